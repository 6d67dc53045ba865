"""A linear, truncation-tolerant MCAP reader that yields raw message batches.

Why not `mcap.reader.make_reader`: its seeking reader needs the summary section (it
returns nothing on a file whose recording crashed, and raises ``KeyError`` on valid
files whose summary does not repeat schemas and channels); its non-seeking reader
builds one Python object per message. This reader walks the records in file order
(spec: https://mcap.dev/spec): Schema, Channel, Message and Metadata records in the data
section, Chunks decompressed one at a time (``""``, ``zstd``, ``lz4``), and the summary's
Statistics (for the expected message count). Per chunk it collects each message's
channel, log time and byte span in the decompressed buffer (`aapd_tools.rosio.read.raw.Batch`),
so memory stays bounded by one chunk whatever the file size.

Damage: a record that runs past the end of the file (a crashed recording) stops the
read with a warning naming the byte offset; the complete messages before it, including
those in the complete part of a truncated chunk (zstd and lz4 decompress partially),
are kept. A chunk whose CRC (when non-zero) does not match its records is skipped with a
warning. Records are skipped by their length prefix, so padded records and unknown
opcodes are fine. Messages are yielded in file order (``log_time_order=False``); the
caller sorts.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path

import lz4.frame
import numpy as np
import zstandard

from aapd_tools.errors import IngestError
from aapd_tools.rosio.read.raw import Batch, Connection, normalize_type
from aapd_tools.rosio.signatures import MCAP_MAGIC

__all__ = ["McapScan"]

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_ATTACHMENT, OP_STATISTICS, OP_METADATA, OP_DATA_END = 9, 11, 12, 15

#: Bytes read at most of a record that claims to run past the end of the file.
MAX_PARTIAL = 256 * 2**20
_MALFORMED = (struct.error, IndexError, ValueError, OverflowError)

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    n = _U32.unpack_from(buf, pos)[0]
    pos += 4
    return bytes(buf[pos : pos + n]).decode("utf-8", "replace"), pos + n


def _strmap(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    n = _U32.unpack_from(buf, pos)[0]
    pos += 4
    end = pos + n
    out: dict[str, str] = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out, end


class McapScan:
    """Stream one MCAP file as raw message batches.

    Attributes (filled while `batches` runs):
        channels: channel id -> `Connection` (schema-less channels get type ``""``).
        metadata: Metadata records, name -> key/value map.
        warnings: what went wrong (truncation point, bad CRC), one line each.
        expected: message count from the Statistics record, or None.
        profile: the Header's profile (``ros2``, ``ros1``, ``""``).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.channels: dict[int, Connection] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.warnings: list[str] = []
        self.expected: int | None = None
        self.profile = ""
        self._schemas: dict[int, tuple[str, str, str]] = {}

    # -- records -----------------------------------------------------------------
    def _schema(self, buf: bytes | memoryview, pos: int) -> None:
        sid = _U16.unpack_from(buf, pos)[0]
        name, p = _string(buf, pos + 2)
        enc, p = _string(buf, p)
        n = _U32.unpack_from(buf, p)[0]
        data = bytes(buf[p + 4 : p + 4 + n]).decode("utf-8", "replace")
        self._schemas[sid] = (name, enc, data)

    def _channel(self, buf: bytes | memoryview, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, p = _string(buf, pos + 4)
        enc, p = _string(buf, p)
        name, senc, data = self._schemas.get(sid, ("", "", ""))
        typ = normalize_type(name) if name else ""
        self.channels[cid] = Connection(topic, typ, enc, senc, data)

    def _records(
        self, buf: bytes | memoryview, pos: int, end: int, out: list[int], where: str
    ) -> int:
        """Walk records in ``buf[pos:end]``; collect message record offsets; return stop."""
        rec = _REC.unpack_from
        add = out.append
        while pos + 9 <= end:
            op, ln = rec(buf, pos)
            nxt = pos + 9 + ln
            if nxt > end:
                break
            if op == OP_MESSAGE:
                if ln >= 22:
                    add(pos)
            elif op == OP_SCHEMA or op == OP_CHANNEL:
                try:
                    (self._schema if op == OP_SCHEMA else self._channel)(buf, pos + 9)
                except _MALFORMED:
                    break
            pos = nxt
        if pos < end:
            self.warnings.append(f"{self.path}: {where} ends inside a record at byte {pos}")
        return pos

    @staticmethod
    def _batch(buf: bytes, out: list[int]) -> Batch | None:
        """Message records at offsets ``out`` of ``buf`` -> a `Batch` (numpy gathers)."""
        if not out:
            return None
        u8 = np.frombuffer(buf, dtype=np.uint8)
        pos = np.asarray(out, dtype=np.int64)  # [n] record starts (opcode byte)

        def field(offset: int, size: int, dtype: str) -> np.ndarray:
            idx = pos[:, None] + (offset + np.arange(size, dtype=np.int64))  # [n, size]
            return np.ascontiguousarray(u8[idx]).view(dtype)[:, 0].astype(np.int64)

        length = field(1, 8, "<u8") - 22
        return Batch(field(9, 2, "<u2"), field(15, 8, "<u8"), u8, pos + 31, length)

    def _chunk(self, content: bytes, offset: int, complete: bool) -> Batch | None:
        try:
            _s, _e, size, crc = struct.unpack_from("<QQQI", content, 0)
            comp, p = _string(content, 28)
            n = _U64.unpack_from(content, p)[0]
        except struct.error:
            self.warnings.append(f"{self.path}: chunk at byte {offset} is cut before its records")
            return None
        data = content[p + 8 : p + 8 + n]
        whole = complete and len(data) == n
        try:
            if comp == "":
                records = data
            elif comp == "zstd":  # streaming: never trusts the stated size for allocation
                records = zstandard.ZstdDecompressor().decompressobj().decompress(data)
            elif comp == "lz4":
                if whole:
                    records = lz4.frame.decompress(data)
                else:
                    records = lz4.frame.LZ4FrameDecompressor().decompress(data)
            else:
                self.warnings.append(
                    f"{self.path}: chunk at byte {offset} has unknown compression {comp!r}, skipped"
                )
                return None
        except (zstandard.ZstdError, RuntimeError, ValueError) as err:
            self.warnings.append(
                f"{self.path}: chunk at byte {offset} does not decompress ({err}), skipped"
            )
            return None
        if whole and len(records) != size:
            self.warnings.append(
                f"{self.path}: chunk at byte {offset} decompresses to {len(records)} bytes,"
                f" not {size}; skipped"
            )
            return None
        if whole and crc != 0 and zlib.crc32(records) != crc:
            self.warnings.append(f"{self.path}: chunk at byte {offset} fails its CRC, skipped")
            return None
        out: list[int] = []
        where = f"chunk at byte {offset}" + ("" if whole else " (cut short)")
        self._records(records, 0, len(records), out, where)
        return self._batch(records, out)

    # -- the file ----------------------------------------------------------------
    def batches(self) -> Iterator[Batch]:
        """Yield the file's messages chunk by chunk, in file order.

        Raises:
            IngestError: the file is not MCAP (bad magic) or cannot be opened.
        """
        try:
            f = self.path.open("rb")
        except OSError as err:
            msg = f"{self.path}: cannot open ({err.strerror})"
            raise IngestError(msg) from err
        with f:
            magic = f.read(8)
            if magic != MCAP_MAGIC:
                msg = f"{self.path}: not an MCAP file (bad magic)"
                raise IngestError(msg)
            size = os.fstat(f.fileno()).st_size
            offset = 8
            loose: list[int] = []  # offsets of whole message records in b"".join(loose_bufs)
            loose_bufs: list[bytes] = []
            loose_size = 0
            ended = False
            while True:
                head = f.read(9)
                if len(head) < 9:
                    if head or not ended:
                        self.warnings.append(
                            f"{self.path}: truncated: reading stopped at byte {offset} (no footer)"
                        )
                    break
                op, ln = _REC.unpack(head)
                if op == OP_FOOTER:
                    break
                if op == OP_ATTACHMENT:
                    f.seek(ln, 1)
                    offset += 9 + ln
                    continue
                remaining = size - offset - 9
                content = f.read(ln if ln <= remaining else min(remaining, MAX_PARTIAL))
                complete = len(content) == ln
                try:
                    if op == OP_CHUNK:
                        batch = self._chunk(content, offset, complete)
                    else:
                        batch = None
                        self._record(op, content, complete)
                except _MALFORMED as err:
                    self.warnings.append(
                        f"{self.path}: malformed record at byte {offset} ({err}),"
                        " reading stopped there"
                    )
                    break
                if batch is not None:
                    yield batch
                if complete and op == OP_MESSAGE:
                    if ln >= 22:
                        loose.append(loose_size)
                        loose_bufs.append(head)
                        loose_bufs.append(content)
                        loose_size += 9 + ln
                    if len(loose) >= 4096:
                        yield from self._flush(loose, loose_bufs)
                        loose, loose_bufs, loose_size = [], [], 0
                elif op == OP_DATA_END:
                    ended = True
                if not complete:
                    self.warnings.append(
                        f"{self.path}: truncated: record at byte {offset} is cut short,"
                        f" reading stopped at byte {offset + 9 + len(content)}"
                    )
                    break
                offset += 9 + ln
            yield from self._flush(loose, loose_bufs)

    def _record(self, op: int, content: bytes, complete: bool) -> None:
        """Schema, Channel, Metadata, Statistics and Header records of the file level."""
        if not complete:
            return
        if op == OP_SCHEMA:
            self._schema(content, 0)
        elif op == OP_CHANNEL:
            self._channel(content, 0)
        elif op == OP_METADATA:
            name, p = _string(content, 0)
            self.metadata[name], _ = _strmap(content, p)
        elif op == OP_STATISTICS:
            self.expected = _U64.unpack_from(content, 0)[0]
        elif op == OP_HEADER:
            self.profile, _ = _string(content, 0)

    def _flush(self, loose: list[int], bufs: list[bytes]) -> Iterator[Batch]:
        if loose:
            batch = self._batch(b"".join(bufs), loose)
            if batch is not None:
                yield batch

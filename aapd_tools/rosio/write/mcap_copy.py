"""Copy MCAP files record by record, chunks verbatim, and append new channels of messages.

`copy_mcap` walks each input file in file order (spec: https://mcap.dev/spec) and
writes one output MCAP file:

- the input's Header profile (the first file's), a new ``library`` string;
- Schema, Channel, Metadata and Attachment records byte for byte (the first copy of
  each schema/channel id; a later record with the same id must agree, else
  `OutputError`), so ids, encodings, schema text and channel metadata (QoS) survive;
- every complete Chunk byte for byte (still compressed); its Message Index records are
  recomputed from the decompressed records (an input without indexes gets them);
- Message records found outside chunks, plus the new messages, go into new chunks
  (zstd) after the copied ones, in log-time order;
- a fresh summary: Schemas, Channels, Statistics, Chunk/Attachment/Metadata Indexes,
  Summary Offsets and a Footer with its CRC. The data-section CRC in DataEnd is 0
  ("not computed", allowed by the spec).

The Chunk, Message Index and summary byte layout is the bulk writer's
(`aapd_tools.rosio.write.mcap_layout`).

Choices: the new messages' chunks overlap the copied chunks in time (MCAP allows it;
indexed readers such as Foxglove, mcap's ``make_reader`` and rosbags merge by the chunk
indexes), so the input's bytes never need re-encoding. A truncated input (a record
running past the end of the file: a crashed recording) stops the copy of that file at
the last complete record with a warning naming the byte offset; the messages of a
partial chunk are not copied. Several input files (a split rosbag2 bag) are copied one
after the other into one output; their schema and channel ids must agree.
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from aapd_tools.errors import IngestError, OutputError
from aapd_tools.rosio.signatures import MCAP_MAGIC
from aapd_tools.rosio.write.mcap_layout import chunk_head, record_bytes, summary_bytes, write_chunk
from aapd_tools.version import __version__

__all__ = ["Additions", "AdditionsFactory", "CopySummary", "NewChannel", "copy_mcap"]

_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_NEW_CHUNK_BYTES = 1 << 20


class NewChannel(NamedTuple):
    """A channel to add and its messages.

    Attributes:
        topic: topic name.
        schema_name: schema (type) name, e.g. ``aapd_msgs/msg/Detection``.
        schema_encoding: e.g. ``ros2msg``.
        schema_data: the schema text, UTF-8.
        message_encoding: e.g. ``cdr``.
        log_time: ``[n]`` int64, ns since the Unix epoch (publish time = log time).
        data: the ``n`` serialised messages.
    """

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    log_time: np.ndarray
    data: list[bytes]


class Additions(NamedTuple):
    """What to add to the copy: new channels with their messages, new Metadata records."""

    channels: Sequence[NewChannel]
    metadata: Sequence[tuple[str, dict[str, str]]] = ()


#: ``(earliest input log time or None, input Metadata records) -> Additions``.
AdditionsFactory = Callable[[int | None, dict[str, dict[str, str]]], Additions]


class CopySummary(NamedTuple):
    """What `copy_mcap` wrote.

    Attributes:
        copied_messages: input messages copied.
        added_messages: new messages written.
        start_ns: earliest log time of the input messages (None if none).
        topics: topic -> message count, every channel of the output.
        metadata: the input's Metadata records, name -> key/value map.
        warnings: truncation or skipped records, one line each.
    """

    copied_messages: int
    added_messages: int
    start_ns: int | None
    topics: dict[str, int]
    metadata: dict[str, dict[str, str]]
    warnings: list[str]


def _parse(cls, body: bytes):
    return cls.read(ReadDataStream(io.BytesIO(body)))


def _decompress(compression: str, data: bytes, size: int, where: str) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        return lz4.frame.decompress(data)
    msg = f"{where}: unsupported chunk compression {compression!r}"
    raise OutputError(msg)


@dataclass
class _State:
    """Everything the output's summary needs, gathered while writing."""

    out: BinaryIO
    pos: int = 0
    schemas: dict[int, Schema] = field(default_factory=dict)
    schema_raw: dict[int, bytes] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    channel_raw: dict[int, bytes] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    metadata_indexes: list[MetadataIndex] = field(default_factory=list)
    attachment_indexes: list[AttachmentIndex] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    loose: list[tuple[int, int, bytes]] = field(default_factory=list)  # (log, cid, record)
    start: int | None = None
    end: int | None = None
    messages: int = 0
    warnings: list[str] = field(default_factory=list)

    def emit(self, data: bytes) -> int:
        at = self.pos
        self.out.write(data)
        self.pos += len(data)
        return at

    def seen(self, lo: int, hi: int, n: int) -> None:
        self.start = lo if self.start is None else min(self.start, lo)
        self.end = hi if self.end is None else max(self.end, hi)
        self.messages += n


def _index_records(records: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Channel id, log time and offset of every Message record in a chunk's records."""
    cids, times, offs = [], [], []
    pos, end = 0, len(records)
    unpack, msg = _REC.unpack_from, _MSG.unpack_from
    while pos + 9 <= end:
        op, ln = unpack(records, pos)
        if op == Opcode.MESSAGE:
            cid, _, t, _ = msg(records, pos + 9)
            cids.append(cid)
            times.append(t)
            offs.append(pos)
        pos += 9 + ln
    return (
        np.asarray(cids, dtype=np.int64),
        np.asarray(times, dtype=np.uint64),
        np.asarray(offs, dtype=np.uint64),
    )


def _write_chunk(
    st: _State,
    head: bytes,
    compressed: bytes,
    compression: str,
    uncompressed_size: int,
    cids: np.ndarray,
    times: np.ndarray,
    offs: np.ndarray,
) -> None:
    """Emit a Chunk and its Message Indexes (`write_chunk`); index and count it."""
    st.chunk_indexes.append(
        write_chunk(st.emit, head, compressed, compression, uncompressed_size, cids, times, offs)
    )
    uniq, n = np.unique(cids, return_counts=True)
    for cid, k in zip(uniq.tolist(), n.tolist(), strict=True):
        st.counts[cid] = st.counts.get(cid, 0) + k


def _copy_chunk(st: _State, body: bytes, where: str) -> None:
    size, crc = struct.unpack_from("<QI", body, 16)
    (clen,) = struct.unpack_from("<I", body, 28)
    compression = body[32 : 32 + clen].decode()
    (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
    data_at = 40 + clen
    compressed = body[data_at : data_at + dlen]
    records = _decompress(compression, compressed, size, where)
    if crc and zlib.crc32(records) != crc:
        st.warnings.append(f"{where}: chunk CRC mismatch, chunk not copied")
        return
    cids, times, offs = _index_records(records)
    _register_inline(st, records, where)
    head = _REC.pack(Opcode.CHUNK, len(body)) + body[:data_at]
    _write_chunk(st, head, compressed, compression, size, cids, times, offs)
    if cids.size:
        st.seen(int(times.min()), int(times.max()), int(cids.size))


def _register_inline(st: _State, records: bytes, where: str) -> None:
    """Schema and Channel records inside a chunk enter the summary (not re-emitted)."""
    pos, end = 0, len(records)
    while pos + 9 <= end:
        op, ln = _REC.unpack_from(records, pos)
        if op in (Opcode.SCHEMA, Opcode.CHANNEL):
            raw = records[pos : pos + 9 + ln]
            _remember(st, op, raw, where, emit=False)
        pos += 9 + ln


def _remember(st: _State, op: int, raw: bytes, where: str, *, emit: bool) -> None:
    body = raw[9:]
    rec: Any
    table: dict[int, Any]
    if op == Opcode.SCHEMA:
        rec = _parse(Schema, body)
        table, raws, what = st.schemas, st.schema_raw, "schema"
    else:
        rec = _parse(Channel, body)
        table, raws, what = st.channels, st.channel_raw, "channel"
    if rec.id in table:
        if table[rec.id] != rec:
            msg = f"{where}: {what} id {rec.id} is defined twice with different contents"
            raise OutputError(msg)
        return
    table[rec.id] = rec
    raws[rec.id] = raw
    if emit:
        st.emit(raw)


def _copy_file(st: _State, path: Path) -> None:
    """Copy one input file's data section into the output."""
    where = str(path)
    try:
        f = path.open("rb")
    except OSError as err:
        msg = f"{path}: cannot open ({err.strerror})"
        raise IngestError(msg) from err
    with f:
        if f.read(8) != MCAP_MAGIC:
            msg = f"{path}: not an MCAP file"
            raise IngestError(msg)
        offset = 8
        while True:
            head = f.read(9)
            if len(head) == 0:
                st.warnings.append(f"{where}: no footer (truncated at byte {offset})")
                return
            if len(head) < 9:
                st.warnings.append(f"{where}: truncated at byte {offset}; copied what precedes")
                return
            op, ln = _REC.unpack(head)
            body = f.read(ln)
            if len(body) < ln:
                st.warnings.append(
                    f"{where}: truncated at byte {offset} (a record runs past the end);"
                    " copied every complete record before it"
                )
                return
            raw = head + body
            if op in (Opcode.SCHEMA, Opcode.CHANNEL):
                _remember(st, op, raw, where, emit=True)
            elif op == Opcode.CHUNK:
                _copy_chunk(st, body, f"{where} byte {offset}")
            elif op == Opcode.MESSAGE:
                cid, _, t, _ = _MSG.unpack_from(body, 0)
                st.loose.append((t, cid, raw))
                st.seen(t, t, 1)
            elif op == Opcode.METADATA:
                rec = _parse(Metadata, body)
                st.metadata.setdefault(rec.name, {}).update(rec.metadata)
                at = st.emit(raw)
                st.metadata_indexes.append(MetadataIndex(offset=at, length=len(raw), name=rec.name))
            elif op == Opcode.ATTACHMENT:
                rec = _parse(Attachment, body)
                at = st.emit(raw)
                st.attachment_indexes.append(
                    AttachmentIndex(
                        offset=at,
                        length=len(raw),
                        log_time=rec.log_time,
                        create_time=rec.create_time,
                        data_size=len(rec.data),
                        name=rec.name,
                        media_type=rec.media_type,
                    )
                )
            elif op in (Opcode.DATA_END, Opcode.FOOTER):
                return  # the summary is rebuilt
            # Header, MessageIndex, ChunkIndex, Statistics, ...: rebuilt or not needed
            offset += 9 + ln


def _new_chunks(st: _State, messages: list[tuple[int, int, bytes]]) -> None:
    """Write (log time, channel id, Message record) tuples as zstd chunks, time order."""
    messages.sort(key=lambda m: (m[0], m[1]))
    zstd = zstandard.ZstdCompressor(level=3)
    a = 0
    while a < len(messages):
        size, b = 0, a
        while b < len(messages) and (size < _NEW_CHUNK_BYTES or b == a):
            size += len(messages[b][2])
            b += 1
        part = messages[a:b]
        records = b"".join(m[2] for m in part)
        cids = np.array([m[1] for m in part], dtype=np.int64)
        times = np.array([m[0] for m in part], dtype=np.uint64)
        lens = np.array([len(m[2]) for m in part], dtype=np.uint64)
        offs = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.uint64)
        compressed = zstd.compress(records)
        head = chunk_head(
            int(times.min()), int(times.max()), len(records), zlib.crc32(records), "zstd",
            len(compressed),
        )  # fmt: skip
        _write_chunk(st, head, compressed, "zstd", len(records), cids, times, offs)
        a = b


def _summary(st: _State, rb: RecordBuilder, profile_stats: tuple[int, int]) -> None:
    st.emit(record_bytes(rb, DataEnd(data_section_crc=0)))
    lo, hi = profile_stats
    stats = Statistics(
        message_count=sum(st.counts.values()),
        schema_count=len(st.schemas),
        channel_count=len(st.channels),
        attachment_count=len(st.attachment_indexes),
        metadata_count=len(st.metadata_indexes),
        chunk_count=len(st.chunk_indexes),
        message_start_time=lo,
        message_end_time=hi,
        channel_message_counts={cid: st.counts.get(cid, 0) for cid in sorted(st.channels)},
    )
    st.emit(
        summary_bytes(
            rb,
            st.pos,
            schemas=[st.schemas[i] for i in sorted(st.schemas)],
            channels=[st.channels[i] for i in sorted(st.channels)],
            statistics=stats,
            chunk_indexes=st.chunk_indexes,
            attachment_indexes=st.attachment_indexes,
            metadata_indexes=st.metadata_indexes,
        )
    )


def _profile(path: Path) -> str:
    try:
        with path.open("rb") as f:
            head = f.read(8 + 9)
            if len(head) < 17 or head[:8] != MCAP_MAGIC or head[8] != Opcode.HEADER:
                return ""
            (ln,) = struct.unpack_from("<Q", head, 9)
            return _parse(Header, f.read(ln)).profile
    except (OSError, struct.error, UnicodeDecodeError):
        return ""


def copy_mcap(
    sources: Sequence[Path],
    out: BinaryIO,
    additions: AdditionsFactory,
) -> CopySummary:
    """Copy MCAP files into ``out`` and add channels of new messages (module docstring).

    Args:
        sources: the input MCAP files, in order.
        out: a binary stream at offset 0.
        additions: called once the inputs are copied with (earliest input log time or
            None, the inputs' Metadata records), so stamps can depend on the recording
            start; returns the channels to add (their topics must not exist in the
            input) and extra Metadata records ``(name, map)``.

    Returns:
        What was written.

    Raises:
        IngestError: an input is missing or not MCAP.
        OutputError: conflicting schema/channel ids, a new topic that exists already, an
            unsupported chunk compression.
    """
    rb = RecordBuilder()
    st = _State(out)
    st.emit(MCAP_MAGIC)
    profile = _profile(Path(sources[0])) if sources else ""
    st.emit(record_bytes(rb, Header(profile=profile, library=f"aapd-tools {__version__} annotate")))
    for path in sources:
        _copy_file(st, Path(path))
    copied = st.messages
    start = st.start
    add = additions(start, st.metadata)
    new = list(add.channels)
    topics_in = {c.topic for c in st.channels.values()}
    clash = sorted(topics_in & {c.topic for c in new})
    if clash:
        msg = (
            f"the input already has topic {clash[0]} (an annotated file?); "
            "annotate the original recording"
        )
        raise OutputError(msg)
    for name, data in add.metadata:
        rec = Metadata(name=name, metadata={str(k): str(v) for k, v in sorted(data.items())})
        raw = record_bytes(rb, rec)
        at = st.emit(raw)
        st.metadata_indexes.append(MetadataIndex(offset=at, length=len(raw), name=name))
    next_schema = max(st.schemas, default=0) + 1
    next_channel = max(st.channels, default=0) + 1
    by_type: dict[tuple[str, str, bytes], int] = {}
    added = 0
    messages = list(st.loose)
    for nc in new:
        key = (nc.schema_name, nc.schema_encoding, nc.schema_data)
        if key not in by_type:
            schema = Schema(
                id=next_schema,
                data=nc.schema_data,
                encoding=nc.schema_encoding,
                name=nc.schema_name,
            )
            next_schema += 1
            _remember(st, Opcode.SCHEMA, record_bytes(rb, schema), "new schema", emit=True)
            by_type[key] = schema.id
        cid = next_channel
        next_channel += 1
        channel = Channel(
            id=cid, topic=nc.topic, message_encoding=nc.message_encoding, metadata={},
            schema_id=by_type[key],
        )  # fmt: skip
        _remember(st, Opcode.CHANNEL, record_bytes(rb, channel), "new channel", emit=True)
        times = np.asarray(nc.log_time, dtype=np.int64)
        for seq, (t, payload) in enumerate(zip(times.tolist(), nc.data, strict=True)):
            head = struct.pack("<BQ", Opcode.MESSAGE, 22 + len(payload))
            messages.append((t, cid, head + _MSG.pack(cid, seq, t, t) + payload))
        if times.size:
            st.seen(int(times.min()), int(times.max()), 0)
        added += int(times.size)
    _new_chunks(st, messages)
    _summary(st, rb, (st.start or 0, st.end or 0))
    topics = {st.channels[c].topic: st.counts.get(c, 0) for c in sorted(st.channels)}
    return CopySummary(copied, added, start, topics, st.metadata, st.warnings)

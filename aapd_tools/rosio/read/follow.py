"""A recording being written: how much of it has landed whole, and whether it is closed.

`Follow` watches an MCAP file, or a rosbag2 folder whose MCAP split files appear one
after another, without reading any message. It walks the record headers (opcode and
length, https://mcap.dev/spec) from where it stopped last, so each poll costs a few
``read`` calls however long the file: a record counts as landed only once all of its
bytes are on disk, so a chunk the recorder is still writing is never read. For each
landed Chunk it reads the chunk's ``message_end_time`` (the first 16 bytes of its
content), the recording clock the file has reached.

A file is closed when its Footer record and the closing magic have landed. A rosbag2
folder is closed when ``metadata.yaml`` has appeared (the recorder writes it at the end,
after its last split's footer) and every split is closed. `Follow.prefix` copies what
has landed whole into a folder (each split cut at its last whole record), so the usual
readers read exactly that and nothing half-written.

Only MCAP storage is followed: a ``.db3`` split is an SQLite database whose pages are
rewritten in place, so "what has landed" is not a prefix of the file (`FollowError`).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from aapd_tools.errors import IngestError
from aapd_tools.rosio.read.parts import natural_key
from aapd_tools.rosio.signatures import MCAP_MAGIC

__all__ = ["Follow", "FollowError"]

_OP_FOOTER, _OP_CHUNK = 0x02, 0x06
_REC = struct.Struct("<BQ")
_U64 = struct.Struct("<Q")
#: A record longer than this is damage (no recorder writes one).
_MAX_RECORD = 1 << 40


class FollowError(IngestError):
    """The input cannot be followed while it is written (db3 storage, not MCAP)."""


@dataclass
class _File:
    """One MCAP file's walk: the end of its last whole record, and what it landed."""

    path: Path
    whole: int = 0  # bytes that are whole records (the magic counts)
    chunks: int = 0
    end_ns: int | None = None  # the latest chunk's message_end_time
    closed: bool = False
    bad: str = ""

    def poll(self) -> bool:
        """Walk the records that landed since the last poll; True when something did."""
        if self.closed or self.bad:
            return False
        try:
            size = self.path.stat().st_size
        except OSError:
            return False
        if self.whole and size <= self.whole:
            return False  # nothing new on disk: no open, no read (an idle poll is a stat)
        before = self.whole
        with self.path.open("rb") as f:
            if self.whole == 0:
                if size < len(MCAP_MAGIC):
                    return False
                if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                    self.bad = f"{self.path}: not an MCAP file (bad magic)"
                    return False
                self.whole = len(MCAP_MAGIC)
            while self.whole + 9 <= size:
                f.seek(self.whole)
                op, ln = _REC.unpack(f.read(9))
                if ln > _MAX_RECORD:
                    self.bad = f"{self.path}: malformed record at byte {self.whole}"
                    break
                end = self.whole + 9 + ln
                if end > size:
                    break  # still being written
                if op == _OP_CHUNK and ln >= 16:
                    self.chunks += 1
                    self.end_ns = max(self.end_ns or 0, _U64.unpack(f.read(16)[8:16])[0])
                self.whole = end
                if op == _OP_FOOTER:
                    if size >= end + len(MCAP_MAGIC):
                        f.seek(end)
                        if f.read(len(MCAP_MAGIC)) == MCAP_MAGIC:
                            self.whole = end + len(MCAP_MAGIC)
                            self.closed = True
                    else:
                        self.whole = self.whole - 9 - ln  # wait for the magic
                    break
        return self.whole != before or self.closed


def _db3(path: Path) -> str:
    return (
        f"{path}: db3 storage cannot be followed while it is written (SQLite rewrites its "
        "pages in place); record with `ros2 bag record -s mcap`, or run aapd detect once "
        "the recording is finished"
    )


@dataclass
class Follow:
    """A recording being written (module docstring).

    Attributes:
        path: the MCAP file or rosbag2 folder.
        files: the storage files seen so far, in natural name order.
    """

    path: Path
    files: list[_File] = field(default_factory=list)

    def exists(self) -> bool:
        """Whether the recording has appeared (a folder: with a storage file in it)."""
        if self.path.is_dir():
            self._scan_folder()
            return bool(self.files)
        return self.path.is_file()

    def _scan_folder(self) -> None:
        found = sorted((p for p in self.path.iterdir() if p.is_file()), key=natural_key)
        db3 = [p for p in found if p.suffix == ".db3"]
        if db3:
            raise FollowError(_db3(db3[0]))
        known = {f.path for f in self.files}
        self.files += [_File(p) for p in found if p.suffix == ".mcap" and p not in known]

    def poll(self) -> bool:
        """Walk what landed since the last poll; True when something did.

        Raises:
            FollowError: db3 storage; IngestError: a file is not MCAP.
        """
        if self.path.suffix == ".db3":
            raise FollowError(_db3(self.path))
        if self.path.is_dir():
            self._scan_folder()
        elif not self.files and self.path.is_file():
            self.files = [_File(self.path)]
        grew = False
        for f in self.files:
            grew |= f.poll()
            if f.bad:
                raise IngestError(f.bad)
        return grew

    @property
    def closed(self) -> bool:
        """The recorder closed the recording (module docstring)."""
        if not self.files or not all(f.closed for f in self.files):
            return False
        return not self.path.is_dir() or (self.path / "metadata.yaml").is_file()

    @property
    def whole_bytes(self) -> int:
        """Bytes landed as whole records, over every file."""
        return sum(f.whole for f in self.files)

    @property
    def chunks(self) -> int:
        """Whole chunks landed, over every file."""
        return sum(f.chunks for f in self.files)

    @property
    def end_ns(self) -> int | None:
        """The recording clock the landed chunks reach (None before the first)."""
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        return max(ends) if ends else None

    @property
    def torn_bytes(self) -> int:
        """Bytes on disk past the last whole record (a chunk still being written, or
        cut by a recorder that died)."""
        out = 0
        for f in self.files:
            try:
                out += max(0, f.path.stat().st_size - f.whole)
            except OSError:
                pass
        return out

    def prefix(self, folder: Path) -> Path:
        """Copy what has landed whole into ``folder``; the path to read (a file, or a
        folder of split files without ``metadata.yaml``)."""
        folder.mkdir(parents=True, exist_ok=True)
        outs = []
        for f in self.files:
            dst = folder / f.path.name
            with f.path.open("rb") as src, dst.open("wb") as out:
                _copy(src, out, f.whole)
            outs.append(dst)
        if self.path.is_dir():
            return folder
        return outs[0]


def _copy(src: BinaryIO, out: BinaryIO, n: int) -> None:
    """The first ``n`` bytes of ``src`` into ``out``."""
    left = n
    while left > 0:
        buf = src.read(min(left, 1 << 22))
        if not buf:
            break
        out.write(buf)
        left -= len(buf)
    out.flush()

"""Whether the storage files of a folder without ``metadata.yaml`` are one recording.

A rosbag2 recorder that crashed, or is still running, leaves its split files
(``bag_0.mcap``, ``bag_1.mcap``, ...) without the ``metadata.yaml`` it writes at the end;
``aapd simulate --replicates 3`` leaves three separate recordings in one folder. Only the
first is one recording. Split files of one recording have, in natural name order:

- one storage kind (all ``.mcap`` or all ``.db3``);
- one set of topics (the recorder registers every topic it records in each split);
- clocks that follow on: each file starts where the one before it ended, within
  `FOLLOW_ON_S` either way (a split cuts the stream at one instant; recordings of the
  same scenario all start at t = 0 and overlap entirely).

`separate_reason` says why files are not one recording (None when they are). Each file's
topics and time range come from its MCAP summary (footer and statistics) or the SQLite
index when there is one, else from reading its messages.
"""

from __future__ import annotations

import functools
import itertools
import re
import sqlite3
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import NamedTuple

from aapd_tools.errors import IngestError

__all__ = [
    "FOLLOW_ON_S",
    "FileSpan",
    "clock_text",
    "file_span",
    "natural_key",
    "recordings_beside",
    "separate_reason",
    "storage_files",
]

#: How far a split's first message may be from the previous split's last (s), either way.
FOLLOW_ON_S = 5.0

_NS = 1_000_000_000


def natural_key(path: Path) -> list[object]:
    """Sort key: numbers in the name compare as numbers (``bag_2`` before ``bag_10``)."""
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", path.name)]


def storage_files(folder: Path) -> list[Path]:
    """The ``.mcap`` and ``.db3`` files directly in ``folder``, in natural name order."""
    return sorted(
        (f for f in folder.iterdir() if f.suffix in (".mcap", ".db3") and f.is_file()),
        key=natural_key,
    )


def recordings_beside(folder: Path, suffixes: Sequence[str] = (".bag",)) -> list[Path]:
    """What in ``folder`` is a recording other than its storage files: rosbag2
    sub-folders (they hold ``metadata.yaml``) and files with one of ``suffixes``, sorted."""
    return sorted(
        q for q in folder.iterdir()
        if (q.is_dir() and (q / "metadata.yaml").is_file())
        or (q.is_file() and q.suffix.lower() in suffixes)
    )  # fmt: skip


class FileSpan(NamedTuple):
    """One storage file's kind, topics and time range (ns of its clock, ends included)."""

    path: Path
    kind: str
    topics: frozenset[str]
    start_ns: int | None
    end_ns: int | None


def _mcap_summary(path: Path) -> FileSpan | None:
    from mcap.reader import make_reader

    try:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # no footer, a cut file: read its messages instead
        return None
    if summary is None or summary.statistics is None:
        return None
    st = summary.statistics
    topics = frozenset(c.topic for c in summary.channels.values())
    if st.message_count == 0:
        return FileSpan(path, ".mcap", topics, None, None)
    return FileSpan(path, ".mcap", topics, int(st.message_start_time), int(st.message_end_time))


def _db3_index(path: Path) -> FileSpan | None:
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    except sqlite3.Error:
        return None
    try:
        topics = frozenset(str(r[0]) for r in con.execute("SELECT name FROM topics"))
        lo, hi = con.execute("SELECT min(timestamp), max(timestamp) FROM messages").fetchone()
    except sqlite3.DatabaseError:
        return None
    finally:
        con.close()
    return FileSpan(path, ".db3", topics, None if lo is None else int(lo),
                    None if hi is None else int(hi))  # fmt: skip


def _scanned(path: Path) -> FileSpan:
    from aapd_tools.rosio.read.db3 import Db3Source
    from aapd_tools.rosio.read.mcap_scan import McapScan

    sources = [McapScan(path) if path.suffix == ".mcap" else Db3Source(path)]
    lo: int | None = None
    hi: int | None = None
    topics: set[str] = set()
    for src in sources:
        for batch in src.batches():
            if len(batch.log_time):
                a, b = int(batch.log_time.min()), int(batch.log_time.max())
                lo = a if lo is None else min(lo, a)
                hi = b if hi is None else max(hi, b)
        topics.update(c.topic for c in src.channels.values())
    return FileSpan(path, path.suffix, frozenset(topics), lo, hi)


def file_span(path: Path) -> FileSpan:
    """A storage file's `FileSpan` (from its summary or index when it has one).

    Kept per (path, size, modification time): expanding a folder, reading it and a
    worker's reading of it each ask, and a file without a summary is read whole to
    answer; a file that grows is a new key.

    Raises:
        IngestError: the file cannot be read.
    """
    try:
        st = path.stat()
    except OSError as err:
        msg = f"{path}: cannot open ({err.strerror})"
        raise IngestError(msg) from err
    return _span(path, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=256)
def _span(path: Path, size: int, mtime_ns: int) -> FileSpan:
    del size, mtime_ns  # (the cache key)
    quick = _mcap_summary(path) if path.suffix == ".mcap" else _db3_index(path)
    return quick if quick is not None else _scanned(path)


#: Log times from here on (2001-09-09) are a wall clock, shown as UTC dates.
WALL_CLOCK_NS = 10**18


def clock_text(name: str, start_ns: int, end_ns: int) -> str:
    """A recording's time range in words: a UTC date on a wall clock, else seconds of its
    own clock."""
    if start_ns >= WALL_CLOCK_NS:
        when = datetime.fromtimestamp(start_ns / _NS, tz=UTC)
        return f"{name} from {when:%Y-%m-%d %H:%M:%S} UTC for {(end_ns - start_ns) / _NS:.1f} s"
    return f"{name} from t = {start_ns / _NS:.2f} s to {end_ns / _NS:.2f} s of its clock"


def _clock(span: FileSpan) -> str:
    if span.start_ns is None or span.end_ns is None:
        return f"{span.path.name} (no messages)"
    return clock_text(span.path.name, span.start_ns, span.end_ns)


def separate_reason(files: Sequence[Path]) -> str | None:
    """Why ``files`` (natural name order) are not the split files of one recording, or
    None when they are (module docstring). One file is always one recording.

    Raises:
        IngestError: a file cannot be read.
    """
    if len(files) < 2:
        return None
    kinds = sorted({f.suffix for f in files})
    if len(kinds) > 1:
        return f"they mix {' and '.join(kinds)} storage"
    spans = [file_span(f) for f in files]
    first = spans[0]
    for s in spans[1:]:
        if s.topics != first.topics:
            extra = sorted(s.topics ^ first.topics)
            return (
                f"their topics differ ({first.path.name} and {s.path.name} differ in "
                f"{', '.join(extra[:3])}{' ...' if len(extra) > 3 else ''})"
            )
    timed = [s for s in spans if s.start_ns is not None and s.end_ns is not None]
    tol = round(FOLLOW_ON_S * _NS)
    for prev, cur in itertools.pairwise(timed):
        assert prev.end_ns is not None and cur.start_ns is not None
        if cur.start_ns < prev.end_ns - tol:
            return f"their clocks overlap ({_clock(prev)}; {_clock(cur)})"
        if cur.start_ns > prev.end_ns + tol:
            return f"their clocks do not follow on ({_clock(prev)}; {_clock(cur)})"
    return None

"""Storage readers: what an input path is, and its messages as raw batches.

Inputs (DESIGN.md §4): an MCAP file (our own reader, `aapd_tools.ingest.mcap_scan`);
a bare rosbag2 ``.db3`` file (``sqlite3`` from the standard library: the ``topics``,
``message_definitions`` when present, and ``messages`` tables, read in row order); a
ROS 1 ``.bag`` (rosbags' ``rosbag1.Reader``, raw bytes, no deserialisation); or a rosbag2
directory: ``metadata.yaml`` names the storage files and the expected message count;
without it (the input of ``ros2 bag reindex``) or when it names files that are missing,
the ``.mcap``/``.db3`` files found in the folder are read in natural name order. The
storage files are always read directly (never through rosbags' rosbag2 reader, which in
0.11.9 returns 0 messages from some valid bags), and a count below the metadata's
``message_count`` is a warning.
"""

from __future__ import annotations

import re
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

import numpy as np
from ruamel.yaml import YAML, YAMLError

from aapd_tools.errors import IngestError
from aapd_tools.ingest.mcap_scan import MAGIC, McapScan
from aapd_tools.ingest.raw import Batch, Channel, normalize_type, pack

__all__ = ["Source", "open_input"]

BATCH = 4096


class Source(Protocol):
    """One storage file: its channels, warnings and expected count fill while reading."""

    path: Path
    channels: dict[int, Channel]
    warnings: list[str]
    expected: int | None
    metadata: dict[str, dict[str, str]]

    def batches(self) -> Iterator[Batch]:
        """Yield raw message batches in file order."""
        ...


class Db3Source:
    """A rosbag2 SQLite storage file, read with the standard library."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.channels: dict[int, Channel] = {}
        self.warnings: list[str] = []
        self.expected: int | None = None
        self.metadata: dict[str, dict[str, str]] = {}

    def batches(self) -> Iterator[Batch]:
        try:
            con = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True)
        except sqlite3.Error as err:
            msg = f"{self.path}: cannot open as SQLite ({err})"
            raise IngestError(msg) from err
        try:
            yield from self._read(con)
        except sqlite3.DatabaseError as err:
            msg = f"{self.path}: not a readable rosbag2 SQLite file ({err})"
            raise IngestError(msg) from err
        finally:
            con.close()

    def _read(self, con: sqlite3.Connection) -> Iterator[Batch]:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"topics", "messages"} <= tables:
            msg = f"{self.path}: SQLite file without rosbag2 'topics' and 'messages' tables"
            raise IngestError(msg)
        defs: dict[str, tuple[str, str]] = {}
        if "message_definitions" in tables:
            for typ, enc, text in con.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                defs[normalize_type(str(typ or ""))] = (str(enc or ""), str(text or ""))
        for tid, name, typ, fmt in con.execute(
            "SELECT id, name, type, serialization_format FROM topics"
        ):
            mtype = normalize_type(str(typ or ""))
            enc, text = defs.get(mtype, ("", ""))
            self.channels[int(tid or 0)] = Channel(
                str(name or ""), mtype, str(fmt or ""), enc, text
            )
        self.expected = int(con.execute("SELECT count(*) FROM messages").fetchone()[0])
        cur = con.execute(
            "SELECT topic_id, timestamp, data FROM messages WHERE typeof(topic_id) = 'integer'"
            " AND typeof(timestamp) = 'integer' AND typeof(data) = 'blob' ORDER BY id"
        )
        while rows := cur.fetchmany(BATCH):
            cids = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
            times = np.fromiter((r[1] for r in rows), dtype=np.int64, count=len(rows))
            buf, starts, lengths = pack([r[2] for r in rows])
            yield Batch(cids, times, buf, starts, lengths)


class Bag1Source:
    """A ROS 1 bag, read raw through rosbags' ``rosbag1.Reader``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.channels: dict[int, Channel] = {}
        self.warnings: list[str] = []
        self.expected: int | None = None
        self.metadata: dict[str, dict[str, str]] = {}

    def batches(self) -> Iterator[Batch]:
        """Yield the bag's messages in blocks of `BATCH`.

        rosbags raises many kinds of exception on a damaged bag (``ReaderError``,
        ``KeyError``, ``AssertionError``, ``struct.error``...): before any message they
        become an `IngestError` naming the file; after some messages, a warning saying
        where reading stopped (the messages read so far are kept).
        """
        from rosbags.rosbag1 import Reader

        done = 0
        try:
            with Reader(self.path) as reader:
                self.expected = reader.message_count
                for c in reader.connections:
                    self.channels[c.id] = Channel(
                        c.topic, normalize_type(c.msgtype), "ros1", "ros1msg", c.msgdef.data
                    )
                cids: list[int] = []
                times: list[int] = []
                datas: list[bytes] = []
                for conn, t, raw in reader.messages():
                    cids.append(conn.id)
                    times.append(t)
                    datas.append(raw)
                    if len(cids) >= BATCH:
                        done += len(cids)
                        yield self._batch(cids, times, datas)
                        cids, times, datas = [], [], []
                if cids:
                    done += len(cids)
                    yield self._batch(cids, times, datas)
        except Exception as err:  # (see the docstring)
            why = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
            if done == 0:
                msg = f"{self.path}: not a readable ROS 1 bag ({why})"
                raise IngestError(msg) from err
            self.warnings.append(
                f"{self.path}: damaged bag, reading stopped after {done} messages ({why})"
            )

    @staticmethod
    def _batch(cids: list[int], times: list[int], datas: list[bytes]) -> Batch:
        buf, starts, lengths = pack(datas)
        return Batch(np.asarray(cids, np.int64), np.asarray(times, np.int64), buf, starts, lengths)


def _natural(path: Path) -> list[object]:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", path.name)]


def _file_source(path: Path) -> Source:
    try:
        with path.open("rb") as f:
            head = f.read(16)
    except OSError as err:
        msg = f"{path}: cannot open ({err.strerror})"
        raise IngestError(msg) from err
    if not head:
        msg = f"{path}: file is empty"
        raise IngestError(msg)
    if head.startswith(MAGIC[:5]):
        return McapScan(path)
    if head.startswith(b"SQLite format 3"):
        return Db3Source(path)
    if head.startswith(b"#ROSBAG V2.0"):
        return Bag1Source(path)
    if head.startswith(b"#ROSBAG"):
        msg = f"{path}: unsupported ROS bag version {head[:12].decode('ascii', 'replace')!r}"
        raise IngestError(msg)
    msg = f"{path}: not a bag (expected MCAP, rosbag2 .db3 or ROS 1 .bag)"
    raise IngestError(msg)


def _rosbag2_dir(path: Path) -> tuple[list[Source], int | None, list[str]]:
    meta_file = path / "metadata.yaml"
    warnings: list[str] = []
    names: list[str] = []
    expected: int | None = None
    if meta_file.is_file():
        try:
            doc = YAML(typ="safe", pure=True).load(meta_file.read_text())
            info = doc["rosbag2_bagfile_information"]
            names = [str(n) for n in info.get("relative_file_paths") or []]
            expected = int(info.get("message_count", 0)) or None
            formats = {
                str(t["topic_metadata"].get("serialization_format", "cdr"))
                for t in info.get("topics_with_message_count") or []
            }
        except (YAMLError, KeyError, TypeError, ValueError, AttributeError) as err:
            warnings.append(f"{meta_file}: unreadable metadata ({err}); reading the files found")
            names, formats = [], set()
        bad = formats - {"cdr"}
        if bad:
            msg = f"{path}: serialization format {sorted(bad)[0]!r} is not supported (only cdr)"
            raise IngestError(msg)
    files = [path / n for n in names]
    missing = [f for f in files if not f.is_file()]
    if missing or not files:
        if missing:
            warnings.append(
                f"{path}: metadata.yaml names missing {missing[0].name}; reading files found"
            )
        elif not meta_file.is_file():
            warnings.append(f"{path}: no metadata.yaml; reading the storage files found")
        files = sorted(
            (f for f in path.iterdir() if f.suffix in (".mcap", ".db3") and f.is_file()),
            key=_natural,
        )
    if not files:
        msg = f"{path}: folder holds no metadata.yaml, .mcap or .db3 storage file"
        raise IngestError(msg)
    return [_file_source(f) for f in files], expected, warnings


def open_input(path: Path | str) -> tuple[list[Source], int | None, list[str]]:
    """The storage files of one input path.

    Returns:
        (sources in reading order, expected message count or None, warnings).

    Raises:
        IngestError: the path is missing, empty, or not a bag.
    """
    path = Path(path)
    if path.is_dir():
        return _rosbag2_dir(path)
    if not path.exists():
        msg = f"{path}: no such file or folder"
        raise IngestError(msg)
    return [_file_source(path)], None, []

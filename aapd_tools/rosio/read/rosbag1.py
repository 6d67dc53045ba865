"""ROS 1 bags (format 2.0), read raw through rosbags' ``rosbag1.Reader`` (no deserialising)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from aapd_tools.errors import IngestError
from aapd_tools.rosio.read.raw import BATCH, Batch, Connection, normalize_type, pack

__all__ = ["Bag1Source"]


class Bag1Source:
    """A ROS 1 bag, read raw through rosbags' ``rosbag1.Reader``."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.channels: dict[int, Connection] = {}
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
                    self.channels[c.id] = Connection(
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
                yield from self._scanned(why, err)
                return
            self.warnings.append(
                f"{self.path}: damaged bag, reading stopped after {done} messages ({why})"
            )

    def _scanned(self, why: str, err: Exception) -> Iterator[Batch]:
        """The bag read record by record, without its index (`rosbag1_scan`), when
        rosbags cannot open it: a recorder that died never wrote the index, a bag cut
        short lost it. A warning says so; no message found is an `IngestError`."""
        from aapd_tools.rosio.read.rosbag1_scan import scan_bag1

        conns: dict[int, tuple[str, str, str]] = {}
        stops: list[str] = []
        cids: list[int] = []
        times: list[int] = []
        datas: list[bytes] = []
        found = 0
        for m in scan_bag1(self.path, conns, stops):
            for cid, (topic, typ, text) in conns.items():
                if cid not in self.channels:
                    self.channels[cid] = Connection(topic, normalize_type(typ), "ros1", "ros1msg",
                                                 text)  # fmt: skip
            if m.conn not in self.channels:  # a message before its connection: damage
                continue
            cids.append(m.conn)
            times.append(m.t_ns)
            datas.append(m.raw)
            if len(cids) >= BATCH:
                found += len(cids)
                yield self._batch(cids, times, datas)
                cids, times, datas = [], [], []
        found += len(cids)
        if found == 0:
            msg = (
                f"{self.path}: not a readable ROS 1 bag ({why}); reading its records without "
                "the index found no message either"
            )
            raise IngestError(msg) from err
        if cids:
            yield self._batch(cids, times, datas)
        self.expected = None
        self.warnings.append(
            f"{self.path}: its index is missing or damaged ({why}): read by scanning its "
            f"chunks, as `rosbag reindex` would ({found} messages)"
        )
        self.warnings.extend(stops)

    @staticmethod
    def _batch(cids: list[int], times: list[int], datas: list[bytes]) -> Batch:
        buf, starts, lengths = pack(datas)
        return Batch(np.asarray(cids, np.int64), np.asarray(times, np.int64), buf, starts, lengths)

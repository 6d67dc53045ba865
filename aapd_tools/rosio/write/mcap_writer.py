"""A bulk MCAP writer for pre-encoded ROS 2 messages (ros2 profile, zstd chunks).

`mcap.writer.Writer.add_message` runs Python code per message, and a 15-minute, 20-robot
bag has hundreds of thousands (docs/decisions.md, "Bulk bag writing"). `McapRos2Writer`
takes whole blocks of messages (a byte matrix
``[n, size]`` per call), sorts the queued messages by (log time, channel) per flush,
builds the Message records' 31-byte headers as a numpy structured array, and writes fixed
size chunks with their Message Index records computed by numpy. The rare records
(header, schemas, channels, metadata, statistics, chunk indexes, footer) go through
`mcap.records`, so their byte format is mcap's own; the Chunk, Message Index and summary
layout is `aapd_tools.rosio.write.mcap_layout`, shared with `copy_mcap`.

File layout (MCAP spec; read back in the tests by mcap's seeking and CRC-validating
linear readers, mcap_ros2's decoder and rosbags):
magic, Header(profile ``ros2``), Schemas, Channels, Metadata, then Chunks each followed by
its Message Indexes (one per channel, channel id order), DataEnd (with the data-section
CRC), and a summary: Schemas, Channels, Statistics, Chunk Indexes, Metadata Indexes,
Summary Offsets, Footer (with summary CRC), magic.

Streaming: `flush` sorts the messages queued so far and writes every chunk they fill;
only the partial last chunk (under ``chunk_size`` bytes) and the summary's indexes stay
in memory. A caller that queues one time slice at a time (each slice's log times above
the previous one's) writes exactly the bytes of queuing everything and calling `finish`
once (docs/decisions.md, "Bags written in time slices").

Choices the spec leaves open: messages are in non-decreasing log time across the whole
file (ties in channel id order, then insertion order); a chunk is closed once its
uncompressed records exceed ``chunk_size`` bytes (1 MiB, as mcap's writer and
rosbag2 do); Message ``sequence`` is the message's index on its channel; schemas and
channels are written once before the first chunk (not inside chunks) and repeated in the
summary. Nothing depends on the wall clock: same input, same bytes.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from aapd_tools.errors import OutputError
from aapd_tools.rosio.serde import msgdef
from aapd_tools.rosio.signatures import MCAP_MAGIC
from aapd_tools.rosio.write.mcap_layout import chunk_head, record_bytes, summary_bytes, write_chunk
from aapd_tools.rosio.write.records import gather_records
from aapd_tools.version import __version__

__all__ = ["McapRos2Writer", "McapSummary"]

#: Message record header: opcode, record length, channel id, sequence, log/publish time.
_MSG_HEADER = np.dtype(
    [
        ("op", "u1"),
        ("length", "<u8"),
        ("channel", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
)  # itemsize 31, packed
_MSG_HEADER_SIZE = _MSG_HEADER.itemsize


class McapSummary(NamedTuple):
    """What a finished MCAP file holds.

    Attributes:
        message_count: number of messages.
        start_ns: earliest log time (ns since the Unix epoch; 0 if no messages).
        end_ns: latest log time (ns; 0 if no messages).
        topic_counts: topic -> number of messages, for every channel (0 allowed).
        chunk_count: number of chunks.
    """

    message_count: int
    start_ns: int
    end_ns: int
    topic_counts: dict[str, int]
    chunk_count: int


class _Block(NamedTuple):
    channel: int
    log_time: np.ndarray  # [n] int64
    publish_time: np.ndarray  # [n] int64
    data: np.ndarray  # [n, size] uint8


class McapRos2Writer:
    """Write an MCAP file (ros2 profile) from blocks of pre-encoded CDR messages.

    Usage::

        with McapRos2Writer(path) as w:
            cid = w.add_channel("/tb3_0/odom", "nav_msgs/msg/Odometry")
            w.add_metadata("aapd", {"aapd.seed": "1"})
            for t, data in slices:  # in time order
                w.add_messages(cid, t, data)  # data [n, size] uint8
                w.flush()

    Schemas, channels and metadata are written by the first `flush` (or `finish`, called
    by ``__exit__`` when no exception occurred) and cannot be added afterwards. Between
    flushes the queued messages are held in memory; each flush's messages must not be
    earlier than the previous flush's.

    Args:
        output: a path (must not exist) or a binary stream positioned at offset 0.
        chunk_size: uncompressed bytes after which a chunk is closed.
        compression: ``"zstd"`` (default), ``"lz4"`` or ``""`` (none).
        zstd_level: zstd compression level (docs/decisions.md, "MCAP chunk compression
            level").
    """

    def __init__(
        self,
        output: Path | str | BinaryIO,
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        zstd_level: int = 1,
    ) -> None:
        if compression not in ("zstd", "lz4", ""):
            msg = f"unknown MCAP chunk compression {compression!r} (zstd, lz4 or none)"
            raise OutputError(msg)
        if chunk_size < 1:
            msg = f"chunk_size must be positive, got {chunk_size}"
            raise OutputError(msg)
        self._output = output
        self._chunk_size = chunk_size
        self._compression = compression
        self._zstd = zstandard.ZstdCompressor(level=zstd_level)
        self._schemas: dict[str, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._topics: dict[str, int] = {}
        self._metadata: list[Metadata] = []
        self._blocks: list[_Block] = []
        self._summary: McapSummary | None = None
        # streaming state, set by `_begin`
        self._out: BinaryIO | None = None
        self._owned: BinaryIO | None = None
        self._rb = RecordBuilder()
        self._pos = 0
        self._crc = 0
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts = np.zeros(1, dtype=np.int64)  # [channels + 1] messages written
        self._start: int | None = None
        self._end: int | None = None
        empty = np.zeros(0, dtype=np.int64)
        self._pending: tuple[list[bytes], np.ndarray, np.ndarray, np.ndarray] = (
            [],
            empty,
            empty,
            empty,
        )

    def __enter__(self) -> McapRos2Writer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.finish()
        elif self._owned is not None:
            self._owned.close()

    # -- registration -----------------------------------------------------------------

    def _check_open(self) -> None:
        if self._out is not None or self._summary is not None:
            msg = "schemas, channels and metadata must be added before the first flush"
            raise OutputError(msg)

    def add_schema(self, typename: str, text: str | None = None) -> int:
        """Register a ``ros2msg`` schema once per type; return its id.

        Args:
            typename: ROS 2 type name, e.g. ``nav_msgs/msg/Odometry``.
            text: the full definition (dependencies appended as ``MSG:`` blocks); by
                default generated from the rosbags type store (`msgdef`).
        """
        if typename not in self._schemas:
            self._check_open()
            data = (text if text is not None else msgdef(typename, "cdr")[0]).encode()
            sid = len(self._schemas) + 1
            self._schemas[typename] = Schema(id=sid, name=typename, encoding="ros2msg", data=data)
        return self._schemas[typename].id

    def add_channel(
        self, topic: str, typename: str, *, metadata: Mapping[str, str] | None = None
    ) -> int:
        """Register a topic (``cdr`` encoding) and its type's schema; return the channel id.

        Raises:
            OutputError: the topic is registered already, or the writing has begun.
        """
        self._check_open()
        if topic in self._topics:
            msg = f"topic {topic!r} is registered already"
            raise OutputError(msg)
        sid = self.add_schema(typename)
        cid = len(self._channels) + 1
        self._channels[cid] = Channel(
            id=cid,
            topic=topic,
            message_encoding="cdr",
            schema_id=sid,
            metadata=dict(metadata or {}),
        )
        self._topics[topic] = cid
        return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add a Metadata record (string keys and values), written before the chunks."""
        self._check_open()
        items = {str(k): str(v) for k, v in sorted(data.items())}
        self._metadata.append(Metadata(name=name, metadata=items))

    def add_messages(
        self,
        channel_id: int,
        log_time: np.ndarray,
        data: np.ndarray,
        *,
        publish_time: np.ndarray | None = None,
    ) -> None:
        """Queue ``n`` messages of one channel, all ``size`` bytes long.

        Args:
            channel_id: from `add_channel`.
            log_time: ``[n]`` ns since the Unix epoch (any order).
            data: ``[n, size]`` uint8, row i the serialised message i.
            publish_time: ``[n]`` ns; defaults to ``log_time``.
        """
        if channel_id not in self._channels:
            msg = f"unknown channel id {channel_id}"
            raise OutputError(msg)
        t = np.asarray(log_time, dtype=np.int64).reshape(-1)
        d = np.asarray(data, dtype=np.uint8)
        if d.ndim != 2 or d.shape[0] != t.shape[0]:
            msg = f"data must be [n, size] uint8 with n = {t.shape[0]}, got shape {d.shape}"
            raise OutputError(msg)
        if t.size and t.min() < 0:
            msg = "MCAP log times must be non-negative (ns since the epoch)"
            raise OutputError(msg)
        p = t if publish_time is None else np.asarray(publish_time, dtype=np.int64).reshape(-1)
        if t.size:
            self._blocks.append(_Block(channel_id, t, p, d))

    def planned(self) -> McapSummary:
        """What the file will hold if finished now (``chunk_count`` is 0: not yet known)."""
        counts = {
            cid: int(self._counts[cid]) if cid < self._counts.size else 0 for cid in self._channels
        }
        start, end = self._start, self._end
        for b in self._blocks:
            counts[b.channel] += int(b.log_time.size)
            lo, hi = int(b.log_time.min()), int(b.log_time.max())
            start = lo if start is None else min(start, lo)
            end = hi if end is None else max(end, hi)
        topic_counts = {ch.topic: counts[cid] for cid, ch in self._channels.items()}
        return McapSummary(sum(counts.values()), start or 0, end or 0, topic_counts, 0)

    # -- writing -------------------------------------------------------------------------

    def _compress(self, data: bytes) -> bytes:
        if self._compression == "zstd":
            return self._zstd.compress(data)
        if self._compression == "lz4":
            import lz4.frame

            return lz4.frame.compress(data)
        return data

    def _emit(self, data: bytes) -> int:
        """Write bytes of the data section; return their offset."""
        assert self._out is not None
        start = self._pos
        self._out.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)
        return start

    def _begin(self) -> None:
        """Open the output; write magic, Header, Schemas, Channels and Metadata."""
        if isinstance(self._output, (str, Path)):
            path = Path(self._output)
            try:
                self._owned = path.open("xb")
            except OSError as err:
                msg = f"{path}: cannot create the MCAP file ({err.strerror or err})"
                raise OutputError(msg) from err
            self._out = self._owned
        else:
            self._out = self._output
        rb = self._rb
        self._emit(MCAP_MAGIC)
        self._emit(record_bytes(rb, Header(profile="ros2", library=f"aapd-tools {__version__}")))
        for schema in self._schemas.values():
            self._emit(record_bytes(rb, schema))
        for channel in self._channels.values():
            self._emit(record_bytes(rb, channel))
        for meta in self._metadata:
            data = record_bytes(rb, meta)
            start = self._emit(data)
            self._metadata_indexes.append(
                MetadataIndex(offset=start, length=len(data), name=meta.name)
            )
        self._counts = np.zeros(len(self._channels) + 1, dtype=np.int64)

    def _records(self) -> tuple[list[bytes], np.ndarray, np.ndarray, np.ndarray]:
        """The queued Message records in file order: (records, log_time, channel, size)."""
        if not self._blocks:
            empty = np.zeros(0, dtype=np.int64)
            return [], empty, empty, empty
        log = np.concatenate([b.log_time for b in self._blocks])  # [M]
        chan = np.concatenate([np.full(b.log_time.size, b.channel, np.int64) for b in self._blocks])
        order = np.lexsort((chan, log))  # stable: ties keep insertion order
        if self._end is not None and log[order[0]] < self._end:
            msg = "MCAP messages of a flush must not be earlier than the previous flush's"
            raise OutputError(msg)
        # sequence = index of the message on its channel, in file order
        sorted_chan = chan[order]
        by_chan = np.argsort(sorted_chan, kind="stable")
        counts = np.bincount(sorted_chan, minlength=len(self._channels) + 1)
        first = np.concatenate([[0], np.cumsum(counts)[:-1]]) - self._counts
        seq_sorted = np.empty(order.size, dtype=np.int64)
        seq_sorted[by_chan] = np.arange(order.size) - first[sorted_chan[by_chan]]
        seq = np.empty_like(seq_sorted)
        seq[order] = seq_sorted
        self._counts += counts
        mats: list[np.ndarray] = []
        at = 0
        for b in self._blocks:
            n, size = b.data.shape
            head = np.empty(n, dtype=_MSG_HEADER)  # [n]
            head["op"] = int(Opcode.MESSAGE)
            head["length"] = size + _MSG_HEADER_SIZE - 9
            head["channel"] = b.channel
            head["sequence"] = seq[at : at + n]
            head["log_time"] = b.log_time
            head["publish_time"] = b.publish_time
            width = size + _MSG_HEADER_SIZE
            rec = np.empty((n, width), dtype=np.uint8)  # [n, 31 + size]
            rec[:, :_MSG_HEADER_SIZE] = head.view(np.uint8).reshape(n, _MSG_HEADER_SIZE)
            rec[:, _MSG_HEADER_SIZE:] = b.data
            mats.append(rec)
            at += n
        self._blocks.clear()
        records, sizes = gather_records(mats, order)
        lo, hi = int(log[order[0]]), int(log[order[-1]])
        self._start = lo if self._start is None else self._start
        self._end = hi
        return records, log[order], sorted_chan, sizes

    def flush(self) -> None:
        """Write the queued messages: every chunk they fill; keep the partial last one.

        Raises:
            OutputError: a queued message is earlier than one flushed already.
        """
        if self._summary is not None:
            msg = "the MCAP file is finished"
            raise OutputError(msg)
        if self._out is None:
            self._begin()
        records, log, chan, sizes = self._records()
        if not records:
            return
        p_rec, p_log, p_chan, p_size = self._pending
        records = p_rec + records
        log, chan = np.concatenate([p_log, log]), np.concatenate([p_chan, chan])
        sizes = np.concatenate([p_size, sizes])
        ends = np.cumsum(sizes)  # [M] end of record i in a virtual concatenation
        m = len(records)
        a = 0
        while a < m:
            base = int(ends[a - 1]) if a else 0
            # close the chunk after the first record that takes it past chunk_size
            j = int(np.searchsorted(ends, base + self._chunk_size, side="right"))
            if j >= m:
                break  # not full yet: wait for more messages or `finish`
            self._write_chunk(
                records[a : j + 1], log[a : j + 1], chan[a : j + 1], ends[a : j + 1] - base
            )
            a = j + 1
        self._pending = (records[a:], log[a:], chan[a:], sizes[a:])

    def finish(self) -> McapSummary:
        """Flush, write the last chunk and the summary; return what the file holds. Idempotent."""
        if self._summary is not None:
            return self._summary
        try:
            self.flush()
            self._summary = self._finish()
        finally:
            if self._owned is not None:
                self._owned.close()
        return self._summary

    def _finish(self) -> McapSummary:
        rb = self._rb
        records, log, chan, sizes = self._pending
        if records:
            self._write_chunk(records, log, chan, np.cumsum(sizes))
        self._pending = ([], log[:0], chan[:0], sizes[:0])
        self._emit(record_bytes(rb, DataEnd(data_section_crc=self._crc)))
        m = int(self._counts.sum())
        stats = Statistics(
            message_count=m,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start or 0,
            message_end_time=self._end or 0,
            channel_message_counts={cid: int(self._counts[cid]) for cid in self._channels},
        )
        assert self._out is not None
        self._out.write(
            summary_bytes(
                rb,
                self._pos,
                schemas=self._schemas.values(),
                channels=self._channels.values(),
                statistics=stats,
                chunk_indexes=self._chunk_indexes,
                metadata_indexes=self._metadata_indexes,
            )
        )
        topic_counts = {
            ch.topic: stats.channel_message_counts[cid] for cid, ch in self._channels.items()
        }
        return McapSummary(
            m,
            stats.message_start_time,
            stats.message_end_time,
            topic_counts,
            len(self._chunk_indexes),
        )

    def _write_chunk(self, records, log, chan, ends) -> None:
        """Write one Chunk and its Message Indexes; keep its Chunk Index."""
        data = b"".join(records)
        compressed = self._compress(data)
        head = chunk_head(
            int(log.min()),
            int(log.max()),
            len(data),
            zlib.crc32(data),
            self._compression,
            len(compressed),
        )
        offsets_in_chunk = np.concatenate([[0], ends[:-1]]).astype(np.uint64)  # [k]
        self._chunk_indexes.append(
            write_chunk(
                self._emit,
                head,
                compressed,
                self._compression,
                len(data),
                chan,
                log,
                offsets_in_chunk,
            )
        )

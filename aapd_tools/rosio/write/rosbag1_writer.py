"""ROS 1 bags (format 2.0) of pre-encoded ROS 1 messages, written in bulk.

Message bytes come from `aapd_tools.rosio.serde` templates in ROS 1 serialisation. The
container is written here with numpy, in the layout ``rosbag record`` and rosbags write
(ROS wiki "Bags/Format/2.0"): the ``#ROSBAG V2.0`` line; a Bag Header record padded to
4096 bytes (``index_pos``, ``conn_count``, ``chunk_count``); Chunk records (the first one
starting with every Connection record) each followed by one Index Data record per
connection (``ver`` 1: time + offset into the uncompressed chunk); then the Connection
records again (``topic``, ROS 1 ``type`` such as ``nav_msgs/Odometry``, ``md5sum``,
``message_definition``, ``latching`` where set) and one Chunk Info record per chunk.

Choices: messages in non-decreasing time (ties in connection order), a chunk is closed
once its uncompressed data exceeds 1 MiB (rosbags' and rosbag's default), chunks
uncompressed (``none``) by default or ``bz2`` (level 9). Record header fields are in
the order ``op`` first, then as listed by the ROS wiki; readers look fields up by name.

ROS 1 has no file-level metadata: the ``aapd.*`` strings go as one JSON object (sorted
keys) in a single latched ``std_msgs/String`` on `METADATA_TOPIC`, stamped at the bag's
first message time (``BAG_EPOCH_NS`` for a bag with no messages).
"""

from __future__ import annotations

import bz2
import json
import struct
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import BinaryIO

import numpy as np

from aapd_tools.errors import OutputError
from aapd_tools.rosio.serde import compile_layout, msgdef
from aapd_tools.rosio.signatures import ROSBAG1_MAGIC
from aapd_tools.rosio.well_known import BAG_EPOCH_NS, METADATA_TOPIC
from aapd_tools.rosio.write.records import MessageBlock, Topic, gather_records
from aapd_tools.units import NS_PER_S

__all__ = ["ROS1_COMPRESSION", "write_rosbag1", "write_rosbag1_file", "write_rosbag1_slices"]

ROS1_COMPRESSION = ("none", "bz2")

_TYPE_STRING = "std_msgs/msg/String"
_CHUNK_THRESHOLD = 1 << 20

_OP_MSG_DATA = 0x02
_OP_BAG_HEADER = 0x03
_OP_INDEX_DATA = 0x04
_OP_CHUNK = 0x05
_OP_CHUNK_INFO = 0x06
_OP_CONNECTION = 0x07

#: Message Data record up to its data: header length, op, conn and time fields, data length.
_MSG_HEADER = np.dtype(
    [
        ("header_len", "<u4"),
        ("op_len", "<u4"),
        ("op_key", "S3"),
        ("op", "u1"),
        ("conn_len", "<u4"),
        ("conn_key", "S5"),
        ("conn", "<u4"),
        ("time_len", "<u4"),
        ("time_key", "S5"),
        ("sec", "<u4"),
        ("nsec", "<u4"),
        ("data_len", "<u4"),
    ]
)  # itemsize 46, packed
_MSG_HEADER_SIZE = _MSG_HEADER.itemsize


def _field(name: str, value: bytes) -> bytes:
    kv = name.encode() + b"=" + value
    return struct.pack("<I", len(kv)) + kv


def _header(op: int | None, fields: Sequence[tuple[str, bytes]]) -> bytes:
    body = b"".join(
        ([_field("op", bytes([op]))] if op is not None else []) + [_field(k, v) for k, v in fields]
    )
    return struct.pack("<I", len(body)) + body


def _record(op: int, fields: Sequence[tuple[str, bytes]], data: bytes) -> bytes:
    return _header(op, fields) + struct.pack("<I", len(data)) + data


def _time(t_ns: int) -> bytes:
    sec, nsec = divmod(int(t_ns), NS_PER_S)
    return struct.pack("<II", sec, nsec)


def _u32(x: int) -> bytes:
    return struct.pack("<I", int(x))


def _connection_record(cid: int, topic: str, typename: str, latching: bool) -> bytes:
    text, md5 = msgdef(typename, "ros1")
    ros1_type = typename.replace("/msg/", "/")
    fields = [
        ("topic", topic.encode()),
        ("type", ros1_type.encode()),
        ("md5sum", md5.encode()),
        ("message_definition", text.encode()),
    ]
    if latching:
        fields.append(("latching", b"1"))
    data = _header(None, fields)[4:]  # the connection header: fields without a length
    return _record(_OP_CONNECTION, [("conn", _u32(cid)), ("topic", topic.encode())], data)


def _message_records(
    blocks: Sequence[MessageBlock], conn_of: Mapping[str, int]
) -> tuple[list[bytes], np.ndarray, np.ndarray, np.ndarray]:
    """Message Data records in file order: (records, time, connection, record size)."""
    if not blocks:
        empty = np.zeros(0, dtype=np.int64)
        return [], empty, empty, empty
    log = np.concatenate([b.log_time for b in blocks])  # [M]
    conn = np.concatenate([np.full(b.log_time.size, conn_of[b.topic], np.int64) for b in blocks])
    order = np.lexsort((conn, log))
    mats: list[np.ndarray] = []
    for b in blocks:
        n, size = b.data.shape
        head = np.empty(n, dtype=_MSG_HEADER)  # [n]
        head["header_len"] = _MSG_HEADER_SIZE - 8
        head["op_len"], head["op_key"], head["op"] = 4, b"op=", _OP_MSG_DATA
        head["conn_len"], head["conn_key"], head["conn"] = 9, b"conn=", conn_of[b.topic]
        head["time_len"], head["time_key"] = 13, b"time="
        head["sec"] = b.log_time // NS_PER_S
        head["nsec"] = b.log_time % NS_PER_S
        head["data_len"] = size
        width = size + _MSG_HEADER_SIZE
        rec = np.empty((n, width), dtype=np.uint8)  # [n, 46 + size]
        rec[:, :_MSG_HEADER_SIZE] = head.view(np.uint8).reshape(n, _MSG_HEADER_SIZE)
        rec[:, _MSG_HEADER_SIZE:] = b.data
        mats.append(rec)
    records, sizes = gather_records(mats, order)
    return records, log[order], conn[order], sizes


def _index_records(log: np.ndarray, conn: np.ndarray, offsets: np.ndarray) -> tuple[bytes, dict]:
    """Index Data records (one per connection, connection order) and per-connection counts."""
    by_conn = np.argsort(conn, kind="stable")
    uniq, first = np.unique(conn[by_conn], return_index=True)
    last = np.append(first[1:], by_conn.size)
    entries = np.empty(by_conn.size, dtype=[("sec", "<u4"), ("nsec", "<u4"), ("off", "<u4")])
    t = log[by_conn]
    entries["sec"] = t // NS_PER_S
    entries["nsec"] = t % NS_PER_S
    entries["off"] = offsets[by_conn]
    flat = entries.tobytes()
    parts: list[bytes] = []
    counts: dict[int, int] = {}
    for cid, i, j in zip(uniq.tolist(), first.tolist(), last.tolist(), strict=True):
        fields = [("ver", _u32(1)), ("conn", _u32(cid)), ("count", _u32(j - i))]
        parts.append(_record(_OP_INDEX_DATA, fields, flat[12 * i : 12 * j]))
        counts[cid] = j - i
    return b"".join(parts), counts


class _Ros1Stream:
    """The container of `write_rosbag1`, written as slices of messages arrive.

    Each `add` merges one slice by (time, connection) and writes every chunk it fills; the
    partial last chunk waits for the next slice or `close`. Slices in time order give the
    bytes of one slice holding everything (docs/decisions.md, "Bags written in time
    slices").
    """

    def __init__(
        self, out: BinaryIO, topics: Sequence[tuple[str, str, bool]], compression: str
    ) -> None:
        self._out = out
        self._topics = topics
        self._compression = compression
        self._conn_of = {topic: cid for cid, (topic, _, _) in enumerate(topics)}
        self._conn_records = [
            _connection_record(cid, topic, typename, latching)
            for cid, (topic, typename, latching) in enumerate(topics)
        ]
        self._prefix = b"".join(self._conn_records)  # leads the first chunk
        self._chunk_infos: list[bytes] = []
        empty = np.zeros(0, dtype=np.int64)
        self._pending: tuple[list[bytes], np.ndarray, np.ndarray, np.ndarray]
        self._pending = ([], empty, empty, empty)
        out.write(ROSBAG1_MAGIC)
        out.write(b"\x00" * 4096)  # bag header placeholder, rewritten at the end
        self._pos = len(ROSBAG1_MAGIC) + 4096

    def add(self, blocks: Sequence[MessageBlock]) -> None:
        """Merge one time slice of messages; write the chunks it fills."""
        records, log, conn, sizes = _message_records(blocks, self._conn_of)
        p_rec, p_log, p_conn, p_size = self._pending
        records = p_rec + records
        log, conn = np.concatenate([p_log, log]), np.concatenate([p_conn, conn])
        sizes = np.concatenate([p_size, sizes])
        lead = 0 if self._chunk_infos else len(self._prefix)
        ends = np.cumsum(sizes) + lead  # [M] end of record i in the next chunk's frame
        m = len(records)
        a = 0
        while a < m:
            base = int(ends[a - 1]) if a else 0
            j = int(np.searchsorted(ends, base + _CHUNK_THRESHOLD, side="right"))
            if j >= m:
                break  # not full: wait for the next slice or `close`
            b = j + 1
            self._chunk(records[a:b], log[a:b], conn[a:b], ends[a:b] - sizes[a:b] - base)
            a = b
        self._pending = (records[a:], log[a:], conn[a:], sizes[a:])

    def _chunk(self, records: list[bytes], log, conn, starts) -> None:
        """Write one Chunk (records at offsets ``starts``), its Index Data; keep its info."""
        head = b"" if self._chunk_infos else self._prefix
        data = head + b"".join(records)
        compression = self._compression
        packed = bz2.compress(data, 9) if compression == "bz2" else data
        chunk_pos = self._pos
        rec = _record(
            _OP_CHUNK, [("compression", compression.encode()), ("size", _u32(len(data)))], packed
        )
        index, counts = _index_records(log, conn, starts)
        self._out.write(rec)
        self._out.write(index)
        self._pos += len(rec) + len(index)
        fields = [
            ("ver", _u32(1)),
            ("chunk_pos", struct.pack("<Q", chunk_pos)),
            ("start_time", _time(log.min())),
            ("end_time", _time(log.max())),
            ("count", _u32(len(counts))),
        ]
        body = b"".join(_u32(cid) + _u32(n) for cid, n in counts.items())
        self._chunk_infos.append(_record(_OP_CHUNK_INFO, fields, body))

    def close(self) -> None:
        """Write the last chunk, the index section and the bag header."""
        records, log, conn, sizes = self._pending
        if records:
            lead = 0 if self._chunk_infos else len(self._prefix)
            self._chunk(records, log, conn, np.cumsum(sizes) - sizes + lead)
        index_pos = self._pos
        out = self._out
        out.write(b"".join(self._conn_records))
        out.write(b"".join(self._chunk_infos))
        header = _header(
            _OP_BAG_HEADER,
            [
                ("index_pos", struct.pack("<Q", index_pos)),
                ("conn_count", _u32(len(self._topics))),
                ("chunk_count", _u32(len(self._chunk_infos))),
            ],
        )
        pad = 4096 - len(header) - 4
        out.seek(len(ROSBAG1_MAGIC))
        out.write(header + _u32(pad) + b" " * pad)


def write_rosbag1(
    stream: BinaryIO,
    topics: Sequence[Topic],
    blocks: Sequence[MessageBlock],
    meta: Mapping[str, str],
    *,
    compression: str = "none",
) -> dict[str, int]:
    """Write a ROS 1 bag to a seekable binary stream at offset 0.

    Args:
        stream: the output (seekable: the bag header is rewritten at the end).
        topics: every topic, in connection order (a topic may have no messages).
        blocks: ROS 1 encoded messages (`encode_tables(..., "ros1")`).
        meta: ``aapd.*`` strings for the latched metadata message.
        compression: chunk compression, one of `ROS1_COMPRESSION`.

    Returns:
        topic -> message count (the metadata topic included).
    """
    start = min((int(b.log_time.min()) for b in blocks), default=BAG_EPOCH_NS)
    return write_rosbag1_slices(stream, topics, [blocks], meta, start, compression=compression)


def write_rosbag1_slices(
    stream: BinaryIO,
    topics: Sequence[Topic],
    slices: Iterable[Sequence[MessageBlock]],
    meta: Mapping[str, str],
    start_ns: int,
    *,
    compression: str = "none",
) -> dict[str, int]:
    """`write_rosbag1` of messages given one time slice at a time (in time order).

    Args:
        stream: the output (seekable).
        topics: every topic, in connection order.
        slices: the messages, slice by slice (`encode_slices(..., "ros1")`); each slice's
            times not below the previous slice's.
        meta: ``aapd.*`` strings for the latched metadata message.
        start_ns: the bag's first message time (``BAG_EPOCH_NS`` when it has none): the
            metadata message's stamp.
        compression: chunk compression, one of `ROS1_COMPRESSION`.

    Returns:
        topic -> message count (the metadata topic included).
    """
    if compression not in ROS1_COMPRESSION:
        msg = f"unknown ROS 1 chunk compression {compression!r} (none or bz2)"
        raise OutputError(msg)
    payload = json.dumps(dict(sorted(meta.items())), sort_keys=True)
    lay = compile_layout(_TYPE_STRING, "ros1", {"data": payload})
    meta_block = MessageBlock(
        METADATA_TOPIC, np.array([start_ns], dtype=np.int64), lay.template.reshape(1, -1)
    )
    # the latched metadata connection comes first, so its message leads the bag
    all_topics = [(METADATA_TOPIC, _TYPE_STRING, True)]
    all_topics += [(t.name, t.typename, False) for t in topics]
    writer = _Ros1Stream(stream, all_topics, compression)
    counts = {METADATA_TOPIC: 1, **dict.fromkeys([t.name for t in topics], 0)}
    first = True
    for blocks in slices:
        writer.add([*blocks, meta_block] if first else blocks)
        first = False
        for b in blocks:
            counts[b.topic] += int(b.log_time.size)
    if first:
        writer.add([meta_block])
    writer.close()
    return counts


def write_rosbag1_file(path: Path, *args, **kwargs) -> dict[str, int]:
    """`write_rosbag1` into a new file at ``path`` (refused if it exists)."""
    try:
        stream = Path(path).open("xb")
    except OSError as err:
        msg = f"{path}: cannot create the ROS 1 bag ({err.strerror or err})"
        raise OutputError(msg) from err
    with stream:
        return write_rosbag1(stream, *args, **kwargs)

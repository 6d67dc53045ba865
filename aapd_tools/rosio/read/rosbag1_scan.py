"""A ROS 1 bag read without its index, record by record (as ``rosbag reindex`` does).

A bag whose recorder died was never indexed (its header's ``index_pos`` is 0), and a bag
cut short or damaged at its end has lost the index that follows the last chunk; rosbags'
reader needs that index. The records themselves are still there, one after another
after the bag header record (format 2.0: http://wiki.ros.org/Bags/Format/2.0): each is a header
(``name=value`` fields, ``op`` among them) and its data. Chunk records hold connection
records and message data records, compressed ``none``, ``bz2`` or ``lz4`` (the LZ4 frame
format roslz4 writes). `scan_bag1` walks them in file order and stops, with a warning,
at the first record that is cut short or malformed; what came before is kept.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

__all__ = ["Scanned", "scan_bag1"]

_OP_MSG_DATA = 0x02
_OP_CHUNK = 0x05
_OP_CONNECTION = 0x07
#: The magic line ``#ROSBAG V2.0\n`` before the bag header record.
_MAGIC_LEN = 13
_U32 = struct.Struct("<I")
#: A header or record longer than this is damage, not data (a chunk is a few MB).
_MAX_RECORD = 1 << 31


class Scanned(NamedTuple):
    """One message: connection id, log time (ns), raw ROS 1 bytes."""

    conn: int
    t_ns: int
    raw: bytes


class _Malformed(Exception):
    pass


def _fields(head: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos < len(head):
        if pos + 4 > len(head):
            raise _Malformed("header field cut short")
        (n,) = _U32.unpack_from(head, pos)
        field = head[pos + 4 : pos + 4 + n]
        if len(field) != n or b"=" not in field:
            raise _Malformed("bad header field")
        key, _, value = field.partition(b"=")
        out[key.decode("ascii", "replace")] = value
        pos += 4 + n
    return out


def _records(buf: bytes | memoryview, start: int = 0) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """``(header fields, data)`` of each record of ``buf`` from ``start``."""
    pos = start
    end = len(buf)
    while pos < end:
        if pos + 4 > end:
            raise _Malformed(f"record header length cut short at byte {pos}")
        (hl,) = _U32.unpack_from(buf, pos)
        if hl > _MAX_RECORD or pos + 4 + hl + 4 > end:
            raise _Malformed(f"record at byte {pos} is cut short")
        head = bytes(buf[pos + 4 : pos + 4 + hl])
        (dl,) = _U32.unpack_from(buf, pos + 4 + hl)
        data_at = pos + 8 + hl
        if dl > _MAX_RECORD or data_at + dl > end:
            raise _Malformed(f"record at byte {pos} is cut short")
        yield _fields(head), bytes(buf[data_at : data_at + dl])
        pos = data_at + dl


def _decompress(kind: bytes, data: bytes) -> bytes:
    if kind == b"none":
        return data
    if kind == b"bz2":
        return bz2.decompress(data)
    if kind == b"lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    raise _Malformed(f"unknown chunk compression {kind.decode('ascii', 'replace')!r}")


def _time(value: bytes) -> int:
    sec, nsec = struct.unpack("<II", value)
    return sec * 1_000_000_000 + nsec


def scan_bag1(
    path: Path, connections: dict[int, tuple[str, str, str]], warnings: list[str]
) -> Iterator[Scanned]:
    """The messages of the ROS 1 bag at ``path``, read without its index.

    Args:
        path: the bag.
        connections: filled with connection id -> (topic, type, message definition) as
            connection records are met (each precedes its first message).
        warnings: where reading stopped early, if it did.
    """
    data = path.read_bytes()
    view = memoryview(data)
    try:
        # the bag header record (padded with spaces: rosbag pads it to 4096 bytes)
        (hl,) = _U32.unpack_from(data, _MAGIC_LEN)
        (dl,) = _U32.unpack_from(data, _MAGIC_LEN + 4 + hl)
    except struct.error:
        warnings.append(f"{path}: cut short inside its header ({len(data)} bytes)")
        return
    first = _MAGIC_LEN + 8 + hl + dl
    try:
        yield from _walk(view, first, connections)
    except (_Malformed, KeyError, struct.error, OSError, ValueError, RuntimeError) as err:
        warnings.append(f"{path}: reading stopped at a damaged record ({err})")


def _connection(
    fields: dict[str, bytes], payload: bytes, connections: dict[int, tuple[str, str, str]]
) -> None:
    cid = _U32.unpack(fields["conn"])[0]
    info = _fields(payload)
    topic = fields.get("topic", info.get("topic", b"")).decode("utf-8", "replace")
    connections.setdefault(cid, (
        topic,
        info.get("type", b"").decode("utf-8", "replace"),
        info.get("message_definition", b"").decode("utf-8", "replace"),
    ))  # fmt: skip


def _walk(
    buf: bytes | memoryview, start: int, connections: dict[int, tuple[str, str, str]]
) -> Iterator[Scanned]:
    """The messages of the records of ``buf`` from ``start``: a chunk's records (inside
    it) the same way as the file's own, connection records noted as they come."""
    for fields, payload in _records(buf, start):
        op = fields.get("op", b"\xff")[:1]
        if op == bytes([_OP_CHUNK]):
            yield from _walk(_decompress(fields.get("compression", b"none"), payload), 0,
                             connections)  # fmt: skip
        elif op == bytes([_OP_CONNECTION]):
            _connection(fields, payload, connections)
        elif op == bytes([_OP_MSG_DATA]):
            yield Scanned(_U32.unpack(fields["conn"])[0], _time(fields["time"]), payload)

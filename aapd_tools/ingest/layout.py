"""Fixed-layout message decoding: pull numeric fields out of raw bytes with numpy.

A ROS message type with strings or sequences has no fixed layout in general, but within
one recording channel the string and sequence lengths rarely change (a ``frame_id`` is
the same in every Odometry message). So the layout is computed from the *first* message
of a group: `walk` visits every field of the type (its field definitions come from
rosbags' type system), reading string and sequence lengths from that message, and
records each primitive leaf's byte offset (``leaves``) and each length field it read
(``checks``). Every other message of the same byte length whose length fields hold the
same values has the same layout, and its fields are gathered for the whole group at
once: ``u8[offsets[:, None] + leaf_offset + arange(size)]`` viewed as the leaf's dtype.

Encodings: ``cdr`` (ROS 2 XCDR1: a 4-byte encapsulation header, then primitives
aligned to their size, at most 8, relative to the end of that header; strings are a
``uint32`` length counting the NUL, then the bytes; sequences a ``uint32`` count) in
either byte order, and ``ros1`` (little endian, packed, strings without the NUL).
``wstring`` fields are not supported here (`LayoutError`; callers fall back to rosbags'
deserialiser).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Layout", "LayoutError", "Leaf", "gather", "matches", "walk"]

#: Primitive type -> (numpy dtype char without byte order, size in bytes).
PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("u1", 1),
    "byte": ("u1", 1),
    "char": ("u1", 1),
    "int8": ("i1", 1),
    "uint8": ("u1", 1),
    "int16": ("i2", 2),
    "uint16": ("u2", 2),
    "int32": ("i4", 4),
    "uint32": ("u4", 4),
    "int64": ("i8", 8),
    "uint64": ("u8", 8),
    "float32": ("f4", 4),
    "float64": ("f8", 8),
}

#: Types rosbags leaves out of message definitions (built into every ROS distribution).
BUILTIN_FIELDS: dict[str, list[tuple[str, tuple[int, Any]]]] = {
    "builtin_interfaces/msg/Time": [("sec", (1, ("int32", 0))), ("nanosec", (1, ("uint32", 0)))],
    "builtin_interfaces/msg/Duration": [
        ("sec", (1, ("int32", 0))),
        ("nanosec", (1, ("uint32", 0))),
    ],
}

NODE_BASE, NODE_NAME, NODE_ARRAY, NODE_SEQUENCE = 1, 2, 3, 4


class LayoutError(Exception):
    """The message cannot be laid out (unsupported field, or bytes too short)."""


@dataclass(frozen=True)
class Leaf:
    """One primitive or string field at a fixed byte offset from the message start.

    Attributes:
        offset: byte offset from the start of the raw message (encapsulation included).
        dtype: numpy dtype string with byte order (``<f8``), or ``"str"`` for a string.
        size: bytes of one value (string: its byte length without NUL).
        count: number of consecutive values (1 for a scalar; n for an array).
    """

    offset: int
    dtype: str
    size: int
    count: int = 1


@dataclass
class Layout:
    """The layout of one message: leaves by dotted path, the length fields it assumed.

    Attributes:
        length: total byte length of the raw message.
        leaves: dotted field path (``pose.pose.position.x``; array elements as
            ``cell_voltage.0`` for complex elements, a primitive array is one leaf)
            -> `Leaf`.
        checks: (byte offset, uint32 value) pairs that must hold in every message sharing
            this layout (string/sequence lengths and the encapsulation header).
    """

    length: int
    leaves: dict[str, Leaf] = field(default_factory=dict)
    checks: list[tuple[int, int]] = field(default_factory=list)


class _Walker:
    def __init__(self, fielddefs: dict[str, Any], buf: bytes, encoding: str) -> None:
        self.defs = fielddefs
        self.buf = buf
        self.ros1 = encoding == "ros1"
        self.base = 0 if self.ros1 else 4
        self.layout = Layout(len(buf))
        if self.ros1:
            self.bo = "<"
        else:
            if len(buf) < 4:
                msg = "CDR message shorter than its 4-byte header"
                raise LayoutError(msg)
            if buf[0] != 0 or buf[1] not in (0, 1):
                msg = f"unsupported CDR encapsulation {bytes(buf[:2]).hex()}"
                raise LayoutError(msg)
            self.bo = "<" if buf[1] == 1 else ">"
            self.layout.checks.append((0, struct.unpack_from("<I", buf, 0)[0]))
        self.pos = self.base

    def align(self, size: int) -> None:
        if not self.ros1 and size > 1:
            a = min(size, 8)
            rel = self.pos - self.base
            self.pos += (-rel) % a

    def need(self, n: int) -> None:
        if self.pos + n > len(self.buf):
            msg = "message shorter than its type"
            raise LayoutError(msg)

    def u32(self) -> int:
        self.align(4)
        self.need(4)
        value = struct.unpack_from(f"{self.bo}I", self.buf, self.pos)[0]
        self.layout.checks.append((self.pos, struct.unpack_from("<I", self.buf, self.pos)[0]))
        self.pos += 4
        return value

    def string(self, path: str) -> None:
        n = self.u32()
        self.need(n)
        size = n if self.ros1 else max(n - 1, 0)
        self.layout.leaves[path] = Leaf(self.pos, "str", size)
        self.pos += n

    def prim(self, path: str, typ: str, count: int) -> None:
        if typ == "string":
            if count == 1:
                self.string(path)
                return
            for i in range(count):
                self.string(f"{path}.{i}")
            return
        if typ not in PRIMITIVES:
            msg = f"unsupported field type {typ!r}"
            raise LayoutError(msg)
        char, size = PRIMITIVES[typ]
        self.align(size)
        self.need(size * count)
        self.layout.leaves[path] = Leaf(self.pos, self.bo + char if size > 1 else char, size, count)
        self.pos += size * count

    def node(self, path: str, desc: tuple[int, Any], count: int | None = None) -> None:
        kind, detail = desc
        kind = int(kind)
        if kind == NODE_BASE:
            self.prim(path, detail[0], 1 if count is None else count)
        elif kind == NODE_NAME:
            n = 1 if count is None else count
            for i in range(n):
                self.struct(detail, path if count is None else f"{path}.{i}")
        elif kind in (NODE_ARRAY, NODE_SEQUENCE):
            sub, length = detail
            n = length if kind == NODE_ARRAY else self.u32()
            if n > len(self.buf):
                msg = f"sequence of {n} elements in a {len(self.buf)}-byte message"
                raise LayoutError(msg)
            if int(sub[0]) == NODE_BASE:
                self.prim(path, sub[1][0], n)
            else:
                self.node(path, sub, n)
        else:
            msg = f"unsupported node type {kind}"
            raise LayoutError(msg)

    def struct(self, typename: str, prefix: str) -> None:
        fields = BUILTIN_FIELDS.get(typename)
        if fields is None:
            if typename not in self.defs:
                msg = f"no definition for {typename!r}"
                raise LayoutError(msg)
            fields = self.defs[typename][1]
        if not fields and not self.ros1:
            # ROS 2 serialises an empty message as one dummy uint8.
            self.prim(f"{prefix}.structure_needs_at_least_one_member", "uint8", 1)
            return
        for name, desc in fields:
            self.node(f"{prefix}.{name}" if prefix else name, desc)


def walk(fielddefs: dict[str, Any], typename: str, buf: bytes, encoding: str) -> Layout:
    """Lay out one raw message of ``typename`` (``encoding``: ``"cdr"`` or ``"ros1"``).

    Args:
        fielddefs: rosbags field definitions (``Typestore.fielddefs``), keyed by type.
        typename: the message type, e.g. ``nav_msgs/msg/Odometry``.
        buf: the raw message bytes.
        encoding: ``"cdr"`` or ``"ros1"``.

    Raises:
        LayoutError: an unsupported field, or the bytes do not fit the type (too short,
            or trailing bytes beyond CDR's 4-byte padding).
    """
    w = _Walker(fielddefs, buf, encoding)
    w.struct(typename, "")
    extra = len(buf) - w.pos
    if extra < 0 or extra > (0 if w.ros1 else 3):
        msg = f"message is {len(buf)} bytes, its type lays out {w.pos}"
        raise LayoutError(msg)
    return w.layout


def _bytes(rows: np.ndarray, offset: int, nbytes: int) -> np.ndarray:
    """Bytes ``[offset, offset + nbytes)`` of each row of ``rows`` ([n, L] uint8), contiguous."""
    return np.ascontiguousarray(rows[:, offset : offset + nbytes])


def matches(layout: Layout, rows: np.ndarray) -> np.ndarray:
    """Which messages (rows of ``rows``, ``[n, L]`` uint8) hold the layout's length fields.

    Returns:
        bool array ``[n]``.
    """
    ok = np.ones(rows.shape[0], dtype=bool)
    if rows.shape[1] != layout.length:
        return ~ok
    for off, value in layout.checks:
        ok &= _bytes(rows, off, 4).view("<u4")[:, 0] == value
    return ok


def gather(leaf: Leaf, rows: np.ndarray) -> np.ndarray:
    """The values of one leaf for every message (row of ``rows``, ``[n, L]`` uint8).

    Returns:
        ``[n]`` (scalar leaf) or ``[n, count]`` array of the leaf's dtype in native byte
        order, or an object array of ``str`` for a string leaf.
    """
    n = rows.shape[0]
    if leaf.dtype == "str":
        if leaf.size == 0:
            return np.full(n, "", dtype=object)
        raw = _bytes(rows, leaf.offset, leaf.size).view(f"S{leaf.size}")[:, 0]  # [n]
        uniq, inv = np.unique(raw, return_inverse=True)
        text = np.array([b.decode("utf-8", "replace") for b in uniq], dtype=object)
        return text[inv.reshape(-1)]
    raw = _bytes(rows, leaf.offset, leaf.size * leaf.count)  # [n, size * count]
    vals = raw.view(leaf.dtype).astype(np.dtype(leaf.dtype).newbyteorder("="))
    return vals[:, 0] if leaf.count == 1 else vals

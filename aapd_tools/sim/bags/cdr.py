"""Fixed-layout message templates: encode many ROS messages at once from numpy columns.

A message whose strings are known in advance (a frame id per robot, one controller state)
and whose sequences are empty has a fixed byte layout. `compile_layout` walks the message
definition in a rosbags type store once and returns a `MessageLayout`: the template bytes
(constants, strings and zeros already in place) and the byte offset of every primitive
field. `MessageLayout.encode` then tiles the template into a byte matrix
``[n_msgs, size]`` and writes each varying field as one strided numpy column copy, so a
topic of 100k messages is encoded in a few milliseconds instead of ~10 µs per message.

Two wire formats:

- ``"cdr"`` (ROS 2): the 4-byte encapsulation header ``00 01 00 00`` (little-endian CDR),
  then XCDR1: every primitive aligned to its size (at most 8) relative to the end of the
  header; strings are a uint32 length *including* the NUL, the bytes and a NUL;
  sequences a uint32 count; fixed arrays have no count. No trailing padding (as rosbags
  and rclpy write it).
- ``"ros1"``: no header, no alignment; strings are a uint32 length *without* NUL and the
  bytes; ROS 1 ``std_msgs/Header`` carries a uint32 ``seq`` first.

Both are checked byte for byte against rosbags' own serialisers in the tests.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from aapd_tools.errors import OutputError
from aapd_tools.well_known import AAPD_MSG_DEFS

__all__ = [
    "Encoding",
    "FieldSlot",
    "MessageLayout",
    "compile_layout",
    "msgdef",
    "ros1_typestore",
    "ros2_typestore",
]

Encoding = Literal["cdr", "ros1"]

_PRIMITIVES: dict[str, str] = {
    "bool": "u1",
    "byte": "u1",
    "char": "u1",
    "int8": "i1",
    "uint8": "u1",
    "int16": "<i2",
    "uint16": "<u2",
    "int32": "<i4",
    "uint32": "<u4",
    "int64": "<i8",
    "uint64": "<u8",
    "float32": "<f4",
    "float64": "<f8",
}

#: Path of the header stamp fields, filled from nanosecond times by `MessageLayout.encode`.
STAMP = "header.stamp"


def _typestore(stores: Stores) -> Any:
    """A fresh rosbags type store of ``stores`` with the ``aapd_msgs`` types registered."""
    store = get_typestore(stores)
    for name, text in AAPD_MSG_DEFS.items():
        store.register(get_types_from_msg(text, name))
    return store


@functools.cache
def ros2_typestore() -> Any:
    """The ROS 2 (Jazzy) type store with the ``aapd_msgs`` types registered."""
    return _typestore(Stores.ROS2_JAZZY)


@functools.cache
def ros1_typestore() -> Any:
    """The ROS 1 (Noetic) type store with the ``aapd_msgs`` types registered."""
    return _typestore(Stores.ROS1_NOETIC)


def _store(encoding: Encoding) -> Any:
    return ros2_typestore() if encoding == "cdr" else ros1_typestore()


@functools.cache
def msgdef(typename: str, encoding: Encoding = "cdr") -> tuple[str, str]:
    """Full message definition text and hash of ``typename``.

    For ``"cdr"``: the ROS 2 ``ros2msg`` text with every dependency appended as an
    ``=====`` separated ``MSG: pkg/Type`` block (what rosbag2 stores and mcap_ros2 /
    Foxglove parse), and the RIHS01 type hash. For ``"ros1"``: the ROS 1 ``message_definition``
    text and its md5sum (as ``rosbag record`` writes them).
    """
    store = _store(encoding)
    if encoding == "cdr":
        text, _ = store.generate_msgdef(typename, ros_version=2)
        return text, store.hash_rihs01(typename)
    return store.generate_msgdef(typename, ros_version=1)


@dataclass(frozen=True)
class FieldSlot:
    """Where one primitive field (or fixed array of primitives) lives in a message.

    Attributes:
        offset: byte offset from the start of the serialised message (header included).
        dtype: little-endian numpy dtype of one element.
        count: number of elements (1 for a scalar, N for a fixed ``T[N]`` array).
    """

    offset: int
    dtype: np.dtype
    count: int

    @property
    def nbytes(self) -> int:
        return self.dtype.itemsize * self.count


@dataclass(frozen=True)
class MessageLayout:
    """A compiled fixed-length message: template bytes and primitive field slots.

    Attributes:
        typename: ROS type name (``nav_msgs/msg/Odometry``).
        encoding: ``"cdr"`` or ``"ros1"``.
        template: the serialised message with constants and zeros, ``[size]`` uint8.
        fields: dotted field path (``pose.pose.position.x``) -> slot.
    """

    typename: str
    encoding: Encoding
    template: np.ndarray
    fields: Mapping[str, FieldSlot]

    @property
    def size(self) -> int:
        """Length of one serialised message in bytes."""
        return int(self.template.shape[0])

    def encode(
        self,
        n: int,
        values: Mapping[str, Any],
        *,
        stamp_ns: np.ndarray | None = None,
    ) -> np.ndarray:
        """Serialise ``n`` messages into a byte matrix.

        Args:
            n: number of messages.
            values: field path -> value; a scalar, an array ``[n]`` (or ``[n, count]`` /
                ``[count]`` for fixed arrays). Cast to the field's type (float64 ->
                float32 rounds to nearest; out-of-range finite values become ±inf).
            stamp_ns: header stamp times ``[n]`` in ns since the Unix epoch, written as
                ``header.stamp.sec`` (int32) and ``header.stamp.nanosec`` (uint32).

        Returns:
            ``[n, size]`` uint8, row i the bytes of message i.

        Raises:
            OutputError: unknown field path, or a stamp outside the int32 seconds range.
        """
        mat = np.tile(self.template, (n, 1))  # [n, size]
        items = dict(values)
        if stamp_ns is not None:
            t = np.asarray(stamp_ns, dtype=np.int64)  # [n]
            sec = t // 1_000_000_000
            if n and (sec.min() < 0 or sec.max() > np.iinfo(np.int32).max):
                msg = "bag stamps must lie between 1970 and 2038 (int32 seconds)"
                raise OutputError(msg)
            items[f"{STAMP}.sec"] = sec
            items[f"{STAMP}.nanosec"] = t - sec * 1_000_000_000
        for path, value in items.items():
            slot = self.fields.get(path)
            if slot is None:
                msg = f"{self.typename} has no primitive field {path!r}"
                raise OutputError(msg)
            with np.errstate(over="ignore", invalid="ignore"):
                arr = np.asarray(value).astype(slot.dtype, copy=False)
            shape = (n,) if slot.count == 1 else (n, slot.count)
            arr = np.ascontiguousarray(np.broadcast_to(arr, shape))
            mat[:, slot.offset : slot.offset + slot.nbytes] = arr.view(np.uint8).reshape(
                n, slot.nbytes
            )
        return mat


class _Builder:
    """Accumulates a template while walking a message definition."""

    def __init__(self, encoding: Encoding, constants: Mapping[str, Any]) -> None:
        self.cdr = encoding == "cdr"
        self.buf = bytearray(b"\x00\x01\x00\x00" if self.cdr else b"")
        self.base = len(self.buf)
        self.constants = constants
        self.used: set[str] = set()
        self.fields: dict[str, FieldSlot] = {}

    def align(self, size: int) -> None:
        if self.cdr:
            self.buf += bytes((-(len(self.buf) - self.base)) % min(size, 8))

    def primitive(self, path: str, tname: str, count: int) -> None:
        dtype = np.dtype(_PRIMITIVES[tname])
        self.align(dtype.itemsize)
        value = self.constants.get(path, 0)
        if path in self.constants:
            self.used.add(path)
        with np.errstate(over="ignore", invalid="ignore"):
            data = np.broadcast_to(np.asarray(value).astype(dtype), (count,))
        self.fields[path] = FieldSlot(len(self.buf), dtype, count)
        self.buf += np.ascontiguousarray(data).tobytes()

    def string(self, path: str) -> None:
        value = self.constants.get(path, "")
        if path in self.constants:
            self.used.add(path)
        if not isinstance(value, str):
            msg = f"string field {path!r} needs a str constant, got {type(value).__name__}"
            raise OutputError(msg)
        data = value.encode()
        self.align(4)
        if self.cdr:
            self.buf += struct.pack("<I", len(data) + 1) + data + b"\x00"
        else:
            self.buf += struct.pack("<I", len(data)) + data

    def empty_sequence(self, path: str) -> None:
        if path in self.constants:
            msg = f"sequence field {path!r} must stay empty in a fixed layout"
            raise OutputError(msg)
        self.align(4)
        self.buf += b"\x00\x00\x00\x00"

    def walk(self, store: Any, typename: str, prefix: str) -> None:
        for name, (node, detail) in store.fielddefs[typename][1]:
            path = f"{prefix}{name}"
            if node == Nodetype.BASE:
                tname = detail[0]
                if tname == "string":
                    self.string(path)
                else:
                    self.primitive(path, tname, 1)
            elif node == Nodetype.NAME:
                self.walk(store, detail, f"{path}.")
            elif node == Nodetype.ARRAY:
                (sub_node, sub_detail), count = detail
                if sub_node == Nodetype.BASE and sub_detail[0] in _PRIMITIVES:
                    self.primitive(path, sub_detail[0], count)
                elif sub_node == Nodetype.BASE:
                    for i in range(count):
                        self.string(f"{path}.{i}")
                else:
                    for i in range(count):
                        self.walk(store, sub_detail, f"{path}.{i}.")
            elif node == Nodetype.SEQUENCE:
                self.empty_sequence(path)
            else:  # pragma: no cover - rosbags has no other node types
                msg = f"{typename}.{name}: unsupported field kind {node!r}"
                raise OutputError(msg)


def compile_layout(
    typename: str,
    encoding: Encoding = "cdr",
    constants: Mapping[str, Any] | None = None,
) -> MessageLayout:
    """Compile the fixed layout of ``typename`` with the given constant fields.

    Args:
        typename: ROS 2 style type name, e.g. ``nav_msgs/msg/Odometry`` (also for ROS 1).
        encoding: ``"cdr"`` (ROS 2) or ``"ros1"``.
        constants: dotted field path -> value baked into the template: every string
            field's text (default ``""``) and any numeric field that never varies.
            Sequences are always empty.

    Returns:
        The layout; cached for equal arguments.

    Raises:
        OutputError: unknown type or a constant naming no field.
    """
    key = tuple(sorted((constants or {}).items(), key=lambda kv: kv[0]))
    return _compile(typename, encoding, key)


@functools.lru_cache(maxsize=1024)
def _compile(typename: str, encoding: Encoding, constants: tuple[tuple[str, Any], ...]):
    store = _store(encoding)
    if typename not in store.fielddefs:
        msg = f"unknown message type {typename!r}"
        raise OutputError(msg)
    builder = _Builder(encoding, dict(constants))
    builder.walk(store, typename, "")
    unused = sorted(set(builder.constants) - builder.used)
    if unused:
        msg = f"{typename} has no field {unused[0]!r}"
        raise OutputError(msg)
    template = np.frombuffer(bytes(builder.buf), dtype=np.uint8).copy()
    template.setflags(write=False)
    return MessageLayout(typename, encoding, template, dict(builder.fields))


def quaternion_z(theta: np.ndarray) -> dict[str, np.ndarray]:
    """Orientation quaternion (x, y, z, w) of a planar heading ``theta`` (rad), [n] each."""
    half = np.asarray(theta, dtype=np.float64) * 0.5
    zero = np.zeros_like(half)
    return {"x": zero, "y": zero, "z": np.sin(half), "w": np.cos(half)}


__all__ += ["STAMP", "quaternion_z"]

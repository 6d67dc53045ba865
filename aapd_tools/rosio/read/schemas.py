"""Message definitions for a channel: field definitions and a fallback typestore.

Order of preference for a channel's type: the definition embedded in the file
(``ros2msg``/``ros1msg`` text via rosbags' ``get_types_from_msg``, ``ros2idl`` via
``get_types_from_idl``); else the ``aapd_msgs`` definitions in
`aapd_tools.rosio.well_known.AAPD_MSG_DEFS`; else rosbags' built-in store of standard types
(ROS 2 latest for CDR channels, Noetic for ROS 1). Definitions with the ``std_msgs``
dependencies missing from an embedded text are completed from the built-in store.
"""

from __future__ import annotations

import functools
from typing import Any

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from aapd_tools.rosio.read.raw import Connection
from aapd_tools.rosio.serde.walk import BUILTIN_FIELDS
from aapd_tools.rosio.well_known import AAPD_MSG_DEFS

__all__ = ["Types", "types_for"]


class Types:
    """Field definitions (for `aapd_tools.rosio.serde.decode.walk`) and a rosbags typestore."""

    def __init__(self, fielddefs: dict[str, Any], store: Typestore) -> None:
        self.fielddefs = fielddefs
        self.store = store

    def deserialize(self, raw: bytes, typename: str, encoding: str) -> object:
        """Decode one message with rosbags (the slow, general path)."""
        if encoding == "ros1":
            return self.store.deserialize_ros1(raw, typename)
        return self.store.deserialize_cdr(raw, typename)


@functools.cache
def _builtin(ros1: bool) -> Typestore:
    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)


def _missing(defs: dict[str, Any]) -> set[str]:
    need: set[str] = set()
    for _consts, fields in defs.values():
        for _name, (kind, detail) in fields:
            kind = int(kind)
            if kind == Nodetype.NAME:
                need.add(detail)
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and int(detail[0][0]) == Nodetype.NAME:
                need.add(detail[0][1])
    return need - set(defs) - set(BUILTIN_FIELDS)


def _complete(defs: dict[str, Any], base: Typestore) -> dict[str, Any]:
    defs = dict(defs)
    for _ in range(16):
        need = _missing(defs)
        if not need:
            break
        for name in need:
            if name in base.fielddefs:
                defs[name] = base.fielddefs[name]
            else:
                defs[name] = ([], [])  # unknown: layout fails, counted only
    return defs


@functools.cache
def _types(msgtype: str, encoding: str, schema_encoding: str, schema: str) -> Types | None:
    ros1 = encoding == "ros1"
    base = _builtin(ros1)
    defs: dict[str, Any] | None = None
    try:
        if schema and schema_encoding in ("ros2msg", "ros1msg", "msg", ""):
            defs = dict(get_types_from_msg(schema, msgtype))
        elif schema and schema_encoding == "ros2idl":
            defs = dict(get_types_from_idl(schema))
    except Exception:
        defs = None
    if defs is None and msgtype in AAPD_MSG_DEFS:
        defs = dict(get_types_from_msg(AAPD_MSG_DEFS[msgtype], msgtype))
    if defs is None:
        if msgtype not in base.fielddefs:
            return None
        return Types(base.fielddefs, base)
    defs = _complete(defs, base)
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(defs)
    except Exception:
        store = base
    return Types(defs, store)


def types_for(channel: Connection) -> Types | None:
    """The definitions for ``channel``'s type, or None when no definition is known."""
    if not channel.msgtype:
        return None
    return _types(channel.msgtype, channel.encoding, channel.schema_encoding, channel.schema)

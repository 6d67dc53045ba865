"""Decode the wanted fields of each channel from raw batches into numeric columns.

Per batch, messages are grouped by (channel, byte length); the raw bytes of each group of
a wanted channel are copied into an ``[n, L]`` uint8 matrix and kept pending; pending
matrices are decoded in blocks (when they exceed `FLUSH_BYTES` or at the end) with
fixed layouts (`aapd_tools.rosio.serde.decode`): the layout of the first message of a group,
then of the first message that does not match, and so on up to `MAX_LAYOUTS` per
(channel, length); what remains goes through rosbags' deserialiser one message at a
time. Only the decoded columns are kept, so memory stays bounded on any bag size.
Messages that cannot be decoded at all are counted (the report says so), never invented.

With a ``spill`` folder the decoded columns are not kept in memory either: each decoded
block goes to one Arrow IPC stream per channel, and `Collector.store` loads a channel
back (in file order, exactly as in memory) only when a robot's rows are built
(docs/decisions.md, "Streaming bags").
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pyarrow as pa

from aapd_tools.fieldexpr import Expr, parse, plain_path
from aapd_tools.ingest.evaluate import on_layout, on_object
from aapd_tools.rosio.read import Batch, Connection, types_for
from aapd_tools.rosio.serde import Encoding, Layout, LayoutError, gather, matches, walk

__all__ = ["FLUSH_BYTES", "ChannelData", "ChannelStore", "Collector", "Quantity"]

FLUSH_BYTES = 64 * 2**20
MAX_LAYOUTS = 64

#: Connection message encodings decoded (the others are counted only) -> their wire format.
_WIRE: dict[str, Encoding] = {"cdr": "cdr", "ros1": "ros1"}


@dataclass(frozen=True)
class Quantity:
    """One value to pull from a message.

    Attributes:
        name: the quantity (``x``, ``theta``, ``current``, ...).
        paths: candidate dotted field paths, first match wins.
        kind: ``"float"``, ``"quat"`` (path to a quaternion: yaw, rad; or a float),
            ``"any"`` (bool "any component non-zero" of the paths), ``"bool"`` or
            ``"str"``.
        expr: a field expression (`aapd_tools.fieldexpr`) tried before ``paths``
            (a topic map's or a channel file's field; None: the paths only).
    """

    name: str
    paths: tuple[str, ...]
    kind: str = "float"
    expr: Expr | None = None


@dataclass
class ChannelData:
    """What was read from one (topic, type) over all inputs.

    Attributes:
        channel: the channel.
        count: messages seen.
        log_time: ``[n]`` int64 log times of decoded messages, in file order.
        values: quantity -> ``[n]`` array (float64 with NaN for missing, or object).
        undecoded: messages that could not be decoded.
        reasons: why (first reason per kind).
        missing_paths: quantities none of whose paths exist in the message.
        decoded: messages decoded (the size of ``log_time`` once loaded).
        resolved: quantity -> the fields its expression resolved to, in words.
    """

    channel: Connection
    count: int = 0
    log_time: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    values: dict[str, np.ndarray] = field(default_factory=dict)
    undecoded: int = 0
    reasons: list[str] = field(default_factory=list)
    missing_paths: set[str] = field(default_factory=set)
    decoded: int = 0
    resolved: dict[str, set[str]] = field(default_factory=dict)


def _yaw(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray, qw: np.ndarray) -> np.ndarray:
    """Yaw (rad) of unit quaternions (x, y, z, w): atan2(2(wz + xy), 1 − 2(y² + z²))."""
    return np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _empty(q: Quantity, n: int) -> np.ndarray:
    if q.kind == "str":
        return np.full(n, None, dtype=object)
    return np.full(n, np.nan)


def _from_layout(
    q: Quantity, layout: Layout, rows: np.ndarray, cd: ChannelData | None = None
) -> np.ndarray | None:
    if q.expr is not None:
        seen: set[str] = set()
        hit = on_layout(q.expr, layout, rows, seen.add)
        if hit is not None:
            if cd is not None:
                cd.resolved.setdefault(q.name, set()).add("*".join(sorted(seen)))
            return hit
    leaves = layout.leaves
    if q.kind == "any":
        got = [gather(leaves[p], rows).astype(np.float64) for p in q.paths if p in leaves]
        if not got:
            return None
        stack = np.stack(got, axis=1)  # [n, k]
        out = np.any(stack != 0, axis=1).astype(np.float64)
        out[~np.all(np.isfinite(stack), axis=1)] = np.nan
        return out
    for p in q.paths:
        if q.kind == "quat" and f"{p}.w" in leaves:
            qx, qy, qz, qw = (gather(leaves[f"{p}.{c}"], rows).astype(np.float64) for c in "xyzw")
            return _yaw(qx, qy, qz, qw)
        if p in leaves:
            leaf = leaves[p]
            if leaf.count != 1:
                continue
            vals = gather(leaf, rows)
            if q.kind == "str":
                return vals
            return vals.astype(np.float64)
    return None


def _attr(obj: object, path: str) -> object:
    for part in path.split("."):
        obj = obj[int(part)] if part.isdigit() else getattr(obj, part)  # type: ignore[index]
    return obj


def _from_object(q: Quantity, obj: object, cd: ChannelData | None = None) -> object:
    """One value from a deserialised message (the slow path); None when absent."""
    if q.expr is not None:
        seen: set[str] = set()
        got = on_object(q.expr, obj, seen.add)
        if got is not None:
            if cd is not None:
                cd.resolved.setdefault(q.name, set()).add("*".join(sorted(seen)))
            return got
    if q.kind == "any":
        vals = []
        for p in q.paths:
            try:
                vals.append(float(_attr(obj, p)))  # type: ignore[arg-type]
            except (AttributeError, IndexError, TypeError, ValueError):
                continue
        if not vals:
            return None
        return np.nan if not np.all(np.isfinite(vals)) else float(any(v != 0 for v in vals))
    for p in q.paths:
        try:
            value = _attr(obj, p)
        except (AttributeError, IndexError, TypeError):
            continue
        if q.kind == "quat" and hasattr(value, "w"):
            return float(
                _yaw(*(np.float64(getattr(value, c)) for c in "xyzw"))  # type: ignore[arg-type]
            )
        if q.kind == "str":
            return str(value)
        try:
            return float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            continue
    return None


def _rows(u8: np.ndarray, mv: memoryview, starts: np.ndarray, length: int) -> np.ndarray:
    """The messages of ``length`` bytes at ``starts`` in ``u8`` as an ``[n, L]`` matrix.

    Equally spaced messages (a run of records of one channel, the common case) are one
    strided copy; others are joined slice by slice.
    """
    n = starts.size
    if n > 1:
        stride = int(starts[1] - starts[0])
        if stride >= length and int(starts[-1] - starts[0]) == stride * (n - 1):
            if np.all(np.diff(starts) == stride):
                s0 = int(starts[0])
                view = np.lib.stride_tricks.as_strided(
                    u8[s0:], shape=(n, length), strides=(stride, 1), writeable=False
                )
                return view.copy()
    raw = b"".join([mv[s : s + length] for s in starts.tolist()])
    return np.frombuffer(raw, dtype=np.uint8).reshape(n, length)


class Collector:
    """Decode wanted quantities of wanted channels from a stream of batches.

    Args:
        wanted: called once per new (topic, type) with its `Connection`; returns the
            quantities to decode, or an empty tuple to only count its messages.
        spill: a folder for the decoded columns (module docstring); None keeps them in
            memory.
        flush_bytes: pending raw bytes that trigger a decode (a block boundary; the
            results do not depend on it); default `FLUSH_BYTES`.
    """

    def __init__(
        self,
        wanted: Callable[[Connection], tuple[Quantity, ...]],
        *,
        spill: Path | None = None,
        flush_bytes: int | None = None,
    ) -> None:
        self._wanted_fn = wanted
        self._spill = spill
        self._flush_bytes = int(FLUSH_BYTES if flush_bytes is None else flush_bytes)
        self._writers: dict[tuple[str, str], pa.ipc.RecordBatchStreamWriter] = {}
        self.store = ChannelStore(self)
        self.data: dict[tuple[str, str], ChannelData] = {}
        self.quantities: dict[tuple[str, str], tuple[Quantity, ...]] = {}
        self.start_ns: int | None = None
        self.messages = 0
        self._pending: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
        self._pending_bytes = 0
        self._layouts: dict[tuple[tuple[str, str], int], list[Layout]] = {}
        self._parts: dict[tuple[str, str], list[tuple[np.ndarray, np.ndarray, dict]]] = {}
        self._paths: dict[tuple[str, str], Path] = {}

    def _key(self, channel: Connection) -> tuple[str, str]:
        key = (channel.topic, channel.msgtype)
        if key not in self.data:
            self.data[key] = ChannelData(channel)
            self.quantities[key] = self._wanted_fn(channel)
        return key

    def add(self, batch: Batch, channels: dict[int, Connection]) -> None:
        """Take one batch (``channels``: the reader's id -> `Connection` map)."""
        n = batch.channel.shape[0]
        if n == 0:
            return
        base = self.messages
        self.messages += n
        t0 = int(batch.log_time.min())
        self.start_ns = t0 if self.start_ns is None else min(self.start_ns, t0)
        group = (batch.channel << 32) | batch.length  # [n]
        order = np.argsort(group, kind="stable")
        g = group[order]
        cuts = np.concatenate([[0], np.flatnonzero(g[1:] != g[:-1]) + 1, [n]]).tolist()
        mv = memoryview(batch.buf)  # type: ignore[arg-type]  # numpy arrays are buffers
        for a, b in itertools.pairwise(cuts):
            idx = order[a:b]
            first = int(idx[0])
            cid = int(batch.channel[first])
            length = int(batch.length[first])
            channel = channels.get(cid)
            if channel is None:
                channel = Connection(f"<unknown channel {cid}>", "", "")
            key = self._key(channel)
            self.data[key].count += idx.size
            if not self.quantities[key]:
                continue
            rows = _rows(batch.buf, mv, batch.start[idx], length)  # [n, L]
            self._pending.setdefault(key, []).append((rows, batch.log_time[idx], base + idx))
            self._pending_bytes += rows.nbytes
        if self._pending_bytes > self._flush_bytes:
            self.flush()

    def flush(self) -> None:
        """Decode every pending block."""
        for key, blocks in self._pending.items():
            by_len: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
            for b in blocks:
                by_len.setdefault(b[0].shape[1], []).append(b)
            for length, group in by_len.items():
                rows = np.concatenate([b[0] for b in group]) if len(group) > 1 else group[0][0]
                times = np.concatenate([b[1] for b in group])
                arrival = np.concatenate([b[2] for b in group])
                self._decode(key, length, rows, times, arrival)
        self._pending.clear()
        self._pending_bytes = 0

    def _decode(
        self,
        key: tuple[str, str],
        length: int,
        rows: np.ndarray,
        times: np.ndarray,
        arrival: np.ndarray,
    ) -> None:
        cd = self.data[key]
        qs = self.quantities[key]
        types = types_for(cd.channel)
        n = rows.shape[0]
        out = {q.name: _empty(q, n) for q in qs}
        done = np.zeros(n, dtype=bool)
        wire = _WIRE.get(cd.channel.encoding)
        if types is not None and wire is not None:
            layouts = self._layouts.setdefault((key, length), [])
            for layout in layouts:
                self._apply(layout, rows, done, out, qs, cd)
            while not done.all() and len(layouts) < MAX_LAYOUTS:
                first = int(np.flatnonzero(~done)[0])
                try:
                    layout = walk(
                        types.fielddefs,
                        cd.channel.msgtype,
                        rows[first].tobytes(),
                        wire,
                    )
                except LayoutError:
                    break
                layouts.append(layout)
                self._apply(layout, rows, done, out, qs, cd)
        ok = done.copy()
        rest = np.flatnonzero(~done)
        if rest.size:
            if types is None or wire is None:
                why = (
                    f"no definition of {cd.channel.msgtype or 'its type'}"
                    if types is None
                    else f"encoding {cd.channel.encoding!r}"
                )
                self._undecoded(cd, rest.size, why)
            else:
                for i in rest:
                    try:
                        obj = types.deserialize(
                            rows[i].tobytes(), cd.channel.msgtype, cd.channel.encoding
                        )
                    except Exception as err:
                        self._undecoded(cd, 1, f"{type(err).__name__}: {err}")
                        continue
                    ok[i] = True
                    for q in qs:
                        value = _from_object(q, obj, cd)
                        if value is None:
                            cd.missing_paths.add(q.name)
                        else:
                            out[q.name][i] = value
        self._keep(key, times[ok], arrival[ok], {k: v[ok] for k, v in out.items()})

    def _keep(
        self, key: tuple[str, str], times: np.ndarray, arrival: np.ndarray, values: dict
    ) -> None:
        """One decoded block of ``key``: kept in memory, or appended to its spill stream."""
        self.data[key].decoded += int(times.size)
        if self._spill is None:
            self._parts.setdefault(key, []).append((times, arrival, values))
            return
        cols = {"_t": pa.array(times, pa.int64()), "_a": pa.array(arrival, pa.int64())}
        for q in self.quantities[key]:
            v = values[q.name]
            cols[q.name] = pa.array(v, pa.string() if q.kind == "str" else pa.float64())
        table = pa.table(cols)
        writer = self._writers.get(key)
        if writer is None:
            path = self._spill / f"{len(self._writers)}.arrows"
            writer = self._writers[key] = pa.ipc.new_stream(str(path), table.schema)
            self._paths[key] = path
        writer.write_table(table)

    @staticmethod
    def _undecoded(cd: ChannelData, n: int, why: str) -> None:
        cd.undecoded += n
        if len(cd.reasons) < 3 and why not in cd.reasons:
            cd.reasons.append(why)

    @staticmethod
    def _apply(
        layout: Layout,
        rows: np.ndarray,
        done: np.ndarray,
        out: dict,
        qs: tuple[Quantity, ...],
        cd: ChannelData,
    ) -> None:
        todo = np.flatnonzero(~done)
        if todo.size == 0:
            return
        sub = rows[todo]
        ok = matches(layout, sub)
        if not ok.any():
            return
        sel = todo[ok]
        part = sub[ok]
        for q in qs:
            vals = _from_layout(q, layout, part, cd)
            if vals is None:
                cd.missing_paths.add(q.name)
            else:
                out[q.name][sel] = vals
        done[sel] = True

    def has_path(self, key: tuple[str, str], path: str) -> bool | None:
        """Whether ``path`` (a leaf, or a quaternion's parent) is in a layout of ``key``.

        None when no message of the channel went through a fixed layout.
        """
        layouts = [lay for (k, _n), lays in self._layouts.items() if k == key for lay in lays]
        if not layouts:
            return None
        return any(path in lay.leaves or f"{path}.w" in lay.leaves for lay in layouts)

    def mapped_found(self, key: tuple[str, str], name: str, path: str) -> bool:
        """Whether a topic map's ``[fields]`` entry for quantity ``name`` (``path``)
        resolved in some message of ``key``."""
        if name in self.data[key].resolved:
            return True
        if plain_path(parse(path)) is None:
            return False
        return self.has_path(key, path) is not False

    def finish(self) -> dict[tuple[str, str], ChannelData]:
        """Decode what is pending and put each channel's columns in file order.

        With a spill folder the returned channels hold counts only (their columns stay on
        disk: read them through `store`)."""
        self.flush()
        for w in self._writers.values():
            w.close()
        for key, parts in self._parts.items():
            self._join(self.data[key], parts)
        self._parts.clear()
        return self.data

    def _join(self, cd: ChannelData, parts: list[tuple[np.ndarray, np.ndarray, dict]]) -> None:
        """Set ``cd``'s columns from its decoded blocks, in file (arrival) order."""
        arrival = np.concatenate([p[1] for p in parts])
        order = np.argsort(arrival, kind="stable")
        cd.log_time = np.concatenate([p[0] for p in parts])[order]
        for q in self.quantities[(cd.channel.topic, cd.channel.msgtype)]:
            cd.values[q.name] = np.concatenate([p[2][q.name] for p in parts])[order]

    def load(self, key: tuple[str, str]) -> ChannelData:
        """One channel with its columns (after `finish`): read back from the spill."""
        cd = self.data[key]
        path = self._paths.get(key)
        if path is None:
            return cd
        with pa.OSFile(str(path), "rb") as src:
            table = pa.ipc.open_stream(src).read_all()
        parts = [(table.column("_t").to_numpy(), table.column("_a").to_numpy(), {
            q.name: table.column(q.name).to_numpy(zero_copy_only=False)
            for q in self.quantities[key]
        })]  # fmt: skip
        out = replace(cd, values={})
        self._join(out, parts)
        return out


class ChannelStore(Mapping[tuple[str, str], ChannelData]):
    """The channels with their columns: the collector's own, or loaded from its spill
    on first use and kept until `release` (one robot's channels at a time)."""

    def __init__(self, collector: Collector) -> None:
        self._c = collector
        self._cache: dict[tuple[str, str], ChannelData] = {}

    def __getitem__(self, key: tuple[str, str]) -> ChannelData:
        if self._c._spill is None:
            return self._c.data[key]
        if key not in self._cache:
            self._cache[key] = self._c.load(key)
        return self._cache[key]

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(self._c.data)

    def __len__(self) -> int:
        return len(self._c.data)

    def release(self) -> None:
        """Drop the loaded columns."""
        self._cache.clear()

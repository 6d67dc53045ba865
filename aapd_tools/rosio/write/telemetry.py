"""Telemetry + events tables -> blocks of serialised ROS messages, one topic at a time.

This is the bag layout of the telemetry table (`aapd_tools.telemetry`): `write_bag`
(`aapd_tools.rosio.write.bag`) writes it for the simulator's replicates and any table,
and ``aapd detect --annotate`` for a non-MCAP input. What each topic carries
(docs/design.md §4; all stamps are ``t_ns + BAG_EPOCH_NS``, one message per table row,
i.e. at the table's 6 Hz samples; events at their own times):

- ``/<robot>/odom`` nav_msgs/Odometry: ``header.frame_id = "odom"``, ``child_frame_id =
  "<robot>/base_footprint"``, ``pose.pose.position`` = (x, y, 0), orientation the yaw
  quaternion (0, 0, sin θ/2, cos θ/2), ``twist.twist.linear.x = v``,
  ``twist.twist.angular.z = ω``; every other field and both covariances zero.
- ``/<robot>/battery_state`` sensor_msgs/BatteryState (float32 fields): ``voltage =
  BATTERY_VOLTAGE_V``; ``current = −ΔP · P_max / V = −ΔP · Ah · 3600`` A (the
  `aapd_tools.rosio.well_known` convention; NaN when ΔP is null); ``percentage = P`` (inf for
  P = ∞); ``charge = P · Ah``; ``capacity = design_capacity = Ah``; ``temperature`` NaN
  (not measured); ``power_supply_status`` DISCHARGING, health UNKNOWN, technology LIPO,
  ``present`` true; no cells, empty location and serial number.
- ``/<robot>/cmd_vel`` geometry_msgs/TwistStamped: the command. ``moving = False`` -> the
  zero twist; ``moving = True`` -> ``twist.linear.x = CMD_VEL_LINEAR_MPS`` (the TurtleBot3
  Burger's nominal 0.22 m/s: the controllers command full speed and degradation lowers
  what is achieved, which odom shows), everything else zero. A reader derives ``moving``
  as "any component non-zero".
- ``/<robot>/handshake`` aapd_msgs/Handshake: ``gamma`` (NaN when null).
- ``/<robot>/ground_truth`` aapd_msgs/Degradation: ``d_l, d_r, d_s`` (NaN when null);
  the topic is left out of the bag when ``d_*`` are null in every row of the table.
- ``/<robot>/controller_state`` aapd_msgs/ControllerState: ``state`` ("" when null) and
  ``moving``.
- ``/swarm/events`` aapd_msgs/SwarmEvent: ``robot``, ``kind``, ``detail`` ("" when null),
  ``header.frame_id = ""``.

Per-robot messages have ``header.frame_id = "<robot>/base_footprint"`` except odom. ROS 1
headers get ``seq`` = the message's index on its topic.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import pandas as pd

from aapd_tools import telemetry as tm
from aapd_tools.rosio.serde import Encoding, compile_layout
from aapd_tools.rosio.well_known import (
    BAG_EPOCH_NS,
    BATTERY_DESIGN_CAPACITY_AH,
    BATTERY_VOLTAGE_V,
    EVENTS_TOPIC,
    ROBOT_TOPICS,
    SECONDS_PER_HOUR,
    TYPE_BATTERY,
    TYPE_CONTROLLER_STATE,
    TYPE_DEGRADATION,
    TYPE_HANDSHAKE,
    TYPE_ODOMETRY,
    TYPE_SWARM_EVENT,
    TYPE_TWIST_STAMPED,
    robot_topic,
)
from aapd_tools.rosio.write.records import MessageBlock, Topic

__all__ = [
    "CMD_VEL_LINEAR_MPS",
    "DEFAULT_SLICE_NS",
    "BagPlan",
    "encode_slices",
    "encode_tables",
    "plan_bag",
    "plan_topics",
    "quaternion_z",
]

#: Time slice `encode_slices` encodes at once by default: 2 minutes of recording
#: (docs/decisions.md, "Bags written in time slices").
DEFAULT_SLICE_NS = 120_000_000_000

#: Forward speed (m/s) published on cmd_vel while a robot is commanded to move.
CMD_VEL_LINEAR_MPS = 0.22

_POWER_SUPPLY_STATUS_DISCHARGING = 2
_POWER_SUPPLY_TECHNOLOGY_LIPO = 3


def quaternion_z(theta: np.ndarray) -> dict[str, np.ndarray]:
    """Orientation quaternion (x, y, z, w) of a planar heading ``theta`` (rad), [n] each."""
    half = np.asarray(theta, dtype=np.float64) * 0.5
    zero = np.zeros_like(half)
    return {"x": zero, "y": zero, "z": np.sin(half), "w": np.cos(half)}


def _has_ground_truth(telemetry: pd.DataFrame) -> bool:
    return bool(any(telemetry[c].notna().any() for c in ("d_l", "d_r", "d_s")))


def _robots(telemetry: pd.DataFrame) -> list[tuple[str, slice]]:
    """Robot names in table order with their row ranges (the table is sorted by robot)."""
    codes = telemetry["robot"].cat.codes.to_numpy()
    if codes.size == 0:
        return []
    cats = np.asarray(telemetry["robot"].cat.categories, dtype=object)
    starts = np.flatnonzero(np.concatenate([[True], codes[1:] != codes[:-1]]))
    ends = np.append(starts[1:], codes.size)
    return [(str(cats[codes[a]]), slice(int(a), int(b))) for a, b in zip(starts, ends, strict=True)]


def plan_topics(telemetry: pd.DataFrame, events: pd.DataFrame) -> list[Topic]:
    """The topics a bag of these tables has, in channel order.

    Per robot (table order, i.e. sorted by name) the `ROBOT_TOPICS` in their order,
    ``ground_truth`` only when some ``d_*`` is not null; then ``/swarm/events`` (always
    present, possibly with no messages).
    """
    gt = _has_ground_truth(telemetry)
    out: list[Topic] = []
    for robot, _ in _robots(telemetry):
        for suffix, typename in ROBOT_TOPICS.items():
            if suffix == "ground_truth" and not gt:
                continue
            out.append(Topic(robot_topic(robot, suffix), typename))
    if events is not None:
        out.append(Topic(EVENTS_TOPIC, TYPE_SWARM_EVENT))
    return out


def _floats(df: pd.DataFrame, name: str) -> np.ndarray:
    return df[name].to_numpy(dtype=np.float64, na_value=np.nan)


def _header(frame_id: str) -> dict[str, str]:
    return {"header.frame_id": frame_id}


def _seq(encoding: Encoding, rows: np.ndarray) -> dict[str, np.ndarray]:
    return {"header.seq": rows} if encoding == "ros1" else {}


def _robot_blocks(
    robot: str,
    cols: dict[str, np.ndarray],
    state_names: np.ndarray,
    rows: slice,
    encoding: Encoding,
    gt: bool,
    seq0: int = 0,
) -> Iterator[MessageBlock]:
    t = cols["t_ns"][rows] + BAG_EPOCH_NS  # [n] ns since the Unix epoch
    n = t.shape[0]
    seq = np.arange(seq0, seq0 + n, dtype=np.int64)  # index on the topic
    base = f"{robot}/base_footprint"
    c = {k: v[rows] for k, v in cols.items()}

    odom = compile_layout(TYPE_ODOMETRY, encoding, {**_header("odom"), "child_frame_id": base})
    q = quaternion_z(c["theta"])
    values = {
        "pose.pose.position.x": c["x"],
        "pose.pose.position.y": c["y"],
        "pose.pose.orientation.z": q["z"],
        "pose.pose.orientation.w": q["w"],
        "twist.twist.linear.x": c["v"],
        "twist.twist.angular.z": c["omega"],
        **_seq(encoding, seq),
    }
    yield MessageBlock(robot_topic(robot, "odom"), t, odom.encode(n, values, stamp_ns=t))

    ah = BATTERY_DESIGN_CAPACITY_AH
    battery = compile_layout(
        TYPE_BATTERY,
        encoding,
        {
            **_header(base),
            "voltage": BATTERY_VOLTAGE_V,
            "temperature": float("nan"),
            "capacity": ah,
            "design_capacity": ah,
            "power_supply_status": _POWER_SUPPLY_STATUS_DISCHARGING,
            "power_supply_technology": _POWER_SUPPLY_TECHNOLOGY_LIPO,
            "present": True,
        },
    )
    values = {
        "current": -c["power"] * (ah * SECONDS_PER_HOUR),
        "charge": c["battery"] * ah,
        "percentage": c["battery"],
        **_seq(encoding, seq),
    }
    yield MessageBlock(
        robot_topic(robot, "battery_state"), t, battery.encode(n, values, stamp_ns=t)
    )

    cmd = compile_layout(TYPE_TWIST_STAMPED, encoding, _header(base))
    values = {
        "twist.linear.x": np.where(c["moving"], CMD_VEL_LINEAR_MPS, 0.0),
        **_seq(encoding, seq),
    }
    yield MessageBlock(robot_topic(robot, "cmd_vel"), t, cmd.encode(n, values, stamp_ns=t))

    hs = compile_layout(TYPE_HANDSHAKE, encoding, _header(base))
    values = {"gamma": c["gamma"], **_seq(encoding, seq)}
    yield MessageBlock(robot_topic(robot, "handshake"), t, hs.encode(n, values, stamp_ns=t))

    if gt:
        deg = compile_layout(TYPE_DEGRADATION, encoding, _header(base))
        values = {"d_l": c["d_l"], "d_r": c["d_r"], "d_s": c["d_s"], **_seq(encoding, seq)}
        yield MessageBlock(robot_topic(robot, "ground_truth"), t, deg.encode(n, values, stamp_ns=t))

    # controller state: one fixed layout per state string
    codes = c["state_code"]
    names = state_names
    topic = robot_topic(robot, "controller_state")
    for code in np.unique(codes):
        sel = np.flatnonzero(codes == code)
        text = "" if code < 0 else str(names[code])
        lay = compile_layout(TYPE_CONTROLLER_STATE, encoding, {**_header(base), "state": text})
        values = {"moving": c["moving"][sel], **_seq(encoding, seq[sel])}
        yield MessageBlock(topic, t[sel], lay.encode(sel.size, values, stamp_ns=t[sel]))


class _Events(NamedTuple):
    """The events table as arrays: times, ROS 1 ``seq`` and (robot, kind, detail) codes."""

    t: np.ndarray  # [n_events] int64 ns since the Unix epoch
    seq: np.ndarray  # [n_events] index in time order (ties in row order)
    keys: np.ndarray  # [n_events, 3] category codes of robot, kind, detail
    names: tuple[np.ndarray, ...]  # categories of robot, kind, detail


def _event_arrays(events: pd.DataFrame) -> _Events:
    t = events["t_ns"].to_numpy().astype(np.int64) + BAG_EPOCH_NS  # [n_events]
    order = np.argsort(t, kind="stable")  # seq follows time order
    seq = np.empty_like(order)
    seq[order] = np.arange(order.size)
    cols = [events[name] for name in ("robot", "kind", "detail")]
    keys = np.stack([s.cat.codes.to_numpy().astype(np.int64) for s in cols], axis=1)
    if keys.size == 0:
        keys = np.zeros((0, 3), dtype=np.int64)
    names = tuple(np.asarray(s.cat.categories, dtype=object) for s in cols)
    return _Events(t, seq, keys, names)


def _event_blocks(ev: _Events, rows: np.ndarray, encoding: Encoding) -> Iterator[MessageBlock]:
    """The events ``rows`` (ascending row numbers), one block per distinct text."""
    if rows.size == 0:
        return
    uniq, inverse = np.unique(ev.keys[rows], axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    for g, key in enumerate(uniq):
        sel = rows[np.flatnonzero(inverse == g)]
        strings = {
            name: "" if key[i] < 0 else str(ev.names[i][key[i]])
            for i, name in enumerate(("robot", "kind", "detail"))
        }
        lay = compile_layout(TYPE_SWARM_EVENT, encoding, {**_header(""), **strings})
        data = lay.encode(sel.size, _seq(encoding, ev.seq[sel]), stamp_ns=ev.t[sel])
        yield MessageBlock(EVENTS_TOPIC, ev.t[sel], data)


def _columns(telemetry: pd.DataFrame) -> dict[str, np.ndarray]:
    cols: dict[str, np.ndarray] = {
        "t_ns": telemetry["t_ns"].to_numpy().astype(np.int64),
        "moving": telemetry["moving"].to_numpy().astype(bool),
        "state_code": telemetry["state"].cat.codes.to_numpy().astype(np.int64),
    }
    for name in ("x", "y", "theta", "v", "omega", "power", "gamma", "battery"):
        cols[name] = _floats(telemetry, name)
    for name in ("d_l", "d_r", "d_s"):
        cols[name] = _floats(telemetry, name)
    return cols


def encode_tables(
    telemetry: pd.DataFrame, events: pd.DataFrame, encoding: Encoding
) -> list[MessageBlock]:
    """Serialise every message of a bag, topic by topic (not yet in global time order).

    Args:
        telemetry: a telemetry table (validated here).
        events: an events table (validated here).
        encoding: ``"cdr"`` (ROS 2) or ``"ros1"``.

    Returns:
        The blocks; a topic may span several blocks (one per controller-state string or
        per distinct event text).

    Raises:
        TelemetryError: a table breaks its contract.
    """
    tm.validate(telemetry)
    tm.validate_events(events)
    gt = _has_ground_truth(telemetry)
    cols = _columns(telemetry)
    state_names = np.asarray(telemetry["state"].cat.categories, dtype=object)
    blocks: list[MessageBlock] = []
    for robot, rows in _robots(telemetry):
        blocks.extend(_robot_blocks(robot, cols, state_names, rows, encoding, gt))
    blocks.extend(_event_blocks(_event_arrays(events), np.arange(len(events)), encoding))
    return blocks


def encode_slices(
    telemetry: pd.DataFrame,
    events: pd.DataFrame,
    encoding: Encoding,
    slice_ns: int = DEFAULT_SLICE_NS,
) -> Iterator[list[MessageBlock]]:
    """`encode_tables` one time slice at a time: memory bounded by a slice, not the table.

    Slice k holds every row and event with ``t0 + k·slice_ns <= t_ns < t0 + (k+1)·slice_ns``
    (``t0`` the earliest time of both tables), in the block order `encode_tables` uses,
    with the same ROS 1 ``seq`` numbers; slices without messages are skipped. Merging
    each slice by (log time, topic order) and writing them one after the other gives
    exactly the file `encode_tables` gives (docs/decisions.md, "Bags written in time
    slices").

    Raises:
        TelemetryError: a table breaks its contract.
        ValueError: ``slice_ns`` is not positive.
    """
    if slice_ns < 1:
        msg = f"slice_ns must be positive, got {slice_ns}"
        raise ValueError(msg)
    tm.validate(telemetry)  # here, not at the first slice: errors before any output
    tm.validate_events(events)
    return _slices(telemetry, events, encoding, slice_ns)


def _slices(
    telemetry: pd.DataFrame, events: pd.DataFrame, encoding: Encoding, slice_ns: int
) -> Iterator[list[MessageBlock]]:
    gt = _has_ground_truth(telemetry)
    cols = _columns(telemetry)
    state_names = np.asarray(telemetry["state"].cat.categories, dtype=object)
    robots = _robots(telemetry)
    ev = _event_arrays(events)
    t_all = cols["t_ns"]
    ev_t = ev.t - BAG_EPOCH_NS  # [n_events] back on the table's clock
    starts = [int(x.min()) for x in (t_all, ev_t) if x.size]
    if not starts:
        return
    t0 = min(starts)
    ev_order = np.argsort(ev_t, kind="stable")
    ev_sorted = ev_t[ev_order]
    # only the slices holding something (a clock jump of years is not millions of slices)
    used = np.unique((np.concatenate([t_all, ev_t]) - t0) // slice_ns)
    for k in used.tolist():
        lo = t0 + k * slice_ns
        hi = lo + slice_ns
        blocks: list[MessageBlock] = []
        for robot, rows in robots:
            a, b = np.searchsorted(t_all[rows], [lo, hi], side="left")
            if b > a:
                part = slice(rows.start + int(a), rows.start + int(b))
                blocks.extend(
                    _robot_blocks(robot, cols, state_names, part, encoding, gt, seq0=int(a))
                )
        a, b = np.searchsorted(ev_sorted, [lo, hi], side="left")
        blocks.extend(_event_blocks(ev, np.sort(ev_order[a:b]), encoding))
        yield blocks


class BagPlan(NamedTuple):
    """What a bag of the tables will hold, known before any message is encoded.

    Attributes:
        topic_counts: topic -> number of messages, in `plan_topics` order.
        start_ns: earliest message time (ns since the Unix epoch; 0 if no messages).
        end_ns: latest message time (0 if no messages).
    """

    topic_counts: dict[str, int]
    start_ns: int
    end_ns: int


def plan_bag(telemetry: pd.DataFrame, events: pd.DataFrame) -> BagPlan:
    """Message counts and time range of the bag `encode_tables` would make."""
    counts = dict.fromkeys((t.name for t in plan_topics(telemetry, events)), 0)
    for robot, rows in _robots(telemetry):
        for suffix in ROBOT_TOPICS:
            name = robot_topic(robot, suffix)
            if name in counts:
                counts[name] = rows.stop - rows.start
    if events is not None:
        counts[EVENTS_TOPIC] = len(events)
    times = [telemetry["t_ns"].to_numpy().astype(np.int64)]
    if events is not None:
        times.append(events["t_ns"].to_numpy().astype(np.int64))
    t = np.concatenate(times)
    if t.size == 0:
        return BagPlan(counts, 0, 0)
    return BagPlan(counts, int(t.min()) + BAG_EPOCH_NS, int(t.max()) + BAG_EPOCH_NS)

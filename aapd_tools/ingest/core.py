"""Bags -> telemetry table: find the topics, decode them, resample to 6 Hz (`ingest`).

Several paths are parts of ONE recording (e.g. the split files of a rosbag2 bag, or a
bag and its continuation): their messages are merged in time order, topics with the same
name and type are one topic, and the recording start is the earliest message log time
over all of them. ``t_ns`` = grid time since that start; for our own bags (MCAP metadata
or rosbag2 storage holding ``aapd.bag_epoch_ns``, or a ROS 1 bag with the JSON metadata
message on `aapd_tools.well_known.METADATA_TOPIC`) the start is that epoch, so the
simulator's times come back exactly.

Mapping (DESIGN.md §4; a `TopicMap` overrides it): topics are found by message type
(`AUTO_ROLES`), the robot id is the namespace (`aapd_tools.ingest.topic_map.robot_of`;
a bare ``/odom`` belongs to the first input's file stem). Times are message log
(receive) times, not header stamps. Per robot, rows run over the 6 Hz grid from its first
to its last pose sample; values are held (`aapd_tools.ingest.resample.hold`) with a
gap limit of 0.5 s for pose, twist and cmd_vel (a row without a fresh pose or twist is
absent, and the gap is reported), 2 s for battery and handshake, and none for ground
truth and controller state (state topics hold until the next message). A robot whose
first row is later than `LATE_S` after the start is reported as a late joiner.

Columns:
- ``x, y, theta`` from Odometry (or the mapped pose topic); theta is the yaw of the
  quaternion. ``v, omega`` = twist linear.x, angular.z. Non-finite samples are left out
  before holding (counted in the report).
- ``moving``: ControllerState.moving when present; else cmd_vel "any component ≠ 0"
  (no fresh command within the gap -> False: a robot without a command stops); else
  ``|v| > 1e-3 or |omega| > 1e-3`` from the odometry (reported).
- ``battery`` = BatteryState.percentage (NaN -> null, inf kept for P = ∞ runs); when a
  robot's finite percentages exceed 1 the topic is read as 0..100 and divided by 100
  (reported).
- ``power`` = ΔP = V·(−I)/P_max (`aapd_tools.well_known` convention), P_max =
  V_nominal·design_capacity·3600 with V_nominal the median positive voltage of the robot;
  design_capacity ≤ 0/NaN falls back to capacity, then to the TurtleBot3 pack of
  `aapd_tools.well_known` (reported). When every current of a robot is 0 or NaN (a real
  TurtleBot3 never sets it) or there is no positive voltage, power is null and the report
  says power is unavailable; it is never invented.
- ``gamma`` from Handshake; ``d_l, d_r, d_s`` from Degradation (null without the topic;
  values outside [0, 1] are nulled and reported); ``state`` from ControllerState (``""``
  -> null). Events from SwarmEvent (``detail`` ``""`` -> null), at their own times.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools import telemetry as tm
from aapd_tools.errors import IngestError
from aapd_tools.ingest.collect import ChannelData, Collector, Quantity
from aapd_tools.ingest.raw import Channel
from aapd_tools.ingest.resample import Series, grid_span, hold, order_samples, runs
from aapd_tools.ingest.storage import open_input
from aapd_tools.ingest.topic_map import TopicMap, robot_of
from aapd_tools.well_known import (
    BATTERY_DESIGN_CAPACITY_AH,
    BATTERY_VOLTAGE_V,
    METADATA_TOPIC,
    ROBOT_TOPICS,
    TYPE_BATTERY,
    TYPE_CONTROLLER_STATE,
    TYPE_DEGRADATION,
    TYPE_HANDSHAKE,
    TYPE_ODOMETRY,
    TYPE_SWARM_EVENT,
    TYPE_TWIST,
    TYPE_TWIST_STAMPED,
)

__all__ = ["AUTO_ROLES", "IngestReport", "IngestResult", "ingest"]

#: Message type -> the role its topics play when found by type.
AUTO_ROLES: dict[str, str] = {
    TYPE_ODOMETRY: "odom",
    TYPE_TWIST: "cmd_vel",
    TYPE_TWIST_STAMPED: "cmd_vel",
    TYPE_BATTERY: "battery",
    TYPE_HANDSHAKE: "handshake",
    TYPE_DEGRADATION: "ground_truth",
    TYPE_CONTROLLER_STATE: "controller_state",
    TYPE_SWARM_EVENT: "events",
}

#: Well-known topic suffix of each role (preferred when a robot has two candidates).
_SUFFIX = {
    "odom": "odom",
    "cmd_vel": "cmd_vel",
    "battery": "battery_state",
    "handshake": "handshake",
    "ground_truth": "ground_truth",
    "controller_state": "controller_state",
}
assert set(_SUFFIX.values()) <= set(ROBOT_TOPICS)

_POS = ("pose.pose.position", "pose.position", "position")
_ORI = ("pose.pose.orientation", "pose.orientation", "orientation")
_TW = ("twist.twist", "twist", "")


def _p(prefixes: tuple[str, ...], leaf: str) -> tuple[str, ...]:
    return tuple(f"{p}.{leaf}" if p else leaf for p in prefixes)


#: Quantity name -> default candidate field paths (first that exists wins) and kind.
DEFAULT_QUANTITIES: dict[str, Quantity] = {
    "x": Quantity("x", _p(_POS, "x")),
    "y": Quantity("y", _p(_POS, "y")),
    "theta": Quantity("theta", _ORI, "quat"),
    "v": Quantity("v", _p(_TW, "linear.x")),
    "omega": Quantity("omega", _p(_TW, "angular.z")),
    "cmd": Quantity(
        "cmd",
        tuple(f"{p}{a}.{c}" for p in ("twist.", "") for a in ("linear", "angular") for c in "xyz"),
        "any",
    ),
    "battery": Quantity("battery", ("percentage",)),
    "voltage": Quantity("voltage", ("voltage",)),
    "current": Quantity("current", ("current",)),
    "design_capacity": Quantity("design_capacity", ("design_capacity",)),
    "capacity": Quantity("capacity", ("capacity",)),
    "gamma": Quantity("gamma", ("gamma",)),
    "d_l": Quantity("d_l", ("d_l",)),
    "d_r": Quantity("d_r", ("d_r",)),
    "d_s": Quantity("d_s", ("d_s",)),
    "state": Quantity("state", ("state",), "str"),
    "moving": Quantity("moving", ("moving",)),
    "ev_robot": Quantity("ev_robot", ("robot",), "str"),
    "ev_kind": Quantity("ev_kind", ("kind",), "str"),
    "ev_detail": Quantity("ev_detail", ("detail",), "str"),
    "meta_json": Quantity("meta_json", ("data",), "str"),
}

ROLE_QUANTITIES: dict[str, tuple[str, ...]] = {
    "odom": ("x", "y", "theta", "v", "omega"),
    "pose": ("x", "y", "theta"),
    "twist": ("v", "omega"),
    "cmd_vel": ("cmd",),
    "battery": ("battery", "voltage", "current", "design_capacity", "capacity"),
    "handshake": ("gamma",),
    "ground_truth": ("d_l", "d_r", "d_s"),
    "controller_state": ("state", "moving"),
    "events": ("ev_robot", "ev_kind", "ev_detail"),
    "meta": ("meta_json",),
}

FAST_ROLES = ("pose", "twist", "cmd_vel")
LATE_S = 1.0  # s: a robot whose first sample comes later than this "joins late" (reported)
MOVING_EPS = 1e-3  # m/s and rad/s: "moving" from odometry when no command is recorded
S = 1_000_000_000

Key = tuple[str, str]


@dataclass(frozen=True)
class IngestReport:
    """What was mapped, and what was odd about the input.

    Attributes:
        inputs: the input paths as given.
        messages: messages read over all inputs.
        expected_messages: the count the inputs' metadata announced (None if unknown).
        start_ns: the recording start (ns since the Unix epoch).
        topics: one dict per (topic, type): topic, type, messages, robot, role, decoded.
        robots: robot id -> rows, first_s, last_s, sources (column -> topic), power
            ("available" or why not), moving (its source), gap_rows.
        resampling: method, rate and the gap limits used (s).
        warnings: one line each (truncation, gaps, stamps, NaN/inf, power, late joiners).
    """

    inputs: list[str]
    messages: int
    expected_messages: int | None
    start_ns: int
    topics: list[dict[str, Any]]
    robots: dict[str, dict[str, Any]]
    resampling: dict[str, Any]
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the report."""
        return {
            "inputs": self.inputs,
            "messages": self.messages,
            "expected_messages": self.expected_messages,
            "start_ns": self.start_ns,
            "topics": self.topics,
            "robots": self.robots,
            "resampling": self.resampling,
            "warnings": self.warnings,
        }


@dataclass(frozen=True)
class IngestResult:
    """The result of `ingest`.

    Attributes:
        telemetry: the telemetry table (passes `aapd_tools.telemetry.validate`).
        events: the events table (passes `aapd_tools.telemetry.validate_events`).
        meta: ``aapd.*`` metadata found in the bag, or ``{"aapd.source": ...}``.
        report: what was mapped (`IngestReport`).
    """

    telemetry: pd.DataFrame
    events: pd.DataFrame
    meta: dict[str, str]
    report: IngestReport


def _stem(path: Path) -> str:
    name = path.name if path.is_dir() else path.stem
    return name or "robot_0"


class _Plan:
    """Which channels are wanted and for which roles (from the map and by type)."""

    def __init__(self, tmap: TopicMap, bare: str) -> None:
        self.tmap = tmap
        self.bare = bare
        self.claimed = tmap.claimed()
        self.mapped_roles: dict[str, set[str]] = {}
        for roles in tmap.robots.values():
            for role, topic in roles.items():
                self.mapped_roles.setdefault(topic, set()).add(role)
        if tmap.events:
            self.mapped_roles.setdefault(tmap.events, set()).add("events")

    def auto_role(self, channel: Channel) -> str | None:
        if not self.tmap.auto or channel.topic in self.claimed:
            return None
        role = AUTO_ROLES.get(channel.msgtype)
        if role == "events" and self.tmap.events and channel.topic != self.tmap.events:
            return None
        return role

    def roles(self, channel: Channel) -> set[str]:
        roles = set(self.mapped_roles.get(channel.topic, set()))
        if channel.topic == METADATA_TOPIC and channel.msgtype == "std_msgs/msg/String":
            roles.add("meta")
        auto = self.auto_role(channel)
        if auto:
            roles.add(auto)
        return roles

    def quantities(self, channel: Channel) -> tuple[Quantity, ...]:
        names: list[str] = []
        for role in sorted(self.roles(channel)):
            names.extend(n for n in ROLE_QUANTITIES[role] if n not in names)
        out = []
        for n in names:
            q = DEFAULT_QUANTITIES[n]
            override = self.tmap.fields.get(n)
            if override:
                q = Quantity(q.name, (override, *q.paths), q.kind)
            out.append(q)
        return tuple(out)


def _read(paths: Sequence[Path], plan: _Plan) -> tuple[Collector, dict, int | None, list[str]]:
    collector = Collector(plan.quantities)
    warnings: list[str] = []
    meta: dict[str, str] = {}
    expected_total: int | None = 0
    for path in paths:
        sources, expected, warns = open_input(path)
        warnings.extend(warns)
        before = collector.messages
        counted = 0
        for src in sources:
            for batch in src.batches():
                collector.add(batch, src.channels)
            warnings.extend(src.warnings)
            for name, kv in src.metadata.items():
                for k, v in kv.items():
                    key = k if k.startswith("aapd.") else f"aapd.{k}" if name == "aapd" else None
                    if key:
                        meta[key] = v
            if src.expected is not None:
                counted += src.expected
        if expected is None and counted:
            expected = counted
        got = collector.messages - before
        if expected is not None and got < expected:
            warnings.append(
                f"{path}: read {got} messages, its metadata announces {expected}"
                " (truncated or damaged storage)"
            )
        if expected is None or expected_total is None:
            expected_total = None
        else:
            expected_total += expected
    return collector, meta, expected_total, warnings


def _series(cd: ChannelData, names: tuple[str, ...], start: int) -> Series:
    t = cd.log_time - start
    return order_samples(t, {n: cd.values[n] for n in names if n in cd.values})


class _Builder:
    def __init__(self, data: dict[Key, ChannelData], start: int, tmap: TopicMap) -> None:
        self.data = data
        self.start = start
        self.tmap = tmap
        self.warnings: list[str] = []
        self.gap = {
            "fast": round(tmap.gap_s * S),
            "slow": round(tmap.slow_gap_s * S),
        }

    def warn(self, text: str) -> None:
        self.warnings.append(text)

    def _stamps(self, key: Key, s: Series) -> None:
        if s.inversions:
            self.warn(f"{key[0]}: {s.inversions} messages out of time order (sorted)")
        if s.duplicates:
            self.warn(f"{key[0]}: {s.duplicates} duplicate log times (kept the last)")

    def _finite(self, key: Key, s: Series, names: tuple[str, ...]) -> Series:
        ok = np.ones(s.t_ns.size, dtype=bool)
        for n in names:
            ok &= np.isfinite(s.values[n].astype(np.float64))
        bad = int(s.t_ns.size - np.count_nonzero(ok))
        if bad:
            self.warn(f"{key[0]}: {bad} samples with NaN/inf in {'/'.join(names)} left out")
        return Series(s.t_ns[ok], {k: v[ok] for k, v in s.values.items()}, 0, 0)

    def robot(self, robot: str, roles: dict[str, Key]) -> tuple[pd.DataFrame | None, dict]:
        info: dict[str, Any] = {"sources": {}, "rows": 0}
        pose_key = roles.get("pose") or roles.get("odom")
        twist_key = roles.get("twist") or roles.get("odom")
        if pose_key is None:
            self.warn(f"robot {robot}: no odometry or pose topic, its topics are ignored")
            return None, info
        if twist_key is None:
            self.warn(f"robot {robot}: no twist (v, omega) source, robot left out")
            return None, info
        pose = self._finite(
            pose_key,
            _series(self.data[pose_key], ("x", "y", "theta"), self.start),
            ("x", "y", "theta"),
        )
        self._stamps(pose_key, _series(self.data[pose_key], (), self.start))
        twist = self._finite(
            twist_key, _series(self.data[twist_key], ("v", "omega"), self.start), ("v", "omega")
        )
        if twist_key != pose_key:
            self._stamps(twist_key, _series(self.data[twist_key], (), self.start))
        if pose.t_ns.size == 0 or twist.t_ns.size == 0:
            self.warn(f"robot {robot}: no usable pose/twist sample, robot left out")
            return None, info
        grid = grid_span(int(pose.t_ns[0]), int(pose.t_ns[-1]))  # [m]
        pi, pv = hold(pose.t_ns, grid, self.gap["fast"])
        ti, tv = hold(twist.t_ns, grid, self.gap["fast"])
        keep = pv & tv
        info["gap_rows"] = int(grid.size - np.count_nonzero(keep))
        gaps = runs(~keep)
        for a, b in gaps[:3]:
            self.warn(
                f"robot {robot}: no fresh pose/twist for {(b - a) / tm.SAMPLE_RATE_HZ:.2f} s"
                f" from t = {grid[a] / S:.2f} s ({b - a} rows absent)"
            )
        if len(gaps) > 3:
            self.warn(f"robot {robot}: {len(gaps) - 3} more pose/twist gaps")
        grid, pi, ti = grid[keep], pi[keep], ti[keep]
        m = grid.size
        if m == 0:
            self.warn(f"robot {robot}: no grid sample with a fresh pose, robot left out")
            return None, info
        cols: dict[str, Any] = {
            "t_ns": grid,
            "x": pose.values["x"][pi].astype(np.float64),
            "y": pose.values["y"][pi].astype(np.float64),
            "theta": pose.values["theta"][pi].astype(np.float64),
            "v": twist.values["v"][ti].astype(np.float64),
            "omega": twist.values["omega"][ti].astype(np.float64),
        }
        src = info["sources"]
        for c in ("x", "y", "theta"):
            src[c] = pose_key[0]
        for c in ("v", "omega"):
            src[c] = twist_key[0]
        cols["moving"] = self._moving(robot, roles, grid, cols, info)
        cols["battery"], cols["power"] = self._battery(robot, roles.get("battery"), grid, info)
        cols["gamma"] = self._held(roles.get("handshake"), "gamma", grid, self.gap["slow"], info)
        for d in ("d_l", "d_r", "d_s"):
            vals = self._held(roles.get("ground_truth"), d, grid, None, info)
            bad = np.isfinite(vals) & ((vals < 0) | (vals > 1))
            if bad.any():
                self.warn(f"robot {robot}: {int(bad.sum())} values of {d} outside [0, 1] nulled")
                vals[bad] = np.nan
            cols[d] = vals
        cols["state"] = self._state(roles.get("controller_state"), grid, info)
        first, last = grid[0] / S, grid[-1] / S
        info.update(rows=m, first_s=float(first), last_s=float(last))
        if first > LATE_S:
            self.warn(f"robot {robot}: joins late, first sample at t = {first:.2f} s")
        cols["robot"] = robot
        return pd.DataFrame(cols), info

    def _sampled(self, key: Key, names: tuple[str, ...], grid: np.ndarray, gap: int | None):
        s = _series(self.data[key], names, self.start)
        self._stamps(key, s)
        idx, valid = hold(s.t_ns, grid, gap)
        return s, idx, valid

    def _held(
        self, key: Key | None, name: str, grid: np.ndarray, gap: int | None, info
    ) -> np.ndarray:
        out = np.full(grid.size, np.nan)
        if key is None or name not in self.data[key].values:
            return out
        s, idx, valid = self._sampled(key, (name,), grid, gap)
        if s.t_ns.size == 0:
            return out
        vals = s.values[name].astype(np.float64)
        out[valid] = vals[idx[valid]]
        info["sources"][name] = key[0]
        nonfinite = int(np.count_nonzero(~np.isfinite(vals)))
        if nonfinite and name != "battery":
            self.warn(f"{key[0]}: {nonfinite} NaN/inf values of {name} (null where held)")
        return out

    def _moving(self, robot: str, roles: dict[str, Key], grid, cols, info) -> np.ndarray:
        cs = roles.get("controller_state")
        if cs is not None and "moving" in self.data[cs].values:
            s, idx, valid = self._sampled(cs, ("moving",), grid, None)
            if s.t_ns.size:
                vals = s.values["moving"][idx]
                info["moving"] = cs[0]
                return valid & np.isfinite(vals) & (vals != 0)
        cmd = roles.get("cmd_vel")
        if cmd is not None and "cmd" in self.data[cmd].values:
            s, idx, valid = self._sampled(cmd, ("cmd",), grid, self.gap["fast"])
            if s.t_ns.size:
                vals = s.values["cmd"][idx]
                info["moving"] = cmd[0]
                nan = int(np.count_nonzero(np.isnan(s.values["cmd"])))
                if nan:
                    self.warn(f"{cmd[0]}: {nan} commands with NaN/inf (read as not moving)")
                return valid & (vals == 1)
        info["moving"] = "odometry (|v| or |omega| > 1e-3)"
        self.warn(f"robot {robot}: no cmd_vel or controller state, moving derived from odometry")
        return (np.abs(cols["v"]) > MOVING_EPS) | (np.abs(cols["omega"]) > MOVING_EPS)

    def _battery(self, robot: str, key: Key | None, grid, info) -> tuple[np.ndarray, np.ndarray]:
        nan = np.full(grid.size, np.nan)
        if key is None:
            info["power"] = "unavailable: no BatteryState topic"
            self.warn(f"robot {robot}: no battery topic, battery and power are null")
            return nan, nan.copy()
        names = ("battery", "voltage", "current", "design_capacity", "capacity")
        s, idx, valid = self._sampled(key, names, grid, self.gap["slow"])
        if s.t_ns.size == 0:
            info["power"] = "unavailable: no BatteryState message"
            return nan, nan.copy()
        info["sources"]["battery"] = key[0]
        pct = s.values["battery"].astype(np.float64)
        finite = pct[np.isfinite(pct)]
        if finite.size and finite.max() > 1.0:
            self.warn(f"{key[0]}: percentage read as 0..100 (max {finite.max():g}), divided by 100")
            pct = pct / 100.0
        battery = nan.copy()
        battery[valid] = pct[idx[valid]]
        volt = s.values["voltage"].astype(np.float64)
        cur = s.values["current"].astype(np.float64)
        volt = np.where(volt > 0, volt, np.nan)
        real = np.isfinite(cur) & (cur != 0)
        if not real.any() or not np.isfinite(volt).any():
            why = "current is 0/NaN" if not real.any() else "no positive voltage"
            info["power"] = f"unavailable: BatteryState {why}"
            self.warn(f"robot {robot}: power unavailable ({key[0]}: {why}), power is null")
            return battery, nan.copy()
        v_nom = float(np.median(volt[np.isfinite(volt)]))
        cap = s.values["design_capacity"].astype(np.float64)
        cap = cap[np.isfinite(cap) & (cap > 0)]
        if cap.size == 0:
            cap = s.values["capacity"].astype(np.float64)
            cap = cap[np.isfinite(cap) & (cap > 0)]
            if cap.size:
                self.warn(f"{key[0]}: design_capacity unset, P_max from capacity")
        if cap.size:
            p_max = v_nom * float(cap[0]) * 3600.0
        else:
            p_max = BATTERY_VOLTAGE_V * BATTERY_DESIGN_CAPACITY_AH * 3600.0
            self.warn(f"{key[0]}: no capacity, P_max of the TurtleBot3 pack ({p_max:g} J)")
        dp = volt * (-cur) / p_max  # [n] ΔP, fraction of P_max per s
        power = nan.copy()
        power[valid] = dp[idx[valid]]
        info["power"] = f"available (P_max = {p_max:g} J)"
        return battery, power

    def _state(self, key: Key | None, grid, info) -> np.ndarray:
        out = np.full(grid.size, None, dtype=object)
        if key is None or "state" not in self.data[key].values:
            return out
        s, idx, valid = self._sampled(key, ("state",), grid, None)
        if s.t_ns.size == 0:
            return out
        vals = s.values["state"]
        out[valid] = vals[idx[valid]]
        out[out == ""] = None
        info["sources"]["state"] = key[0]
        return out


def _choose(robot: str, role: str, keys: list[Key], data: dict[Key, ChannelData], warn) -> Key:
    if len(keys) == 1:
        return keys[0]
    suffix = _SUFFIX.get(role)
    pref = [k for k in keys if suffix and k[0].rstrip("/").endswith("/" + suffix)]
    pick = pref[0] if len(pref) == 1 else max(keys, key=lambda k: data[k].count)
    others = ", ".join(k[0] for k in keys if k != pick)
    warn(f"robot {robot}: several {role} topics, using {pick[0]} (ignored {others})")
    return pick


def _assign(data: dict[Key, ChannelData], plan: _Plan, warn) -> dict[str, dict[str, Key]]:
    cands: dict[str, dict[str, list[Key]]] = {}
    by_topic: dict[str, list[Key]] = {}
    for key in data:
        by_topic.setdefault(key[0], []).append(key)
    for robot, roles in plan.tmap.robots.items():
        for role, topic in roles.items():
            keys = by_topic.get(topic)
            if not keys:
                warn(f"topic map: robots.{robot}.{role}: topic {topic} is not in the input")
                continue
            cands.setdefault(robot, {}).setdefault(role, []).extend(keys)
    for key, cd in data.items():
        role = plan.auto_role(cd.channel)
        if role is None or role == "events":
            continue
        name = robot_of(key[0], plan.bare)
        robot = plan.tmap.robot_ids.get(name, name)
        cands.setdefault(robot, {}).setdefault(role, []).append(key)
    out: dict[str, dict[str, Key]] = {}
    for robot, roles in cands.items():
        out[robot] = {role: _choose(robot, role, keys, data, warn) for role, keys in roles.items()}
    return out


def _events(data: dict[Key, ChannelData], plan: _Plan, start: int) -> pd.DataFrame:
    keys = [k for k, cd in data.items() if "events" in plan.roles(cd.channel)]
    t, robot, kind, detail = [], [], [], []
    for k in keys:
        cd = data[k]
        if "ev_kind" not in cd.values:
            continue
        t.append(cd.log_time - start)
        robot.append(cd.values["ev_robot"])
        kind.append(cd.values["ev_kind"])
        detail.append(cd.values["ev_detail"])
    if not t:
        return tm.empty_events()
    tt = np.concatenate(t)
    order = np.argsort(tt, kind="stable")
    det = np.concatenate(detail)[order]
    det[det == ""] = None
    cols = {
        "robot": np.concatenate(robot)[order],
        "kind": np.concatenate(kind)[order],
        "detail": det,
    }
    out: dict[str, Any] = {"t_ns": tt[order].astype(np.int64)}
    for name, vals in cols.items():
        vals = np.where(pd.isna(vals), None, vals) if name != "detail" else vals
        if name != "detail":
            vals = np.array(["" if v is None else v for v in vals], dtype=object)
        cats = pd.Index(sorted({v for v in vals if v is not None}), dtype=object)
        out[name] = pd.Categorical(vals, categories=cats)
    return pd.DataFrame(out)


def _ros1_meta(data: dict[Key, ChannelData], plan: _Plan, warnings: list[str]) -> dict[str, str]:
    """``aapd.*`` metadata of our ROS 1 bags: JSON in a std_msgs/String on METADATA_TOPIC."""
    out: dict[str, str] = {}
    for key, cd in data.items():
        if "meta" not in plan.roles(cd.channel) or "meta_json" not in cd.values:
            continue
        for text in cd.values["meta_json"]:
            try:
                doc = json.loads(text)
            except (TypeError, ValueError):
                warnings.append(f"{key[0]}: metadata message is not JSON, ignored")
                continue
            if isinstance(doc, dict):
                out.update({str(k): str(v) for k, v in doc.items() if str(k).startswith("aapd.")})
    return out


def _start(first_ns: int, meta: dict[str, str]) -> int:
    """The recording start: our bags' ``aapd.bag_epoch_ns`` (when not after the first
    message), else the earliest log time."""
    try:
        epoch = int(meta.get("aapd.bag_epoch_ns", ""))
    except ValueError:
        return first_ns
    return epoch if epoch <= first_ns else first_ns


def _table(frames: list[pd.DataFrame]) -> pd.DataFrame:
    if not frames:
        return tm.empty_table()
    df = pd.concat(frames, ignore_index=True)
    robots = pd.Index(sorted(df["robot"].unique()), dtype=object)
    df["robot"] = pd.Categorical(df["robot"].to_numpy(dtype=object), categories=robots)
    states = df["state"].to_numpy(dtype=object)
    cats = pd.Index(sorted({s for s in states if s is not None}), dtype=object)
    df["state"] = pd.Categorical(states, categories=cats)
    df["moving"] = df["moving"].astype(bool)
    df["t_ns"] = df["t_ns"].astype(np.int64)
    df = df[[c.name for c in tm.COLUMNS]]
    return df.sort_values(["robot", "t_ns"], kind="stable").reset_index(drop=True)


def ingest(paths: Sequence[Path | str], *, topic_map: TopicMap | None = None) -> IngestResult:
    """Read one recording (one or more bag paths) into a telemetry table.

    Args:
        paths: MCAP files, rosbag2 folders, bare ``.db3`` files or ROS 1 ``.bag`` files;
            several paths are parts of one recording, merged in time order.
        topic_map: overrides of topics, fields and robot ids (`TopicMap`).

    Returns:
        An `IngestResult` (table, events, metadata, report).

    Raises:
        IngestError: no input, an unreadable input (named), or no odometry/pose topic.
    """
    if isinstance(paths, str | Path):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        msg = "no input given"
        raise IngestError(msg)
    tmap = topic_map or TopicMap()
    plan = _Plan(tmap, _stem(paths[0]))
    collector, meta, expected, warnings = _read(paths, plan)
    data = collector.finish()
    label = ", ".join(str(p) for p in paths)
    if collector.start_ns is None:
        msg = f"{label}: no messages"
        raise IngestError(msg)
    meta.update(_ros1_meta(data, plan, warnings))
    start = _start(collector.start_ns, meta)
    builder = _Builder(data, start, tmap)
    for cd in data.values():
        if cd.undecoded:
            builder.warn(
                f"{cd.channel.topic}: {cd.undecoded} messages not decoded ({cd.reasons[0]})"
            )
    assignment = _assign(data, plan, builder.warn)
    frames, robots = [], {}
    for robot in sorted(assignment):
        frame, info = builder.robot(robot, assignment[robot])
        if frame is not None:
            frames.append(frame)
            robots[robot] = info
    if not frames:
        found = ", ".join(sorted({f"{k[0]} [{k[1] or '?'}]" for k in data})[:8]) or "none"
        msg = f"{label}: no odometry topic (nav_msgs/msg/Odometry) found; topics: {found}"
        raise IngestError(msg)
    table = _table(frames)
    events = _events(data, plan, start)
    topics = []
    role_of = {key: (r, role) for r, roles in assignment.items() for role, key in roles.items()}
    for key, cd in sorted(data.items()):
        robot, role = role_of.get(
            key, (None, "events" if "events" in plan.roles(cd.channel) else None)
        )
        topics.append(
            {
                "topic": key[0],
                "type": key[1],
                "messages": cd.count,
                "decoded": int(cd.log_time.size),
                "robot": robot,
                "role": role,
            }
        )
    report = IngestReport(
        inputs=[str(p) for p in paths],
        messages=collector.messages,
        expected_messages=expected,
        start_ns=int(start),
        topics=topics,
        robots=robots,
        resampling={
            "method": "hold-last",
            "rate_hz": tm.SAMPLE_RATE_HZ,
            "gap_s": {
                "pose/twist/cmd_vel": tmap.gap_s,
                "battery/handshake": tmap.slow_gap_s,
                "ground_truth/controller_state": None,
            },
        },
        warnings=list(dict.fromkeys(warnings + builder.warnings)),  # once each, in order
    )
    if not meta:
        meta = {"aapd.source": label}
    tm.validate(table)
    tm.validate_events(events)
    return IngestResult(table, events, meta, report)

"""One robot's rows of the telemetry table from its topics' samples (`RobotBuilder`).

See `aapd_tools.ingest.core` for what each column is made of; this module does it:
rows over the 6 Hz grid from the robot's first to its last pose sample, values held with
the gap limits of the topic map, oddities (stamps, NaN/inf, gaps, power, late joiners)
reported as warnings.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.channels import ChannelSpec
from aapd_tools.ingest.collect import ChannelData
from aapd_tools.ingest.derive import twist_from_pose
from aapd_tools.ingest.plan import CH_ROLE, GT_ROLE, POSE_AUTO, Key
from aapd_tools.ingest.resample import (
    Series,
    absent_runs,
    fresh_grid,
    hold,
    order_samples,
    span_index,
)
from aapd_tools.ingest.topic_map import TopicMap
from aapd_tools.rosio.well_known import (
    BATTERY_DESIGN_CAPACITY_AH,
    BATTERY_VOLTAGE_V,
    SECONDS_PER_HOUR,
)
from aapd_tools.telemetry import grid_index, grid_ns, is_extra
from aapd_tools.units import NS_PER_S, SAMPLE_RATE_HZ

__all__ = [
    "LATE_S",
    "MOVING_EPS",
    "MOVING_FROM_COMMAND",
    "MOVING_FROM_ODOMETRY",
    "MOVING_FROM_STATE",
    "RobotBuilder",
]

#: Where a robot's ``moving`` came from (ingest's metadata ``aapd.moving_from``, per robot).
MOVING_FROM_STATE = "controller_state"
MOVING_FROM_COMMAND = "command"
MOVING_FROM_ODOMETRY = "odometry"

LATE_S = 1.0  # s: a robot whose first sample comes later than this "joins late" (reported)
MOVING_EPS = 1e-3  # m/s and rad/s: "moving" from odometry when no command is recorded


#: Columns in the words of a recording (warnings name what is missing, not a column).
_COLUMN_WORDS = {"gamma": "the handshake distance γ", "battery": "the battery percentage"}


def _resolved(cd: ChannelData, name: str) -> str | None:
    """The field(s) a quantity's expression resolved to, in words (None: never)."""
    seen = cd.resolved.get(name)
    return " | ".join(sorted(seen)) if seen else None


def _series(cd: ChannelData, names: tuple[str, ...], start: int) -> Series:
    t = cd.log_time - start
    return order_samples(t, {n: cd.values[n] for n in names if n in cd.values})


class RobotBuilder:
    """Build robots' rows from decoded channels; collects warnings in ``warnings``."""

    def __init__(
        self, data: Mapping[Key, ChannelData], start: int, tmap: TopicMap,
        channels: Sequence[ChannelSpec] = (),
    ) -> None:  # fmt: skip
        self.data = data
        self.channels = tuple(channels)
        self.start = start
        self.tmap = tmap
        self.warnings: list[str] = []
        self.gap = {
            "fast": round(tmap.gap_s * NS_PER_S),
            "slow": round(tmap.slow_gap_s * NS_PER_S),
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
        pose_key = roles.get("pose") or roles.get("odom") or roles.get(POSE_AUTO)
        twist_key = roles.get("twist") or roles.get("odom")
        if pose_key is None:
            self.warn(f"robot {robot}: no odometry or pose topic, its topics are ignored")
            return None, info
        derived = twist_key is None  # a pose-only robot: v, ω by differencing
        if twist_key is None:
            twist_key = pose_key
            info["twist"] = f"derived from {pose_key[0]} (centred difference over 1 s)"
            self.warn(f"robot {robot}: no twist topic, v and omega derived from the pose "
                      f"{pose_key[0]} (3-D speed)")  # fmt: skip
        pose = self._finite(
            pose_key,
            _series(self.data[pose_key], ("x", "y", "z", "theta"), self.start),
            ("x", "y", "theta"),
        )
        self._stamps(pose_key, _series(self.data[pose_key], (), self.start))
        if derived:
            twist = pose
        else:
            twist = self._finite(
                twist_key, _series(self.data[twist_key], ("v", "omega"), self.start),
                ("v", "omega"),
            )  # fmt: skip
        if twist_key != pose_key:
            self._stamps(twist_key, _series(self.data[twist_key], (), self.start))
        if pose.t_ns.size == 0 or twist.t_ns.size == 0:
            self.warn(f"robot {robot}: no usable pose/twist sample, robot left out")
            return None, info
        # rows: the grid points from the first to the last pose sample where both pose
        # and twist are fresh, built from the samples (never over the whole span, so a
        # jump of the clock costs nothing: docs/decisions.md, "Clocks")
        k0, k1 = span_index(int(pose.t_ns[0]), int(pose.t_ns[-1]))
        grid = grid_ns(fresh_grid(pose.t_ns, self.gap["fast"], k0, k1))  # [m]
        pi, pv = hold(pose.t_ns, grid, self.gap["fast"])
        ti, tv = hold(twist.t_ns, grid, self.gap["fast"])
        keep = pv & tv
        grid, pi, ti = grid[keep], pi[keep], ti[keep]
        info["gap_rows"] = int(max(k1 - k0 + 1, 0) - grid.size)
        gaps = absent_runs(grid_index(grid), k0, k1)
        for a, b in gaps[:3]:
            self.warn(
                f"robot {robot}: no fresh pose/twist for {(b - a) / SAMPLE_RATE_HZ:.2f} s"
                f" from t = {int(grid_ns(a)) / NS_PER_S:.2f} s ({b - a} rows absent)"
            )
        if len(gaps) > 3:
            self.warn(f"robot {robot}: {len(gaps) - 3} more pose/twist gaps")
        m = grid.size
        if m == 0:
            self.warn(f"robot {robot}: no grid sample with a fresh pose, robot left out")
            return None, info
        cols: dict[str, Any] = {
            "t_ns": grid,
            "x": pose.values["x"][pi].astype(np.float64),
            "y": pose.values["y"][pi].astype(np.float64),
            "theta": pose.values["theta"][pi].astype(np.float64),
        }
        if derived:
            z = pose.values.get("z")
            if z is not None and pose_key == roles.get(POSE_AUTO):
                cols["z"] = z[pi].astype(np.float64)  # the pose's height, held
            cols["v"], cols["omega"] = twist_from_pose(
                pose.t_ns, pose.values["x"], pose.values["y"],
                None if z is None or not np.isfinite(z).all() else z, pose.values["theta"], grid,
            )  # fmt: skip
        else:
            cols["v"] = twist.values["v"][ti].astype(np.float64)
            cols["omega"] = twist.values["omega"][ti].astype(np.float64)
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
        cols.update(self._channels(robot, roles, grid, info))
        first, last = grid[0] / NS_PER_S, grid[-1] / NS_PER_S
        info.update(rows=m, first_s=float(first), last_s=float(last))
        if first > LATE_S:
            self.warn(f"robot {robot}: joins late, first sample at t = {first:.2f} s")
        cols["robot"] = robot
        return pd.DataFrame(cols), info

    def _channels(self, robot: str, roles: dict[str, Key], grid, info) -> dict[str, np.ndarray]:
        """A channel file's columns (`aapd_tools.channels`): each field held up to the slow
        gap limit, the ground truth until the next message; ``info["channels"]`` says
        which topic and field each resolved to (``aapd ingest --explain``)."""
        out: dict[str, np.ndarray] = {}
        explain = info.setdefault("channels", {})
        for spec in self.channels:
            key = roles.get(CH_ROLE + spec.name)
            got: dict[str, str | None] = {}
            for col, fld in zip(spec.columns, spec.fields, strict=True):
                out[col] = self._held(key, col, grid, self.gap["slow"], info)
                got[fld] = _resolved(self.data[key], col) if key is not None else None
                if key is not None and got[fld] is None:
                    self.warn(f"robot {robot}: channel {spec.name}: {fld} is not a field of "
                              f"{key[0]} ({key[1]}), that dimension is null")  # fmt: skip
            if key is None:
                self.warn(f"robot {robot}: channel {spec.name}: no topic {spec.topic} for it")
            doc: dict[str, object] = {"topic": key[0] if key else None,
                                      "type": key[1] if key else None, "fields": got}
            if spec.truth is not None:
                gkey = roles.get(GT_ROLE + spec.name)
                out[spec.truth_column] = self._held(gkey, spec.truth_column, grid, None, info)
                doc["truth"] = None if gkey is None else (
                    f"{gkey[0]}: {_resolved(self.data[gkey], spec.truth_column)}")
            explain[spec.name] = doc
        return out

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
        if nonfinite == vals.size and is_extra(name):
            return out  # a channel file's field not in the message (worded by the caller)
        if nonfinite and name != "battery":
            what = _COLUMN_WORDS.get(name, name)
            self.warn(f"{key[0]}: {nonfinite} NaN/inf values of {what} (null where held)")
        return out

    def _moving(self, robot: str, roles: dict[str, Key], grid, cols, info) -> np.ndarray:
        cs = roles.get("controller_state")
        if cs is not None and "moving" in self.data[cs].values:
            s, idx, valid = self._sampled(cs, ("moving",), grid, None)
            if s.t_ns.size:
                vals = s.values["moving"][idx]
                info["moving"] = cs[0]
                info["moving_from"] = MOVING_FROM_STATE
                return valid & np.isfinite(vals) & (vals != 0)
        cmd = roles.get("cmd_vel")
        if cmd is not None and "cmd" in self.data[cmd].values:
            s, idx, valid = self._sampled(cmd, ("cmd",), grid, self.gap["fast"])
            if s.t_ns.size:
                vals = s.values["cmd"][idx]
                info["moving"] = cmd[0]
                info["moving_from"] = MOVING_FROM_COMMAND
                nan = int(np.count_nonzero(np.isnan(s.values["cmd"])))
                if nan:
                    self.warn(f"{cmd[0]}: {nan} commands with NaN/inf (read as not moving)")
                return valid & (vals == 1)
        info["moving"] = "odometry (|v| or |omega| > 1e-3)"
        info["moving_from"] = MOVING_FROM_ODOMETRY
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
        kind = key[1].rsplit("/", 1)[-1] or "battery topic"  # its own type, in words
        pct = s.values["battery"].astype(np.float64)
        finite = pct[np.isfinite(pct)]
        if not np.isfinite(pct).any() and not np.isinf(pct).any():
            self.warn(f"robot {robot}: {key[0]} ({key[1]}) has no percentage, battery is null")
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
            has_cur = np.isfinite(cur).any()
            why = (
                ("current is 0/NaN" if has_cur else "no current")
                if not real.any() else "no positive voltage"
            )
            info["power"] = f"unavailable: {kind} {why}"
            self.warn(f"robot {robot}: power unavailable ({key[0]}: {why}), power is null")
            return battery, nan.copy()
        v_nom = float(np.median(volt[np.isfinite(volt)]))
        cap = s.values["design_capacity"].astype(np.float64)
        cap = cap[np.isfinite(cap) & (cap > 0)]
        if cap.size == 0:
            cap = s.values["capacity"].astype(np.float64)
            cap = cap[np.isfinite(cap) & (cap > 0)]
            if cap.size:
                self.warn(
                    f"{key[0]}: the battery's design capacity is not set; power draw is "
                    "scaled by its capacity instead"
                )
        if cap.size:
            p_max = v_nom * float(cap[0]) * SECONDS_PER_HOUR
        else:
            p_max = BATTERY_VOLTAGE_V * BATTERY_DESIGN_CAPACITY_AH * SECONDS_PER_HOUR
            self.warn(
                f"{key[0]}: the battery's capacity is not set; power draw is scaled to a "
                f"TurtleBot3 battery ({BATTERY_VOLTAGE_V:g} V, {BATTERY_DESIGN_CAPACITY_AH:g} Ah)"
            )
        dp = volt * (-cur) / p_max  # [n] ΔP, fraction of P_max per s
        power = nan.copy()
        power[valid] = dp[idx[valid]]
        info["power"] = f"available (full battery {p_max:g} J)"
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

"""Bags -> telemetry table: find the topics, decode them, resample to 6 Hz (`ingest`).

Several paths are parts of ONE recording (e.g. the split files of a rosbag2 bag, or a
bag and its continuation): their messages are merged in time order, topics with the same
name and type are one topic, and the recording start is the earliest message log time
over all of them. ``t_ns`` = grid time since that start; for our own bags (MCAP metadata
or rosbag2 storage holding ``aapd.bag_epoch_ns``, or a ROS 1 bag with the JSON metadata
message on `aapd_tools.rosio.well_known.METADATA_TOPIC`) the start is that epoch, so the
simulator's times come back exactly.

Mapping (docs/design.md §4; a `TopicMap` overrides it): topics are found by message type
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
- ``power`` = ΔP = V·(−I)/P_max (`aapd_tools.rosio.well_known` convention), P_max =
  V_nominal·design_capacity·3600 with V_nominal the median positive voltage of the robot;
  design_capacity ≤ 0/NaN falls back to capacity, then to the TurtleBot3 pack of
  `aapd_tools.rosio.well_known` (reported). When every current of a robot is 0 or NaN (a real
  TurtleBot3 never sets it) or there is no positive voltage, power is null and the report
  says power is unavailable; it is never invented.
- ``gamma`` from Handshake; ``d_l, d_r, d_s`` from Degradation (null without the topic;
  values outside [0, 1] are nulled and reported); ``state`` from ControllerState (``""``
  -> null). Events from SwarmEvent (``detail`` ``""`` -> null), at their own times.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools import telemetry as tm
from aapd_tools.channels import ChannelSpec, table_columns
from aapd_tools.errors import IngestError
from aapd_tools.ingest.collect import ChannelData, Collector
from aapd_tools.ingest.columns import RobotBuilder
from aapd_tools.ingest.plan import AUTO_ROLES, POSE_AUTO, Key, Plan, assign
from aapd_tools.ingest.topic_map import TopicMap
from aapd_tools.rosio.read import open_input
from aapd_tools.rosio.read.parts import clock_text
from aapd_tools.units import NS_PER_S, SAMPLE_RATE_HZ

__all__ = [
    "AUTO_ROLES",
    "JOIN_GAP_S",
    "MOVING_FROM_KEY",
    "IngestReport",
    "IngestResult",
    "IngestRun",
    "Span",
    "check_clocks",
    "ingest",
    "moving_meta",
    "table_of",
]

#: Metadata key: JSON {robot: "command" | "controller_state" | "odometry"}.
MOVING_FROM_KEY = "aapd.moving_from"

#: Paths whose time ranges are this close (s) still join into one recording (the split
#: parts of one bag follow each other within a message period; different clocks differ
#: by hours to decades).
JOIN_GAP_S = 5.0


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


#: Quantities whose absence `RobotBuilder` words itself (a battery without percentage,
#: current or capacity: its own warning, naming the topic's real type).
_QUIET_MISSING = frozenset({"battery", "voltage", "current", "design_capacity", "capacity"})


def _stem(path: Path) -> str:
    name = path.name if path.is_dir() else path.stem
    return name or "robot_0"


class Span(NamedTuple):
    """One input path's clock: its start (own epoch handling, `_start`) and last log time."""

    path: Path
    start_ns: int
    last_ns: int


def _path_meta(sources: list[Any]) -> dict[str, str]:
    meta: dict[str, str] = {}
    for src in sources:
        for name, kv in src.metadata.items():
            for k, v in kv.items():
                key = k if k.startswith("aapd.") else f"aapd.{k}" if name == "aapd" else None
                if key:
                    meta[key] = v
    return meta


def _read(
    paths: Sequence[Path], collector: Collector
) -> tuple[dict, int | None, list[str], list[Span]]:
    warnings: list[str] = []
    meta: dict[str, str] = {}
    spans: list[Span] = []
    expected_total: int | None = 0
    for path in paths:
        sources, expected, warns = open_input(path)
        warnings.extend(warns)
        before, first = collector.messages, len(warnings)
        counted = 0
        lo: int | None = None
        hi: int | None = None
        for src in sources:
            for batch in src.batches():
                collector.add(batch, src.channels)
                if batch.log_time.size:
                    b_lo, b_hi = int(batch.log_time.min()), int(batch.log_time.max())
                    lo = b_lo if lo is None else min(lo, b_lo)
                    hi = b_hi if hi is None else max(hi, b_hi)
            warnings.extend(src.warnings)
            if src.expected is not None:
                counted += src.expected
        own = _path_meta(sources)
        meta.update(own)
        if lo is not None and hi is not None:
            spans.append(Span(path, _start(lo, own), hi))
        if expected is None and counted:
            expected = counted
        got = collector.messages - before
        if expected is not None and got < expected:
            warnings.append(
                f"{path}: read {got} messages, its metadata announces {expected}"
                " (truncated or damaged storage)"
            )
        if spans and spans[-1].path == path:  # how much of a cut-short file the results cover
            read_s = (spans[-1].last_ns - spans[-1].start_ns) / NS_PER_S
            warnings[first:] = [
                f"{w}; what was read spans {read_s:.1f} s, the results cover only that"
                if "truncated" in w else w
                for w in warnings[first:]
            ]  # fmt: skip
        if expected is None or expected_total is None:
            expected_total = None
        else:
            expected_total += expected
    return meta, expected_total, warnings, spans


def _clock_text(span: Span) -> str:
    """A path's time range in words (`aapd_tools.rosio.read.parts.clock_text`)."""
    return clock_text(span.path.name, span.start_ns, span.last_ns)


def check_clocks(spans: Sequence[Span]) -> None:
    """Several paths are one recording only when their time ranges overlap.

    The ranges (each path's start, after its own epoch handling, to its last log time)
    must join into one interval; ranges that touch within `JOIN_GAP_S` count as joined
    (the split parts of one recording follow each other). Recordings on different
    clocks (a wall-clock bag and a sim-time bag, two days) would make one table spanning
    years of absent samples: they are refused (docs/decisions.md, "Clocks").

    Raises:
        IngestError: the ranges fall apart, naming each file with its range.
    """
    if len(spans) < 2:
        return
    order = sorted(spans, key=lambda s: (s.start_ns, s.last_ns))
    reach = order[0].last_ns
    tol = round(JOIN_GAP_S * NS_PER_S)
    for s in order[1:]:
        if s.start_ns > reach + tol:
            ranges = "; ".join(_clock_text(x) for x in spans)
            msg = (
                f"the recordings' clocks do not overlap ({ranges}), so they are not one "
                "swarm recording: ingest them separately, or run `aapd detect` on them "
                "(each input is its own run there)"
            )
            raise IngestError(msg)
        reach = max(reach, s.last_ns)


def _events(
    data: dict[Key, ChannelData], store: Mapping[Key, ChannelData], plan: Plan, start: int
) -> pd.DataFrame:
    keys = [k for k, cd in data.items() if "events" in plan.roles(cd.channel)]
    t, robot, kind, detail = [], [], [], []
    for k in keys:
        cd = store[k]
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
        vals = (
            np.where(pd.isna(vals), np.array(None, dtype=object), vals)
            if name != "detail"
            else vals
        )
        if name != "detail":
            vals = np.array(["" if v is None else v for v in vals], dtype=object)
        cats = pd.Index(sorted({v for v in vals if v is not None}), dtype=object)
        out[name] = pd.Categorical(vals, categories=cats)
    return pd.DataFrame(out)


def _ros1_meta(
    data: dict[Key, ChannelData], store: Mapping[Key, ChannelData], plan: Plan,
    warnings: list[str],
) -> dict[str, str]:  # fmt: skip
    """``aapd.*`` metadata of our ROS 1 bags: JSON in a std_msgs/String on METADATA_TOPIC."""
    out: dict[str, str] = {}
    for key, light in data.items():
        if "meta" not in plan.roles(light.channel):
            continue
        cd = store[key]
        if "meta_json" not in cd.values:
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


def _table(frames: list[pd.DataFrame], extra: Sequence[str] = ()) -> pd.DataFrame:
    if not frames:
        return tm.empty_table(extra)
    df = pd.concat(frames, ignore_index=True)
    robots = pd.Index(sorted(df["robot"].unique()), dtype=object)
    df["robot"] = pd.Categorical(df["robot"].to_numpy(dtype=object), categories=robots)
    states = df["state"].to_numpy(dtype=object)
    cats = pd.Index(sorted({s for s in states if s is not None}), dtype=object)
    df["state"] = pd.Categorical(states, categories=cats)
    df["moving"] = df["moving"].astype(bool)
    df["t_ns"] = df["t_ns"].astype(np.int64)
    for col in extra:
        if col not in df.columns:
            df[col] = np.nan
    df = df[[c.name for c in tm.COLUMNS] + list(extra)]
    return df.sort_values(["robot", "t_ns"], kind="stable").reset_index(drop=True)


def moving_meta(report: IngestReport) -> dict[str, str]:
    """``{MOVING_FROM_KEY: JSON}``: where each robot's ``moving`` came from (a command,
    a controller state, or derived from odometry). ``aapd ingest`` stores it with the
    table, so ``--annotate`` writes a cmd_vel topic only for robots that had commands."""
    doc = {r: i.get("moving_from") for r, i in sorted(report.robots.items())}
    return {MOVING_FROM_KEY: json.dumps(doc, sort_keys=True)}


def _alone(robots: dict[str, dict[str, Any]], warn: Any) -> None:
    """Warn of each robot whose time range overlaps no other robot's (a clock apart)."""
    if len(robots) < 2:
        return
    spans = {r: (i["first_s"], i["last_s"]) for r, i in robots.items()}
    for r, (a, b) in spans.items():
        if all(b < c or d < a for o, (c, d) in spans.items() if o != r):
            warn(
                f"robot {r} (t = {a:.2f} … {b:.2f} s) overlaps no other robot in time"
                " (a different clock?): the model compares robots sample by sample, so it"
                " has no one to compare it with"
            )


#: Words of the builder's warnings that say why a robot was not read.
_WHY_LEFT_OUT = ("left out", "no field for", "not in the input", "is not a field", "ignored")


def _no_robot(label: str, data: dict[Key, ChannelData], tmap: TopicMap, warns: list[str]) -> str:
    """The one-line error when no robot has rows: what was seen, looked for, and why."""
    seen = sorted({f"{k[0]} [{k[1] or '?'}]" for k in data})
    found = ", ".join(seen[:8]) + (f" (+{len(seen) - 8} more)" if len(seen) > 8 else "")
    looked = "nav_msgs/msg/Odometry topics (found by type)"
    if tmap.robots:
        looked += " and the pose/twist topics the topic map names"
    why = [w for w in dict.fromkeys(warns) if any(k in w for k in _WHY_LEFT_OUT)][:3]
    return (
        f"{label}: no odometry topic: looked for {looked}; topics seen: {found or 'none'}"
        + (f"; {'; '.join(why)}" if why else "")
        + "; name each robot's pose and twist topics (and [fields]) with --topic-map"
        " (README, 'Topic maps')"
    )


def table_of(frames: list[pd.DataFrame], extra: Sequence[str] = ()) -> pd.DataFrame:
    """The telemetry table of robots' frames (`IngestRun.frames`, in their order): one
    robot's piece of a streamed file, or the whole table."""
    return _table(frames, extra)


class IngestRun:
    """One recording's ingest in three steps, so that a table can be written (or
    detected) one robot at a time (docs/decisions.md, "Streaming bags").

    `read` passes over the bags once (decoding the wanted fields; the clocks, the
    metadata, the topics' roles and robots are known after it), `frames` yields each
    robot's rows in robot order (`RobotBuilder`, on that robot's channels only), and
    `finish` gives the events and the report (every warning of the ingest, in the
    order the in-memory `ingest` gives them). With ``spill=True`` the decoded columns
    wait in a temporary folder (removed by `close`), so memory holds one robot's
    channels instead of the recording's.

    Raises (from the steps): IngestError as `ingest`.
    """

    def __init__(
        self,
        paths: Sequence[Path | str] | Path | str,
        topic_map: TopicMap | None = None,
        *,
        spill: bool = False,
        flush_bytes: int | None = None,
        channels: Sequence[ChannelSpec] = (),
    ) -> None:
        if isinstance(paths, str | Path):
            paths = [paths]
        self.files = [Path(p) for p in paths]
        if not self.files:
            msg = "no input given"
            raise IngestError(msg)
        self.tmap = topic_map or TopicMap()
        self.channels = tuple(channels)
        #: the telemetry columns the channel file adds (`aapd_tools.channels`)
        self.extra = table_columns(self.channels)
        self.plan = Plan(self.tmap, _stem(self.files[0]), self.channels)
        self.label = ", ".join(str(p) for p in self.files)
        self._dir = Path(tempfile.mkdtemp(prefix="aapd-ingest-")) if spill else None
        self.collector = Collector(self.plan.quantities, spill=self._dir, flush_bytes=flush_bytes)
        self.meta: dict[str, str] = {}
        self.robots: dict[str, dict[str, Any]] = {}
        self._data: dict[Key, ChannelData] = {}
        self._assignment: dict[str, dict[str, Key]] = {}
        self._expected: int | None = None
        self._warnings: list[str] = []
        self._start = 0
        self._builder: RobotBuilder | None = None

    def __enter__(self) -> IngestRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Remove the spilled columns."""
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)

    def read(self) -> dict[str, str]:
        """Pass over the bags; return the recording's ``aapd.*`` metadata (``meta``)."""
        with np.errstate(all="ignore"):  # garbage values become NaN/inf and are reported
            self._read()
        return self.meta

    def _read(self) -> None:
        collector, plan, tmap = self.collector, self.plan, self.tmap
        meta, self._expected, warnings, spans = _read(self.files, collector)
        check_clocks(spans)
        data = self._data = collector.finish()
        if collector.start_ns is None:
            msg = f"{self.label}: no messages"
            raise IngestError(msg)
        meta.update(_ros1_meta(data, collector.store, plan, warnings))
        collector.store.release()
        self._warnings = warnings
        self._start = _start(collector.start_ns, meta)
        builder = self._builder = RobotBuilder(collector.store, self._start, tmap,
                                                    self.channels)
        for key, cd in data.items():
            names = {q.name for q in collector.quantities.get(key, ())}
            for name, path in tmap.fields.items():
                if name in names and not collector.mapped_found(key, name, path):
                    fallback = (
                        f"no value for {name}" if name in cd.missing_paths
                        else "the default field was used"
                    )
                    builder.warn(
                        f"topic map: fields.{name} = {path!r} is not a field of {key[0]}"
                        f" ({key[1]}); {fallback}"
                    )
            missing = {m for m in cd.missing_paths - _QUIET_MISSING - set(tmap.fields)
                       if not tm.is_extra(m)}  # a channel file's: RobotBuilder words it
            if missing:
                text = ", ".join(sorted(missing))
                builder.warn(f"{key[0]}: no field for {text} in {key[1] or 'its type'}")
            if cd.undecoded:
                builder.warn(
                    f"{cd.channel.topic}: {cd.undecoded} messages not decoded ({cd.reasons[0]})"
                )
        self._assignment = assign(data, plan, builder.warn)
        if any(POSE_AUTO in roles and not {"odom", "pose"} & set(roles)
               for roles in self._assignment.values()):  # a 3-D pose: z kept
            self.extra = ("z", *self.extra)  # fmt: skip
        self.meta = meta or {"aapd.source": self.label}

    def frames(self) -> Iterator[pd.DataFrame]:
        """Each robot's rows (a frame of `aapd_tools.ingest.columns.RobotBuilder`), in
        robot order; `table_of` makes a telemetry table of them."""
        assert self._builder is not None, "read() first"
        for robot in sorted(self._assignment):
            with np.errstate(all="ignore"):
                frame, info = self._builder.robot(robot, self._assignment[robot])
            self.collector.store.release()
            if frame is not None:
                self.robots[robot] = info
                yield frame

    def finish(self) -> tuple[pd.DataFrame, IngestReport]:
        """The events table and the report, once every frame was taken.

        Raises:
            IngestError: no robot has rows (what was seen and looked for).
        """
        builder = self._builder
        assert builder is not None, "read() first"
        if not self.robots:
            raise IngestError(_no_robot(self.label, self._data, self.tmap, builder.warnings))
        _alone(self.robots, builder.warn)
        with np.errstate(all="ignore"):
            events = _events(self._data, self.collector.store, self.plan, self._start)
        self.collector.store.release()
        role_of: dict[Key, tuple[str | None, str | None]] = {
            key: (r, role) for r, roles in self._assignment.items() for role, key in roles.items()
        }
        topics = []
        for key, cd in sorted(self._data.items()):
            owner, role = role_of.get(
                key, (None, "events" if "events" in self.plan.roles(cd.channel) else None)
            )
            topics.append({"topic": key[0], "type": key[1], "messages": cd.count,
                           "decoded": cd.decoded, "robot": owner, "role": role})  # fmt: skip
        report = IngestReport(
            inputs=[str(p) for p in self.files],
            messages=self.collector.messages,
            expected_messages=self._expected,
            start_ns=int(self._start),
            topics=topics,
            robots=self.robots,
            resampling={
                "method": "hold-last",
                "rate_hz": SAMPLE_RATE_HZ,
                "gap_s": {
                    "pose/twist/cmd_vel": self.tmap.gap_s,
                    "battery/handshake": self.tmap.slow_gap_s,
                    "ground_truth/controller_state": None,
                },
            },
            warnings=list(dict.fromkeys(self._warnings + builder.warnings)),  # once each
        )
        tm.validate_events(events)
        return events, report


def ingest(
    paths: Sequence[Path | str], *, topic_map: TopicMap | None = None,
    channels: Sequence[ChannelSpec] = (),
) -> IngestResult:  # fmt: skip
    """Read one recording (one or more bag paths) into a telemetry table, in memory.

    Args:
        paths: MCAP files, rosbag2 folders, bare ``.db3`` files or ROS 1 ``.bag`` files;
            several paths are parts of one recording, merged in time order.
        topic_map: overrides of topics, fields and robot ids (`TopicMap`).
        channels: a channel file's channels (`aapd_tools.channels`): their fields
            become ``ch.<channel>.<field>`` columns (their truth ``gt.<channel>``).

    Returns:
        An `IngestResult` (table, events, metadata, report). `IngestRun` gives the same
        one robot at a time (``aapd ingest`` and ``aapd detect`` stream through it).

    Raises:
        IngestError: no input, an unreadable input (named), or no odometry/pose topic.
    """
    with IngestRun(paths, topic_map, channels=channels) as run:
        run.read()
        frames = list(run.frames())
        events, report = run.finish()
    table = _table(frames, run.extra)
    tm.validate(table)
    return IngestResult(table, events, run.meta, report)

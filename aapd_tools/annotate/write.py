"""`annotate`: the input recording plus its detections, as one MCAP file for Foxglove.

What is written depends on the input (``aapd detect INPUT --annotate OUT.mcap``):

- an MCAP file, or a rosbag2 folder whose storage is MCAP: every input message as is
  (chunks copied byte for byte; schemas, channels with their metadata, Metadata and
  Attachment records preserved: `aapd_tools.rosio.write.copy_mcap`), plus the detection
  topics;
- anything else (a ROS 1 ``.bag``, a rosbag2 ``.db3`` bag, a telemetry Parquet file):
  the input's messages are not copied (they are not CDR, or there are none). Instead the
  telemetry as the model saw it (the ingested 6 Hz table and its events) is written as
  our standard ROS 2 topics (`aapd_tools.rosio.write.telemetry`), plus the detection topics.
  Only the topics the input held are written (`held_topics`): odometry always; a
  robot's battery_state, handshake, ground_truth and controller_state only when its
  columns have values; its cmd_vel only when its ``moving`` came from a command or a
  controller state (ingest's ``aapd.moving_from``; a table without that key, such as a
  simulated one, had commands), never invented from odometry; ``/swarm/events`` only
  with events (docs/decisions.md, "Annotate writes what the input held").
  Stamps are the recording's clock (``start_ns + t_ns``, header stamps too); the
  ``aapd`` Metadata record carries the input's ``aapd.*`` keys with
  ``aapd.bag_epoch_ns`` = the recording start, so ``aapd ingest`` of the output
  gives the same table back. A Parquet input has no clock: start = `BAG_EPOCH_NS`.

The detection topics are `aapd_tools.annotate.messages` (one ``/<robot>/aapd/detection``
per robot, a message at every computation sample). The recording start is the one
ingest uses (`aapd_tools.ingest.IngestReport.start_ns`): pass it when known; for an
MCAP input it is otherwise derived the same way (earliest message log time, or the
bag's ``aapd.bag_epoch_ns`` when that is not later). A Metadata record
``aapd_annotate`` names the detections' provenance (keys without the ``aapd.`` prefix,
so ingest does not mistake them for the recording's).

The output is written atomically and refused when it exists unless ``force``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.annotate.messages import (
    DetectionBlock,
    detection_blocks,
    detection_schema,
    pick_run,
)
from aapd_tools.atomic import atomic_file, check_writable
from aapd_tools.errors import IngestError, OutputError
from aapd_tools.ingest.columns import MOVING_FROM_ODOMETRY, MOVING_FROM_STATE
from aapd_tools.ingest.core import MOVING_FROM_KEY, moving_meta
from aapd_tools.model.timeline import validate_timeline
from aapd_tools.rosio.read import open_input
from aapd_tools.rosio.serde import compile_layout
from aapd_tools.rosio.signatures import MCAP_MAGIC
from aapd_tools.rosio.well_known import (
    BAG_EPOCH_NS,
    DETECTION_SUFFIX,
    EVENTS_TOPIC,
    METADATA_RECORD,
    TYPE_DETECTION,
    robot_topic,
)
from aapd_tools.rosio.write import (
    Additions,
    McapRos2Writer,
    NewChannel,
    bag_meta,
    copy_mcap,
    encode_tables,
    plan_topics,
    qos_yaml,
)
from aapd_tools.warnlog import LEGACY_KEYS, META_KEY

if TYPE_CHECKING:
    from aapd_tools.ingest import TopicMap

__all__ = [
    "ANNOTATE_RECORD",
    "AnnotateResult",
    "annotate",
    "annotate_detections",
    "held_topics",
    "mcap_sources",
]

#: Name of the Metadata record describing the detections in an annotated file.
ANNOTATE_RECORD = "aapd_annotate"

PARQUET_MAGIC = b"PAR1"


class AnnotateResult(NamedTuple):
    """What `annotate` wrote.

    Attributes:
        out: the output MCAP file.
        mode: ``"copy"`` (input messages copied) or ``"telemetry"`` (standard topics
            from the ingested table).
        start_ns: the recording start used for the detection stamps (ns since epoch).
        input_messages: messages copied or written for the input.
        detection_messages: detection messages written.
        topics: topic -> message count in the output.
        warnings: one line each (truncated input, ...).
    """

    out: Path
    mode: str
    start_ns: int
    input_messages: int
    detection_messages: int
    topics: dict[str, int]
    warnings: list[str]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "out": str(self.out),
            "mode": self.mode,
            "start_ns": self.start_ns,
            "input_messages": self.input_messages,
            "detection_messages": self.detection_messages,
            "detection_topics": sorted(
                t for t in self.topics if t.endswith(f"/{DETECTION_SUFFIX}")
            ),
            "warnings": self.warnings,
        }


def _head(path: Path) -> bytes:
    try:
        with path.open("rb") as f:
            return f.read(8)
    except OSError as err:
        msg = f"{path}: cannot open ({err.strerror})"
        raise IngestError(msg) from err


def mcap_sources(path: Path | str) -> list[Path] | None:
    """The MCAP storage files of an input (an MCAP file or a rosbag2 folder), else None.

    A rosbag2 folder counts when every storage file it holds is MCAP; the files are
    taken in ``metadata.yaml`` order when it lists them, else in natural name order.

    Raises:
        IngestError: the path does not exist.
    """
    path = Path(path)
    if path.is_file():
        return [path] if _head(path) == MCAP_MAGIC else None
    if not path.is_dir():
        msg = f"{path}: no such file or folder"
        raise IngestError(msg)
    sources, _, _ = open_input(path)  # the folder as ingest reads it
    files = [Path(s.path) for s in sources]
    if files and all(f.is_file() and _head(f) == MCAP_MAGIC for f in files):
        return files
    return None


def _meta_start(first_ns: int | None, records: Mapping[str, Mapping[str, str]]) -> int:
    """The recording start as ingest derives it (`aapd_tools.ingest.core`)."""
    meta = {k: v for kv in records.values() for k, v in kv.items() if k.startswith("aapd.")}
    if first_ns is None:
        msg = "the input holds no messages"
        raise IngestError(msg)
    try:
        epoch = int(meta.get("aapd.bag_epoch_ns", ""))
    except ValueError:
        return first_ns
    return epoch if epoch <= first_ns else first_ns


def _provenance(timeline_meta: Mapping[str, str] | None, start_ns: int) -> dict[str, str]:
    out = {"start_ns": str(start_ns), "type": TYPE_DETECTION}
    for key, value in (timeline_meta or {}).items():
        if key in ("aapd.order", "aapd.config", "aapd.repertoire"):
            out[key.removeprefix("aapd.")] = str(value)
    return out


def _copy(
    sources: list[Path],
    timeline: pd.DataFrame,
    out: Path,
    start_ns: int | None,
    timeline_meta: Mapping[str, str] | None,
    force: bool,
) -> AnnotateResult:
    schema = detection_schema().encode()
    used: dict[str, int] = {}

    def make(first: int | None, records: dict[str, dict[str, str]]) -> Additions:
        start = int(start_ns) if start_ns is not None else _meta_start(first, records)
        used["start"] = start
        chans = _channels(detection_blocks(timeline, start), schema)
        return Additions(chans, [(ANNOTATE_RECORD, _provenance(timeline_meta, start))])

    with atomic_file(out, force=force) as tmp, tmp.open("wb") as stream:
        summary = copy_mcap(sources, stream, make)
    return AnnotateResult(
        out,
        "copy",
        used["start"],
        summary.copied_messages,
        summary.added_messages,
        summary.topics,
        summary.warnings,
    )


def _channels(blocks: list[DetectionBlock], schema: bytes) -> list[NewChannel]:
    """One new channel per detection topic (blocks of a topic merged, time order)."""
    by_topic: dict[str, list[DetectionBlock]] = {}
    for b in blocks:
        by_topic.setdefault(b.topic, []).append(b)
    out = []
    for topic, bs in sorted(by_topic.items()):
        t = np.concatenate([b.log_time for b in bs])
        data = [row.tobytes() for b in bs for row in b.data]
        order = np.argsort(t, kind="stable")
        out.append(
            NewChannel(
                topic,
                TYPE_DETECTION,
                "ros2msg",
                schema,
                "cdr",
                t[order],
                [data[i] for i in order.tolist()],
            )
        )
    return out


def _has(df: pd.DataFrame, columns: Sequence[str]) -> bool:
    return any(df[c].notna().any() for c in columns)


def held_topics(telemetry: pd.DataFrame, events: pd.DataFrame, meta: Mapping[str, str]) -> set[str]:
    """The standard topics of `plan_topics` that carry what the input held (module docstring)."""
    try:
        moving_from = json.loads(meta.get(MOVING_FROM_KEY, "") or "{}")
    except json.JSONDecodeError:
        moving_from = {}
    out: set[str] = set()
    codes = telemetry["robot"].cat.codes.to_numpy()
    for code, robot in enumerate(telemetry["robot"].cat.categories):
        rows = telemetry[codes == code]
        if len(rows) == 0:
            continue
        name = str(robot)
        source = moving_from.get(name) if isinstance(moving_from, dict) else None
        wanted = {
            "odom": True,
            "battery_state": _has(rows, ("battery", "power")),
            "cmd_vel": source != MOVING_FROM_ODOMETRY,
            "handshake": _has(rows, ("gamma",)),
            "ground_truth": _has(rows, ("d_l", "d_r", "d_s")),
            "controller_state": _has(rows, ("state",)) or source == MOVING_FROM_STATE,
        }
        out |= {robot_topic(name, suffix) for suffix, ok in wanted.items() if ok}
    if len(events):
        out.add(EVENTS_TOPIC)
    return out


def _telemetry(
    telemetry: pd.DataFrame,
    events: pd.DataFrame,
    meta: Mapping[str, str],
    start_ns: int,
    timeline: pd.DataFrame,
    out: Path,
    timeline_meta: Mapping[str, str] | None,
    force: bool,
) -> AnnotateResult:
    keep = held_topics(telemetry, events, meta)
    topics = [t for t in plan_topics(telemetry, events) if t.name in keep]
    types = {t.name: t.typename for t in topics}
    shift = np.int64(start_ns - BAG_EPOCH_NS)
    det = detection_blocks(timeline, start_ns)
    strings = bag_meta({k: v for k, v in meta.items() if k != "aapd.bag_epoch_ns"})
    strings["aapd.bag_epoch_ns"] = str(int(start_ns))
    n_in = 0
    with atomic_file(out, force=force) as tmp, tmp.open("wb") as stream:
        writer = McapRos2Writer(stream)
        qos = {"offered_qos_profiles": qos_yaml()}
        ids = {t.name: writer.add_channel(t.name, t.typename, metadata=qos) for t in topics}
        for b in encode_tables(telemetry, events, "cdr"):
            if b.topic not in keep:
                continue
            t = b.log_time + shift
            data = b.data if shift == 0 else compile_layout(types[b.topic]).restamp(b.data, t)
            writer.add_messages(ids[b.topic], t, data)
            n_in += int(t.size)
        for d in det:
            if d.topic not in ids:
                ids[d.topic] = writer.add_channel(d.topic, TYPE_DETECTION, metadata=qos)
            writer.add_messages(ids[d.topic], d.log_time, d.data)
        writer.add_metadata(METADATA_RECORD, strings)
        writer.add_metadata(ANNOTATE_RECORD, _provenance(timeline_meta, start_ns))
        summary = writer.finish()
    n_det = sum(int(d.log_time.size) for d in det)
    return AnnotateResult(out, "telemetry", int(start_ns), n_in, n_det, summary.topic_counts, [])


def annotate(
    source: Path | str,
    timeline: pd.DataFrame,
    out: Path | str,
    *,
    run: str | None = None,
    start_ns: int | None = None,
    timeline_meta: Mapping[str, str] | None = None,
    topic_map: TopicMap | None = None,
    force: bool = False,
) -> AnnotateResult:
    """Write ``out``: the input recording plus its detections (module docstring).

    Args:
        source: the input ``aapd detect`` read (MCAP file, rosbag2 folder, ROS 1 bag,
            ``.db3`` or telemetry Parquet).
        timeline: the detections of that input (`aapd_tools.model.timeline`).
        out: the output ``.mcap`` file.
        run: which run of ``timeline`` (needed when it holds several).
        start_ns: the recording start (ns since the Unix epoch) ingest used, when known
            (`aapd_tools.ingest.IngestReport.start_ns`); derived otherwise.
        timeline_meta: the detections' ``aapd.*`` metadata (order, config, repertoire
            are recorded in the ``aapd_annotate`` Metadata record).
        topic_map: the `aapd_tools.ingest.TopicMap` used for a non-MCAP bag.
        force: replace an existing ``out``.

    Returns:
        What was written.

    Raises:
        OutputError: ``out`` exists (without ``force``), its folder is not writable, the
            input already holds detection topics, or ``run`` is ambiguous.
        IngestError: the input cannot be read.
    """
    source = Path(source)
    out = check_writable(Path(out), force=force)
    if out.resolve() == source.resolve():
        msg = f"{out}: the annotated output cannot replace its input"
        raise OutputError(msg)
    validate_timeline(timeline)
    rows = pick_run(timeline, run)
    sources = mcap_sources(source)
    if sources is not None:
        return _copy(sources, rows, out, start_ns, timeline_meta, force)
    if source.is_file() and (_head(source)[:4] == PARQUET_MAGIC or source.suffix == ".parquet"):
        from aapd_tools.telemetry import empty_events, read_table

        telemetry, meta = read_table(source)
        events = empty_events()
        start = BAG_EPOCH_NS if start_ns is None else int(start_ns)
    else:
        from aapd_tools.ingest import ingest

        result = ingest([source], topic_map=topic_map)
        telemetry, events = result.telemetry, result.events
        meta = {**result.meta, **moving_meta(result.report)}
        start = result.report.start_ns if start_ns is None else int(start_ns)
    meta = {k: v for k, v in meta.items() if k not in (META_KEY, *LEGACY_KEYS)}
    return _telemetry(telemetry, events, meta, start, rows, out, timeline_meta, force)


def annotate_detections(
    inputs: Sequence[Path | str],
    timeline: pd.DataFrame,
    out: Path | str,
    *,
    meta: Mapping[str, str] | None = None,
    topic_map: TopicMap | None = None,
    force: bool = False,
) -> AnnotateResult:
    """``aapd detect INPUT --annotate OUT.mcap``: `annotate` the one input of a detect run
    (a bag read with the command's topic map).

    Raises:
        OutputError: not exactly one input (an annotated file holds one recording), or
            any `annotate` error.
    """
    if len(inputs) != 1:
        msg = f"--annotate takes exactly one input recording, got {len(inputs)}"
        raise OutputError(msg)
    return annotate(inputs[0], timeline, out, timeline_meta=meta, topic_map=topic_map,
                    force=force)  # fmt: skip

"""`write_bag`: a telemetry table and its events as an MCAP file, rosbag2 directory or ROS 1 bag.

Timestamps: every message's log time = publish time = ``header.stamp`` = the row's
``t_ns + BAG_EPOCH_NS`` (`aapd_tools.rosio.well_known`), so the ingester subtracts the
bag's start (or `BAG_EPOCH_NS`) to recover ``t_ns``. What each topic carries is
documented in `aapd_tools.rosio.write.telemetry`.

Metadata: the ``meta`` mapping (scenario, seed, source, ...) becomes ``aapd.*`` string
keys exactly as `aapd_tools.telemetry.write_table` stores them (prefix ``aapd.`` added when
missing; non-string values as JSON with sorted keys), plus ``aapd.schema_version``,
``aapd.sample_rate_hz`` and ``aapd.bag_epoch_ns``. MCAP and rosbag2 keep them in a Metadata
record named ``aapd`` (`METADATA_RECORD`; rosbag2 also in metadata.yaml ``custom_data``);
ROS 1 in the latched `METADATA_TOPIC` message. The simulator's bag writers
(`aapd_tools.sim.output`) pass a replicate's Parquet metadata, so its bag and its
Parquet file carry the same ``aapd.*`` keys.

Memory: every format is encoded and written one time slice of the recording at a time
(`encode_slices`), so beyond the tables it holds about one slice and one chunk, whatever
the duration; the bytes are those of the whole-table path (docs/decisions.md, "Bags
written in time slices").

Outputs are atomic (temporary sibling, then rename) and byte-identical for equal inputs.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import pandas as pd

from aapd_tools.atomic import atomic_dir, atomic_file, check_writable
from aapd_tools.errors import OutputError
from aapd_tools.rosio.well_known import BAG_EPOCH_NS, METADATA_RECORD
from aapd_tools.rosio.write.mcap_writer import McapRos2Writer, McapSummary
from aapd_tools.rosio.write.rosbag1_writer import write_rosbag1_slices
from aapd_tools.rosio.write.rosbag2_writer import metadata_yaml, qos_yaml, storage_name
from aapd_tools.rosio.write.telemetry import (
    DEFAULT_SLICE_NS,
    encode_slices,
    plan_bag,
    plan_topics,
)
from aapd_tools.telemetry import SCHEMA_VERSION
from aapd_tools.units import SAMPLE_RATE_HZ

__all__ = ["BAG_FORMATS", "bag_meta", "write_bag", "write_mcap"]

#: The formats `write_bag` accepts.
BAG_FORMATS = ("mcap", "rosbag2", "rosbag1")


def bag_meta(meta: Mapping[str, Any] | None) -> dict[str, str]:
    """The ``aapd.*`` strings stored in a bag (same convention as Parquet metadata)."""
    out = {
        "aapd.schema_version": SCHEMA_VERSION,
        "aapd.sample_rate_hz": str(SAMPLE_RATE_HZ),
        "aapd.bag_epoch_ns": str(BAG_EPOCH_NS),
    }
    for key, value in (meta or {}).items():
        name = key if key.startswith("aapd.") else f"aapd.{key}"
        out[name] = (
            value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)
        )
    return dict(sorted(out.items()))


def write_mcap(
    telemetry: pd.DataFrame,
    events: pd.DataFrame,
    stream: BinaryIO,
    *,
    meta: Mapping[str, str],
    rosbag2_storage: str | None = None,
    chunk_size: int = 1 << 20,
    slice_ns: int = DEFAULT_SLICE_NS,
) -> McapSummary:
    """Encode the tables and write one MCAP file (ros2 profile) to a binary stream.

    Messages are encoded and written one time slice at a time (`encode_slices`), so
    the memory beyond the tables is about one slice, whatever the recording's length;
    the bytes do not depend on ``slice_ns``.

    Args:
        telemetry: the telemetry table.
        events: the events table.
        stream: binary stream at offset 0.
        meta: ``aapd.*`` strings (`bag_meta`).
        rosbag2_storage: when the file is a rosbag2 storage file, its name in the bag
            directory: also write the ``rosbag2`` Metadata record rosbag2's MCAP storage
            carries.
        chunk_size: uncompressed bytes per chunk.
        slice_ns: the time slice encoded at once (ns).
    """
    topics = plan_topics(telemetry, events)
    slices = encode_slices(telemetry, events, "cdr", slice_ns)  # validates, lazily
    writer = McapRos2Writer(stream, chunk_size=chunk_size)
    qos = {"offered_qos_profiles": qos_yaml()}
    ids = {t.name: writer.add_channel(t.name, t.typename, metadata=qos) for t in topics}
    writer.add_metadata(METADATA_RECORD, meta)
    if rosbag2_storage is not None:
        types = {t.name: t.typename for t in topics}
        plan = plan_bag(telemetry, events)
        planned = McapSummary(
            sum(plan.topic_counts.values()), plan.start_ns, plan.end_ns, plan.topic_counts, 0
        )
        _, inner = metadata_yaml(rosbag2_storage, planned, types, meta)
        writer.add_metadata("rosbag2", {"serialized_metadata": inner})
    for blocks in slices:
        for b in blocks:
            writer.add_messages(ids[b.topic], b.log_time, b.data)
        writer.flush()
    return writer.finish()


def write_bag(
    telemetry: pd.DataFrame,
    events: pd.DataFrame,
    path: Path,
    *,
    fmt: str,
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write a telemetry table and its events as a bag.

    Args:
        telemetry: the telemetry table (`aapd_tools.telemetry` contract; validated).
        events: the events table (may be empty).
        path: the output; must not exist. ``mcap``: a ``.mcap`` file; ``rosbag2``: a
            directory (created) holding ``metadata.yaml`` and ``<name>_0.mcap``;
            ``rosbag1``: a ``.bag`` file.
        fmt: ``"mcap"``, ``"rosbag2"`` or ``"rosbag1"``.
        meta: table metadata (scenario, seed, source, ...), stored as ``aapd.*`` strings.

    Returns:
        ``path``.

    Raises:
        OutputError: unknown format, ``path`` exists or its folder is not writable.
        TelemetryError: a table breaks its contract.
    """
    if fmt not in BAG_FORMATS:
        msg = f"unknown bag format {fmt!r} (choose from {', '.join(BAG_FORMATS)})"
        raise OutputError(msg)
    path = check_writable(Path(path), folder=fmt == "rosbag2")
    strings = bag_meta(meta)
    if fmt == "mcap":
        with atomic_file(path) as tmp, tmp.open("wb") as stream:
            write_mcap(telemetry, events, stream, meta=strings)
    elif fmt == "rosbag2":
        with atomic_dir(path) as tmp:
            name = storage_name(path)
            with (tmp / name).open("xb") as stream:
                summary = write_mcap(telemetry, events, stream, meta=strings, rosbag2_storage=name)
            types = {t.name: t.typename for t in plan_topics(telemetry, events)}
            text, _ = metadata_yaml(name, summary, types, strings)
            (tmp / "metadata.yaml").write_text(text, encoding="utf-8")
    else:
        slices = encode_slices(telemetry, events, "ros1")  # validates
        topics = plan_topics(telemetry, events)
        start = plan_bag(telemetry, events).start_ns or BAG_EPOCH_NS
        with atomic_file(path) as tmp, tmp.open("wb") as stream:
            write_rosbag1_slices(stream, topics, slices, strings, start)
    return path

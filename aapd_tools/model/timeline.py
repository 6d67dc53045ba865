"""The detections table ("timeline"): what ``aapd detect`` writes and ``aapd report`` reads.

Long format, one row per (run, robot, channel, sample) on the telemetry's 6 Hz grid,
from the robot's first sample to its last, sorted by (run, robot, channel, t_ns). The
monitor's state is piecewise constant: it is refreshed at computation samples
(``computed``) and held until the next one (docs/design.md §5: "the state holds until
the next computation"). Rows with ``onset`` are the detections a user reads (rising edges
of ``detected``); ``population_id`` and ``x`` name the strongest population above F.

Ground truth (``d_l``, ``d_r``, ``d_s`` and ``d_true`` = min(d_l, d_r) for motor, d_s
for sensor: how much of the hardware is left, 1 = healthy) is copied from the telemetry
so metrics and figures need only this file; it is null for real bags without ground
truth. ``d_est`` is the model's own estimate of that coefficient at detected computations
(`aapd_tools.model.severity`), null while not detected. Files written before the
column was named ``d_true`` call it ``severity``; `read_timeline` reads them under the
new name (and files without ``d_est`` with it null).

Parquet metadata: ``aapd.config`` (model config JSON), ``aapd.order``,
``aapd.repertoire`` (provenance JSON or ""), plus the input's ``aapd.*`` metadata.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from aapd_tools.errors import TelemetryError
from aapd_tools.telemetry import (
    Column,
    _check_columns,
    _empty,
    _read,
    _write,
    pieces_writer,
)
from aapd_tools.vocab import Channel, choices

__all__ = [
    "CHANNELS",
    "DETECTION_COLUMNS",
    "empty_timeline",
    "read_timeline",
    "timeline_writer",
    "validate_timeline",
    "write_timeline",
]

#: The channels a detections table may hold, motor first.
CHANNELS: tuple[str, ...] = choices(Channel)

DETECTION_COLUMNS: tuple[Column, ...] = (
    Column("run", "category", False, "", "recording id (input file stem or given name)"),
    Column("robot", "category", False, "", "robot id"),
    Column("channel", "category", False, "", "motor or sensor"),
    Column("t_ns", "int64", False, "ns", "sample time since recording start"),
    Column("computed", "bool", False, "", "a population computation happened at this sample"),
    Column("detected", "bool", False, "", "any x_i > F at the latest computation (held)"),
    Column("onset", "bool", False, "", "detected here and not at the previous computation"),
    Column("n_populations", "int64", False, "", "|X| after the latest computation (held)"),
    Column("population_id", "int64", False, "", "id of the strongest population > F, -1 if none"),
    Column("x", "float64", True, "", "population of that antibody (null if none)"),
    Column("diagnosis", "category", True, "", "left/right/both/false-positive/undiagnosed/sensor"),
    Column("d_est", "float64", True, "", "estimated coefficient of the detected channel (held)"),
    Column(
        "d_true", "float64", True, "", "true coefficient: min(d_l, d_r) (motor) or d_s (sensor)"
    ),
    Column("d_l", "float64", True, "", "ground-truth left motor degradation"),
    Column("d_r", "float64", True, "", "ground-truth right motor degradation"),
    Column("d_s", "float64", True, "", "ground-truth sensor degradation"),
)


#: Columns a file (or another detector's table) may lack: read as null.
OPTIONAL_COLUMNS: tuple[str, ...] = ("d_est",)


#: A channel file's channel name (`aapd_tools.channels`).
_CHANNEL_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def empty_timeline() -> pd.DataFrame:
    """A detections table with no rows."""
    return _empty(DETECTION_COLUMNS)


def validate_timeline(df: pd.DataFrame) -> None:
    """Check a detections table against `DETECTION_COLUMNS`; raise naming the first bad column."""
    _check_columns(df, DETECTION_COLUMNS, "detections")
    used = df["channel"].cat.remove_unused_categories().cat.categories
    bad = {c for c in used if c not in CHANNELS and not _CHANNEL_NAME.match(str(c))}
    if bad:
        msg = f"detections: column 'channel' has unknown value {sorted(bad)[0]!r}"
        raise TelemetryError(msg)


def write_timeline(
    df: pd.DataFrame, path: Path | str, *, meta: dict[str, Any] | None = None, force: bool = False
) -> Path:
    """Validate and write a detections table as Parquet, atomically."""
    validate_timeline(df)
    return _write(df, DETECTION_COLUMNS, path, meta, force)


def read_timeline(path: Path | str) -> tuple[pd.DataFrame, dict[str, str]]:
    """Read and validate a detections Parquet file; return (table, ``aapd.*`` metadata)."""
    df, meta = _read(path, DETECTION_COLUMNS, "detections", renamed={"severity": "d_true"},
                     optional=OPTIONAL_COLUMNS)  # fmt: skip
    validate_timeline(df)
    return df, meta


@contextmanager
def timeline_writer(
    path: Path | str,
    *,
    meta: dict[str, Any] | None = None,
    force: bool = False,
    late_meta: Callable[[], Mapping[str, Any]] | None = None,
) -> Iterator[Any]:
    """Write a detections table piece by piece (each piece validated, one row group or
    more); the file appears atomically when the block ends without error.

    Yields a function taking one piece (a detections table); the pieces in the order
    written are the file's rows, so they must come in (run, robot, channel, t_ns) order.
    ``late_meta`` gives metadata known only once every piece is written (the run's
    warnings); it is called when the block ends and joins ``meta`` in the file's footer,
    in the key-value metadata and in the Arrow schema stored there (``ARROW:schema``,
    base64 of the serialized schema, which pyarrow's readers take the metadata from).
    """
    with pieces_writer(path, DETECTION_COLUMNS, validate_timeline, meta=meta, force=force,
                       late_meta=late_meta) as put:  # fmt: skip
        yield put

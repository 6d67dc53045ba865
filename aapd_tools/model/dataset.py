"""A detections dataset: many runs' timelines as one Parquet dataset, partitioned by run.

What ``aapd detect DIR_OR_GLOB... --out DET_DIR`` writes and ``aapd report DET_DIR``
reads. Layout (Hive partitioning, as `pyarrow.dataset`, pandas, DuckDB and Spark read
it: ``pandas.read_parquet(DET_DIR)`` gives the whole timeline with its ``run`` column):

```
DET_DIR/run=<name>/part-0.parquet   one run's timeline (the `DETECTION_COLUMNS` but run)
DET_DIR/_summary.json               what the batch did (written last; `aapd_tools.workflows.batch`)
```

``<name>`` is the run name percent-encoded (`urllib.parse.quote`, no safe characters),
as `pyarrow.dataset` decodes it. The ``run`` column lives in the folder name only (a
column of the same name in the files would clash with the partition key). Each
partition file keeps its run's own ``aapd.*`` metadata (config, order, the recording's
scenario). Files and folders starting with ``.`` or ``_`` are not data (temporary
partitions, the summary), as every Hive reader agrees.

`write_run` writes one partition atomically: a temporary folder beside it is renamed
into place, so a reader (or a crash) never sees half a run. `read_dataset` reads every
partition, in run-name order, into one timeline with the same columns, dtypes and
sorting as `aapd_tools.model.timeline.read_timeline` gives for a file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple
from urllib.parse import quote

import pyarrow as pa
import pyarrow.dataset as pads

from aapd_tools.atomic import atomic_dir
from aapd_tools.errors import TelemetryError
from aapd_tools.model.timeline import DETECTION_COLUMNS, OPTIONAL_COLUMNS, validate_timeline
from aapd_tools.telemetry import _from_arrow, _read, _write

__all__ = [
    "PART_FILE",
    "RunPart",
    "is_dataset",
    "partition_dir",
    "read_dataset",
    "run_parts",
    "write_run",
]

#: The file of a partition.
PART_FILE = "part-0.parquet"
#: The columns a partition file holds (all but ``run``).
_PART_COLUMNS = tuple(c for c in DETECTION_COLUMNS if c.name != "run")


class RunPart(NamedTuple):
    """One partition of a dataset: its run name and file."""

    run: str
    path: Path


def partition_dir(root: Path, run: str) -> Path:
    """The folder of ``run``'s partition under ``root``."""
    return Path(root) / f"run={quote(run, safe='')}"


def write_run(timeline: Any, root: Path, run: str, *, meta: dict[str, Any] | None = None) -> Path:
    """Write one run's detections as its partition, replacing an older one, atomically.

    Args:
        timeline: the run's detections table (one run).
        root: the dataset folder (must exist).
        run: the run name (the partition key).
        meta: ``aapd.*`` metadata of the file.

    Returns:
        The partition folder.

    Raises:
        TelemetryError: not a detections table, or another run's rows in it.
    """
    validate_timeline(timeline)
    runs = set(timeline["run"].astype(object).unique())
    if runs - {run}:
        msg = f"detections of run {run!r} hold rows of {sorted(runs - {run})[0]!r}"
        raise TelemetryError(msg)
    final = partition_dir(root, run)
    with atomic_dir(final, force=True) as tmp:
        _write(timeline.drop(columns=["run"]), _PART_COLUMNS, tmp / PART_FILE, meta, False)
    return final


def is_dataset(path: Path) -> bool:
    """Whether ``path`` is a folder holding ``run=...`` partitions."""
    path = Path(path)
    return path.is_dir() and any(p.is_dir() and p.name.startswith("run=") for p in path.iterdir())


def run_parts(root: Path) -> list[RunPart]:
    """The partitions under ``root``, by run name (decoded as `pyarrow.dataset` does)."""
    try:
        ds = pads.dataset(root, format="parquet", partitioning="hive")
    except (OSError, pa.ArrowException) as err:
        msg = f"{root}: not a readable detections dataset ({err})"
        raise TelemetryError(msg) from err
    parts = []
    for frag in ds.get_fragments():
        keys = pads.get_partition_keys(frag.partition_expression)
        if "run" not in keys:
            msg = f"{frag.path}: not inside a run=<name> folder"
            raise TelemetryError(msg)
        parts.append(RunPart(str(keys["run"]), Path(frag.path)))
    parts.sort(key=lambda p: (p.run, str(p.path)))
    return parts


def read_dataset(root: Path) -> tuple[Any, list[dict[str, str]], list[str]]:
    """Read a whole dataset into one detections timeline.

    Returns:
        (timeline sorted by run name, each partition's ``aapd.*`` metadata, run names),
        the metadata and names in the timeline's run order.

    Raises:
        TelemetryError: no partitions, or a partition that is not a detections table.
    """
    parts = run_parts(root)
    if not parts:
        msg = f"{root}: no run=<name> partitions (not a detections dataset)"
        raise TelemetryError(msg)
    tables, metas = [], []
    for part in parts:
        df, meta = _read(part.path, _PART_COLUMNS, "detections", optional=OPTIONAL_COLUMNS)
        table = pa.Table.from_pandas(df, preserve_index=False)
        run = pa.DictionaryArray.from_arrays(
            pa.array([0] * len(df), type=pa.int32()), pa.array([part.run], type=pa.string())
        )
        tables.append(table.add_column(0, "run", run))
        metas.append(meta)
    joined = pa.concat_tables(tables, promote_options="permissive")
    timeline = _from_arrow(joined, DETECTION_COLUMNS)
    validate_timeline(timeline)
    return timeline, metas, [p.run for p in parts]

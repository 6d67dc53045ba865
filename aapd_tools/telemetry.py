"""The telemetry table: the contract every stage speaks (docs/design.md §3).

Long format, one row per robot per sample, sorted by (``robot``, ``t_ns``), on a uniform
6 Hz grid per robot. In memory it is a `pandas.DataFrame` whose columns and dtypes are
`COLUMNS`; on disk it is Parquet with key-value metadata (`META_KEYS`).

A second table, the events table (`EVENT_COLUMNS`), holds swarm events: resource
collected/deposited, robot lost, recalled, repaired, fault injected.

Units: ``t_ns`` in nanoseconds since the recording start; ``x``/``y``/``gamma`` in m;
``theta`` in rad; ``v`` in m/s; ``omega`` in rad/s; ``power`` as ΔP, a fraction of P_max
per second; ``battery`` as P, a fraction of P_max (inf for P = ∞ runs); ``d_l``/``d_r``/
``d_s`` ground-truth degradation in [0, 1] (null in real bags).
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from aapd_tools.atomic import atomic_file
from aapd_tools.errors import TelemetryError
from aapd_tools.pointers import parquet_error
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_NS, SAMPLE_RATE_HZ

__all__ = [
    "COLUMNS",
    "EVENT_COLUMNS",
    "EVENT_KINDS",
    "EXTRA_NAMES",
    "EXTRA_PREFIXES",
    "META_KEYS",
    "SAMPLE_PERIOD_NS",
    "SAMPLE_RATE_HZ",
    "SCHEMA_VERSION",
    "Column",
    "columns_of",
    "empty_events",
    "empty_table",
    "events_schema",
    "extra_column",
    "grid_index",
    "grid_ns",
    "is_extra",
    "pieces_writer",
    "read_events",
    "read_table",
    "schema",
    "validate",
    "validate_events",
    "write_events",
    "write_table",
]

SCHEMA_VERSION = "1"
# SAMPLE_RATE_HZ and SAMPLE_PERIOD_NS come from `aapd_tools.units`; re-exported here for
# the stages that read them beside the table contract.


def grid_ns(k: np.ndarray | int) -> np.ndarray:
    """Time of sample index ``k`` on the 6 Hz grid: ``k * 10**9 // 6`` ns (exact, no drift).

    Computed as ``(k // 6)·10⁹ + (k % 6)·10⁹ // 6``, the same integers without the
    int64 overflow of ``k·10⁹`` (times since the Unix epoch are ~1.7·10¹⁸ ns).
    """
    k = np.asarray(k, dtype=np.int64)
    q, r = np.divmod(k, SAMPLE_RATE_HZ)
    return q * NS_PER_S + (r * NS_PER_S) // SAMPLE_RATE_HZ


def grid_index(t_ns: np.ndarray | int) -> np.ndarray:
    """Nearest 6 Hz grid index of times ``t_ns`` (inverse of `grid_ns` on grid points).

    ``round(t·6 / 10⁹)`` (halves up), computed per whole second so that no product
    overflows int64 whatever the clock (a naive ``t·6`` wraps past 1.5·10¹⁸ ns).
    """
    t = np.asarray(t_ns, dtype=np.int64)
    sec, sub = np.divmod(t, NS_PER_S)
    return sec * SAMPLE_RATE_HZ + (sub * SAMPLE_RATE_HZ + NS_PER_S // 2) // NS_PER_S


#: Parquet key-value metadata keys (values are strings; ``aapd.scenario`` is JSON).
META_KEYS = (
    "aapd.schema_version",
    "aapd.source",
    "aapd.sample_rate_hz",
    "aapd.scenario",
    "aapd.seed",
)


@dataclass(frozen=True)
class Column:
    """One column of a table contract."""

    name: str
    kind: str  # "int64" | "float64" | "bool" | "category"
    nullable: bool
    unit: str
    doc: str

    @property
    def arrow_type(self) -> pa.DataType:
        if self.kind == "category":
            return pa.dictionary(pa.int32(), pa.string())
        return {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}[self.kind]


COLUMNS: tuple[Column, ...] = (
    Column("t_ns", "int64", False, "ns", "sample time since recording start"),
    Column("robot", "category", False, "", "robot id, e.g. tb3_0"),
    Column("x", "float64", False, "m", "pose x"),
    Column("y", "float64", False, "m", "pose y"),
    Column("theta", "float64", False, "rad", "heading"),
    Column("v", "float64", False, "m/s", "linear velocity"),
    Column("omega", "float64", False, "rad/s", "angular velocity"),
    Column(
        "power", "float64", True, "1/s", "rate of power consumption ΔP (fraction of P_max per s)"
    ),
    Column("gamma", "float64", True, "m", "handshake metric γ (r_max when no asymmetric contact)"),
    Column("battery", "float64", True, "", "remaining power P (fraction; inf for P = ∞)"),
    Column("moving", "bool", False, "", "robot commanded to move this sample"),
    Column("d_l", "float64", True, "", "ground-truth left motor degradation (null in real bags)"),
    Column("d_r", "float64", True, "", "ground-truth right motor degradation"),
    Column("d_s", "float64", True, "", "ground-truth sensor degradation"),
    Column("state", "category", True, "", "controller state (explore, approach, collect, ...)"),
)

#: Prefixes of the columns a channel file adds (`aapd_tools.channels`): a channel's field
#: ``ch.<channel>.<field>`` and its ground truth ``gt.<channel>`` (float64, nullable,
#: after `COLUMNS`, in the channel file's order; docs/design.md §3).
EXTRA_PREFIXES = ("ch.", "gt.")


#: Optional columns outside a channel file: ``z`` (m), the height of a robot whose pose
#: is 3-D (a PoseStamped drone; present only when some robot has one).
EXTRA_NAMES = ("z",)


def is_extra(name: object) -> bool:
    """Whether a column name is an optional column (`EXTRA_PREFIXES`, `EXTRA_NAMES`)."""
    if name in EXTRA_NAMES:
        return True
    return isinstance(name, str) and name.startswith(EXTRA_PREFIXES) and len(name) > 3


def extra_column(name: str) -> Column:
    """The contract of one optional column."""
    if name == "z":
        return Column("z", "float64", True, "m", "pose z (3-D pose sources only)")
    doc = "ground truth (health in [0, 1])" if name.startswith("gt.") else "channel field"
    return Column(name, "float64", True, "", doc)


def columns_of(df: pd.DataFrame) -> tuple[Column, ...]:
    """`COLUMNS` plus the table's channel file columns, in its order."""
    return COLUMNS + tuple(extra_column(c) for c in df.columns if is_extra(c))


#: Event kinds the simulator emits (ingest keeps whatever a bag says).
EVENT_KINDS = (
    "collected",
    "deposited",
    "lost",
    "recalled",
    "repaired",
    "recharged",
    "fault",
)

EVENT_COLUMNS: tuple[Column, ...] = (
    Column("t_ns", "int64", False, "ns", "event time since recording start"),
    Column("robot", "category", False, "", "robot id"),
    Column("kind", "category", False, "", "event kind, one of EVENT_KINDS for simulated runs"),
    Column("detail", "category", True, "", "free text, e.g. 'motor', 'sensor', 'H1'"),
)


def _schema(columns: tuple[Column, ...]) -> pa.Schema:
    return pa.schema([pa.field(c.name, c.arrow_type, nullable=c.nullable) for c in columns])


def schema() -> pa.Schema:
    """The Arrow schema of the telemetry table."""
    return _schema(COLUMNS)


def events_schema() -> pa.Schema:
    """The Arrow schema of the events table."""
    return _schema(EVENT_COLUMNS)


def _empty(columns: tuple[Column, ...]) -> pd.DataFrame:
    data: dict[str, Any] = {}
    for c in columns:
        if c.kind == "category":
            data[c.name] = pd.Categorical([], categories=pd.Index([], dtype=object))
        else:
            data[c.name] = np.array([], dtype=c.kind)
    return pd.DataFrame(data)


def empty_table(extra: Sequence[str] = ()) -> pd.DataFrame:
    """A telemetry table with no rows and the contract's columns and dtypes (plus the
    channel file columns ``extra``)."""
    return _empty(COLUMNS + tuple(extra_column(c) for c in extra))


def empty_events() -> pd.DataFrame:
    """An events table with no rows."""
    return _empty(EVENT_COLUMNS)


def _check_columns(df: pd.DataFrame, columns: tuple[Column, ...], what: str) -> None:
    if not isinstance(df, pd.DataFrame):
        msg = f"{what} must be a pandas DataFrame, got {type(df).__name__}"
        raise TelemetryError(msg)
    for c in columns:
        if c.name not in df.columns:
            msg = f"{what}: column {c.name!r} is missing"
            raise TelemetryError(msg)
        s = df[c.name]
        if c.kind == "category":
            if not isinstance(s.dtype, pd.CategoricalDtype):
                msg = f"{what}: column {c.name!r} must be categorical, got {s.dtype}"
                raise TelemetryError(msg)
        elif c.kind == "bool":
            if s.dtype != np.bool_:
                msg = f"{what}: column {c.name!r} must be bool, got {s.dtype}"
                raise TelemetryError(msg)
        elif s.dtype != np.dtype(c.kind):
            msg = f"{what}: column {c.name!r} must be {c.kind}, got {s.dtype}"
            raise TelemetryError(msg)
        if not c.nullable and s.isna().any():
            msg = f"{what}: column {c.name!r} has nulls but is not nullable"
            raise TelemetryError(msg)
    extra = [name for name in df.columns if name not in {c.name for c in columns}]
    if columns is COLUMNS:  # a telemetry table: channel file columns are float64
        for name in [n for n in extra if is_extra(n)]:
            if df[name].dtype != np.float64:
                msg = f"{what}: column {name!r} must be float64, got {df[name].dtype}"
                raise TelemetryError(msg)
        extra = [n for n in extra if not is_extra(n)]
    if extra:
        msg = f"{what}: unexpected column {extra[0]!r}"
        raise TelemetryError(msg)


def validate(df: pd.DataFrame) -> None:
    """Check a telemetry table against the contract; raise naming the first bad column.

    Checks presence, dtype and nullability of every column in `COLUMNS` order, no extra
    columns but a channel file's (`EXTRA_PREFIXES`, float64), no negative ``t_ns``
    (before the recording start), sorting by (robot, t_ns)
    with strictly increasing ``t_ns`` per robot, and
    ``d_*`` within [0, 1] where present.

    Raises:
        TelemetryError: with the first offending column (or rule) in the message.
    """
    _check_columns(df, COLUMNS, "telemetry")
    if len(df) == 0:
        return
    codes = df["robot"].cat.codes.to_numpy()
    names = np.asarray(df["robot"].cat.categories, dtype=object)[codes]
    t = df["t_ns"].to_numpy()
    if (t < 0).any():  # t_ns counts from the recording start
        robot = names[int(np.argmax(t < 0))]
        msg = (
            f"telemetry: {int((t < 0).sum())} samples (robot {robot} first) lie before the "
            "recording start (negative t_ns); re-ingest the bag or shift the table"
        )
        raise TelemetryError(msg)
    same = names[1:] == names[:-1]
    if np.any(same & (t[1:] <= t[:-1])):
        msg = "telemetry: column 't_ns' must increase strictly within each robot"
        raise TelemetryError(msg)
    # robot blocks must be contiguous and sorted by name
    starts = np.concatenate([[True], ~same])
    order = names[starts]
    if len(set(order)) != len(order) or list(order) != sorted(order):
        msg = "telemetry: column 'robot' must be sorted (rows ordered by robot, then t_ns)"
        raise TelemetryError(msg)
    for name in ("d_l", "d_r", "d_s"):
        d = df[name].to_numpy(dtype=float, na_value=np.nan)
        bad = np.isfinite(d) & ((d < 0) | (d > 1))
        if bad.any():
            msg = f"telemetry: column {name!r} must lie in [0, 1]"
            raise TelemetryError(msg)


def validate_events(df: pd.DataFrame) -> None:
    """Check an events table against `EVENT_COLUMNS`; raise naming the first bad column."""
    _check_columns(df, EVENT_COLUMNS, "events")


def _meta_bytes(meta: dict[str, Any] | None) -> dict[bytes, bytes]:
    out = {"aapd.schema_version": SCHEMA_VERSION, "aapd.sample_rate_hz": str(SAMPLE_RATE_HZ)}
    for key, value in (meta or {}).items():
        if not key.startswith("aapd."):
            key = f"aapd.{key}"
        out[key] = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return {k.encode(): v.encode() for k, v in sorted(out.items())}


def _to_arrow(df: pd.DataFrame, columns: tuple[Column, ...], meta: dict[str, Any] | None):
    arrays = []
    for c in columns:
        s = df[c.name]
        if c.kind == "category":
            cats = pa.array(np.asarray(s.cat.categories, dtype=object), type=pa.string())
            codes = s.cat.codes.to_numpy().astype(np.int32)
            mask = codes < 0
            arr = pa.DictionaryArray.from_arrays(
                pa.array(codes, mask=mask if mask.any() else None), cats
            )
        elif c.kind == "float64":
            vals = s.to_numpy(dtype=float, na_value=np.nan)
            arr = pa.array(vals, type=pa.float64(), mask=np.isnan(vals) if c.nullable else None)
        else:
            arr = pa.array(s.to_numpy(), type=c.arrow_type)
        arrays.append(arr)
    table = pa.Table.from_arrays(arrays, schema=_schema(columns))
    return table.replace_schema_metadata(_meta_bytes(meta))


def _write(df, columns, path, meta, force) -> Path:
    table = _to_arrow(df, columns, meta)
    with atomic_file(path, force=force) as tmp:
        pq.write_table(table, tmp, compression="zstd", write_statistics=True)
    return Path(path)


def write_table(
    df: pd.DataFrame, path: Path | str, *, meta: dict[str, Any] | None = None, force: bool = False
) -> Path:
    """Validate and write a telemetry table as Parquet, atomically.

    Args:
        df: the telemetry table.
        path: the output ``.parquet`` file.
        meta: extra key-value metadata (keys get an ``aapd.`` prefix if missing;
            non-string values are stored as JSON).
        force: replace an existing file.
    """
    validate(df)
    return _write(df, columns_of(df), path, meta, force)


def write_events(
    df: pd.DataFrame, path: Path | str, *, meta: dict[str, Any] | None = None, force: bool = False
) -> Path:
    """Validate and write an events table as Parquet, atomically."""
    validate_events(df)
    return _write(df, EVENT_COLUMNS, path, meta, force)


def _categorical(col: pa.ChunkedArray) -> pd.Categorical:
    """A string column as a Categorical with the sorted used values as categories.

    Works on the dictionary codes (the values are looked up once per dictionary entry,
    not once per row): the same result as building it from ``col.to_pylist()``.
    """
    chunks = [
        ch if pa.types.is_dictionary(ch.type) else ch.dictionary_encode() for ch in col.chunks
    ]
    used: set = set()
    for ch in chunks:
        words = ch.dictionary.to_pylist()
        idx = np.unique(ch.indices.fill_null(-1).to_numpy(zero_copy_only=False))
        used.update(words[i] for i in idx if i >= 0 and words[i] is not None)
    cats = sorted(used)
    lookup = {v: i for i, v in enumerate(cats)}
    parts = [np.empty(0, dtype=np.int64)]
    for ch in chunks:
        remap = np.array([lookup.get(w, -1) for w in ch.dictionary.to_pylist()] + [-1])
        idx = ch.indices.fill_null(-1).to_numpy(zero_copy_only=False).astype(np.int64)
        parts.append(remap[idx])  # -1 (null) picks the trailing -1
    codes = np.concatenate(parts)
    return pd.Categorical.from_codes(codes, categories=pd.Index(cats, dtype=object))


def _from_arrow(table: pa.Table, columns: tuple[Column, ...]) -> pd.DataFrame:
    data: dict[str, Any] = {}
    names = set(table.column_names)
    for c in columns:
        if c.name not in names:
            msg = f"column {c.name!r} is missing"
            raise TelemetryError(msg)
        col = table.column(c.name)
        if c.kind == "category":
            data[c.name] = _categorical(col)
        elif c.kind == "float64":
            data[c.name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
        elif c.kind == "bool":
            data[c.name] = col.to_numpy(zero_copy_only=False).astype(bool)
        else:
            data[c.name] = col.to_numpy(zero_copy_only=False).astype(np.int64)
    return pd.DataFrame(data, copy=False)  # fresh arrays: no copy, no block stacking


def read_meta(path: Path | str) -> dict[str, str]:
    """The ``aapd.*`` key-value metadata of a Parquet file written by this package."""
    md = pq.read_schema(path).metadata or {}
    return {k.decode(): v.decode() for k, v in md.items() if k.startswith(b"aapd.")}


def _read(
    path: Path | str,
    columns: tuple[Column, ...],
    what: str,
    renamed: dict[str, str] | None = None,
    optional: tuple[str, ...] = (),
):
    """Read a table file; ``renamed`` maps an old column name to its present one.

    ``optional``: nullable float columns a file may lack (read as null)."""
    path = Path(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as err:
        raise TelemetryError(parquet_error(path, err)) from err
    names = table.column_names
    for old, new in (renamed or {}).items():
        if old in names and new not in names:
            table = table.rename_columns([new if n == old else n for n in names])
            names = table.column_names
    for name in optional:
        if name not in names:
            table = table.append_column(name, pa.nulls(table.num_rows, pa.float64()))
    try:
        df = _from_arrow(table, columns)
    except TelemetryError as err:
        msg = f"{path}: not a {what} table: {err}"
        raise TelemetryError(msg) from err
    md = table.schema.metadata or {}
    meta = {k.decode(): v.decode() for k, v in md.items() if k.startswith(b"aapd.")}
    return df, meta


def read_table(path: Path | str) -> tuple[pd.DataFrame, dict[str, str]]:
    """Read and validate a telemetry Parquet file; return (table, ``aapd.*`` metadata)."""
    try:
        names = pq.read_schema(path).names
    except (OSError, pa.ArrowException):
        names = []  # `_read` words the error
    extra = tuple(extra_column(n) for n in names if is_extra(n))
    df, meta = _read(path, COLUMNS + extra, "telemetry")
    validate(df)
    return df, meta


def read_events(path: Path | str) -> tuple[pd.DataFrame, dict[str, str]]:
    """Read and validate an events Parquet file; return (table, ``aapd.*`` metadata)."""
    df, meta = _read(path, EVENT_COLUMNS, "events")
    validate_events(df)
    return df, meta


__all__ += ["read_meta"]


@contextmanager
def pieces_writer(
    path: Path | str,
    columns: tuple[Column, ...],
    check: Callable[[pd.DataFrame], Any],
    *,
    meta: dict[str, Any] | None = None,
    force: bool = False,
    late_meta: Callable[[], Mapping[str, Any]] | None = None,
) -> Iterator[Callable[[pd.DataFrame], None]]:
    """Write a table of ``columns`` piece by piece, each piece passed to ``check`` and
    written as its own row groups; the file appears atomically when the block ends
    without error (the telemetry and the detections writers:
    `aapd_tools.ingest.write.telemetry_writer`, `aapd_tools.model.timeline.timeline_writer`).

    ``late_meta`` gives metadata known only once every piece is written (e.g. the run's
    warnings); it is called when the block ends and joins ``meta`` in the file's footer,
    in the key-value metadata and in the Arrow schema stored there (``ARROW:schema``,
    base64 of the serialized schema, which pyarrow's readers take the metadata from).
    """
    schema = _schema(columns).with_metadata(_meta_bytes(meta))
    with atomic_file(path, force=force) as tmp:
        with pq.ParquetWriter(tmp, schema, compression="zstd", write_statistics=True) as w:

            def put(df: pd.DataFrame) -> None:
                check(df)
                w.write_table(_to_arrow(df, columns, meta))

            yield put
            if late_meta is not None:
                full = _meta_bytes({**(meta or {}), **late_meta()})
                stored = _schema(columns).with_metadata(full).serialize()
                kv = {k.decode(): v.decode() for k, v in full.items()}
                kv["ARROW:schema"] = base64.b64encode(stored.to_pybytes()).decode()
                w.add_key_value_metadata(kv)

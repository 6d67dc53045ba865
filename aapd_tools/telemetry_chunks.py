"""A telemetry Parquet file read in time chunks, in memory bounded by the swarm size.

The file is sorted by (robot, t_ns) (`aapd_tools.telemetry`), so one time slice of the
swarm is spread over the whole file. `TelemetryChunks.open` reads it once in record
batches (pyarrow ``iter_batches``): it checks each batch against the telemetry contract
(and the order across batches), gathers what decisions over the whole recording need
(the robots, the 6 Hz grid range, per robot which value columns hold data and the first
finite value of each) and spills the rows into one Arrow IPC stream per time chunk of
``chunk_samples`` grid points (a temporary folder, removed on close). `chunks` then
yields the chunks in time order, each a table sorted by (robot, t_ns). Peak memory: one
batch plus one chunk (N robots × chunk length), whatever the recording's duration
(docs/decisions.md, "Streaming long recordings"). `TelemetryChunks.from_tables` spills
tables of whole robots the same way (a bag, ingested one robot at a time:
docs/decisions.md, "Streaming bags").
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType
from typing import NamedTuple

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from aapd_tools.errors import TelemetryError
from aapd_tools.pointers import parquet_error
from aapd_tools.telemetry import COLUMNS, _from_arrow, grid_index, validate

__all__ = ["CHUNK_SAMPLES", "POSITIONS", "VALUE_COLUMNS", "Chunk", "TelemetryChunks"]

#: Grid points per chunk (10 minutes at 6 Hz); results do not depend on it.
CHUNK_SAMPLES = 3600
#: Rows per record batch of the first pass.
BATCH_ROWS = 65_536
#: The value columns whose per-robot data the model's decisions need.
VALUE_COLUMNS: tuple[str, ...] = ("v", "omega", "power", "gamma")
#: The columns kept per chunk (what the model reads).
KEPT: tuple[str, ...] = ("t_ns", *VALUE_COLUMNS, "moving", "d_l", "d_r", "d_s")
#: Kept too when the model's suppression scope is local (the positions it needs).
POSITIONS: tuple[str, ...] = ("x", "y")


class Chunk(NamedTuple):
    """Grid points [k_start, k_stop) and the rows on them, sorted by (robot, t_ns)."""

    k_start: int
    k_stop: int
    table: pd.DataFrame  # robot (categorical over all robots) + the kept columns


class TelemetryChunks:
    """A telemetry Parquet file, validated and spilled into time chunks (module docstring).

    Attributes:
        path: the file.
        meta: its ``aapd.*`` metadata.
        robots: robot ids, sorted (the file's order).
        k_first, k_last: the first and last grid index of any row.
        t_first, t_last: the first and last ``t_ns`` of any row.
        has_data: column -> [robot] bool, any finite value.
        first: column -> [robot] the first finite value (NaN if none).
        n_rows: rows in the file.
    """

    def __init__(self, path: Path, chunk_samples: int, positions: bool = False) -> None:
        self.path = path
        self.chunk_samples = int(chunk_samples)
        self.kept = KEPT + (POSITIONS if positions else ())
        self.meta: dict[str, str] = {}
        self.robots: list[str] = []
        self.k_first = 0
        self.k_last = -1
        self.t_first = 0
        self.t_last = -1
        self.has_data: dict[str, np.ndarray] = {}
        self.first: dict[str, np.ndarray] = {}
        self.n_rows = 0
        self._dir = Path(tempfile.mkdtemp(prefix="aapd-chunks-"))
        self._files: dict[int, Path] = {}
        self._has, self._first, self._last = {}, {}, None  # filled by the rows
        self._kmin, self._kmax = np.iinfo(np.int64).max, np.iinfo(np.int64).min
        self._tmin, self._tmax = self._kmin, self._kmax

    @classmethod
    def open(
        cls, path: Path | str, *, chunk_samples: int = CHUNK_SAMPLES, positions: bool = False
    ) -> TelemetryChunks:
        """Read and spill ``path`` (module docstring); close it (or use ``with``) after.
        ``positions`` keeps "x", "y" too (a local suppression scope needs them).

        Raises:
            TelemetryError: not a readable Parquet file, or it breaks the contract.
        """
        self = cls(Path(path), chunk_samples, positions)
        try:
            self._spill()
        except BaseException:
            self.close()
            raise
        return self

    def __enter__(self) -> TelemetryChunks:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Remove the spilled chunks."""
        shutil.rmtree(self._dir, ignore_errors=True)

    def _spill(self) -> None:
        try:
            pf = pq.ParquetFile(self.path)
            md = pf.schema_arrow.metadata or {}
            batches = pf.iter_batches(batch_size=BATCH_ROWS)
            self.meta = {k.decode(): v.decode() for k, v in md.items() if k.startswith(b"aapd.")}
            self._fill(self._frame(pa.Table.from_batches([b])) for b in batches)
        except (OSError, pa.ArrowException) as err:
            msg = parquet_error(self.path, err)
            raise TelemetryError(msg) from err

    @classmethod
    def from_tables(
        cls, tables: Iterable[pd.DataFrame], name: Path | str, meta: dict[str, str], *,
        chunk_samples: int = CHUNK_SAMPLES, positions: bool = False,
    ) -> TelemetryChunks:  # fmt: skip
        """Spill telemetry tables of whole robots, in robot order (one robot at a time
        from a bag, `aapd_tools.ingest.core.IngestRun`), as `open` spills a file;
        ``name`` names the recording in errors, ``meta`` is its metadata."""
        self = cls(Path(name), chunk_samples, positions)
        self.meta = dict(meta)
        try:
            self._fill(tables)
        except BaseException:
            self.close()
            raise
        return self

    def _seal(self) -> None:
        """The whole-recording facts, once every row is spilled."""
        if self.n_rows:
            self.k_first, self.k_last = int(self._kmin), int(self._kmax)
            self.t_first, self.t_last = int(self._tmin), int(self._tmax)
        for col in VALUE_COLUMNS:
            n = len(self.robots)
            self.has_data[col] = np.array(self._has.get(col, [False] * n)[:n], dtype=bool)
            self.first[col] = np.array(self._first.get(col, [np.nan] * n)[:n], dtype=np.float64)

    _has: dict[str, list[bool]]
    _first: dict[str, list[float]]
    _kmin: int
    _kmax: int
    _tmin: int
    _tmax: int
    _last: tuple[str, int] | None

    def _fill(self, tables: Iterable[pd.DataFrame]) -> None:
        """Check each table, update the whole-recording facts, spill its rows by chunk;
        then the facts that need every row (`_seal`)."""
        writers: dict[int, pa.ipc.RecordBatchStreamWriter] = {}
        try:
            for df in tables:
                self._check(df)
                self._take_df(df, writers)
        finally:
            for w in writers.values():
                w.close()
        self._seal()

    def _frame(self, table: pa.Table) -> pd.DataFrame:
        """One batch of the file as a telemetry table."""
        try:
            return _from_arrow(table, COLUMNS)
        except TelemetryError as err:
            msg = f"{self.path}: not a telemetry table: {err}"
            raise TelemetryError(msg) from err

    def _check(self, df: pd.DataFrame) -> None:
        try:
            validate(df)
        except TelemetryError as err:
            msg = f"{self.path}: not a telemetry table: {err}"
            raise TelemetryError(msg) from err

    def _take_df(
        self, df: pd.DataFrame, writers: dict[int, pa.ipc.RecordBatchStreamWriter]
    ) -> None:
        if len(df) == 0:
            return
        names = np.asarray(df["robot"].cat.categories, dtype=object)[df["robot"].cat.codes]
        t = df["t_ns"].to_numpy()
        self._check_order(str(names[0]), int(t[0]))
        self._last = (str(names[-1]), int(t[-1]))
        starts = np.flatnonzero(np.r_[True, names[1:] != names[:-1]])
        for s in starts:
            if not self.robots or self.robots[-1] != names[s]:
                self.robots.append(str(names[s]))
        index = {r: i for i, r in enumerate(self.robots)}
        codes = np.array([index[str(n)] for n in names[starts]], dtype=np.int32)
        bounds = np.r_[starts, len(df)]  # each robot's rows (validated: one run each)
        for col in VALUE_COLUMNS:
            has, first = self._has.setdefault(col, []), self._first.setdefault(col, [])
            while len(has) < len(self.robots):
                has.append(False)
                first.append(np.nan)
            vals = df[col].to_numpy(dtype=np.float64, na_value=np.nan)
            for j, i in enumerate(codes):
                if not has[i]:
                    seg = vals[bounds[j] : bounds[j + 1]]
                    ok = np.flatnonzero(np.isfinite(seg))
                    if ok.size:
                        has[i] = True
                        first[i] = float(seg[ok[0]])
        codes = np.repeat(codes, np.diff(bounds))
        k = grid_index(t)
        self._kmin, self._kmax = min(self._kmin, int(k.min())), max(self._kmax, int(k.max()))
        self._tmin, self._tmax = min(self._tmin, int(t.min())), max(self._tmax, int(t.max()))
        self.n_rows += len(df)
        cols = {"robot": pa.array(codes)} | {
            c: pa.array(df[c].to_numpy(dtype=np.float64, na_value=np.nan))
            if c not in ("t_ns", "moving")
            else pa.array(df[c].to_numpy())
            for c in self.kept
        }
        part = pa.table(cols)
        bucket = k // self.chunk_samples
        for b in np.unique(bucket):
            b = int(b)
            if b not in writers:
                self._files[b] = self._dir / f"{b}.arrows"
                writers[b] = pa.ipc.new_stream(str(self._files[b]), part.schema)
            writers[b].write_table(part.filter(pa.array(bucket == b)))

    def _check_order(self, robot: str, t_ns: int) -> None:
        """The rows continue the previous batch's order (robot, then strictly later t)."""
        if self._last is None:
            return
        last_robot, last_t = self._last
        if robot == last_robot and t_ns <= last_t:
            msg = "telemetry: column 't_ns' must increase strictly within each robot"
        elif robot != last_robot and (robot < last_robot or robot in self.robots):
            msg = "telemetry: column 'robot' must be sorted (rows ordered by robot, then t_ns)"
        else:
            return
        msg = f"{self.path}: not a telemetry table: {msg}"
        raise TelemetryError(msg)

    def chunks(self) -> Iterator[Chunk]:
        """The chunks holding rows, in time order, each over its own grid range (gaps
        inside included). A chunk without rows is skipped: a grid point where every
        robot is absent computes nothing (the in-memory pass leaves such points out:
        docs/decisions.md, "Clocks"), and a recording whose clock jumps by years would
        otherwise be millions of empty chunks (docs/decisions.md, "Streaming bags")."""
        if self.n_rows == 0:
            return
        c = self.chunk_samples
        cats = pd.Index(self.robots, dtype=object)
        for b in sorted(self._files):
            lo, hi = max(b * c, self.k_first), min((b + 1) * c, self.k_last + 1)
            with pa.OSFile(str(self._files[b]), "rb") as src:
                tbl = pa.ipc.open_stream(src).read_all()
            data = {k: tbl.column(k).to_numpy() for k in tbl.column_names}
            order = np.lexsort((data["t_ns"], data["robot"]))
            out = {k: v[order] for k, v in data.items()}
            out["robot"] = pd.Categorical.from_codes(out["robot"], categories=cats)
            yield Chunk(lo, hi, pd.DataFrame(out, copy=False))

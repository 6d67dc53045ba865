"""The offline pass over a long recording, in time chunks: memory bounded by the swarm.

`stream_detection` is `aapd_tools.model.detect.run_detection` (without candidates) fed
chunk by chunk from a `ChunkSource` (`aapd_tools.telemetry_chunks.TelemetryChunks` reads
a telemetry Parquet file so). The detections table it produces is identical, row for
row, to the in-memory pass (tests/model/test_stream.py):

- the channel plan comes from the source's whole-recording facts (which columns hold
  data per robot), the same decision `plan_channels` makes on the whole table;
- each chunk is placed on the 6 Hz grid over its own grid range (gaps included), and
  the value hold carries over: the value before a chunk is the previous chunk's last
  (before a robot's first finite value: that value, as `fill_hold` back-fills);
- one `Monitor` consumes the chunks through `Monitor.feed` (a block split anywhere
  gives the same computations);
- the timeline rows of a chunk hold the latest earlier computation of each robot and
  channel until the chunk's first; they are spilled per robot to Arrow IPC streams in
  a temporary folder, and at the end each robot's rows (both channels) are assembled,
  sorted (robot, channel, t_ns) and handed to ``write`` one robot at a time (or a few
  consecutive robots at once, ``rows_per_write``).

Peak memory: one chunk of telemetry and its computations, the monitor, and one robot's
timeline (or ``rows_per_write`` rows) at the end (docs/decisions.md, "Streaming long recordings").
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd
import pyarrow as pa

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import (
    ChannelPlan,
    _samples,
    assemble_timeline,
    plan_from_data,
    timeline_parts,
)
from aapd_tools.model.monitor import Computation, Monitor
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.severity import severity_of
from aapd_tools.vocab import Channel, Engine

__all__ = ["ChunkSource", "stream_detection"]


class ChunkSource(Protocol):
    """A recording in time chunks (see `aapd_tools.telemetry_chunks.TelemetryChunks`)."""

    robots: list[str]
    has_data: dict[str, np.ndarray]
    first: dict[str, np.ndarray]
    n_rows: int

    def chunks(self) -> Iterable[tuple[int, int, pd.DataFrame]]: ...


#: Spilled columns of one robot's timeline rows (everything but ``run``).
_SPILL = (
    "robot", "channel", "t_ns", "computed", "detected", "onset", "n_populations",
    "population_id", "x", "d_est", "_diag", "d_true", "d_l", "d_r", "d_s",
)  # fmt: skip

_Window = tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]


def _severity(
    comps: Sequence[Computation], robots: Sequence[str], chunk: _Window,
    tail: _Window | None, config: ModelConfig, est: dict[tuple[str, str, int], float],
) -> _Window:  # fmt: skip
    """Add the chunk's detected computations' d_est to ``est``; return the new tail.

    `severity_of` reads the |W| grid points up to each computation, on the grid of
    points where some robot has a row (the in-memory grid, `_dense`): the chunk's
    points with a row, after the previous chunks' last |W| such points (``tail``).
    """
    times, samples, present = chunk
    keep = present.any(axis=1)
    cols = ("v", "omega", "gamma", "moving")
    t, s, p = times[keep], {c: samples[c][keep] for c in cols}, present[keep]
    if tail is not None:
        t = np.concatenate([tail[0], t])
        s = {c: np.concatenate([tail[1][c], s[c]]) for c in cols}
        p = np.concatenate([tail[2], p])
    est.update(severity_of(comps, robots, t, s, p, config))
    n = config.window_len
    return t[-n:], {c: v[-n:] for c, v in s.items()}, p[-n:]


def stream_detection(
    source: ChunkSource,
    write: Callable[[pd.DataFrame], None],
    config: ModelConfig | None = None,
    repertoire: Repertoire | None = None,
    channels: Sequence[str] = (Channel.motor.value, Channel.sensor.value),
    run: str = "run",
    *,
    engine: str = Engine.numba,
    rows_per_write: int = 0,
) -> ChannelPlan:
    """Run the monitor over ``source`` chunk by chunk; ``write`` each robot's timeline.

    Args:
        source: the recording (validated telemetry, robots sorted).
        write: called with the detections rows (both channels) of whole robots, in
            robot order; their concatenation is `run_detection`'s timeline.
        config, repertoire, channels, run, engine: as `run_detection`.
        rows_per_write: each ``write`` gets consecutive robots until their rows reach
            this many (one table assembled for all of them: fewer, larger pieces cost
            less per row); 0: one robot per ``write``.

    Returns:
        The channel plan.

    Raises:
        ModelError: as `run_detection` (an empty recording, fewer than 2 robots, no
            channel can run, off-grid samples).
    """
    config = config or ModelConfig()
    if source.n_rows == 0:
        msg = "telemetry table is empty"
        raise ModelError(msg)
    robots = list(source.robots)
    plan = plan_from_data(robots, source.has_data, channels)
    for note in plan.notes:
        warnings.warn(note, ModelWarning, stacklevel=2)
    monitor = Monitor(
        robots, config=config, repertoire=repertoire, channels=plan.channels,
        dims=plan.dims, engine=engine,
    )  # fmt: skip
    for ch, out in plan.excluded.items():
        for r in out:
            monitor.exclude(r, ch)
    carry = {c: np.array(v, dtype=np.float64) for c, v in source.first.items()}
    held: dict[tuple[str, str], Computation] = {}
    est: dict[tuple[str, str, int], float] = {}
    tail: _Window | None = None
    folder = Path(tempfile.mkdtemp(prefix="aapd-timeline-"))
    try:
        spill = _Spill(folder, len(robots))
        try:
            for k_start, k_stop, table in source.chunks():
                scope = config.suppression_scope
                chunk = _samples(table, robots, (k_start, k_stop), carry, scope)
                comps = monitor.feed(*chunk)
                tail = _severity(comps, monitor.robots, chunk, tail, config, est)
                spill.add(timeline_parts(table, comps, plan.channels, robots, held, est))
        finally:
            spill.close()
        for group in spill.groups(rows_per_write):
            parts = spill.read(group[0])
            for i in group[1:]:
                for c, arrays in spill.read(i).items():
                    parts[c].extend(arrays)
            write(assemble_timeline(parts, run, robots, plan.channels))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return plan


class _Spill:
    """One Arrow IPC stream per robot of its timeline rows, in time order."""

    def __init__(self, folder: Path, n_robots: int) -> None:
        self.paths = [folder / f"{i}.arrows" for i in range(n_robots)]
        self.writers: dict[int, pa.ipc.RecordBatchStreamWriter] = {}
        self.rows = [0] * n_robots

    def add(self, parts: Mapping[str, list[np.ndarray]]) -> None:
        by_robot: dict[int, list[int]] = {}
        for j, codes in enumerate(parts["robot"]):
            if len(codes):
                by_robot.setdefault(int(codes[0]), []).append(j)
        for i, js in by_robot.items():
            tbl = pa.table({c: np.concatenate([parts[c][j] for j in js]) for c in _SPILL})
            if i not in self.writers:
                self.writers[i] = pa.ipc.new_stream(str(self.paths[i]), tbl.schema)
            self.writers[i].write_table(tbl)
            self.rows[i] += len(tbl)

    def close(self) -> None:
        for w in self.writers.values():
            w.close()

    def groups(self, rows: int) -> list[list[int]]:
        """The robots in order, in runs of consecutive robots until their rows reach
        ``rows`` (each alone: 0)."""
        out: list[list[int]] = []
        n = rows
        for i, k in enumerate(self.rows):
            if n >= rows:
                out.append([])
                n = 0
            out[-1].append(i)
            n += k
        return out

    def read(self, i: int) -> dict[str, list[np.ndarray]]:
        """Robot ``i``'s rows as `timeline_parts` (one array per column; none: empty)."""
        if i not in self.writers:
            return {c: [] for c in _SPILL}
        with pa.OSFile(str(self.paths[i]), "rb") as src:
            tbl = pa.ipc.open_stream(src).read_all()
        return {c: [tbl.column(c).to_numpy()] for c in _SPILL}

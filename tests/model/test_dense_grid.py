"""The model's grid holds the grid points with rows only (docs/decisions.md, "Clocks").

Absent robots do not advance, so a grid point where every robot is absent computes
nothing: leaving those points out must give the same timeline as the full min..max grid
(the reference below is the grid as it was before), and memory must follow the rows,
not the span of the clock.
"""

from __future__ import annotations

import sys
import tracemalloc
import warnings

import numpy as np
import pandas as pd
from synth import synthetic_table

from aapd_tools.model.detect import run_detection
from aapd_tools.telemetry import grid_index, grid_ns

det = sys.modules[run_detection.__module__]  # the module (the package re-exports `detect`)


def _full_grid(table: pd.DataFrame, robots: list[str], k_range: tuple[int, int] | None = None):
    """The dense grid over every point from the first to the last row (the old one)."""
    assert k_range is None  # the in-memory pass places the whole table
    codes = np.array([robots.index(str(r)) for r in table["robot"].astype(object)])
    k = grid_index(table["t_ns"].to_numpy())
    k0 = int(k.min())
    n_t = int(k.max()) - k0 + 1
    rowidx = np.full((n_t, len(robots)), -1, dtype=np.int64)
    rowidx[k - k0, codes] = np.arange(len(table))
    return grid_ns(np.arange(k0, k0 + n_t)), rowidx >= 0, rowidx


def _run(table: pd.DataFrame) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return det.run_detection(table, run="r").timeline


def test_skipping_empty_grid_points_changes_nothing(monkeypatch):
    table = synthetic_table(5, 400.0, seed=3, faulty=0, fault_at_s=80.0)
    t = table["t_ns"].to_numpy()
    hole = (t >= 150 * 10**9) & (t < 260 * 10**9)  # every robot absent for 110 s
    late = (table["robot"] == "tb3_04").to_numpy() & (t < 60 * 10**9)  # one joins late
    table = table[~hole & ~late].reset_index(drop=True)
    got = _run(table)
    monkeypatch.setattr(det, "_dense", _full_grid)
    want = _run(table)
    pd.testing.assert_frame_equal(got, want)
    assert got["computed"].sum() > 0 and got["onset"].sum() > 0


def test_a_clock_jump_costs_rows_not_span():
    table = synthetic_table(4, 120.0, seed=1, faulty=None)
    late = table["robot"].isin(["tb3_02", "tb3_03"]).to_numpy()
    table.loc[late, "t_ns"] += grid_ns(6 * 3600 * 24 * 365 * 20)  # 20 years later
    table = table.sort_values(["robot", "t_ns"], kind="stable").reset_index(drop=True)
    tracemalloc.start()
    times, present, _ = det._dense(table, sorted(table["robot"].astype(str).unique()))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(times) == 2 * 720 and present.sum() == len(table)
    assert peak < 5 * 2**20  # the full grid would be 3.8e9 points × 4 robots

"""Synthetic telemetry tables for model tests (no simulator): smoothed random walks."""

from __future__ import annotations

import numpy as np
import pandas as pd
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from aapd_tools.telemetry import COLUMNS, grid_ns

__all__ = ["streamed_matches_in_memory", "synthetic_table", "timeline_case"]


def synthetic_table(
    n_robots: int = 10,
    seconds: float = 300.0,
    *,
    seed: int = 0,
    faulty: int | None = 0,
    fault_at_s: float = 60.0,
    power: bool = True,
    gamma: bool = True,
) -> pd.DataFrame:
    """A telemetry table of ``n_robots`` driving smoothed random walks at 6 Hz.

    Robot ``faulty`` (None: none) slows to a crawl and turns from ``fault_at_s`` on, with
    its sensor range (γ) shrinking; ground truth d_* falls to 0.3 then.
    """
    rng = np.random.default_rng(seed)
    n_t = int(seconds * 6)
    t = grid_ns(np.arange(n_t))
    v = 0.2 + 0.02 * rng.standard_normal((n_robots, n_t))
    turn = rng.random((n_robots, n_t)) < 0.05
    omega = np.where(turn, 1.5, 0.0) + 0.1 * rng.standard_normal((n_robots, n_t))
    pw = 0.002 + 0.0002 * rng.standard_normal((n_robots, n_t))
    gam = np.full((n_robots, n_t), 4.0)
    near = rng.random((n_robots, n_t)) < 0.05
    gam[near] = 1.0 + rng.random(near.sum())
    d = np.ones((n_robots, n_t))
    ds = np.ones((n_robots, n_t))
    if faulty is not None:
        f = np.arange(n_t) >= fault_at_s * 6
        v[faulty, f] = 0.05 + 0.01 * rng.standard_normal(f.sum())
        omega[faulty, f] = 0.8 + 0.05 * rng.standard_normal(f.sum())
        pw[faulty, f] = 0.0008
        gam[faulty, f] = 2.0 + 0.1 * rng.standard_normal(f.sum())
        d[faulty, f] = 0.3
        ds[faulty, f] = 0.3
    names = [f"tb3_{i:02d}" for i in range(n_robots)]
    data = {
        "t_ns": np.tile(t, n_robots),
        "robot": pd.Categorical(np.repeat(names, n_t), categories=pd.Index(names, dtype=object)),
        "x": np.zeros(n_robots * n_t),
        "y": np.zeros(n_robots * n_t),
        "theta": np.zeros(n_robots * n_t),
        "v": v.ravel(),
        "omega": omega.ravel(),
        "power": pw.ravel() if power else np.full(n_robots * n_t, np.nan),
        "gamma": gam.ravel() if gamma else np.full(n_robots * n_t, np.nan),
        "battery": np.ones(n_robots * n_t),
        "moving": np.ones(n_robots * n_t, dtype=bool),
        "d_l": d.ravel(),
        "d_r": d.ravel(),
        "d_s": ds.ravel(),
        "state": pd.Categorical(
            np.full(n_robots * n_t, "explore", dtype=object),
            categories=pd.Index(["explore"], dtype=object),
        ),
    }
    return pd.DataFrame(data)[[c.name for c in COLUMNS]]


_sizes = st.tuples(st.integers(1, 2), st.integers(1, 3), st.integers(2, 40))


def wide_samples(table, robots, *, first=None, moving=False):
    """(sample times, {column: time × robot array}) of ``table`` for `Monitor.feed`.

    The first ``first`` samples (all by default), robots in the order of ``robots``; with
    ``moving``, an all-True ``moving`` column too.
    """
    wide = {
        c: table.pivot(index="t_ns", columns="robot", values=c)[robots].to_numpy()[:first]
        for c in ("v", "omega", "power", "gamma")
    }
    if moving:
        wide["moving"] = np.ones_like(wide["v"], dtype=bool)
    return np.sort(table["t_ns"].unique())[:first], wide


@st.composite
def timeline_case(draw):
    """A random metrics case: d_true [run, robot, t] (NaN allowed), detected [same], the
    first computation, the computation period and d0 (shared by the metrics and
    earliness property tests)."""
    n_run, n_rob, n_t = draw(_sizes)
    shape = (n_run, n_rob, n_t)
    sev = draw(hnp.arrays(float, shape, elements=st.floats(0.0, 1.0) | st.just(float("nan"))))
    det = draw(hnp.arrays(bool, shape))
    first = draw(st.integers(0, n_t + 2))
    period = draw(st.integers(1, 10))
    d0 = draw(st.sampled_from([0.5, 0.75, 0.9]))
    return sev, det, first, period, d0


def streamed_matches_in_memory(inputs, tmp_path):
    """`detect_files` streamed and in memory on the same inputs write the same file,
    metadata, rows, summary, metrics and warnings; returns the streamed result and table."""
    from aapd_tools.model.timeline import read_timeline
    from aapd_tools.workflows.detect import detect_files

    res = detect_files(inputs, tmp_path / "streamed.parquet")
    ref = detect_files(inputs, tmp_path / "in-memory.parquet", stream=False)
    assert res.timeline is None and ref.timeline is not None  # streamed / in memory
    got, meta = read_timeline(tmp_path / "streamed.parquet")
    want, ref_meta = read_timeline(tmp_path / "in-memory.parquet")
    pd.testing.assert_frame_equal(got, want)
    assert meta == ref_meta
    assert res.rows == ref.rows == len(want)
    assert res.robots == ref.robots and res.metrics == ref.metrics
    assert res.warnings == ref.warnings
    assert res.metrics is not None and res.metrics["motor"]["tp_onsets"] > 0
    return res, got

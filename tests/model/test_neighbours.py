"""suppression_scope: local suppression sums ("range", "nearest") vs the paper's "all"."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from synth import synthetic_table
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.errors import ConfigError, ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.monitor import Monitor
from aapd_tools.model.neighbours import suppressors
from aapd_tools.telemetry import write_table

runner = CliRunner()

# robots 0..5 on a line at x = 0, 1, 2, 4, 7, 7 (m); robot 5's position unknown
XY = np.array([[0, 0], [1, 0], [2, 0], [4, 0], [7, 0], [np.nan, np.nan]], dtype=float)
FULL = np.array([0, 1, 2, 3, 5])  # robot 4 has no full W
COMP = np.array([2, 4])


def _sets(mask: np.ndarray) -> list[list[int]]:
    return [FULL[row].tolist() for row in mask]


def test_range_hand_checked():
    cfg = ModelConfig(suppression_scope="range", comm_range_m=2.0)
    # robot 2: 0 (2 m, on the edge: in), 1 (1 m), 3 (2 m); robot 4: 3 is 3 m away
    assert _sets(suppressors(COMP, FULL, XY, cfg)) == [[0, 1, 3], []]
    cfg = ModelConfig(suppression_scope="range", comm_range_m=3.0)
    assert _sets(suppressors(COMP, FULL, XY, cfg)) == [[0, 1, 3], [3]]


def test_nearest_hand_checked():
    cfg = ModelConfig(suppression_scope="nearest", k_nearest=2)
    # robot 2: 1 at 1 m, then 0 and 3 tie at 2 m: the lower index wins; robot 4: 3, 2
    assert _sets(suppressors(COMP, FULL, XY, cfg)) == [[0, 1], [2, 3]]
    cfg = ModelConfig(suppression_scope="nearest", k_nearest=1)
    assert _sets(suppressors(COMP, FULL, XY, cfg)) == [[1], [3]]
    # more k than candidates: every other with a known position (not 5, not itself)
    cfg = ModelConfig(suppression_scope="nearest", k_nearest=50)
    assert _sets(suppressors(COMP, FULL, XY, cfg)) == [[0, 1, 3], [0, 1, 2, 3]]


def test_all_is_every_other_and_unknown_own_position_hears_nobody():
    assert _sets(suppressors(COMP, FULL, None, ModelConfig())) == [[0, 1, 3, 5], [0, 1, 2, 3, 5]]
    comp = np.array([5])
    for cfg in (
        ModelConfig(suppression_scope="range", comm_range_m=math.inf),
        ModelConfig(suppression_scope="nearest", k_nearest=3),
    ):
        assert not suppressors(comp, FULL, XY, cfg).any()
    with pytest.raises(ModelError, match="positions"):
        suppressors(COMP, FULL, None, ModelConfig(suppression_scope="range"))


def _moving_table(n: int, seconds: float, seed: int) -> pd.DataFrame:
    """`synthetic_table` with the robots wandering a 10 × 10 m arena (seeded)."""
    table = synthetic_table(n, seconds, seed=seed, fault_at_s=40.0)
    rng = np.random.default_rng(seed + 1000)
    n_t = len(table) // n
    start = rng.uniform(1, 9, (n, 1, 2))
    walk = np.cumsum(0.03 * rng.standard_normal((n, n_t, 2)), axis=1)
    xy = np.clip(start + walk, 0, 10).reshape(-1, 2)
    table["x"], table["y"] = xy[:, 0], xy[:, 1]
    return table


@pytest.fixture(scope="module")
def table():
    return _moving_table(10, 300.0, seed=7)


def _run(table: pd.DataFrame, **kw) -> tuple[pd.DataFrame, list]:
    """The timeline and each computation's (time, robot, channel, |X|, x of those > F)."""
    res = run_detection(table, ModelConfig(**kw), candidates=False)
    comps = [(c.t_ns, c.robot, c.channel, c.n_populations, [a.x for a in c.above])
             for c in res.computations]  # fmt: skip
    return res.timeline, comps


@pytest.fixture(scope="module")
def base(table):
    return _run(table)


def test_unbounded_variants_equal_the_default_exactly(table, base):
    assert base[0]["detected"].any()  # the comparison covers detections
    for kw in (
        {"suppression_scope": "range", "comm_range_m": math.inf},
        {"suppression_scope": "nearest", "k_nearest": 9},
    ):
        timeline, comps = _run(table, **kw)
        pd.testing.assert_frame_equal(timeline, base[0], check_exact=True)
        assert comps == base[1]


def test_a_twin_out_of_range_no_longer_suppresses():
    """Robots 0 and 1 fail alike; 1 is far away (9, 9), the healthy 2-5 are near 0."""
    table = synthetic_table(6, 300.0, seed=1, faulty=0, fault_at_s=0.0)
    n = len(table) // 6
    rng = np.random.default_rng(1)
    for c in ("v", "omega", "power", "gamma"):
        a = table[c].to_numpy().copy()
        a[n : 2 * n] = a[:n] * (1 + 0.02 * rng.standard_normal(n))
        table[c] = a
    table["x"] = np.repeat([0.0, 9.0, 0.5, 1.0, 1.5, 2.0], n)
    table["y"] = np.repeat([0.0, 9.0, 0.0, 0.0, 0.0, 0.0], n)

    def share(**kw):  # per robot: fraction of computations detected, and their count
        res = run_detection(table, ModelConfig(**kw), channels=("motor",), candidates=False)
        comps = pd.DataFrame([(c.robot, c.detected) for c in res.computations])
        return comps.groupby(0)[1].mean().to_dict(), comps[0].value_counts().to_dict()

    (glob, _), (loc, count) = share(), share(suppression_scope="range", comm_range_m=3.0)
    # globally the twins vouch for each other (the first computations stay clear) …
    assert glob["tb3_00"] <= 5 / 6 and glob["tb3_01"] <= 5 / 6
    assert loc["tb3_00"] == 1.0  # … locally robot 0 hears only healthy robots
    assert "tb3_01" not in count  # nobody in range: every computation deferred
    assert all(loc[f"tb3_0{i}"] == 0.0 for i in range(2, 6))


def test_isolated_robots_defer_every_computation():
    n, n_t = 4, 400
    mon = Monitor([f"r{i}" for i in range(n)],
                  config=ModelConfig(suppression_scope="range", comm_range_m=1.0))  # fmt: skip
    rng = np.random.default_rng(3)
    vals = {c: rng.uniform(0, 0.2, (n_t, n)) for c in ("v", "omega", "power", "gamma")}
    far = np.broadcast_to(np.arange(n) * 10.0, (n_t, n))  # 10 m apart: nobody in range
    t = np.arange(n_t, dtype=np.int64)
    assert mon.feed(t, {**vals, "x": far, "y": np.zeros((n_t, n))}) == []
    near = np.broadcast_to(np.arange(n) * 0.5, (n_t, n))  # robots 0-1, 1-2, 2-3 in range
    comps = mon.feed(t + n_t, {**vals, "x": near, "y": np.zeros((n_t, n))})
    assert sorted({c.robot for c in comps}) == ["r0", "r1", "r2", "r3"]
    with pytest.raises(ModelError, match="needed by suppression_scope = 'range'"):
        mon.feed(t + 2 * n_t, vals)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"suppression_scope": "local"}, "suppression_scope must be one of all, range, nearest"),
        ({"comm_range_m": 0.0}, "comm_range_m must be a number > 0"),
        ({"comm_range_m": float("nan")}, "comm_range_m must be a number > 0"),
        ({"comm_range_m": True}, "comm_range_m must be a number > 0"),
        ({"k_nearest": 0}, "k_nearest must be an integer >= 1"),
        ({"k_nearest": 2.5}, "k_nearest must be an integer >= 1"),
    ],
)
def test_bad_values_refused(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        ModelConfig.from_dict(kwargs)


def test_detect_config_toml(tmp_path):
    rec = write_table(_moving_table(6, 120.0, seed=2), tmp_path / "r.parquet")
    good = tmp_path / "good.toml"
    good.write_text('suppression_scope = "nearest"\nk_nearest = 3\n')
    r = runner.invoke(app, ["detect", str(rec), "--out", str(tmp_path / "d.parquet"),
                            "--config", str(good)])  # fmt: skip
    assert r.exit_code == 0, r.output
    bad = tmp_path / "bad.toml"
    bad.write_text('suppression_scope = "range"\ncomm_range_m = -1\n')
    r = runner.invoke(app, ["detect", str(rec), "--out", str(tmp_path / "e.parquet"),
                            "--config", str(bad)])  # fmt: skip
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and "comm_range_m must be a number > 0" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "e.parquet").exists()


def test_closed_loop_feeds_positions():
    from aapd_tools.reproduce.closed_loop import AapdPolicy
    from aapd_tools.sim.policy import Sample

    n, n_t = 5, 650
    rng = np.random.default_rng(4)
    v, om = 0.2 + 0.01 * rng.standard_normal((n_t, n)), 0.05 * rng.standard_normal((n_t, n))
    z, names = np.zeros(n), tuple(f"tb3_{i}" for i in range(n))

    def run(spread: float, **kw):
        pol = AapdPolicy(n, config=ModelConfig(**kw), channels=("motor",))
        for k in range(n_t):
            s = Sample(
                t_ns=k * 10**9 // 6, k=k, robots=names, x=np.arange(n) * spread, y=z,
                theta=z, v=v[k], omega=om[k], power=z + 1 / 300, gamma=z + 4.0,
                battery=z + 1, moving=z == 0, d_l=z + 1, d_r=z + 1, d_s=z + 1,
                state=np.zeros(n, np.int8), recalled=np.zeros(n, bool), lost=np.zeros(n, bool),
            )  # fmt: skip
            pol.decide(s.t_ns, s)
        pol._flush()
        snap = pol.monitors["motor"].snapshot("motor")
        return pol.monitors["motor"].next_computation("motor").since.tolist(), [
            x.tolist() for x in snap.xs
        ]

    base = run(1.0)
    assert run(1.0, suppression_scope="range", comm_range_m=10.0) == base
    since, _ = run(5.0, suppression_scope="range", comm_range_m=1.0)  # nobody in range
    assert since != base[0] and min(since) >= 300  # every computation deferred

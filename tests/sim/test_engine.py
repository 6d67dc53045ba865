"""Simulator behaviour: kinematics, arenas, avoidance, foraging, LPF, faults, γ, seeds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aapd_tools.sim import (
    SimResult,
    make_arena,
    simulate,
)
from aapd_tools.sim.models import RobotModel, wheel_speed
from aapd_tools.telemetry import grid_ns, validate, validate_events

M = RobotModel()
DT = 1 / 6


def _arrays(res: SimResult, column: str) -> np.ndarray:
    """A telemetry column as [robot (table order), step]."""
    tel = res.telemetry
    n = tel["robot"].nunique()
    return tel[column].to_numpy().reshape(n, -1)


def _by_index(res: SimResult, column: str) -> np.ndarray:
    """A telemetry column as [robot index, step] (tb3_0, tb3_1, …)."""
    tel = res.telemetry
    out = {}
    for name, g in tel.groupby("robot", observed=True, sort=False):
        out[int(str(name).split("_")[1])] = g[column].to_numpy()
    return np.stack([out[i] for i in range(len(out))])


@pytest.fixture(scope="module")
def healthy10() -> SimResult:
    """A healthy N = 10 GPF swarm, 300 s, P = 1 (no degradation, no maintenance)."""
    over = {"maintenance": "none", "degradation_prob": "0", "healthy_range": "1"}
    return simulate("foraging", seed=11, duration_s=300, overrides=over)[0]


@pytest.fixture(scope="module")
def constrained() -> SimResult:
    over = {"arena": "constrained", "maintenance": "none", "degradation_prob": "0"}
    return simulate("foraging", seed=12, duration_s=300, overrides=over)[0]


def test_tables_follow_the_contract(healthy10: SimResult) -> None:
    tel, ev = healthy10.telemetry, healthy10.events
    validate(tel)
    validate_events(ev)
    assert list(tel["robot"].cat.categories) == sorted(f"tb3_{i}" for i in range(10))
    steps = 300 * 6
    assert len(tel) == 10 * steps
    first = tel[tel["robot"] == "tb3_0"]["t_ns"].to_numpy()
    np.testing.assert_array_equal(first, grid_ns(np.arange(steps)))
    assert np.isinf(tel["battery"]).sum() == 0 and tel["battery"].max() == 1.0
    x, y = tel["x"].to_numpy(), tel["y"].to_numpy()  # inside the enclosure, body and all
    assert x.min() >= M.radius_m and x.max() <= 10 - M.radius_m
    assert y.min() >= M.radius_m and y.max() <= 10 - M.radius_m
    assert healthy10.meta["scenario"] == "foraging" and healthy10.meta["seed"] == 11
    assert healthy10.meta["params"]["robots"] == 10


def test_healthy_robot_drives_straight_at_v_max() -> None:
    # one robot from (5, 2) facing the nest at (5, 8): 20 s of straight driving
    over = {"degrading_range": "1", "degradation_prob": "0"}
    res = simulate("training", robots=1, duration_s=20, overrides=over)[0]
    x, y = _arrays(res, "x")[0], _arrays(res, "y")[0]
    path = np.hypot(np.diff(x), np.diff(y)).sum()
    expected = float(wheel_speed(np.array(1.0), M)) * (len(x) - 1) * DT  # 0.2185 m/s
    assert path == pytest.approx(expected, rel=0.02)
    assert np.hypot(x[-1] - x[0], y[-1] - y[0]) > 0.97 * expected
    v = _arrays(res, "v")[0]
    assert v.mean() == pytest.approx(0.2185, rel=0.01)
    assert v.std() / v.mean() == pytest.approx(0.05 / np.sqrt(2), rel=0.25)  # two wheels
    # ΔP of a straight healthy robot: (0.2 + 0.8·0.75)/300
    assert _arrays(res, "power")[0].mean() == pytest.approx(0.8003 / 300, rel=0.01)
    assert (_arrays(res, "gamma")[0] == M.r_max).all()  # alone: γ = r_max


def test_robots_stay_in_the_arena_and_out_of_walls(constrained: SimResult) -> None:
    arena = make_arena("constrained")
    tel = constrained.telemetry
    x, y = tel["x"].to_numpy(), tel["y"].to_numpy()
    assert not arena.in_wall(x, y, margin=M.radius_m - 1e-9).any()
    # inside the corridor band, x lies in a corridor
    band = (y > 2.5) & (y < 7.5)
    in_corridor = np.zeros_like(band)
    for c in (2.0, 5.0, 8.0):
        in_corridor |= np.abs(x - c) <= 1.0
    assert in_corridor[band].all()
    # no jumps: a robot moves at most v_max (+ noise) per sample, so it cannot tunnel
    xs, ys = _arrays(constrained, "x"), _arrays(constrained, "y")
    assert np.hypot(np.diff(xs), np.diff(ys)).max() < 1.25 * M.v_max * DT
    # robots do use the corridors to reach the nests
    assert band.mean() > 0.2
    assert (constrained.events["kind"] == "deposited").sum() >= 10


def test_robots_keep_apart(healthy10: SimResult, constrained: SimResult) -> None:
    for res in (healthy10, constrained):
        xs, ys = _by_index(res, "x"), _by_index(res, "y")  # [robot, step]
        d = np.hypot(xs[:, None] - xs[None], ys[:, None] - ys[None])  # [i, j, step]
        n = len(xs)
        d[np.arange(n), np.arange(n)] = np.inf
        nearest = d.min(axis=1)  # [robot, step]
        assert nearest.min() >= 2 * M.radius_m - 0.02  # bodies never overlap
        # ≥ the avoidance distance (0.5 m) from the nearest robot most of the time
        assert (nearest >= 0.5).mean() > 0.75  # ≈ 0.84 empty, 0.95 constrained
        assert (nearest >= 0.3).mean() > 0.95
        pairs = d[np.triu_indices(n, 1)]
        assert (pairs >= 0.6).mean() > 0.95


def test_healthy_swarm_collects_and_degraded_swarm_collects_fewer(
    healthy10: SimResult,
) -> None:
    healthy = (healthy10.events["kind"] == "deposited").sum()
    assert healthy >= 25  # ≈ 40 in 5 min
    over = {"maintenance": "none", "degradation_prob": "0", "degrading_range": "0.35,0.35"}
    weak = simulate("foraging", seed=11, duration_s=300, overrides=over)[0]
    weak_n = (weak.events["kind"] == "deposited").sum()
    assert weak_n < 0.5 * healthy
    assert _arrays(weak, "v").max() < 0.06  # 0.22/(1+e^1.5) = 0.041 m/s + noise
    # every deposit follows a collection by the same robot
    ev = healthy10.events
    for robot, g in ev.groupby("robot", observed=True):
        kinds = [k for k in g["kind"] if k in ("collected", "deposited")]
        assert all(a == "collected" for a in kinds[::2]), robot
        assert all(b == "deposited" for b in kinds[1::2]), robot


def _networked(x: np.ndarray, y: np.ndarray, link: float) -> np.ndarray:
    """Reference chain at one sample: base edge (y = 2) is the root, links ≤ ``link``."""
    net = y - 2.0 <= link
    d = np.hypot(x[:, None] - x[None], y[:, None] - y[None])
    np.fill_diagonal(d, np.inf)
    while True:
        new = net | ((d <= link) & net[:, None]).any(axis=0)
        if (new == net).all():
            return net
        net = new


def test_lpf_robots_out_of_network_wait() -> None:
    over = {
        "algorithm": "LPF",
        "maintenance": "none",
        "degradation_prob": "0",
        "degrading_range": "1",
        "p_max": "inf",
    }
    res = simulate("foraging", robots=5, seed=3, duration_s=300, overrides=over)[0]
    xs, ys = _by_index(res, "x"), _by_index(res, "y")
    state = _by_index(res, "state")
    waiting = state == "wait"
    assert waiting.mean() > 0.02  # out-of-network robots do occur
    # Chain links use the noisy sensing range r = 4 m ± 5 %; the move test is 3 m. Where
    # no distance lies in (3, 5) m (r is within ±5σ of 4 m), acting ⇔ a 3 m chain exists.
    checked = 0
    for k in range(xs.shape[1]):
        x, y = xs[:, k], ys[:, k]
        d = np.hypot(x[:, None] - x[None], y[:, None] - y[None])[np.triu_indices(len(x), 1)]
        near = np.concatenate([d, y - 2.0])
        if ((near > 2.999) & (near < 5.001)).any():
            continue
        checked += 1
        np.testing.assert_array_equal(waiting[:, k], ~_networked(x, y, 3.0), f"sample {k}")
    assert checked > 30
    moving = _by_index(res, "moving")
    v = _by_index(res, "v")
    assert not moving[waiting].any()
    assert (v[waiting] == 0).all()


def test_degradation_rate_matches_probability() -> None:
    over = {"degradation_prob": "0.1", "channel": "motor", "degrading_range": "1"}
    res = simulate("multi-degrading", robots=10, duration_s=300, overrides=over)[0]
    # n_degrading = 3 robots; drops on d_l, d_r only, 0.01 each with p = 0.1 per second
    dl, dr, ds = (_by_index(res, c) for c in ("d_l", "d_r", "d_s"))
    drops = np.concatenate([(1 - dl[:3, -1]) / 0.01, (1 - dr[:3, -1]) / 0.01])
    n_sec = 299  # drops applied at t = 1 … 299 s before the last sample
    mean, sd = 0.1 * n_sec, np.sqrt(n_sec * 0.1 * 0.9) / np.sqrt(len(drops))
    assert abs(drops.mean() - mean) < 4 * sd
    np.testing.assert_allclose(drops, np.round(drops), atol=1e-6)  # steps of 0.01
    assert (ds[:3] == ds[:3, :1]).all()  # the sensor does not degrade
    assert (dl[3:] == dl[3:, :1]).all()  # the healthy robots are static
    lo, hi = 0.75, 1.0
    assert ((dl[3:, 0] > lo) & (dl[3:, 0] <= hi)).all()
    # per-robot probabilities drawn once from U(lo, hi): rates differ between robots
    many = simulate("foraging", robots=10, duration_s=600, overrides={"maintenance": "none"})[0]
    rate = (1 - _by_index(many, "d_s")[:, -1]) / 0.01 / 599
    assert 0.0 < rate.min() and rate.max() < 0.2
    assert rate.std() > 0.02  # independent draws in [1 %, 15 %]


def test_gamma_is_r_max_for_healthy_swarm_and_drops_for_low_sensor() -> None:
    over = {"healthy_range": "1", "degrading_range": "1", "degradation_prob": "0"}
    res = simulate("training", seed=5, duration_s=150, overrides=over)[0]
    g = _by_index(res, "gamma")
    assert np.median(g) == M.r_max
    assert (g > 0.7 * M.r_max).all()  # only noise asymmetries near 4 m
    over = {"healthy_range": "1", "degrading_range": "0.25,0.25", "degradation_prob": "0"}
    low = simulate("training", seed=5, duration_s=150, overrides=over)[0]
    g = _by_index(low, "gamma")
    # robot 0 senses 2 m, the others 4 m: it is sensed without sensing back
    assert (g[0] < M.r_max).mean() > 0.3
    assert g[0].mean() < g[1:].mean() - 0.5
    assert (g[1:] == M.r_max).mean() > 0.9


def test_same_seed_same_arrays_and_seed_matters() -> None:
    a = simulate("single-degrading", seed=7, duration_s=60)[0]
    b = simulate("single-degrading", seed=7, duration_s=60)[0]
    c = simulate("single-degrading", seed=8, duration_s=60)[0]
    pd.testing.assert_frame_equal(a.telemetry, b.telemetry)
    pd.testing.assert_frame_equal(a.events, b.events)
    assert not np.array_equal(a.telemetry["x"].to_numpy(), c.telemetry["x"].to_numpy())


def test_replicate_does_not_depend_on_its_batch() -> None:
    batch = simulate("foraging", seed=4, replicates=3, duration_s=60)
    alone = simulate("foraging", seed=4, replicates=1, first_replicate=1, duration_s=60)[0]
    single = simulate("foraging", seed=4, replicates=3, duration_s=60, batch_size=1)
    pd.testing.assert_frame_equal(batch[1].telemetry, alone.telemetry)
    pd.testing.assert_frame_equal(batch[1].events, alone.events)
    for x, y in zip(batch, single, strict=True):
        pd.testing.assert_frame_equal(x.telemetry, y.telemetry)
    assert batch[1].meta["replicate"] == 1 and alone.meta["replicate"] == 1
    assert not np.array_equal(batch[0].telemetry["x"], batch[1].telemetry["x"])


@pytest.mark.parametrize(
    "over",
    [
        {},
        {"algorithm": "LPF", "arena": "constrained"},
        {"range_noise": "per-robot", "maintenance": "oracle-instant", "d0": "0.97"},
        # the labelled simulator options (tests/sim/test_wheel_lag.py, test_avoid_escape.py)
        {"wheel_lag_s": "0.5"},
        {"noise_period_s": "1.0", "algorithm": "LPF"},
        {"wheel_lag_s": "0.3", "noise_period_s": "1.0", "range_noise": "per-robot"},
        {"avoid_mode": "basic"},
        {"avoid_mode": "escape", "algorithm": "LPF", "avoid_exit_cone_deg": "100"},
        {"battery_rule": "range", "p_max": "1"},
        {"degradation_period_s": "0.1666667", "maintenance": "oracle-instant"},
    ],
)
def test_numba_step_equals_numpy_reference(over: dict[str, str]) -> None:
    kw = {"robots": 8, "duration_s": 40, "replicates": 2, "overrides": over}
    fast = simulate("foraging", engine="numba", **kw)
    ref = simulate("foraging", engine="numpy", **kw)
    for a, b in zip(fast, ref, strict=True):
        pd.testing.assert_frame_equal(a.telemetry, b.telemetry, check_exact=False, atol=1e-9)
        pd.testing.assert_frame_equal(a.events, b.events)
    assert len(fast[0].events) > 0


def test_unknown_engine() -> None:
    from aapd_tools.errors import SimError

    with pytest.raises(SimError, match="engine"):
        simulate("training", duration_s=1, engine="fortran")


def test_numba_kernel_constants_snapshot_is_current() -> None:
    """The kernel's cache is keyed on its own file: the snapshot must track what it compiles in."""
    from aapd_tools.sim import step_numba

    assert step_numba._live_constants() == step_numba._COMPILED_AGAINST

"""Calibration options of the simulator: wheel lag (wheel_lag_s) and held noise (noise_period_s)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from aapd_tools.sim import simulate
from aapd_tools.sim.scenario import ScenarioError, get_scenario

DT = 1 / 6


def _by_robot(tel: pd.DataFrame, column: str) -> np.ndarray:
    """A column as [robot, step] (table is sorted by robot, then time)."""
    n = tel["robot"].nunique()
    return tel[column].to_numpy(dtype=float).reshape(n, -1)


def test_options_off_are_todays_behaviour() -> None:
    kw = {"robots": 5, "duration_s": 30, "replicates": 1}
    base = simulate("single-degrading", **kw)[0]
    zero = {"wheel_lag_s": 0.0, "noise_period_s": 0.0}
    off = simulate("single-degrading", overrides=zero, **kw)[0]
    pd.testing.assert_frame_equal(base.telemetry, off.telemetry)
    pd.testing.assert_frame_equal(base.events, off.events)


def test_wheel_lag_starts_at_rest_and_smooths_speed() -> None:
    tau = 0.5
    kw = {"robots": 10, "duration_s": 120, "replicates": 1, "seed": 4}
    base = simulate("single-degrading", **kw)[0].telemetry
    lag = simulate("single-degrading", overrides={"wheel_lag_s": tau}, **kw)[0].telemetry
    v0, v1 = _by_robot(base, "v"), _by_robot(lag, "v")
    alpha = 1 - math.exp(-DT / tau)
    # sample 0: every robot drives straight from rest: the lag covers α of the way
    np.testing.assert_allclose(v1[:, 0], alpha * v0[:, 0], rtol=1e-12)
    # sample-to-sample jitter of v shrinks (noise filtered by the wheel's inertia)
    j0 = np.median(np.abs(np.diff(v0[:, 30:], axis=1)))
    j1 = np.median(np.abs(np.diff(v1[:, 30:], axis=1)))
    assert j1 < 0.5 * j0


def test_wheel_lag_moves_the_robot_with_the_recorded_speed() -> None:
    kw = {"robots": 4, "duration_s": 60, "replicates": 1, "seed": 2}
    tel = simulate("single-degrading", overrides={"wheel_lag_s": 0.5}, **kw)[0].telemetry
    x, y, v = (_by_robot(tel, c) for c in ("x", "y", "v"))
    step = np.hypot(np.diff(x, axis=1), np.diff(y, axis=1))  # [robot, step − 1]
    ok = np.isclose(step, DT * np.abs(v[:, :-1]), atol=1e-9)
    assert ok.mean() > 0.9  # the rest: moves blocked by walls or bodies


def test_noise_period_holds_each_draw_for_a_second() -> None:
    kw = {"robots": 10, "duration_s": 60, "replicates": 1, "seed": 1}
    held = simulate("single-degrading", overrides={"noise_period_s": 1.0}, **kw)[0].telemetry
    base = simulate("single-degrading", **kw)[0].telemetry
    healthy = slice(1, None)  # R2-R10: static coefficients, d changes only for R1

    def repeats(tel: pd.DataFrame) -> float:
        p = _by_robot(tel, "power")[healthy]
        n = tel["robot"].nunique()
        st = tel["state"].astype(object).to_numpy().reshape(n, -1)[healthy]
        straight = (st[:, 1:] == "explore") & (st[:, :-1] == "explore")  # GPF: u = 1
        k = np.arange(1, p.shape[1])
        inside = (k % 6 != 0)[None, :] & straight  # same draw, same effort
        return float((p[:, 1:] == p[:, :-1])[inside].mean())

    assert repeats(held) > 0.8
    assert repeats(base) < 0.05


@pytest.mark.parametrize("key", ["wheel_lag_s", "noise_period_s"])
def test_negative_values_are_refused(key: str) -> None:
    with pytest.raises(ScenarioError, match=key):
        get_scenario("single-degrading").with_overrides({key: "-0.5"})

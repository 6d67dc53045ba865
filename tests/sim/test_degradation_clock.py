"""The degradation clock (`Scenario.degradation_period_s`): per second by default, per
sample as a labelled reading; the default's draws are the ones it always made."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aapd_tools.sim import simulate
from aapd_tools.sim.engine import drop_every
from aapd_tools.sim.scenario import ScenarioError, get_scenario


def _d_end(res, column: str) -> np.ndarray:
    tel = res.telemetry
    return tel.groupby("robot", observed=True)[column].last().to_numpy()


def test_default_is_per_second_and_unchanged_by_naming_it():
    assert drop_every(get_scenario("single-degrading")) == 6
    a = simulate("single-degrading", seed=11, duration_s=120)[0]
    b = simulate("single-degrading", seed=11, duration_s=120,
                 overrides={"degradation_period_s": "1"})[0]  # fmt: skip
    pd.testing.assert_frame_equal(a.telemetry, b.telemetry)
    pd.testing.assert_frame_equal(a.events, b.events)


def test_per_sample_clock_drops_six_times_as_often():
    over = {"degradation_prob": "0.1", "channel": "motor", "degrading_range": "1",
            "n_degrading": "10"}  # fmt: skip
    runs = {}
    for period in ("1", "0.1666667"):
        res = simulate("multi-degrading", seed=3, robots=10, duration_s=60,
                       overrides={**over, "degradation_period_s": period})[0]  # fmt: skip
        drops = np.r_[(1 - _d_end(res, "d_l")) / 0.01, (1 - _d_end(res, "d_r")) / 0.01]
        np.testing.assert_allclose(drops, np.round(drops), atol=1e-6)  # steps of 0.01
        runs[period] = drops
    # ticks before the last sample (t = 59.83 s): 59 per second, 359 per sample; p = 0.1
    for period, ticks in (("1", 59), ("0.1666667", 359)):
        mean, sd = 0.1 * ticks, np.sqrt(ticks * 0.1 * 0.9 / 20)
        assert abs(runs[period].mean() - mean) < 4 * sd, (period, runs[period].mean())


@pytest.mark.parametrize(("value", "samples"), [("0.01", 1), ("0.5", 3), ("2", 12)])
def test_period_rounds_to_whole_samples(value, samples):
    sc = get_scenario("single-degrading", {"degradation_period_s": value})
    assert drop_every(sc) == samples


@pytest.mark.parametrize("value", ["0", "-1", "inf", "nan"])
def test_bad_period_is_refused(value):
    with pytest.raises(ScenarioError, match="degradation_period_s"):
        get_scenario("single-degrading", {"degradation_period_s": value})


def test_a_typed_number_for_a_range_means_what_its_text_means():
    typed = get_scenario("single-degrading", {"degradation_prob": 0.08, "healthy_range": 0.85})
    text = get_scenario("single-degrading", {"degradation_prob": "0.08", "healthy_range": "0.85"})
    assert typed == text
    assert typed.degradation_prob == (0.08, 0.08) and typed.healthy_range == (0.85, 1.0)

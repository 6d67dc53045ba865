"""Scenario.battery_rule: ``fixed`` P < battery_low, ``range`` P < margin · E_home too."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aapd_tools.sim import simulate
from aapd_tools.sim.scenario import ScenarioError, get_scenario

#: slow robots and a large margin, so the range rule fires within a short run
_FIRES = {"battery_margin": "20", "degrading_range": "0.4,0.6", "maintenance": "none"}


@pytest.mark.parametrize(
    "over",
    [
        {"battery_rule": "range"},
        {"battery_rule": "range", "algorithm": "LPF", "battery_ema_s": "3"},
    ],
)
def test_numba_step_equals_numpy_reference_with_range_rule(over: dict[str, str]) -> None:
    kw = {"robots": 6, "duration_s": 50, "replicates": 2, "overrides": {**_FIRES, **over}}
    fast = simulate("foraging", engine="numba", **kw)
    ref = simulate("foraging", engine="numpy", **kw)
    fixed = simulate(
        "foraging", **{**kw, "overrides": {**kw["overrides"], "battery_rule": "fixed"}}
    )
    ret = [(r.telemetry["state"].astype(object) == "return").sum() for r in (*fast, *fixed)]
    if over.get("algorithm") != "LPF":
        assert sum(ret[:2]) > sum(ret[2:]), "the range rule must send robots home here"
    for a, b in zip(fast, ref, strict=True):
        pd.testing.assert_frame_equal(a.telemetry, b.telemetry, check_exact=False, atol=1e-9)
        pd.testing.assert_frame_equal(a.events, b.events)


def test_fixed_rule_is_the_default_and_todays_behaviour() -> None:
    assert get_scenario("foraging").battery_rule == "fixed"
    kw = {"robots": 5, "duration_s": 60, "replicates": 1}
    base = simulate("foraging", **kw)[0]
    fixed = simulate("foraging", overrides={"battery_rule": "fixed", "battery_margin": 4}, **kw)[0]
    pd.testing.assert_frame_equal(base.telemetry, fixed.telemetry)
    pd.testing.assert_frame_equal(base.events, fixed.events)


def _battery_at_recharge(rule: str) -> np.ndarray:
    """Battery just before each recharge on arrival of slow robots (static d = 0.45)."""
    over = {
        "battery_rule": rule,
        "n_degrading": 0,
        "healthy_range": "0.45,0.45",
        "lost_when_immobile": "false",
        "maintenance": "none",
    }
    res = simulate("foraging", robots=4, duration_s=420, seed=2, overrides=over)[0]
    tel, ev = res.telemetry, res.events
    rec = ev[ev["kind"].astype(object) == "recharged"]
    out = []
    for robot, t in zip(rec["robot"].astype(object), rec["t_ns"], strict=True):
        row = tel[(tel["robot"].astype(object) == robot) & (tel["t_ns"] == t)]
        out.append(float(row["battery"].iloc[0]))
    return np.array(out)


def test_range_rule_sends_slow_robots_home_earlier() -> None:
    fixed = _battery_at_recharge("fixed")
    ranged = _battery_at_recharge("range")
    assert fixed.size and ranged.size
    # fixed: home when P < 0.25, arriving with less (seeded: 0.25, 0.12, 0.06, 0.03);
    # range: home when P < 2.5 x the energy the slow robot needs (0.25, 0.16, 0.16, 0.06)
    assert fixed.max() < 0.25 + 1e-6 and ranged.max() < 0.25 + 1e-6
    assert np.median(ranged) > np.median(fixed) + 0.03
    assert ranged.min() > fixed.min()


@pytest.mark.parametrize(
    ("key", "value"),
    [("battery_rule", "smart"), ("battery_margin", "0.5"), ("battery_ema_s", "0")],
)
def test_bad_battery_rule_values(key: str, value: str) -> None:
    with pytest.raises(ScenarioError, match=key):
        get_scenario("foraging", {key: value})

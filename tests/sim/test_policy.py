"""Maintenance: oracle recalls and repairs, instant resets, external monitors, faults."""

from __future__ import annotations

import numpy as np
import pytest

from aapd_tools.errors import ConfigError, SimError
from aapd_tools.sim import (
    MonitorPolicy,
    NoMaintenance,
    OracleMaintenance,
    Recall,
    Sample,
    simulate,
)
from aapd_tools.telemetry import grid_index


def _series(res, robot: str, column: str) -> np.ndarray:
    tel = res.telemetry
    return tel.loc[tel["robot"] == robot, column].to_numpy()


def test_oracle_recalls_returns_and_repairs() -> None:
    over = {"d0": "0.9", "degradation_prob": "0.1,0.15"}
    res = simulate("foraging", seed=2, duration_s=240, overrides=over)[0]
    ev = res.events
    recalled = ev[ev["kind"] == "recalled"]
    repaired = ev[ev["kind"] == "repaired"]
    assert len(recalled) >= 5 and len(repaired) >= 3
    for _, rep in repaired.iterrows():
        robot = rep["robot"]
        before = recalled[(recalled["robot"] == robot) & (recalled["t_ns"] <= rep["t_ns"])]
        assert len(before), robot  # every repair follows a recall
        k = int(grid_index(rep["t_ns"]))
        state = _series(res, robot, "state")
        assert "return" in set(state[max(0, k - 18) : k + 1])  # it drove back
        assert _series(res, robot, "y")[k] <= 2.0  # repaired in the base
        # coefficients back at their initial values (1.0) on the next sample
        for col in ("d_l", "d_r", "d_s") if rep["detail"] == "all" else ():
            assert _series(res, robot, col)[k + 1] >= 0.99
        if rep["detail"] == "motor":
            assert min(_series(res, robot, "d_l")[k + 1], _series(res, robot, "d_r")[k + 1]) >= 0.99
        if rep["detail"] == "sensor":
            assert _series(res, robot, "d_s")[k + 1] >= 0.99
    # no robot is left far below d0 for long: recalled robots get fixed
    tel = res.telemetry
    assert tel[["d_l", "d_r", "d_s"]].min().min() > 0.5


def test_oracle_instant_never_lets_d_fall_below_d0() -> None:
    over = {"maintenance": "oracle-instant", "d0": "0.9", "degradation_prob": "0.15"}
    res = simulate("foraging", seed=3, duration_s=120, overrides=over)[0]
    tel = res.telemetry
    assert tel[["d_l", "d_r", "d_s"]].min().min() >= 0.9 - 0.01 - 1e-9
    kinds = res.events["kind"].value_counts()
    assert kinds["recalled"] == kinds["repaired"] > 0


def test_no_maintenance_lets_robots_degrade() -> None:
    over = {"maintenance": "none", "degradation_prob": "0.15"}
    res = simulate("foraging", seed=3, duration_s=120, overrides=over)[0]
    assert "recalled" not in set(res.events["kind"].astype(str))
    assert res.telemetry["d_l"].min() < 0.9


class _Recorder:
    """A monitor recalling robot 1's motors, instantly, at t = 10 s."""

    def __init__(self) -> None:
        self.samples = 0
        self.seen: list[int] = []

    def decide(self, t_ns: int, sample: Sample):
        self.samples += 1
        assert sample.v.shape == (4,) and len(sample.robots) == 4
        if sample.k == 60:
            self.seen.append(t_ns)
            return [(1, "motor", True), 2]
        return ()


def test_external_monitor_called_every_sample() -> None:
    monitors: list[_Recorder] = []

    def factory(scenario, replicate):
        mon = _Recorder()
        monitors.append(mon)
        return MonitorPolicy(mon)

    res = simulate(
        "single-degrading", robots=4, duration_s=30, replicates=2, policy_factory=factory
    )
    assert [m.samples for m in monitors] == [180, 180]
    ev = res[0].events
    at10 = ev[ev["t_ns"] == 10 * 10**9]
    got = {(r, k, d) for r, k, d in zip(at10["robot"], at10["kind"], at10["detail"], strict=True)}
    assert ("tb3_1", "recalled", "motor") in got and ("tb3_1", "repaired", "motor") in got
    assert ("tb3_2", "recalled", "all") in got  # bare index: channel all, drive home
    state = _series(res[0], "tb3_2", "state")
    assert "return" in set(state[61:])


def test_policy_errors() -> None:
    with pytest.raises(ConfigError):
        MonitorPolicy(object())
    with pytest.raises(ConfigError):
        OracleMaintenance(d0=1.5)

    class Bad:
        def decide(self, t_ns, sample):
            return [Recall(99)]

    with pytest.raises(SimError, match="robot 99"):
        simulate("training", robots=2, duration_s=1, policy_factory=lambda s, k: Bad())
    assert NoMaintenance().decide(0, None) == ()  # type: ignore[arg-type]


def test_complete_failures_and_sudden_drop() -> None:
    h1 = simulate("complete-failure", robots=3, duration_s=20)[0]
    assert (_series(h1, "tb3_0", "d_l") == 0).all() and (_series(h1, "tb3_0", "d_r") == 0).all()
    assert np.abs(_series(h1, "tb3_0", "v")).max() < 0.01  # cannot move
    assert (_series(h1, "tb3_0", "state") != "lost").all()  # keeps its controller running
    # both motors at full draw: ΔP ≈ (0.2 + 0.8) ΔP_max
    assert _series(h1, "tb3_0", "power").mean() == pytest.approx(1 / 300, rel=0.02)
    h2 = simulate("complete-failure", robots=3, duration_s=20, overrides={"fault": "H2"})[0]
    assert (_series(h2, "tb3_0", "d_l") == 0).all()
    assert (_series(h2, "tb3_0", "d_r") > 0.75).all()
    assert np.abs(_series(h2, "tb3_0", "omega")).mean() > 0.5  # spins on one wheel
    h3 = simulate("complete-failure", robots=3, duration_s=20, overrides={"fault": "H3"})[0]
    assert (_series(h3, "tb3_0", "d_s") == 0).all()
    fault = h3.events[h3.events["kind"] == "fault"]
    assert list(fault["detail"]) == ["H3"] and fault["t_ns"].iloc[0] == 0

    sudden = simulate("sudden", robots=4, duration_s=310, overrides={"sudden_robots": "2"})[0]
    k = 300 * 6
    for robot in ("tb3_0", "tb3_1"):
        d = _series(sudden, robot, "d_l")
        assert d[k] == pytest.approx(d[0] * 2 / 3) and d[k - 1] == d[0]
    d = _series(sudden, "tb3_2", "d_l")
    assert d[k] == d[0]
    assert (sudden.events["detail"] == "sudden").sum() == 2

"""Recall slots of the closed loop: the queue's order, the window's d_est, the slot limit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.severity import motor_d_est, sensor_d_est
from aapd_tools.reproduce.closed_loop import AapdPolicy, AapdPolicyFactory
from aapd_tools.reproduce.recall_queue import RecallQueue, SeverityWindow
from aapd_tools.reproduce.tasks import ClosedLoop, Task, run_task
from aapd_tools.sim import simulate


def test_severity_serves_the_lowest_estimate_first_detection_the_earliest():
    for order, want in (("severity", [2, 0, 1]), ("detection", [0, 1, 2])):
        q = RecallQueue(3, order)
        q.add(0, 1, 0.5, 10, None)
        q.add(1, 2, math.nan, 20, None)  # no estimate: served last by severity
        q.add(2, 1, 0.2, 30, "x")
        got = q.serve(np.zeros(5, dtype=np.int8))
        assert [g[0] for g in got] == want
        assert not q.waiting


def test_slots_count_the_pending_recalls_and_a_refresh_keeps_the_place():
    q = RecallQueue(2, "severity")
    q.add(3, 1, 0.6, 10, None)
    q.add(4, 1, 0.4, 20, None)
    q.add(3, 2, 0.3, 30, None)  # robot 3 again: both channels, the newer estimate
    pending = np.array([1, 0, 0, 0, 0], dtype=np.int8)  # one slot taken
    first = q.serve(pending)
    assert first == [(3, 3, 0.3, None)]
    pending[3] = 3
    assert q.serve(pending) == []  # both slots taken
    q.drop(np.array([4]))  # lost while waiting
    assert q.serve(np.zeros(5, dtype=np.int8)) == []


@pytest.mark.parametrize("slots,order", [(0, "severity"), (True, "severity"), (1, "worst")])
def test_bad_queue_settings_are_refused(slots, order):
    with pytest.raises(ConfigError):
        RecallQueue(slots, order)


def test_window_d_est_equals_the_offline_estimators_after_wrapping():
    cfg = ModelConfig()
    rng = np.random.default_rng(5)
    n, robots = cfg.window_len + 137, 4
    cols = {
        "v": rng.uniform(0, 0.2, (n, robots)),
        "omega": rng.uniform(-1, 1, (n, robots)),
        "gamma": rng.uniform(1, 4.5, (n, robots)),
        "moving": rng.random((n, robots)) > 0.2,
    }
    present = np.ones((n, robots), dtype=bool)
    present[-10:, 3] = False  # robot 3 has no full W: not a reference
    win = SeverityWindow(robots, cfg)
    for t in range(n):
        win.push({c: a[t] for c, a in cols.items()}, present[t])
    last = slice(n - cfg.window_len, n)
    assert win.d_est(1, "sensor") == sensor_d_est(cols["gamma"][last, 1], cfg)
    moving = cols["moving"][last] & present[last]
    want = motor_d_est(cols["v"][last], cols["omega"][last], moving, 0, np.array([1, 2]), cfg)
    assert win.d_est(0, "motor") == pytest.approx(want, abs=1e-12)


class _Counting(AapdPolicy):
    """Records the most robots with a pending recall after any sample."""

    most = 0

    def decide(self, t_ns, sample):
        out = super().decide(t_ns, sample)
        _Counting.most = max(_Counting.most, int((self.pending > 0).sum()))
        return out


class _Factory(AapdPolicyFactory):
    def __call__(self, scenario, replicate):
        pol = _Counting(scenario.robots, config=self.config, channels=self.channels,
                        recall_slots=self.recall_slots, recall_order=self.recall_order)  # fmt: skip
        self.made[replicate] = pol
        return pol


def test_one_slot_means_one_robot_on_its_way_at_a_time():
    _Counting.most = 0
    ov = {"algorithm": "GPF", "arena": "empty", "robots": 10, "duration_s": 600.0}
    fac = _Factory(recall_slots=1, recall_order="severity")
    simulate("foraging", seed=3, replicates=1, overrides=ov, policy_factory=fac)
    recalls = fac.made[0].recalls
    assert len(recalls) >= 3  # every robot degrades: there is something to queue
    assert _Counting.most == 1
    assert all(math.isfinite(r.d_est) for r in recalls)
    _Counting.most = 0
    free = _Factory()  # the paper's policy: nothing queued, several on their way at once
    simulate("foraging", seed=3, replicates=1, overrides=ov, policy_factory=free)
    assert _Counting.most > 1 and all(math.isnan(r.d_est) for r in free.made[0].recalls)


def test_recall_rule_enters_the_cache_key_only_when_set():
    base = Task("c", "foraging", closed_loop=ClosedLoop())
    slotted = Task("c", "foraging", closed_loop=ClosedLoop(recall=(1, "severity")))
    assert "recall" not in ClosedLoop().key() and base.key() != slotted.key()
    res = run_task(Task("c", "foraging", (("duration_s", 300.0), ("robots", 6)), swarm=True,
                        closed_loop=ClosedLoop(recall=(1, "detection"))))  # fmt: skip
    assert all(r["d_est"] is None or 0.0 <= r["d_est"] <= 1.0 for r in res["recalls"])

"""The readings of Ψ_T/δ the earliness section compares (`reproduce.experiments.readings`)."""

from __future__ import annotations

import numpy as np
import pytest

from aapd_tools.model.metrics import compute_metrics
from aapd_tools.report.synthetic import synthetic_timeline
from aapd_tools.reproduce.experiments.readings import Reading, pairs, robot_timeline

T = 120


def test_robot_timeline_joins_channels_any_detection_lowest_coefficient():
    k = np.arange(T)
    d_l = np.clip(1.0 - 0.01 * k, 0, 1)[None, None]  # motor wears
    d_s = np.clip(1.0 - 0.002 * k, 0, 1)[None, None]  # sensor wears slowly
    motor = (k >= 60)[None, None]
    sensor = ((k >= 30) & (k < 45))[None, None]
    tl = synthetic_timeline({"motor": motor, "sensor": sensor}, d_l=d_l, d_r=np.ones_like(d_l),
                            d_s=d_s, first_computation=0, period=15)  # fmt: skip
    rt = robot_timeline(tl, "motor")
    assert len(rt) == T and set(rt["channel"]) == {"motor"}
    np.testing.assert_array_equal(rt["detected"], (k >= 30) & (k < 45) | (k >= 60))
    np.testing.assert_array_equal(np.flatnonzero(rt["onset"]), [30, 60])
    np.testing.assert_allclose(rt["d_true"], np.fmin(d_l[0, 0], d_s[0, 0]))
    m = compute_metrics(rt)
    row = m.rows.iloc[0]
    faulty = np.fmin(d_l[0, 0], d_s[0, 0]) <= 0.75  # from sample 25 on
    det = rt["detected"].to_numpy()
    assert row["psi_t"] == pytest.approx((faulty & det).sum() / faulty.sum())


def _result(onsets, candidates, rows=()):
    extra = {"diagnosis": None, "true_category": None, "diagnosed": False, "correct": False}
    ons = [{**extra, **o} for o in onsets]
    return {"rows": list(rows), "onsets": ons, "limit": [], "candidates": candidates}


def test_delta_readings_first_onset_and_population_crossings():
    ons = [
        {"run": "a", "robot": "tb3_0", "channel": "motor", "t_s": 100.0, "delta": 0.7, "tp": True,
         "fp": False},
        {"run": "a", "robot": "tb3_0", "channel": "motor", "t_s": 300.0, "delta": 0.3, "tp": True,
         "fp": False},
        {"run": "b", "robot": "tb3_0", "channel": "motor", "t_s": 200.0, "delta": 0.5, "tp": True,
         "fp": False},
        {"run": "b", "robot": "tb3_1", "channel": "motor", "t_s": 50.0, "delta": 0.9, "tp": False,
         "fp": True},
    ]  # fmt: skip
    cands = [
        {"robot": "tb3_0", "channel": "motor", "d_l": 0.7, "d_r": 0.9, "d_s": 1.0},
        {"robot": "tb3_0", "channel": "motor", "d_l": 0.6, "d_r": 0.5, "d_s": 1.0},
        {"robot": "tb3_0", "channel": "motor", "d_l": 0.4, "d_r": 0.8, "d_s": 1.0},
        {"robot": "tb3_1", "channel": "motor", "d_l": 0.9, "d_r": 0.9, "d_s": 1.0},  # FP: out
        {"robot": "tb3_0", "channel": "sensor", "d_l": 0.1, "d_r": 0.1, "d_s": 0.2},  # other ch
    ]
    from aapd_tools.model.metrics import ROW_COLUMNS

    rows = [{**dict.fromkeys(ROW_COLUMNS, 0), "run": "a", "robot": "tb3_0", "channel": "motor",
             "psi_t": 0.5, "psi_f": 0.0, "fbeta": 0.5}]  # fmt: skip
    res = [_result(ons, cands, rows)]
    first, _ = pairs(res, "motor", Reading("f", delta="first"))
    assert first == pytest.approx(np.median([0.7, 0.5]))  # one per robot, TP only
    pop, psi = pairs(res, "motor", Reading("p", delta="populations"))
    assert pop == pytest.approx(np.median([0.7, 0.5, 0.4]))
    every, _ = pairs(res, "motor", Reading("o"))
    assert every == pytest.approx(np.median([0.7, 0.3, 0.5]))
    assert psi == pytest.approx(0.5)


def test_a_reading_that_counts_otherwise_needs_its_own_pass():
    assert not Reading("x").own_task and not Reading("x", delta="populations").own_task
    assert Reading("x", count_from=0).own_task and Reading("x", robot=True).own_task

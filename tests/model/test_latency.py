"""Detection latency and FP onsets per robot-hour in the metrics (docs/design.md §6)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from aapd_tools.model.metrics import compute_metrics
from aapd_tools.model.timeline import DETECTION_COLUMNS


def _timeline(d_true, detected, computed_every=300):
    n = len(d_true)
    computed = np.zeros(n, bool)
    computed[computed_every - 1 :: computed_every] = True
    det = np.asarray(detected, bool)
    onset = det & ~np.r_[False, det[:-1]]
    cat = lambda v: pd.Categorical([v] * n)  # noqa: E731
    data = {
        "run": cat("r"), "robot": cat("a"), "channel": cat("motor"),
        "t_ns": (np.arange(n) * 10**9) // 6, "computed": computed, "detected": det,
        "onset": onset, "n_populations": np.zeros(n, np.int64),
        "population_id": np.full(n, -1, np.int64), "x": np.full(n, np.nan),
        "diagnosis": pd.Categorical([None] * n, categories=["undiagnosed"]),
        "d_est": np.full(n, np.nan),
        "d_true": np.asarray(d_true, float), "d_l": np.asarray(d_true, float),
        "d_r": np.asarray(d_true, float), "d_s": np.full(n, np.nan),
    }  # fmt: skip
    return pd.DataFrame(data)[[c.name for c in DETECTION_COLUMNS]]


def test_latency_is_first_tp_minus_first_faulty_sample():
    n = 3000
    d = np.where(np.arange(n) >= 1200, 0.5, 0.9)  # faulty from sample 1200 (200 s)
    det = np.arange(n) >= 1499  # on from the computation at sample 1499
    m = compute_metrics(_timeline(d, det))
    row = m.rows.iloc[0]
    assert math.isclose(row["latency_s"], (1499 - 1200) / 6, rel_tol=1e-9)
    assert m.summary["motor"]["latency_missed"] == 0


def test_a_detection_holding_across_the_fault_has_latency_zero_and_fp_rate():
    n = 3000
    d = np.where(np.arange(n) >= 1200, 0.5, 0.9)
    det = np.arange(n) >= 899  # an FP onset at 149.8 s that holds into the fault
    m = compute_metrics(_timeline(d, det))
    assert m.rows.iloc[0]["latency_s"] == 0.0
    healthy_h = (1200 - 299) / 6 / 3600  # counted from the first computation (sample 299)
    assert math.isclose(m.summary["motor"]["fp_per_robot_hour"], 1 / healthy_h, rel_tol=1e-9)


def test_never_caught_is_missed_not_fast():
    n = 3000
    d = np.where(np.arange(n) >= 1200, 0.5, 0.9)
    m = compute_metrics(_timeline(d, np.zeros(n, bool)))
    assert math.isnan(m.rows.iloc[0]["latency_s"])
    s = m.summary["motor"]
    assert s["latency_missed"] == 1 and s["latency_faulty_rows"] == 1
    assert s["fp_per_robot_hour"] == 0.0
    assert m.to_json()["summary"]["motor"]["latency_s"] is None

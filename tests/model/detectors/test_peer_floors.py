"""Seeded quality floors of AAPD's peers, fitted on training seeds, judged on others.

Floors (pooled over the replicates, counted as `aapd_tools.model.metrics` counts):
every peer sees a robot with both motors dead (H1, N = 10) with Ψ_T ≥ 0.9 and pooled
Ψ_F ≤ 0.05 (a baseline that cannot see a dead robot is a bug, not a result).
"""

from __future__ import annotations

import pandas as pd
import pytest

from aapd_tools.model.config import ModelWarning
from aapd_tools.model.metrics import compute_metrics

TRAIN_SEED, EVAL_SEED = 9_100, 31  # as conftest.py: never the same


def _pooled(timelines, channel):
    rows = pd.concat([compute_metrics(tl).rows for tl in timelines])
    r = rows[rows["channel"] == channel]
    return r["time_tp_s"].sum() / r["time_faulty_s"].sum(), (
        r["time_fp_s"].sum() / r["time_healthy_s"].sum()
    )


def test_training_and_evaluation_seeds_differ():
    assert TRAIN_SEED != EVAL_SEED


@pytest.mark.parametrize("name", ["zscore", "iforest", "crm", "gbm"])
def test_every_peer_sees_a_dead_robot(name, fitted, h1_tables):
    det = fitted[name]
    tls = [det.detect(t, run=f"h1/r{k}") for k, t in enumerate(h1_tables)]
    psi_t, psi_f = _pooled(tls, "motor")
    assert psi_t >= 0.9, (name, psi_t)
    assert psi_f <= 0.05, (name, psi_f)


def test_zscore_untrained_sees_a_dead_robot(h1_tables):
    from aapd_tools.model.detectors import ZScoreDetector

    with pytest.warns(ModelWarning, match="not calibrated"):  # the library's untrained form
        tls = [ZScoreDetector().detect(t) for t in h1_tables]
    psi_t, _ = _pooled(tls, "motor")
    assert psi_t >= 0.9


def test_thresholds_meet_the_budget_on_the_training_runs(fitted, training_runs):
    for name, det in fitted.items():
        tls = [det.detect(r.table, run=r.run) for r in training_runs]
        for ch in ("motor", "sensor"):
            _, psi_f = _pooled(tls, ch)
            assert psi_f <= 0.01 + 1e-9, (name, ch, psi_f)


def test_channel_split_motor_scores_ignore_gamma(fitted, h1_tables):
    """The motor channel reads v, ω, ΔP only: scrambling γ leaves motor detections as they were."""
    t = h1_tables[0].copy()
    t["gamma"] = t["gamma"].sample(frac=1.0, random_state=0).to_numpy()
    det = fitted["iforest"]
    a = det.detect(h1_tables[0])
    b = det.detect(t)
    m = a["channel"] == "motor"
    assert (a.loc[m, "detected"].to_numpy() == b.loc[m, "detected"].to_numpy()).all()

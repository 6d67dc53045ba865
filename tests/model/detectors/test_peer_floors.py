"""Seeded quality floors of AAPD's peers, fitted on training seeds, judged on others.

Floors (pooled over the replicates, counted as `aapd_tools.model.metrics` counts):
every peer sees a robot with both motors dead (H1, N = 10) with Ψ_T ≥ 0.9 and pooled
Ψ_F ≤ 0.05 (a baseline that cannot see a dead robot is a bug, not a result).
"""

from __future__ import annotations

import pytest
from helpers import pooled

from aapd_tools.model.config import ModelWarning
from aapd_tools.sim import get_scenario, replicate_rng


def _streams(scenario: str, seed: int, replicates: int) -> set[tuple[int, ...]]:
    """The random streams a seed set's replicates draw from (as `aapd_tools.sim.simulate`
    seeds them: the run seed plus the scenario's offset, one spawn key per replicate)."""
    offset = get_scenario(scenario).seed_offset
    return {
        tuple(replicate_rng(seed + offset, k).bit_generator.seed_seq.generate_state(4))
        for k in range(replicates)
    }


def test_no_training_run_draws_an_evaluation_stream(seed_sets):
    training = _streams(*seed_sets["training"])
    assert len(training) == seed_sets["training"][2]  # every replicate its own stream
    for evaluation in seed_sets["evaluation"]:
        assert training.isdisjoint(_streams(*evaluation)), evaluation


@pytest.mark.parametrize("name", ["zscore", "iforest", "crm", "gbm"])
def test_every_peer_sees_a_dead_robot(name, fitted, h1_tables):
    det = fitted[name]
    tls = [det.detect(t, run=f"h1/r{k}") for k, t in enumerate(h1_tables)]
    got = pooled(tls, "motor")
    assert got["psi_t"] >= 0.9, (name, got)
    assert got["psi_f"] <= 0.05, (name, got)


def test_zscore_untrained_sees_a_dead_robot(h1_tables):
    from aapd_tools.model.detectors import ZScoreDetector

    with pytest.warns(ModelWarning, match="not calibrated"):  # the library's untrained form
        tls = [ZScoreDetector().detect(t) for t in h1_tables]
    assert pooled(tls, "motor")["psi_t"] >= 0.9


def test_thresholds_meet_the_budget_on_the_training_runs(fitted, training_runs):
    for name, det in fitted.items():
        tls = [det.detect(r.table, run=r.run) for r in training_runs]
        for ch in ("motor", "sensor"):
            psi_f = pooled(tls, ch)["psi_f"]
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

"""A dead wheel among ideal robots (issue 25 §4): the motor smoothing variant.

At N = 20 the simulator's start line puts R_1 (the faulty robot) 0.2 m from the left
wall; with its left wheel dead it pivots into the wall and jitters there (avoid / explore,
v and ω flipping sign every second) for the whole run. Eq. (2) stimulates a paratope only
by how well it matches its own robot's W (mean over Eq. (1)'s offsets), and a jitter
matches neither itself nor anyone, so the paper's model never grows a population
(docs/decisions.md, "A dead wheel among ideal robots"). ``[motor] smooth`` averages the
samples over a few seconds first.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pandas as pd
import pytest
from synth import synthetic_table

from aapd_tools import sim
from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.metrics import compute_metrics
from aapd_tools.model.monitor import Monitor
from aapd_tools.model.paratopes import normalise

DIMS = ("v", "omega", "power")


def _smooth(cfg: ModelConfig, width: int) -> ModelConfig:
    return dataclasses.replace(cfg, motor=dataclasses.replace(cfg.motor, smooth=width))


def _trailing_mean(x: np.ndarray, width: int) -> np.ndarray:
    """Plain loop: sample i is the mean of samples max(0, i − width + 1)..i (last axis)."""
    n = x.shape[-1]
    return np.stack([x[..., max(0, i - width + 1) : i + 1].mean(-1) for i in range(n)], -1)


# -- the option ---------------------------------------------------------------------
def test_smoothing_is_off_by_default_and_a_validated_round_tripping_option():
    paper = ModelConfig()
    assert paper.motor.smooth == 1 and paper.sensor.smooth == 1
    assert "smooth" not in paper.to_dict()["motor"]
    cfg = ModelConfig.from_dict({"motor": {"smooth": 18}})
    assert cfg.motor.smooth == 18 and cfg.sensor.smooth == 1
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.config_hash() != paper.config_hash()
    # a smoothed paratope means something else: a repertoire of the paper's is refused
    assert cfg.encoding_hash() != paper.encoding_hash()
    assert ModelConfig.from_dict({"motor": {"smooth": 1}}).encoding_hash() == paper.encoding_hash()
    for bad in (0, -3, 1.5, True, "18"):
        with pytest.raises(ConfigError, match="smooth"):
            ModelConfig.from_dict({"motor": {"smooth": bad}})


def test_paratopes_are_the_trailing_mean_of_each_robots_own_samples_fed_in_any_blocks():
    rng = np.random.default_rng(7)
    width, n_t = 5, 95
    cfg = _smooth(ModelConfig(), width)
    raw = {"v": 0.2 * rng.random((n_t, 3)), "omega": rng.normal(0, 1, (n_t, 3)),
           "power": 0.003 * rng.random((n_t, 3))}  # fmt: skip
    t = np.arange(n_t, dtype=np.int64) * 166_666_667
    whole = Monitor(["a", "b", "c"], config=cfg, channels=("motor",))
    whole.feed(t, raw)
    pieces = Monitor(["a", "b", "c"], config=cfg, channels=("motor",))
    for lo, hi in ((0, 1), (1, 4), (4, 33), (33, 61), (61, n_t)):
        pieces.feed(t[lo:hi], {k: v[lo:hi] for k, v in raw.items()})
    norm = np.stack([normalise(c, raw[c], cfg) for c in DIMS], axis=0)  # [dim, T, robot]
    want = _trailing_mean(norm.transpose(2, 0, 1), width)  # [robot, dim, T]
    for mon in (whole, pieces):
        snap = mon.snapshot("motor")
        for r in range(3):
            first = snap.paratopes[r][0]  # X's first member: the first block, samples 0-29
            np.testing.assert_allclose(first, want[r, :, :30], rtol=0, atol=1e-12)
    # the paper's (smooth 1) stores the samples themselves
    plain = Monitor(["a", "b", "c"], channels=("motor",))
    plain.feed(t, raw)
    np.testing.assert_allclose(plain.snapshot("motor").paratopes[0][0], norm[:, :30, 0], atol=1e-12)


def test_a_repaired_robot_starts_its_average_afresh():
    cfg = _smooth(ModelConfig(), 4)
    t = np.arange(60, dtype=np.int64) * 166_666_667
    raw = {"v": np.full((60, 2), 0.22), "omega": np.zeros((60, 2)), "power": np.zeros((60, 2))}
    raw["v"][30:, 0] = 0.0  # robot a stops at the repair
    mon = Monitor(["a", "b"], config=cfg, channels=("motor",))
    mon.feed(t[:30], {k: v[:30] for k, v in raw.items()})
    mon.repair("a")
    mon.feed(t[30:], {k: v[30:] for k, v in raw.items()})
    first = mon.snapshot("motor").paratopes[0][0]  # the block after the repair
    np.testing.assert_allclose(first[0], 0.0, atol=1e-12)  # no sample from before the repair


# -- the mechanism, without the simulator ---------------------------------------------
def _jitter_table(seed: int) -> pd.DataFrame:
    """19 robots driving (synth's random walks) and tb3_00 pivoting back and forth on one
    wheel from the start: runs of 4-8 samples alternating (v, ω) = (−0.055, −0.7) and
    (0.11, 1.35), as the simulator's H2 robot does against the wall."""
    t = synthetic_table(20, 600.0, seed=seed, faulty=None)
    rng = np.random.default_rng(seed + 1)
    n = 3600
    runs = rng.integers(4, 9, size=n)
    state = np.repeat(np.arange(runs.size) % 2, runs)[:n].astype(bool)
    f = (t["robot"] == "tb3_00").to_numpy()
    t.loc[f, "v"] = np.where(state, 0.11, -0.055) + 0.005 * rng.standard_normal(n)
    t.loc[f, "omega"] = np.where(state, 1.35, -0.7) + 0.05 * rng.standard_normal(n)
    t.loc[f, "power"] = np.where(state, 0.003, 0.0018)
    t.loc[f, "d_l"] = 0.0
    return t


@pytest.mark.parametrize("seed", [21, 22])
def test_a_jittering_robot_is_missed_by_eq2_and_seen_after_smoothing(seed):
    table = _jitter_table(seed)
    got = {}
    for width in (1, 18):
        cfg = _smooth(ModelConfig(), width)
        tl = run_detection(table, cfg, None, channels=("motor",), candidates=False).timeline
        got[width] = tl.groupby("robot", observed=True)["detected"].mean()
    assert got[1]["tb3_00"] == 0.0  # matches neither itself nor anyone: never stimulated
    assert got[18]["tb3_00"] >= 0.9, got[18]  # every computation once W is full
    assert got[18].drop("tb3_00").max() == 0.0  # and no healthy robot


# -- floors on the simulator (seeds of our own, not those the width was chosen on) -------
@functools.cache
def _tables(scenario: str, seed: int, replicates: int, **overrides: str) -> tuple:
    res = sim.simulate(scenario, seed=seed, replicates=replicates, overrides=overrides)
    return tuple(r.telemetry for r in res)


def _pooled(tables, config) -> dict[str, float]:
    rows = []
    for i, t in enumerate(tables):
        tl = run_detection(t, config, None, channels=("motor",), run=f"r{i}", candidates=False)
        rows.append(compute_metrics(tl.timeline).rows)
    r = pd.concat(rows)
    return {
        "psi_t": r["time_tp_s"].sum() / r["time_faulty_s"].sum(),
        "psi_f": r["time_fp_s"].sum() / r["time_healthy_s"].sum(),
    }


@pytest.mark.slow
def test_h2_among_ideal_robots_at_n20_is_seen_with_smoothing():
    tables = _tables("complete-failure", 610, 3, fault="H2", robots="20", healthy_range="1,1")
    paper = _pooled(tables, ModelConfig())
    smooth = _pooled(tables, _smooth(ModelConfig(), 18))
    assert paper["psi_t"] <= 0.1, paper  # the miss this variant is for
    assert smooth["psi_t"] >= 0.95 and smooth["psi_f"] <= 0.01, smooth


@pytest.mark.slow
def test_smoothing_keeps_single_degrading_detection():
    tables = _tables("single-degrading", 620, 6, channel="motor", healthy_range="0.75,1")
    paper = _pooled(tables, ModelConfig())
    smooth = _pooled(tables, _smooth(ModelConfig(), 18))
    assert smooth["psi_f"] <= 0.02, smooth  # Table 2's budget
    assert smooth["psi_t"] >= paper["psi_t"] - 0.05, (paper, smooth)

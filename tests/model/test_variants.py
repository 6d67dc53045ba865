"""Labelled variants beyond the paper: ΔP weighting, signed Y admission, severity d_est."""

from __future__ import annotations

import math

import numpy as np
import pytest
from synth import synthetic_table

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.matching import specificity
from aapd_tools.model.repertoire import build_repertoire
from aapd_tools.model.severity import (
    _F1,
    motor_d_est,
    sensor_d_est,
    spearman_at_onsets,
)
from aapd_tools.model.signed import signed_admits

DIMS = {"motor": ("v", "omega", "power"), "sensor": ("gamma",)}


# -- config -----------------------------------------------------------------------
def test_paper_config_is_unchanged_by_the_variant_options():
    cfg = ModelConfig()
    assert cfg.config_hash() == "79cef2b93011"  # the hash before the variants existed
    assert "y_residual" not in cfg.to_dict()
    assert "weights" not in cfg.to_dict()["motor"]
    assert cfg.motor.dim_weights(DIMS["motor"], DIMS["motor"]) is None


def test_variant_options_round_trip_and_are_validated():
    cfg = ModelConfig.from_dict({"motor": {"weights": [1, 1, 2]}, "y_residual": "signed"})
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.config_hash() != ModelConfig().config_hash()
    w = cfg.motor.dim_weights(DIMS["motor"], DIMS["motor"])
    assert w is not None
    np.testing.assert_allclose(w, [0.75, 0.75, 1.5])
    # the motor channel without power keeps the weights of v and ω (equal: unweighted)
    assert cfg.motor.dim_weights(("v", "omega"), DIMS["motor"]) is None
    for bad in ({"motor": {"weights": [1, -1, 2]}}, {"motor": {"weights": "2"}},
                {"y_residual": "sign"}):  # fmt: skip
        with pytest.raises(ConfigError):
            ModelConfig.from_dict(bad)
    with pytest.raises(ConfigError, match="dimensions"):
        ModelConfig.from_dict({"motor": {"weights": [1, 2]}}).motor.dim_weights(
            DIMS["motor"], DIMS["motor"]
        )


# -- ΔP weighting -------------------------------------------------------------------
def test_prescaled_matching_is_the_weighted_residual():
    rng = np.random.default_rng(3)
    p, q = rng.random((3, 30)), rng.random((3, 30))
    w = np.array([0.75, 0.75, 1.5])
    got = specificity(p * w[:, None], q * w[:, None], s=1.5, g=1, k=10, joint=True)
    want = []
    for o in range(11):
        r = (w[:, None] * np.abs(p[:, o:] - q[:, : 30 - o])).sum(axis=1)  # [dim]
        want.append(max(1.5 - r.mean(), 0.0))
    assert got == pytest.approx(float(np.mean(want)), abs=1e-12)


def test_weighted_detection_moves_and_keeps_unweighted_paratopes():
    table = synthetic_table(seed=4, seconds=400)
    base = run_detection(table, channels=("motor",))
    cfg = ModelConfig.from_dict({"motor": {"weights": [1, 1, 3]}})
    det = run_detection(table, cfg, channels=("motor",))
    xs0 = [c.x for c in base.computations]
    xs1 = [c.x for c in det.computations]
    assert len(xs0) == len(xs1)
    assert not np.allclose(np.nan_to_num(xs0), np.nan_to_num(xs1))
    # candidates (for Y) are stored in the unweighted normalised units of the telemetry
    assert det.candidates
    c = det.candidates[0]
    rows = table[table["robot"] == c.robot].reset_index(drop=True)
    end = int(np.flatnonzero(rows["t_ns"].to_numpy() == c.t_ns)[0]) + 1
    power = rows["power"].to_numpy()
    hit = [np.allclose(c.paratope[2], power[e - 30 : e] / cfg.dp_max) for e in range(30, end + 1)]
    assert any(hit)


# -- signed Y admission -------------------------------------------------------------
def _signed_m_loop(p, q, s, k, joint):
    vals = []
    for o in range(k + 1):
        r = (p[:, o:] - q[:, : p.shape[1] - o]).sum(axis=1)
        vals.append(max(s - r.mean(), 0.0) if joint else np.maximum(s - r, 0.0))
    return float(np.mean(vals)) if joint else float(np.mean(np.mean(vals, axis=0)))


@pytest.mark.parametrize("joint", [True, False])
def test_signed_admission_matches_the_printed_sum(joint):
    rng = np.random.default_rng(5)
    p = rng.random((3, 30))
    members = rng.random((6, 3, 30)) * 0.2 + p[None] * 0.8
    ms = [_signed_m_loop(p, q, 1.5, 10, joint) for q in members]
    for u in (min(ms) - 1e-6, max(ms) + 1e-6):
        want = not any(m > u for m in ms)
        got = signed_admits(p, members, s=1.5, g=1, k=10, u=u, joint=joint, use_max=False)
        assert got == want
    assert signed_admits(p, members[:0], s=1.5, g=1, k=10, u=0.1, joint=joint, use_max=False)


def test_signed_y_admission_builds_a_smaller_y():
    from aapd_tools.model.repertoire import Candidate

    rng = np.random.default_rng(6)
    base = rng.random((3, 30)) * 0.3 + 0.4
    cands = [
        Candidate(
            "r",
            "tb3_0",
            "motor",
            i,
            i,
            2.0,
            base + 0.05 * rng.standard_normal((3, 30)),
            0.5,
            0.5,
            1.0,
        )
        for i in range(40)
    ]
    kw = {"order": 1, "channels": ("motor",), "dims": {"motor": DIMS["motor"]}}
    n_abs = build_repertoire(cands, config=ModelConfig(), **kw).size("motor")
    signed = ModelConfig.from_dict({"y_residual": "signed"})
    n_sig = build_repertoire(cands, config=signed, **kw).size("motor")
    assert 1 <= n_sig < n_abs


# -- Y learning threshold -------------------------------------------------------------
def test_y_f_is_off_by_default_and_validated():
    assert "y_f" not in ModelConfig().to_dict()
    cfg = ModelConfig.from_dict({"F": 0.0, "y_f": 1})
    assert cfg.y_f == 1.0 and ModelConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.config_hash() != ModelConfig.from_dict({"F": 0.0}).config_hash()
    for bad in (-0.5, "1", float("nan")):
        with pytest.raises(ConfigError, match="y_f"):
            ModelConfig.from_dict({"y_f": bad})


@pytest.mark.parametrize(("f", "y_f"), [(0.0, 1.0), (1.0, 0.2)])
@pytest.mark.parametrize("stride", [None, 60])
def test_y_f_moves_the_candidates_and_not_the_detections(stride, f, y_f):
    """Detection at F, candidates (Y's learning) above y_f: the same detections as the
    run at F and the same candidates as the run at F = y_f, with or without a stride,
    above F or below it."""
    table = synthetic_table(seed=5, seconds=400, faulty=2, fault_at_s=120.0)
    ch = {"stride": stride} if stride else {}
    base = {"F": f, "motor": ch, "sensor": ch}
    at_f = run_detection(table, ModelConfig.from_dict(base))
    at_yf = run_detection(table, ModelConfig.from_dict({**base, "F": y_f}))
    both = run_detection(table, ModelConfig.from_dict({**base, "y_f": y_f}))
    assert both.timeline["detected"].equals(at_f.timeline["detected"])
    assert [(c.robot, c.channel, c.population_id, c.x) for c in both.candidates] == [
        (c.robot, c.channel, c.population_id, c.x) for c in at_yf.candidates
    ]
    assert both.candidates and all(c.x > y_f for c in both.candidates)
    lo, hi = sorted((f, y_f))
    # what y_f keeps out of Y (above F) or lets in (below F)
    assert any(lo < c.x <= hi for c in (at_f if f < y_f else both).candidates)


def test_y_f_leaves_the_normal_repertoires_learning_alone():
    from aapd_tools.model.training import normal_candidates

    table = synthetic_table(seed=5, seconds=300, faulty=None)
    weak = {"k2": 0.05, "k3": 0.0}  # healthy populations that live
    base = {"F": 1.0, "normal_f": 0.0, "motor": weak, "sensor": weak}
    got = [normal_candidates([("r", table, ModelConfig.from_dict(c))])[0]
           for c in (base, {**base, "y_f": 5.0})]  # fmt: skip
    assert got[0] and [c.x for c in got[0]] == [c.x for c in got[1]]


# -- severity ---------------------------------------------------------------------------
def _speed(d):
    return 1.0 / (1.0 + math.exp(-5.0 * (2.0 * d - 1.0))) / _F1


@pytest.mark.parametrize("d", [0.2, 0.5, 0.7, 0.9, 1.0])
def test_motor_d_est_inverts_the_wheel_speed(d):
    cfg = ModelConfig()
    rng = np.random.default_rng(7)
    v = 0.2 + 0.01 * rng.standard_normal((300, 10))
    omega = 0.05 * rng.standard_normal((300, 10))
    v[:, 0] *= _speed(d)
    omega[:, 0] *= _speed(d)
    est = motor_d_est(v, omega, np.ones((300, 10), bool), 0, np.arange(1, 10), cfg)
    assert est == pytest.approx(d, abs=0.05)
    assert 0.0 <= est <= 1.0


def test_sensor_d_est_from_gamma():
    cfg = ModelConfig()
    g = np.full(300, cfg.r_max)
    assert sensor_d_est(g, cfg) == 1.0
    g[40] = cfg.r_max * math.sqrt(0.6) * 1.01
    assert sensor_d_est(g, cfg) == pytest.approx(0.6, abs=0.02)
    # contacts just beyond r_i = r_max·√0.6; one where the noise dipped 20 % does not set it
    rng = np.random.default_rng(2)
    g[:100] = cfg.r_max * math.sqrt(0.6) * (1.0 + 0.02 * rng.random(100))
    g[100] = cfg.r_max * math.sqrt(0.6) * 0.8
    assert sensor_d_est(g, cfg) == pytest.approx(0.6, abs=0.02)
    assert (g[:101].min() / cfg.r_max) ** 2 < 0.4  # what the minimum would say


def test_d_est_is_in_the_detections_table_only_when_detected():
    table = synthetic_table(seed=8, seconds=400)
    tl = run_detection(table).timeline
    det = tl["detected"].to_numpy()
    est = tl["d_est"].to_numpy()
    assert det.any()
    assert np.isnan(est[~det]).all()
    assert np.isfinite(est[det]).all()
    assert ((est[det] >= 0) & (est[det] <= 1)).all()
    # the crawling robot (d = 0.3 from 60 s) is estimated low on the motor channel
    mot = tl[(tl["channel"] == "motor") & tl["detected"] & (tl["robot"] == "tb3_00")]
    assert mot["d_est"].median() < 0.5


def test_spearman_floor_on_seeded_runs():
    """ρ(d_est, d_true) over TP onsets; seed 31 (not used to design the estimator)."""
    from aapd_tools import sim
    from aapd_tools.model.detect import concat_timelines

    tls = []
    for ch in ("motor", "sensor"):
        res = sim.simulate("single-degrading", seed=31, replicates=6,
                           overrides={"channel": ch})  # fmt: skip
        tls += [run_detection(r.telemetry, channels=(ch,), run=f"{ch}{k}").timeline
                for k, r in enumerate(res)]  # fmt: skip
    tl = concat_timelines(tls)
    rho = spearman_at_onsets(tl)
    n = rho["n_motor"] + rho["n_sensor"]
    assert n >= 4, rho
    on = tl[tl["onset"] & (tl["d_true"] <= 0.75)]
    assert on["d_est"].notna().all()
    pooled = on["d_est"].rank().corr(on["d_true"].rank())
    assert pooled >= 0.5, (rho, pooled)
    assert (on["d_est"] - on["d_true"]).abs().median() <= 0.15


def test_detect_profile_and_d_est_in_the_per_robot_table(tmp_path):
    import json

    from typer.testing import CliRunner

    from aapd_tools.cli.main import app
    from aapd_tools.telemetry import write_table

    path = write_table(synthetic_table(seed=8, seconds=400), tmp_path / "run.parquet")
    runner = CliRunner()
    out = {}
    for profile in ("paper", "tuned"):
        r = runner.invoke(app, ["detect", str(path), "--out", str(tmp_path / f"{profile}.parquet"),
                                "--profile", profile, "--json"])  # fmt: skip
        assert r.exit_code == 0, r.stderr
        out[profile] = json.loads(r.stdout)
        assert all("d_est" in row for row in out[profile]["robots"])
    est = [row["d_est"] for row in out["paper"]["robots"] if row["detections"]]
    assert est and all(0.0 <= e <= 1.0 for e in est)
    args = ["--profile", "tuned", "--config", str(tmp_path / "c.toml")]
    bad = runner.invoke(app, ["detect", str(path), "--out", str(tmp_path / "x.parquet"), *args])
    assert bad.exit_code == 2 and bad.stderr.startswith("error:")
    from aapd_tools.report.inputs import load_detections
    from aapd_tools.report.severity import severity_lines

    lines = severity_lines(load_detections([tmp_path / "paper.parquet"]))
    assert lines[0] == "## Severity (d_est)"
    assert any(line.startswith("Spearman") for line in lines)

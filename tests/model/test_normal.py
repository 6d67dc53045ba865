"""The normal-behaviour repertoire Y_N (a labelled variant, off by default)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from synth import synthetic_table, wide_samples

from aapd_tools.errors import ConfigError, ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.matching import specificity_batch
from aapd_tools.model.monitor import Monitor
from aapd_tools.model.normal import build_normal, healthy_robots, load_normal
from aapd_tools.model.repertoire import KIND_NORMAL, Candidate, Repertoire
from aapd_tools.model.training import learn_normal, train_repertoire

MOTOR = ("v", "omega", "power")


@pytest.fixture(scope="module")
def table():
    return synthetic_table(6, 200.0, seed=3, fault_at_s=40.0)


def _normal_of(paratopes: np.ndarray, config: ModelConfig) -> Repertoire:
    cands = [
        Candidate("r", "tb3_01", "motor", i, i, 1.0 + i, p, 0.9, 0.9, 0.9)
        for i, p in enumerate(paratopes)
    ]
    return build_normal(cands, config=config, channels=("motor",), dims={"motor": MOTOR})


def _early(**top) -> ModelConfig:
    motor = dataclasses.replace(ModelConfig().motor, k2=0.1, k3=0.3)
    return dataclasses.replace(ModelConfig(), motor=motor, **top)


def _with(cfg: ModelConfig, path, **motor) -> ModelConfig:
    return dataclasses.replace(
        cfg, normal_repertoire=str(path), motor=dataclasses.replace(cfg.motor, **motor)
    )


def test_off_is_the_paper_config_and_its_hash():
    cfg = ModelConfig()
    assert cfg.config_hash() == "79cef2b93011"
    d = cfg.to_dict()
    assert not {"normal_repertoire", "normal_f", "normal_max"} & set(d)
    assert not {"kn", "sn"} & set(d["motor"]) and not {"kn", "sn"} & set(d["sensor"])
    on = ModelConfig.from_dict({"motor": {"kn": 0.5, "sn": 1.0}, "normal_f": 0.5})
    assert ModelConfig.from_dict(on.to_dict()) == on
    assert on.config_hash() != cfg.config_hash()


def test_a_named_y_n_with_kn_zero_changes_nothing(table, tmp_path):
    path = tmp_path / "yn.parquet"
    _normal_of(np.full((1, 3, 30), 0.5), ModelConfig()).save(path)
    base = run_detection(table).timeline
    named = dataclasses.replace(ModelConfig(), normal_repertoire=str(path))
    assert run_detection(table, named).timeline.equals(base)


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_damping_is_eq2_with_the_kn_term(table, tmp_path, engine):
    """k2 = k3 = 0: x after the first computation is m(p, W_self)·(1 − k_N·g)."""
    robots = sorted(table["robot"].astype(str).unique())
    t, wide = wide_samples(table, robots, first=300)
    plain = dataclasses.replace(
        ModelConfig(), motor=dataclasses.replace(ModelConfig().motor, k2=0.0, k3=0.0)
    )
    mon = Monitor(robots, config=plain, channels=("motor",), engine=engine)
    mon.feed(t, wide)
    before = mon.snapshot("motor")
    # Y_N: three of robot 1's own paratopes (others of its X match them partly)
    yn = _normal_of(before.paratopes[1][:3], plain)
    path = tmp_path / "yn.parquet"
    yn.save(path)
    kn = 0.4
    damped = Monitor(robots, config=_with(plain, path, kn=kn), channels=("motor",),
                     engine=engine)  # fmt: skip
    damped.feed(t, wide)
    after = damped.snapshot("motor")
    g = specificity_batch(before.paratopes[1], yn.paratopes["motor"], s=1.5, g=1, k=10,
                          joint=True).max(axis=1)  # fmt: skip
    assert (g > 0).sum() >= 3 and np.all(1 - kn * g > 0)  # all survive, 3+ are damped
    np.testing.assert_array_equal(after.ids[1], before.ids[1])
    np.testing.assert_allclose(after.xs[1], before.xs[1] * (1 - kn * g), rtol=1e-9)
    np.testing.assert_allclose(after.xs[0], before.xs[0] * (1 - kn * _g(before, 0, yn)))
    # a gain past 1/g removes the matched populations (x < 0), the rest stay as they were
    kn_big = 1.01 / g[:3].min()
    big = Monitor(robots, config=_with(plain, path, kn=kn_big), channels=("motor",),
                  engine=engine)  # fmt: skip
    big.feed(t, wide)
    left = big.snapshot("motor")
    gone = before.ids[1][kn_big * g > 1.0]
    assert gone.size >= 3 and not set(gone) & set(left.ids[1].tolist())
    keep = ~np.isin(before.ids[1], gone)
    np.testing.assert_array_equal(left.ids[1], before.ids[1][keep])


def _g(snap, r, yn):
    return specificity_batch(snap.paratopes[r], yn.paratopes["motor"], s=1.5, g=1, k=10,
                             joint=True).max(axis=1)  # fmt: skip


def test_engines_agree_with_the_variant_on(table, tmp_path):
    cfg = _early(F=0.3, normal_f=0.0)
    rep = learn_normal([("a", synthetic_table(6, 200.0, seed=5, faulty=None), cfg)])
    assert rep.size("motor") >= 5
    path = tmp_path / "yn.parquet"
    rep.save(path)
    on = _with(cfg, path, kn=0.5)
    a = run_detection(table, on, engine="numba").timeline
    b = run_detection(table, on, engine="numpy").timeline
    np.testing.assert_array_equal(a["detected"], b["detected"])
    np.testing.assert_allclose(a["x"], b["x"], rtol=1e-9, equal_nan=True)
    off = run_detection(table, cfg).timeline
    assert (a["n_populations"] < off["n_populations"]).any()  # it damped something
    assert not (a["n_populations"] > off["n_populations"]).any()


def test_learning_keeps_healthy_robots_only_strongest_first_and_bounded(table):
    cfg = _early(F=0.0, normal_f=0.0)
    assert healthy_robots(table, "motor") == {f"tb3_0{i}" for i in range(1, 6)}
    rep = learn_normal([("a", table, cfg)], channels=("motor",))
    info = rep.info["motor"]
    assert rep.kind == KIND_NORMAL and rep.order == 0 and rep.size("motor") > 3
    assert "tb3_00" not in set(info["source_robot"])  # the faulty robot is never a source
    assert np.all(np.diff(info["x"].to_numpy()) <= 0)  # strongest first
    small = learn_normal([("a", table, dataclasses.replace(cfg, normal_max=3))],
                         channels=("motor",))  # fmt: skip
    assert small.size("motor") == 3
    np.testing.assert_array_equal(small.paratopes["motor"], rep.paratopes["motor"][:3])


def test_file_round_trip_and_kinds_are_not_mixed(table, tmp_path):
    yn = _normal_of(np.random.default_rng(0).random((4, 3, 30)), ModelConfig())
    path = tmp_path / "yn.parquet"
    yn.save(path)
    back = load_normal(path)
    assert back.kind == KIND_NORMAL and back.order == 0
    np.testing.assert_array_equal(back.paratopes["motor"], yn.paratopes["motor"])
    assert back.info["motor"]["x"].tolist() == yn.info["motor"]["x"].tolist()
    with pytest.raises(ModelError, match="normal-behaviour repertoire"):
        run_detection(table, repertoire=back, channels=("motor",))
    y1 = tmp_path / "y1.parquet"
    train_repertoire([("a", table, ModelConfig())]).save(y1)
    with pytest.raises(ModelError, match="not a normal-behaviour"):
        run_detection(table, _with(ModelConfig(), y1, kn=0.3), channels=("motor",))
    with pytest.raises(ModelError, match="cannot be used for sensor"):
        run_detection(table, dataclasses.replace(
            _with(ModelConfig(), path), sensor=dataclasses.replace(ModelConfig().sensor, kn=1.0)
        ))  # fmt: skip


def test_bad_config_values_and_a_missing_file_are_refused(tmp_path):
    for bad in ({"motor": {"kn": -1}}, {"sensor": {"sn": 0}}, {"normal_f": -0.1},
                {"normal_max": 0}, {"normal_repertoire": 3}):  # fmt: skip
        with pytest.raises(ConfigError):
            ModelConfig.from_dict(bad)
    toml = tmp_path / "c.toml"
    toml.write_text('normal_repertoire = "missing.parquet"\n[motor]\nkn = 0.5\n')
    with pytest.raises(ConfigError, match=r"missing\.parquet: no such file"):
        ModelConfig.from_toml(toml)
    _normal_of(np.full((1, 3, 30), 0.5), ModelConfig()).save(tmp_path / "missing.parquet")
    cfg = ModelConfig.from_toml(toml)  # relative to the TOML's folder, stored resolved
    assert cfg.normal_repertoire == str((tmp_path / "missing.parquet").resolve())


def test_cli_train_normal_then_detect_with_the_config(tmp_path):
    from typer.testing import CliRunner

    from aapd_tools.cli.main import app
    from aapd_tools.telemetry import write_table

    runner = CliRunner()
    healthy = write_table(synthetic_table(6, 200.0, seed=5, faulty=None), tmp_path / "h.parquet")
    faulty = write_table(synthetic_table(6, 200.0, seed=3, fault_at_s=40.0), tmp_path / "f.parquet")
    early = tmp_path / "early.toml"
    early.write_text("F = 0.3\nnormal_f = 0.0\n[motor]\nk2 = 0.1\nk3 = 0.3\n")
    yn = tmp_path / "yn.parquet"
    r = runner.invoke(app, ["train-repertoire", str(healthy), "--normal", "--channel", "motor",
                            "--config", str(early), "--out", str(yn)])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert r.stdout.startswith("Y_N motor: ") and load_normal(yn).size("motor") >= 5
    cfg = tmp_path / "on.toml"
    cfg.write_text(f'normal_repertoire = "yn.parquet"\n{early.read_text()}kn = 0.5\n')
    out = tmp_path / "d.parquet"
    r = runner.invoke(app, ["detect", str(faulty), "--config", str(cfg), "--out", str(out),
                            "--channel", "motor", "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    # bad input: one line, exit 2
    cfg.write_text('normal_repertoire = "nope.parquet"\n[motor]\nkn = 0.5\n')
    for args in (
        ["detect", str(faulty), "--config", str(cfg), "--out", str(tmp_path / "x.parquet")],
        ["train-repertoire", str(healthy), "--normal", "--from", str(yn),
         "--out", str(tmp_path / "y.parquet")],
        ["detect", str(faulty), "--repertoire", str(yn), "--out", str(tmp_path / "z.parquet")],
    ):  # fmt: skip
        r = runner.invoke(app, args)
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1


def test_streamed_equals_in_memory_with_the_variant_on(table, tmp_path):
    import pandas as pd

    from aapd_tools.model.detect import concat_timelines
    from aapd_tools.model.stream import stream_detection
    from aapd_tools.telemetry import write_table
    from aapd_tools.telemetry_chunks import TelemetryChunks

    cfg = _early(F=0.3, normal_f=0.0)
    path = tmp_path / "yn.parquet"
    learn_normal([("a", synthetic_table(6, 200.0, seed=5, faulty=None), cfg)]).save(path)
    on = _with(cfg, path, kn=0.5)
    ref = run_detection(table, on, candidates=False, run="r").timeline
    assert not ref.equals(run_detection(table, cfg, candidates=False, run="r").timeline)
    rec = write_table(table, tmp_path / "rec.parquet")
    pieces: list[pd.DataFrame] = []
    with TelemetryChunks.open(rec, chunk_samples=401) as src:
        stream_detection(src, pieces.append, on, run="r")
    pd.testing.assert_frame_equal(concat_timelines(pieces), ref)


def test_the_normal_profile_names_a_committed_y_n():
    from aapd_tools.model.profiles import profile_config, profile_path

    cfg = profile_config("normal")
    rep = load_normal(cfg.normal_repertoire)
    assert cfg.motor.kn > 0 and rep.size("motor") > 0
    text = profile_path("normal").read_text(encoding="utf-8")
    assert "train-repertoire" in text and "held-out seed" in text


def test_the_config_hash_follows_the_y_n_bytes_not_its_path(tmp_path):
    """The same profile installed elsewhere has the same hash; another Y_N another one."""
    import shutil

    from aapd_tools.model.profiles import profile_path

    src = profile_path("normal")
    shutil.copy(src, tmp_path / "n.toml")
    shutil.copy(src.parent / "normal-yn.parquet", tmp_path / "normal-yn.parquet")
    here, there = ModelConfig.from_toml(src), ModelConfig.from_toml(tmp_path / "n.toml")
    assert here.normal_repertoire != there.normal_repertoire
    assert here.config_hash() == there.config_hash()
    (tmp_path / "normal-yn.parquet").write_bytes(b"other bytes")
    assert ModelConfig.from_toml(tmp_path / "n.toml").config_hash() != here.config_hash()


@pytest.mark.slow
def test_seeded_floor_y_n_cuts_false_positives_and_keeps_true_ones():
    """Single-degrading motor (healthy (0.75, 1)): Y_N from seed 21 (replicates 0-5) at the
    normal profile's thresholds, scored on seed 22 (0-5). Measured: pooled Ψ_F 0.051 off ->
    0.032 on, pooled Ψ_T 0.73 both, median δ_TP 0.56 both."""
    import pandas as pd

    from aapd_tools import sim
    from aapd_tools.model.metrics import compute_metrics
    from aapd_tools.model.profiles import profile_path

    ov = {"channel": "motor", "healthy_range": (0.75, 1.0)}

    def tables(seed):
        return [r.telemetry for r in sim.simulate("single-degrading", seed=seed, replicates=6,
                                                   overrides=ov)]  # fmt: skip

    prof = ModelConfig.from_toml(profile_path("normal"))
    off = dataclasses.replace(prof, normal_repertoire="")
    rep = learn_normal([(f"r{i}", t, off) for i, t in enumerate(tables(21))], channels=("motor",))
    assert 30 <= rep.size("motor") <= 256

    def pooled(cfg, tabs):
        rows, deltas = [], []
        for i, t in enumerate(tabs):
            m = compute_metrics(run_detection(t, cfg, None, ("motor",), f"r{i}").timeline)
            rows.append(m.rows)
            deltas += m.onsets.loc[m.onsets["tp"].astype(bool), "delta"].tolist()
        r = pd.concat(rows)
        psi_t = r["time_tp_s"].sum() / r["time_faulty_s"].sum()
        return psi_t, r["time_fp_s"].sum() / r["time_healthy_s"].sum(), float(np.median(deltas))

    import tempfile

    with tempfile.TemporaryDirectory() as d:
        rep.save(f"{d}/yn.parquet")
        evals = tables(22)
        t_off, f_off, d_off = pooled(off, evals)
        t_on, f_on, d_on = pooled(dataclasses.replace(prof, normal_repertoire=f"{d}/yn.parquet"),
                                  evals)  # fmt: skip
    assert f_off >= 0.03 and f_on <= 0.7 * f_off
    assert t_on >= 0.7 and t_on >= t_off - 0.02 and d_on >= d_off - 0.02

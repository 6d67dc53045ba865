"""`aapd tune`: trials read training seeds only, the journal resumes, the TOML round-trips."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.errors import ConfigError
from aapd_tools.execute import SerialExecutor
from aapd_tools.model.config import ModelConfig
from aapd_tools.tune import trial as trial_mod
from aapd_tools.tune.run import tune
from aapd_tools.tune.search import objective_value, run_study
from aapd_tools.tune.space import KNOBS, config_from, config_toml, paper_params
from aapd_tools.tune.trial import SeedSet

SHORT = 150.0  # s: two computations per robot, enough to exercise every stage


def _record(monkeypatch, log):
    real = trial_mod._table

    def spy(job):
        log.append(("read", job.seeds.seed))
        return real(job)

    monkeypatch.setattr(trial_mod, "_table", spy)


def test_trials_never_read_held_out_seeds_and_the_journal_resumes(tmp_path, monkeypatch):
    log: list[tuple[str, int]] = []
    _record(monkeypatch, log)

    def advance(number, value, feasible):
        log.append(("trial", number))

    kw = {"trials": 3, "workers": 1, "train_seed": 11, "held_out_seed": 22,
          "replicates": (1, 1), "duration_s": SHORT, "advance": advance}  # fmt: skip
    summary = tune(tmp_path, **kw)
    last_trial = max(i for i, (kind, _) in enumerate(log) if kind == "trial")
    during = {seed for kind, seed in log[:last_trial] if kind == "read"}
    after = {seed for kind, seed in log[last_trial:] if kind == "read"}
    assert during == {11}  # the trials read the training seed only
    assert 22 in after  # the held-out seed is read once the study is over
    assert summary["trials"] == 3
    assert summary["train"]["seed"] == 11 and summary["held_out"]["seed"] == 22
    # trial 0 is the paper; the TOML is a config `aapd detect --config` takes
    first = (tmp_path / "trials.csv").read_text().splitlines()[1].split(",")
    assert [float(x) for x in first[3:]] == list(paper_params().values())
    cfg = ModelConfig.from_toml(tmp_path / "tuned.toml")
    assert cfg == config_from(summary["best_params"])
    for name in ("tuning.md", "convergence.png", "tune.json", "journal.log"):
        assert (tmp_path / name).is_file(), name
    assert json.loads((tmp_path / "tune.json").read_text())["best_trial"] in range(3)
    # resume: two more trials on top of the three kept in the journal
    log.clear()
    summary = tune(tmp_path, **{**kw, "trials": 5})
    assert summary["trials"] == 5
    assert sum(1 for kind, _ in log if kind == "trial") == 2
    rows = (tmp_path / "trials.csv").read_text().splitlines()[1:]
    assert rows[0].split(",")[3:] == first[3:]


def test_study_refuses_overlapping_seeds_and_bad_objectives(tmp_path):
    s = SeedSet("train", 5, 1, SHORT)
    with pytest.raises(ConfigError, match="differ"):
        run_study(out=tmp_path, trials=1, train=s, held_out=s, executor=SerialExecutor())
    with pytest.raises(ConfigError, match="objective"):
        run_study(out=tmp_path, trials=1, train=s, held_out=SeedSet("h", 6, 1),
                  executor=SerialExecutor(), objective="speed")  # fmt: skip


def test_objective_constraints():
    ok = {"psi_t": 0.9, "psi_f": 0.0, "delta_tp": 0.7, "fbeta": 0.8, "latency_s": 100.0}
    scores = {"motor": ok, "sensor": ok}
    v, feasible = objective_value(scores, "delta")
    assert feasible and v == pytest.approx(1.4)
    late = {**ok, "psi_t": 0.7}
    v2, f2 = objective_value({"motor": late, "sensor": ok}, "delta")
    assert not f2 and v2 == pytest.approx(1.4 - 0.2)
    noisy = {**ok, "psi_f": 0.02}
    v3, f3 = objective_value({"motor": noisy, "sensor": ok}, "fbeta")
    assert not f3 and v3 == pytest.approx(1.6 - 1.0)
    v4, _ = objective_value(scores, "latency")
    assert v4 == pytest.approx(-2.0)
    # a higher Ψ_T floor (--min-psi-t) turns the same scores infeasible, by its penalty
    v5, f5 = objective_value(scores, "delta", min_psi_t=0.95)
    assert not f5 and v5 == pytest.approx(1.4 - 2 * 2 * 0.05)
    assert objective_value(scores, "delta", min_psi_t=0.9) == (pytest.approx(1.4), True)


def test_space_weights_and_strides_map_to_the_config():
    p = paper_params()
    assert p["motor.stride"] == p["sensor.stride"] == 300.0
    cfg = config_from({**p, "motor.v_weight": 2.0, "sensor.stride": 90.0})
    assert cfg.motor.weights == (2.0, 1.0, 1.0) and cfg.sensor.stride == 90
    assert cfg.motor.stride is None and cfg.period("sensor") == 90


def test_config_toml_round_trips_every_grid_point():
    rng = np.random.default_rng(0)
    for _ in range(20):
        params = {}
        for k in KNOBS:
            n = round((k.high - k.low) / k.step)
            params[k.name] = round(k.low + k.step * int(rng.integers(0, n + 1)), 6)
        text = config_toml(params, "header line")
        got = ModelConfig.from_dict(__import__("tomllib").loads(text))
        assert got == config_from(params)
    assert config_from(paper_params()) == ModelConfig()


@pytest.mark.parametrize(
    "args",
    [
        ["--objective", "speed"],  # a usage error (the choice list)
        ["--trials", "0"],
        ["--train-seed", "7", "--held-out-seed", "7"],
        ["--min-psi-t", "1.5"],
        ["--executor", "process", "--scheduler", "tcp://127.0.0.1:1"],
    ],
)
def test_cli_refusals_are_one_line_and_write_nothing(tmp_path, capsys, args):
    from aapd_tools.cli.main import main

    out = tmp_path / "t"
    with pytest.raises(SystemExit) as exc:
        main(["tune", *args, "--out", str(out)])
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_out_checked_first_and_the_help_is_a_man_page(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    res = CliRunner().invoke(app, ["tune", "--out", str(other), "--trials", "1"])
    assert res.exit_code == 2 and "other things" in res.stderr
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]
    afile = tmp_path / "f.txt"
    afile.write_text("x")
    res = CliRunner().invoke(app, ["tune", "--out", str(afile)])
    assert res.exit_code == 2 and "is a file" in res.stderr
    res = CliRunner().invoke(app, ["tune", "--out", str(tmp_path / "no" / "such")])
    assert res.exit_code == 2 and "does not exist" in res.stderr
    res = CliRunner().invoke(app, ["tune", "--help"])
    assert res.exit_code == 0
    for word in ("Usage: aapd tune --out DIR [OPTIONS]", "--executor process|dask",
                 "--scheduler tcp://HOST:8786", "--workers N", "delta|fbeta|latency"):  # fmt: skip
        assert word in res.stdout, word


def test_profiles_paper_is_the_default_and_tuned_is_a_committed_config():
    from aapd_tools.model.profiles import PROFILES, profile_config, profile_path

    assert PROFILES == ("paper", "tuned", "normal")
    assert profile_path("paper") is None
    assert profile_config("paper") == ModelConfig()
    tuned = profile_config("tuned")
    assert tuned != ModelConfig()
    text = profile_path("tuned").read_text(encoding="utf-8")
    assert "aapd tune" in text and "held-out seed" in text  # provenance in its header
    with pytest.raises(ConfigError, match="profile"):
        profile_path("fast")

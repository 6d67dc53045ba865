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
    # false alarms per healthy robot-hour: within 0.05 feasible, above it penalised 1 per
    # alarm per robot-hour over (two sensor alarms an hour at N = 10: 0.2)
    calm = {**ok, "fp_per_robot_hour": 0.05}
    assert objective_value({"motor": calm, "sensor": calm}, "delta") == (pytest.approx(1.4), True)
    alarms = {**ok, "fp_per_robot_hour": 0.2}
    v6, f6 = objective_value({"motor": calm, "sensor": alarms}, "delta")
    assert not f6 and v6 == pytest.approx(1.4 - 0.15)


def test_scores_carry_false_alarms_per_robot_hour():
    from aapd_tools.tune.trial import score_results

    row = {"robot": "tb3_1", "psi_t": None, "time_tp_s": 0.0, "time_fp_s": 30.0,
           "time_fn_s": 0.0, "time_healthy_s": 1800.0, "time_faulty_s": 0.0}  # fmt: skip
    res = [{"channel": "motor", "replicate": k, "sudden": 0, "rows": [row], "delta_tp": [],
            "latency_s": [], "fp_onsets": k} for k in (1, 2)]  # fmt: skip
    s = score_results(res)["motor"]
    assert s["fp_per_robot_hour"] == pytest.approx(3 / 1.0)  # 3 onsets in 2 × 0.5 h
    old = [{k: v for k, v in r.items() if k != "fp_onsets"} for r in res]  # cached before
    assert "fp_per_robot_hour" not in score_results(old)["motor"]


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


def test_start_of_inverts_the_space_and_keeps_the_rest_fixed():
    from aapd_tools.model.profiles import profile_config
    from aapd_tools.tune.space import start_of

    assert start_of(ModelConfig()) == (paper_params(), {})
    tuned = profile_config("tuned")
    assert config_from(*start_of(tuned)) == tuned
    other = ModelConfig.from_dict({"u": 1.0, "y_f": 1.0, "clip": True, "matching": "per-dimension",
                                   "motor": {"k1": 0.3, "k2": 0.5, "stride": 60,
                                             "window": {"s": 3.0, "k": 2}}})  # fmt: skip
    params, fixed = start_of(other)
    assert params["u"] == 1.0 and params["motor.k2"] == 0.5 and params["motor.stride"] == 60.0
    assert fixed == {"y_f": 1.0, "clip": True, "matching": "per-dimension",
                     "motor": {"k1": 0.3, "window": {"k": 2}}}  # fmt: skip
    text = config_toml(params, "refined", fixed)
    assert ModelConfig.from_dict(__import__("tomllib").loads(text)) == other
    odd = ModelConfig.from_dict({"dp_max": 1 / 600, "y_f": 1 / 3})  # unsearched: kept exactly
    text = config_toml(*start_of(odd)[:1], "", start_of(odd)[1])
    assert ModelConfig.from_dict(__import__("tomllib").loads(text)) == odd
    for bad in ({"u": 1.25}, {"motor": {"k3": 2.5}}, {"motor": {"stride": 45}}):
        with pytest.raises(ConfigError, match="grid"):
            start_of(ModelConfig.from_dict(bad), "x.toml")
    # a one-channel tune holds the other knobs as given: only its own must be on the grid
    from aapd_tools.tune.space import searched

    held = ModelConfig.from_dict({"u": 1.25, "sensor": {"stride": 45}})
    params, _ = start_of(held, "x.toml", searched(("motor",)))
    assert params["u"] == 1.25 and config_from(params) == held
    with pytest.raises(ConfigError, match="grid"):
        start_of(held, "x.toml", searched(("sensor",)))


def test_a_start_point_is_trial_one_its_fixed_settings_stay_and_a_resume_keeps_it(tmp_path):
    from aapd_tools.tune.space import start_of

    params, fixed = start_of(ModelConfig.from_dict({"F": 0.5, "y_f": 2.0, "motor": {"k1": 0.3}}))
    kw = {"trials": 2, "workers": 1, "train_seed": 11, "held_out_seed": 22,
          "replicates": (1, 1), "duration_s": SHORT}  # fmt: skip
    summary = tune(tmp_path, start=params, fixed=fixed, origin="a.toml:\naapd tune: trial 3",
                   **kw)  # fmt: skip
    head = (tmp_path / "tuned.toml").read_text().splitlines()
    assert "# from a.toml:" in head and "#   aapd tune: trial 3" in head  # its provenance
    rows = (tmp_path / "trials.csv").read_text().splitlines()[1:]
    assert [float(x) for x in rows[1].split(",")[3:]] == list(params.values())
    cfg = ModelConfig.from_toml(tmp_path / "tuned.toml")
    assert cfg.y_f == 2.0 and cfg.motor.k1 == 0.3  # kept whichever trial won
    assert summary["fixed"] == fixed and summary["start_params"] == params
    assert set(summary["held_out_scores"]["start"]) == {"motor", "sensor"}  # scored out of sample
    assert "start (--from), held-out" in (tmp_path / "tuning.md").read_text()
    with pytest.raises(ConfigError, match="other settings"):
        tune(tmp_path, **{**kw, "trials": 3})  # the same folder without the start point


def test_a_start_file_gives_its_knobs_and_its_header_as_the_origin(tmp_path):
    from aapd_tools.tune.run import read_start

    start = tmp_path / "s.toml"
    start.write_text(
        "# aapd tune: trial 7\n# from a.toml:\n#   aapd tune: trial 3\nu = 1.0\n# no\n"
    )
    params, fixed, origin = read_start(start)
    assert params["u"] == 1.0 and fixed == {}
    assert origin == f"{start}:\naapd tune: trial 7\nfrom a.toml:\n  aapd tune: trial 3"


@pytest.mark.parametrize("text", ["u = 1.25\n", "[motor]\nk9 = 1\n", None])
def test_cli_refuses_a_start_config_in_one_line_before_any_work(tmp_path, capsys, text):
    from aapd_tools.cli.main import main

    start = tmp_path / "start.toml"
    if text is not None:
        start.write_text(text)
    out = tmp_path / "t"
    with pytest.raises(SystemExit) as exc:
        main(["tune", "--from", str(start), "--out", str(out)])
    _, err = capsys.readouterr()
    assert exc.value.code == 2 and err.startswith("error:") and str(start) in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_start_at_the_papers_values_is_not_run_twice(tmp_path):
    kw = {"trials": 2, "workers": 1, "train_seed": 11, "held_out_seed": 22,
          "replicates": (1, 1), "duration_s": SHORT, "channels": ("sensor",)}  # fmt: skip
    tune(tmp_path, start=paper_params(), fixed={}, **kw)
    rows = (tmp_path / "trials.csv").read_text().splitlines()[1:]
    assert rows[0].split(",")[3:] != rows[1].split(",")[3:]  # trial 1 sampled, not a copy


def test_a_one_channel_tune_searches_its_own_knobs_and_holds_the_rest(tmp_path, monkeypatch):
    from aapd_tools.tune.space import searched, start_of

    assert searched(("motor", "sensor")) == KNOBS
    own = [k.name for k in searched(("sensor",))]
    assert own == ["sensor.k2", "sensor.k3", "sensor.window.s", "sensor.stride"]
    seen: list[tuple[str, int]] = []
    real = trial_mod._table
    monkeypatch.setattr(trial_mod, "_table", lambda job: seen.append((job.channel, job.seeds.seed))
                        or real(job))  # fmt: skip
    params, fixed = start_of(ModelConfig.from_dict({"u": 1.0, "motor": {"k2": 0.5}}))
    summary = tune(tmp_path, trials=3, workers=1, train_seed=11, held_out_seed=22,
                   replicates=(1, 1), duration_s=SHORT, start=params, fixed=fixed,
                   channels=("sensor",))  # fmt: skip
    assert {ch for ch, seed in seen if seed == 11} == {"sensor"}  # trials score the sensor
    assert {ch for ch, seed in seen if seed == 22} == {"motor", "sensor"}  # held-out: both
    header = (tmp_path / "trials.csv").read_text().splitlines()[0].split(",")
    assert header[3:] == own
    best = summary["best_params"]
    assert best["u"] == 1.0 and best["motor.k2"] == 0.5  # held at the start point
    assert set(summary["held_out_scores"]["best"]) == {"motor", "sensor"}
    assert "sensor knobs only" in (tmp_path / "tuned.toml").read_text()


def test_the_sudden_drop_constraint_scores_its_own_runs_and_is_validated(tmp_path, monkeypatch):
    from aapd_tools.tune.trial import score_results

    row = {"psi_t": 0.9, "time_tp_s": 10.0, "time_fp_s": 1.0, "time_fn_s": 0.0,
           "time_healthy_s": 100.0}  # fmt: skip
    drop = {**row, "psi_t": None, "time_fp_s": 6.0, "time_healthy_s": 200.0}
    res = [{"channel": "motor", "rows": [row], "delta_tp": [0.7], "latency_s": [50.0]},
           {"channel": "motor", "sudden": 5, "rows": [drop, drop], "delta_tp": [0.5],
            "latency_s": [9.0]}]  # fmt: skip
    s = score_results(res)["motor"]
    assert s["psi_f"] == pytest.approx(0.01) and s["delta_tp"] == 0.7  # single-degrading only
    assert s["psi_f_sudden"] == pytest.approx(0.03)
    ok = {"psi_t": 0.9, "psi_f": 0.0, "delta_tp": 0.7, "fbeta": 0.8, "latency_s": 100.0}
    v, f = objective_value({"motor": {**ok, "psi_f_sudden": 0.03}}, "delta")
    assert not f and v == pytest.approx(0.7 - 2.0)  # 100 per unit over the 0.01 budget
    assert objective_value({"motor": {**ok, "psi_f_sudden": 0.01}}, "delta") == (0.7, True)
    s = SeedSet("train", 5, 1, SHORT)
    for bad in (-1, 10, True):
        with pytest.raises(ConfigError, match="--sudden"):
            run_study(out=tmp_path, trials=1, train=s, held_out=SeedSet("h", 6, 1),
                      executor=SerialExecutor(), sudden=bad)  # fmt: skip
    seen: list[int] = []
    real = trial_mod._table
    monkeypatch.setattr(trial_mod, "_table", lambda job: seen.append(job.sudden) or real(job))
    summary = tune(tmp_path / "t", trials=1, workers=1, train_seed=11, held_out_seed=22,
                   replicates=(2, 1), duration_s=SHORT, channels=("sensor",), sudden=3)  # fmt: skip
    assert seen.count(3) >= 1 + 2  # one training sudden run per trial, then held-out ones
    assert "psi_f_sudden" in summary["train_scores"]["best"]["sensor"]
    assert "psi_f_sudden" in summary["held_out_scores"]["best"]["motor"]
    assert "Ψ_F ≤ 0.01 at K = 3" in (tmp_path / "t" / "tuned.toml").read_text()


def test_equal_values_go_to_the_trial_with_fewer_false_alarms():
    import optuna

    from aapd_tools.tune.search import best_trial, false_alarms

    study = optuna.create_study(direction="maximize")
    dist = {"x": optuna.distributions.FloatDistribution(0, 1)}
    rows = ((0.7, 0.001, 0.019, True), (0.7, 0.001, 0.013, True), (0.7, 0.0, 0.0, False),
            (0.6, 0.0, 0.0, True))  # fmt: skip
    for value, psi_f, drop, feasible in rows:
        scores = {"motor": {"psi_f": psi_f, "psi_f_sudden": drop}}
        study.add_trial(optuna.trial.create_trial(
            params={"x": 0.5}, distributions=dist, value=value,
            user_attrs={"scores": scores, "feasible": feasible}))  # fmt: skip
    assert best_trial(study).number == 1  # the tie at 0.7 broken by Ψ_F; infeasible never wins
    assert false_alarms({"motor": {"psi_f": 0.01, "psi_f_sudden": float("nan")},
                         "sensor": {"psi_f": 0.02}}) == pytest.approx(0.03)  # fmt: skip

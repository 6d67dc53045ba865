"""Channel files and field expressions: any robot, any signal (issue 26)."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aapd_tools.channels import ChannelSpec, channels_from_dict, load_channels
from aapd_tools.errors import ConfigError, TelemetryError
from aapd_tools.fieldexpr import Abs, Product, parse
from aapd_tools.fieldexpr import Path as FPath
from aapd_tools.ingest import ingest
from aapd_tools.ingest.topic_map import topic_map_from_dict
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.sim.foreign import write_skid_steer
from aapd_tools.telemetry import read_table, validate, write_table

MINIMAL = """
[channels.wheel_effort]
topic = "/{robot}/joint_states"
fields = ["effort[0]", "effort[1]", "effort[2]", "effort[3]"]
"""


@pytest.fixture(scope="module")
def skid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Six rovers, rover_3's rear-left bearing wearing from 240 s (of 600 s)."""
    path = tmp_path_factory.mktemp("skid") / "skid.mcap"
    return write_skid_steer(path, n_robots=6, duration_s=600.0, worn=2, wheel=1,
                            fault_s=240.0, seed=5)  # fmt: skip


def _file(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "ch.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_grammar_forms() -> None:
    e = parse("effort[name=front_left]")
    assert isinstance(e, FPath) and e.steps[-1].select == "front_left"
    assert parse("position.0") == parse("position[0]")
    p = parse("abs(voltage*current)")
    assert isinstance(p, Abs) and isinstance(p.arg, Product) and len(p.arg.factors) == 2
    assert [s.name or s.index for s in parse("status[1].voltage").steps] == ["status", 1, "voltage"]


@pytest.mark.parametrize("bad", ["", "effort[", "a..b", "abs(x", "x*", "effort[name=]x", "3x y"])
def test_bad_expression_is_one_line_naming_it(bad: str) -> None:
    with pytest.raises(ConfigError) as err:
        channels_from_dict({"channels": {"c": {"topic": "/{robot}/j", "fields": [bad]}}})
    text = str(err.value)
    assert "\n" not in text and "channels.c.fields" in text
    with pytest.raises(ConfigError, match=r"topic map: fields\.v"):
        topic_map_from_dict({"fields": {"v": bad or " "}})


def test_channel_file_keys(tmp_path: Path) -> None:
    (spec,) = load_channels(_file(tmp_path, MINIMAL))
    assert spec.columns[1] == "ch.wheel_effort.effort[1]"
    assert spec.when == "moving" and not spec.scale
    with pytest.raises(ConfigError, match=r"channels\.x\.colour: unknown key"):
        channels_from_dict({"channels": {"x": {"topic": "/a", "fields": ["data"], "colour": 1}}})
    with pytest.raises(ConfigError, match=r"channels\.x: fields is missing"):
        channels_from_dict({"channels": {"x": {"topic": "/a"}}})
    with pytest.raises(ConfigError, match="scale"):
        ChannelSpec("x", "/a", ("data",), scale=((1.0, 0.0),))


def test_paper_config_unchanged_by_channels() -> None:
    spec = ChannelSpec("w", "/{robot}/j", ("effort[0]",))
    base = ModelConfig()
    assert "channels" not in base.to_dict()
    with_ch = ModelConfig(channels=(spec,))
    assert with_ch.config_hash() != base.config_hash()
    back = ModelConfig.from_dict(with_ch.to_dict())
    assert back == with_ch and back.config_hash() == with_ch.config_hash()


def test_ingest_resolves_index_name_and_product(skid: Path, tmp_path: Path) -> None:
    text = """
[channels.w]
topic = "/{robot}/joint_states"
fields = ["effort[name=rear_left]", "effort[1]", "abs(velocity[0])*2", "effort[name=nope]"]
truth = "data"
truth_topic = "/{robot}/wheel_health"
[channels.volts]
topic = "/{robot}/battery_volts"
fields = ["data"]
"""
    specs = load_channels(_file(tmp_path, text))
    res = ingest([skid], channels=specs)
    t = res.telemetry
    validate(t)
    a, b = t["ch.w.effort[name=rear_left]"].to_numpy(), t["ch.w.effort[1]"].to_numpy()
    np.testing.assert_array_equal(a, b)  # rear_left is the second joint
    assert np.all(t["ch.w.abs(velocity[0])*2"].to_numpy() >= 0)
    assert t["ch.w.effort[name=nope]"].isna().all()
    v = t["ch.volts.data"].to_numpy()
    assert np.isfinite(v).mean() > 0.99 and 23.0 < np.nanmedian(v) < 25.3  # Float32 volts
    gt = t.loc[t["robot"] == "rover_3", "gt.w"].to_numpy()
    assert gt[0] == 1.0 and gt[-1] < 0.5  # the worn robot's health falls
    doc = res.report.robots["rover_1"]["channels"]["w"]
    assert doc["topic"] == "/rover_1/joint_states"
    assert doc["fields"]["effort[name=rear_left]"] == "effort[1]"
    assert doc["fields"]["effort[name=nope]"] is None
    assert any("effort[name=nope] is not a field of /rover_1/joint_states" in w
               for w in res.report.warnings)  # fmt: skip
    out = write_table(t, tmp_path / "t.parquet")
    back, _ = read_table(out)
    pd.testing.assert_frame_equal(back, t)


def test_extra_columns_must_be_float(skid: Path) -> None:
    t = ingest([skid]).telemetry
    t["ch.x.data"] = np.ones(len(t))
    validate(t)
    t["ch.x.data"] = t["ch.x.data"].astype(np.float32)
    with pytest.raises(TelemetryError, match=r"ch\.x\.data"):
        validate(t)
    t = t.drop(columns="ch.x.data")
    t["other"] = 1.0
    with pytest.raises(TelemetryError, match="unexpected column 'other'"):
        validate(t)


def test_float32_battery_by_topic_map(skid: Path) -> None:
    tmap = topic_map_from_dict({"robots": {"rover_1": {"odom": "/rover_1/odom",
                                                       "battery": "/rover_1/battery_volts"}},
                                "fields": {"voltage": "data"}})  # fmt: skip
    res = ingest([skid], topic_map=tmap)
    text = "\n".join(res.report.warnings)
    assert "BatteryState" not in text
    assert "no field for" not in text
    assert "power unavailable (/rover_1/battery_volts: no current)" in text
    assert res.report.robots["rover_1"]["power"] == "unavailable: Float32 no current"


def test_minimal_channel_finds_worn_robot(skid: Path, tmp_path: Path) -> None:
    specs = load_channels(_file(tmp_path, MINIMAL))
    table = ingest([skid], channels=specs).telemetry
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tl = run_detection(table, ModelConfig(channels=specs), None,
                           ["motor", "wheel_effort"], candidates=False).timeline  # fmt: skip
    ch = tl[tl["channel"] == "wheel_effort"]
    worn = ch[ch["robot"] == "rover_3"]
    assert worn.loc[worn["t_ns"] > 240e9, "detected"].any()
    assert not worn.loc[worn["t_ns"] < 240e9, "detected"].any()
    healthy = ch[ch["robot"] != "rover_3"].groupby("robot", observed=True)["detected"].mean()
    assert (healthy <= 0.02).all(), healthy.to_dict()


def test_as_swarm_finds_the_worn_run(tmp_path: Path) -> None:
    from aapd_tools.errors import ModelError
    from aapd_tools.workflows.detect import detect_files

    runs = []
    day = 86400 * 10**9
    for k in range(6):  # one rover, six runs on six days; run 4 wears from 240 s
        runs.append(write_skid_steer(tmp_path / f"day{k + 1}.mcap", n_robots=1,
                                     worn=0 if k == 3 else None, wheel=1, fault_s=240.0,
                                     seed=40 + k, start_ns=1_700_000_000 * 10**9 + k * day))
    chfile = _file(tmp_path, MINIMAL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = detect_files(runs, tmp_path / "d.parquet", channels=chfile, as_swarm=True)
    rows = {(r["robot"], r["channel"]): r for r in res.robots}
    assert {r for r, _ in rows} == {f"day{k}" for k in range(1, 7)}
    assert {r["run"] for r in res.robots} == {"swarm"}
    assert rows[("day4", "wheel_effort")]["first_onset_s"] > 240.0
    for k in (1, 2, 3, 5, 6):
        assert rows[(f"day{k}", "wheel_effort")]["time_detected_s"] <= 0.02 * 600
    with pytest.raises(ModelError, match="at least 2 recordings"):
        detect_files(runs[:1], tmp_path / "e.parquet", as_swarm=True)
    (tmp_path / "b").mkdir()
    twin = (tmp_path / "b" / "day1.mcap")
    twin.write_bytes(runs[0].read_bytes())
    with pytest.raises(ModelError, match="same stem 'day1'"):
        detect_files([runs[0], twin], tmp_path / "e.parquet", as_swarm=True)


def test_cli_refuses_a_bad_expression_in_one_line(tmp_path: Path, capsys) -> None:
    from aapd_tools.cli.main import main

    bad = _file(tmp_path, '[channels.w]\ntopic = "/{robot}/j"\nfields = ["effort["]\n')
    for cmd in ("detect", "ingest"):
        argv = [cmd, str(bad), "--channels", str(bad), "--out", str(tmp_path / f"{cmd}.parquet")]
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and "'effort['" in err[0], err


def _run(table: pd.DataFrame, specs: tuple[ChannelSpec, ...], chans: list[str]) -> pd.DataFrame:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_detection(table, ModelConfig(channels=specs), None, chans,
                             candidates=False).timeline  # fmt: skip


def test_truth_gives_metrics_and_options_act(skid: Path, tmp_path: Path) -> None:
    from aapd_tools.workflows.detect import metrics_summary, summary_rows

    text = MINIMAL + 'truth = "data"\ntruth_topic = "/{robot}/wheel_health"\n'
    specs = load_channels(_file(tmp_path, text))
    table = ingest([skid], channels=specs).telemetry
    tl = _run(table, specs, ["wheel_effort"])
    assert set(tl["channel"].astype(str)) == {"wheel_effort"}
    worn = tl[tl["robot"] == "rover_3"]
    np.testing.assert_allclose(worn["d_true"].iloc[-1], 1 / 2.5, atol=0.01)
    m = metrics_summary(tl)
    assert m is not None and m["wheel_effort"]["psi_f"] == 0.0
    assert m["wheel_effort"]["tp_onsets"] >= 1 and m["wheel_effort"]["fp_onsets"] == 0
    assert {r["channel"] for r in summary_rows(tl)} == {"wheel_effort"}
    # a scale given is used as given (a huge axis: nothing stands out)
    wide = (dataclasses.replace(specs[0], scale=((-1e4, 1e4),) * 4),)
    assert not _run(table, wide, ["wheel_effort"])["detected"].any()
    # a loose tolerance: every paratope matches every window, the worn one is suppressed
    loose = (dataclasses.replace(specs[0], tolerance=40.0),)
    assert not _run(table, loose, ["wheel_effort"])["detected"].any()
    # "always": every sample counts (the default, "moving", counts the moving ones)
    always = (dataclasses.replace(specs[0], when="always"),)
    tl_m = _run(table, always, ["wheel_effort"])
    assert tl_m.loc[tl_m["robot"] == "rover_3", "detected"].any()


def test_a_file_motor_replaces_the_builtin(skid: Path, tmp_path: Path) -> None:
    text = '[channels.motor]\ntopic = "/{robot}/joint_states"\nfields = ["effort[1]"]\n'
    specs = load_channels(_file(tmp_path, text))
    table = ingest([skid], channels=specs).telemetry
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run_detection(table, ModelConfig(channels=specs), None, ["motor"],
                            candidates=False)  # fmt: skip
    assert res.plan.dims["motor"] == ("ch.motor.effort[1]",)
    worn = res.timeline[res.timeline["robot"] == "rover_3"]
    assert worn["detected"].any()


def test_train_repertoire_learns_a_channel_file_channel(skid: Path, tmp_path: Path) -> None:
    from aapd_tools.workflows.train import train_files

    chfile = _file(tmp_path, MINIMAL + "scale = [2.5, 9.0]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = train_files([skid], tmp_path / "y.parquet", channels=chfile)
    assert "wheel_effort" in res.channels and res.sizes["wheel_effort"] > 0
    assert set(res.labels["wheel_effort"]) == {"unlabelled"}  # no motor/sensor label
    assert res.repertoire.paratopes["wheel_effort"].shape[1] == 4  # its four fields


def test_fit_builds_aapd_y_for_a_channel_file(skid: Path, tmp_path: Path) -> None:
    from aapd_tools.workflows.detectors import fit_files

    chfile = _file(tmp_path, MINIMAL + "scale = [2.5, 9.0]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = fit_files([skid], tmp_path / "m.model", detector="aapd", channels=chfile)
    assert "wheel_effort" in res.describe["repertoire"]["channels"]
    assert res.detector.config.channels[0].name == "wheel_effort"


def test_report_has_a_channel_file_channel(skid: Path, tmp_path: Path) -> None:
    from aapd_tools.report.build import write_report
    from aapd_tools.workflows.detect import detect_files

    chfile = _file(tmp_path, MINIMAL + 'truth = "data"\ntruth_topic = "/{robot}/wheel_health"\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        detect_files([skid], tmp_path / "d.parquet", channels=chfile)
        write_report([tmp_path / "d.parquet"], tmp_path / "rep", max_timelines=0)
    text = (tmp_path / "rep" / "report.md").read_text(encoding="utf-8")
    assert "**wheel_effort**" in text


def test_minimal_file_on_drones_motor_temperature(tmp_path: Path) -> None:
    from aapd_tools.sim.foreign import write_drones

    bag = write_drones(tmp_path / "drones.mcap", n_robots=6, slow=None, hot=2, seed=11)
    specs = channels_from_dict({"channels": {"temp": {"topic": "/{robot}/motor_temp",
                                                      "fields": ["data"]}}})  # fmt: skip
    table = ingest([bag], channels=specs).telemetry
    ch = _run(table, specs, ["temp"])
    hot = ch[ch["robot"] == "drone_3"]
    assert hot.loc[hot["t_ns"] > 240e9, "detected"].any()
    assert not hot.loc[hot["t_ns"] < 240e9, "detected"].any()
    healthy = ch[ch["robot"] != "drone_3"].groupby("robot", observed=True)["detected"].mean()
    assert (healthy <= 0.02).all(), healthy.to_dict()


def test_topic_patterns() -> None:
    from aapd_tools.channels import topic_robot

    assert topic_robot("/{robot}/joint_states", "/r2/joint_states") == "r2"
    assert topic_robot("/robots/{robot}/joints", "/robots/a_1/joints") == "a_1"
    assert topic_robot("/{robot}/joint_states", "/joint_states") == ""  # one-robot bag
    assert topic_robot("/{robot}/joint_states", "/a/b/joint_states") is None
    assert topic_robot("/{robot}/joint_states", "/r2/other") is None
    assert topic_robot("/wheels", "/wheels") == "" and topic_robot("/wheels", "/x") is None

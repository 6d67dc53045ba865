"""`aapd detect` and `aapd train-repertoire` on telemetry Parquet files."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from synth import synthetic_table
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.model.timeline import read_timeline
from aapd_tools.telemetry import write_table

runner = CliRunner()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("tel")
    out = []
    for s in (1, 2, 3):
        out.append(
            write_table(synthetic_table(6, 150.0, seed=s, fault_at_s=30.0), d / f"r{s}.parquet")
        )
    write_table(synthetic_table(6, 120.0, seed=4, gamma=False), d / "nogamma.parquet")
    write_table(synthetic_table(1, 120.0, seed=5, faulty=None), d / "alone.parquet")
    return d, out


def test_train_then_detect(files, tmp_path):
    _, (a, b, c) = files
    y1 = tmp_path / "y1.parquet"
    r = runner.invoke(app, ["train-repertoire", str(a), str(b), "--out", str(y1), "--json"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    assert info["order"] == 1 and info["sizes"]["motor"] > 0
    out = tmp_path / "det.parquet"
    r = runner.invoke(
        app,
        ["detect", str(c), "--repertoire", str(y1), "--order", "1", "--out", str(out), "--json"],
    )
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["order"] == 1 and summary["matching"] == "joint"
    assert summary["metrics"]["motor"]["psi_t"] > 0.5
    assert summary["metrics"]["motor"]["psi_f"] == 0.0
    caught = [x for x in summary["robots"] if x["detections"]]
    assert {x["robot"] for x in caught} == {"tb3_00"}
    _, meta = read_timeline(out)
    assert meta["aapd.order"] == "1" and json.loads(meta["aapd.config"])["matching"] == "joint"
    assert json.loads(meta["aapd.repertoire"])["order"] == 1
    # Y_2 from order-1 runs, with --from
    y2 = tmp_path / "y2.parquet"
    r = runner.invoke(app, ["train-repertoire", str(a), "--from", str(y1), "--out", str(y2)])
    assert r.exit_code == 0, r.output
    # human output: table on stdout
    r = runner.invoke(app, ["detect", str(c), "--out", str(tmp_path / "d0.parquet")])
    assert r.exit_code == 0 and "tb3_00" in r.stdout and "Ψ_T" in r.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--order", "2"], "--order 2 needs --repertoire"),
        (["--config", "/nonexistent.toml"], "cannot read config"),
    ],
)
def test_bad_options_one_line(files, tmp_path, args, message):
    _, (a, *_) = files
    r = runner.invoke(app, ["detect", str(a), "--out", str(tmp_path / "x.parquet"), *args])
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_inputs(files, tmp_path):
    d, (a, *_) = files
    r = runner.invoke(
        app, ["detect", str(d / "alone.parquet"), "--out", str(tmp_path / "x.parquet")]
    )
    assert r.exit_code == 2 and "at least 2 robots" in r.stderr
    r = runner.invoke(
        app, ["detect", str(tmp_path / "nope.parquet"), "--out", str(tmp_path / "y.parquet")]
    )
    assert r.exit_code == 2 and r.stderr.startswith("error: ")
    # missing gamma: the sensor channel says why, the motor channel runs
    out = tmp_path / "ng.parquet"
    r = runner.invoke(app, ["detect", str(d / "nogamma.parquet"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "warning: sensor channel cannot run: the input has no handshake distance" in r.stderr
    tl, _ = read_timeline(out)
    assert set(tl["channel"].astype(str)) == {"motor"}
    # a motor-only repertoire refused for the sensor channel
    y = tmp_path / "ym.parquet"
    assert (
        runner.invoke(
            app, ["train-repertoire", str(a), "--channel", "motor", "--out", str(y)]
        ).exit_code
        == 0
    )
    r = runner.invoke(
        app,
        [
            "detect",
            str(a),
            "--channel",
            "sensor",
            "--repertoire",
            str(y),
            "--out",
            str(tmp_path / "z.parquet"),
        ],
    )
    assert r.exit_code == 2 and "cannot be used for sensor" in r.stderr
    # existing output refused before any work
    r = runner.invoke(app, ["detect", str(a), "--out", str(out)])
    assert r.exit_code == 2 and "exists" in r.stderr


def test_maintenance_log_labels_and_partial_repertoire(files, tmp_path):
    _, (a, b, _c) = files
    log = tmp_path / "log.csv"
    log.write_text("robot,time_s,part\ntb3_00,140,right\n")
    y = tmp_path / "y.parquet"
    r = runner.invoke(
        app, ["train-repertoire", str(a), "--out", str(y), "--maintenance-log", str(log), "--json"]
    )
    assert r.exit_code == 0, r.output
    labels = json.loads(r.stdout)["labels"]
    assert set(labels["motor"]) <= {"right", "false-positive"} and "right" in labels["motor"]
    assert set(labels["sensor"]) == {"false-positive"}  # a motor repair: not the sensor
    ym = tmp_path / "ym.parquet"
    r = runner.invoke(app, ["train-repertoire", str(a), "--channel", "motor", "--out", str(ym)])
    assert r.exit_code == 0
    out = tmp_path / "d.parquet"
    r = runner.invoke(app, ["detect", str(b), "--repertoire", str(ym), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "warning: repertoire has no sensor channel: running motor" in r.stderr
    tl, _ = read_timeline(out)
    assert set(tl["channel"].astype(str)) == {"motor"}


def test_detect_reads_a_bag(tmp_path):
    sim_out = tmp_path / "sim"
    r = runner.invoke(
        app,
        [
            "simulate",
            "--scenario",
            "complete-failure",
            "--robots",
            "4",
            "--duration",
            "120",
            "--set",
            "fault=H2",
            "--out",
            str(sim_out),
        ],
    )
    assert r.exit_code == 0, r.output  # a broken simulator fails here, it is not skipped
    bag = next(sim_out.glob("*.mcap"))
    out = tmp_path / "det.parquet"
    r = runner.invoke(app, ["detect", str(bag), "--channel", "motor", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert {x["robot"] for x in summary["robots"]} == {f"tb3_{i}" for i in range(4)}
    tl, meta = read_timeline(out)
    assert "aapd.scenario" in meta and tl["computed"].any()


def test_detect_without_ingest_fails_loudly(files, tmp_path):
    _, (a, *_) = files
    out = tmp_path / "d.parquet"
    code = (
        "import sys; sys.modules['aapd_tools.ingest'] = None\n"
        "from aapd_tools.cli.main import main\n"
        f"main(['detect', {str(a)!r}, '--out', {str(out)!r}])"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    # a packaging error is a traceback naming the module, not a Parquet-only run
    assert (
        r.returncode == 1 and "ModuleNotFoundError" in r.stderr and "aapd_tools.ingest" in r.stderr
    )
    assert not out.exists()

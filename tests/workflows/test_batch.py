"""Many recordings, one run each: the dataset, the summary, bad inputs, report, ingest."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.errors import ModelError
from aapd_tools.execute import SerialExecutor
from aapd_tools.model.dataset import read_dataset
from aapd_tools.model.timeline import read_timeline
from aapd_tools.report.inputs import load_detections
from aapd_tools.workflows import batch
from aapd_tools.workflows.detect import detect_files
from aapd_tools.workflows.recordings import expand_recordings

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"
BAGS = ("motor.mcap", "sensor-rosbag2", "complete-h1-ros1.bag")
runner = CliRunner()


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> Path:
    """A folder of the three fixture bags and one that is not a bag."""
    d = tmp_path_factory.mktemp("bags")
    for name in BAGS:
        (d / name).symlink_to(FIXTURES / name)
    (d / "broken.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)  # a torn MCAP
    (d / ".partial.mcap").write_bytes(b"")  # hidden: not a recording
    (d / "notes.txt").write_text("not a bag", encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def one_file(bags, tmp_path_factory):
    """The good bags through the one-file form, in run-name order (the dataset's order)."""
    path = tmp_path_factory.mktemp("one") / "one.parquet"
    res = detect_files([bags / n for n in sorted(BAGS)], path)
    return path, res


@pytest.fixture(scope="module")
def detected(bags, tmp_path_factory):
    """``aapd detect BAGS_DIR --out DET --workers 2`` once, for the tests that read it."""
    out = tmp_path_factory.mktemp("det") / "det"
    r = runner.invoke(app, ["detect", str(bags), "--out", str(out), "--workers", "2", "--json"])
    return out, r


def test_expand_recordings(bags, tmp_path):
    recs = expand_recordings([bags])
    assert [r.run for r in recs] == ["broken", "complete-h1-ros1", "motor", "sensor-rosbag2"]
    assert [r.run for r in expand_recordings([f"{bags}/*.mcap"])] == ["broken", "motor"]
    assert [r.run for r in expand_recordings([bags / "motor.mcap", f"{bags}/mo*"])] == ["motor"]
    with pytest.raises(ModelError, match="no recordings match"):
        expand_recordings([f"{bags}/*.db3"])
    with pytest.raises(ModelError, match="no such file"):
        expand_recordings([tmp_path / "nope.mcap"])
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "motor.mcap").write_bytes((FIXTURES / "motor.mcap").read_bytes())
    with pytest.raises(ModelError, match="both named 'motor'"):
        expand_recordings([bags, tmp_path / "a"])


def test_the_simulators_events_tables_are_not_recordings(tmp_path):
    sim = tmp_path / "sim"
    sim.mkdir()
    for name in ("a.parquet", "a.events.parquet", "b.parquet", "b.events.parquet"):
        (sim / name).write_bytes(b"x")
    assert [r.run for r in expand_recordings([sim])] == ["a", "b"]
    assert [r.run for r in expand_recordings([f"{sim}/*.parquet"])] == ["a", "b"]


def test_a_bad_bag_is_skipped_and_the_others_kept(detected):
    out, r = detected
    assert r.exit_code == 1, r.output
    doc = json.loads(r.stdout)
    status = {x["run"]: x["status"] for x in doc["runs"]}
    assert status == {"broken": "failed", "complete-h1-ros1": "ok", "motor": "ok",
                      "sensor-rosbag2": "ok"}  # fmt: skip
    assert doc["failed"] == 1
    assert sorted(p.name for p in out.iterdir()) == [
        "_robots.csv", "_summary.json", "run=complete-h1-ros1", "run=motor", "run=sensor-rosbag2",
    ]  # fmt: skip
    summary = json.loads((out / "_summary.json").read_text(encoding="utf-8"))
    assert summary["failed"] == 1 and "broken.mcap" in summary["runs"][0]["error"]
    robots = pd.read_csv(out / "_robots.csv")
    assert set(robots["run"]) == {"complete-h1-ros1", "motor", "sensor-rosbag2"}


def test_the_dataset_is_what_one_file_holds(detected, one_file, bags):
    out, r = detected
    good = [bags / n for n in sorted(BAGS)]
    path, single = one_file
    one, _ = read_timeline(path)
    joined, metas, runs = read_dataset(out)
    assert runs == ["complete-h1-ros1", "motor", "sensor-rosbag2"]
    pd.testing.assert_frame_equal(joined, one)
    assert pd.read_parquet(out).shape == one.shape  # any Hive reader reads it
    assert {m["aapd.inputs"] for m in metas} == {json.dumps([str(p)]) for p in good}
    assert json.loads(r.stdout)["metrics"] == single.metrics  # pooled the same way


def test_report_reads_the_dataset_like_the_file(detected, one_file, tmp_path):
    out, _ = detected
    (ds,) = load_detections([out])
    (one,) = load_detections([one_file[0]])
    pd.testing.assert_frame_equal(ds.timeline, one.timeline)
    assert (ds.order, ds.scenario, ds.label) == (one.order, one.scenario, one.label)
    r = runner.invoke(app, ["report", str(out), "--out", str(tmp_path / "rep"),
                            "--max-timelines", "0"])  # fmt: skip
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "rep" / "metrics.json").read_text(encoding="utf-8"))
    assert doc["ground_truth"] and doc["summary"]["motor"]["tp_onsets"] == 3


def test_an_existing_folder_needs_force_and_keeps_what_is_not_ours(detected, bags, tmp_path):
    out = tmp_path / "det"
    out.mkdir()
    (out / "mine.txt").write_text("keep me", encoding="utf-8")
    (out / "run=stale").mkdir()
    r = runner.invoke(app, ["detect", str(bags / "motor.mcap"), "--out", str(out)])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "--force" in r.stderr
    res = batch.detect_many([bags / "motor.mcap"], out, force=True, executor=SerialExecutor())
    assert not res.failed
    assert sorted(p.name for p in out.iterdir()) == [
        "_robots.csv", "_summary.json", "mine.txt", "run=motor",
    ]  # fmt: skip


def test_a_bug_in_one_run_is_reported_with_its_traceback(bags, tmp_path, monkeypatch):
    from aapd_tools.workflows import detect as wdetect

    real = wdetect.run_detection

    def flaky(table, config, rep, chans, run, **kw):
        if run == "motor":
            raise KeyError("a bug")
        return real(table, config, rep, chans, run, **kw)

    monkeypatch.setattr(wdetect, "run_detection", flaky)
    res = batch.detect_many([bags / "motor.mcap", bags / "complete-h1-ros1.bag"],
                            tmp_path / "d", executor=SerialExecutor())  # fmt: skip
    (bad,) = res.failed
    assert bad["run"] == "motor" and "unexpected KeyError" in bad["error"]
    assert "Traceback" in bad["traceback"]
    assert (tmp_path / "d" / "run=complete-h1-ros1").is_dir()


def test_workers_write_their_run_and_return_small_results(detected, bags, tmp_path):
    _, r = detected
    runs = json.loads(r.stdout)["runs"]
    assert all(x["worker"] != os.getpid() and x["peak_rss_mb"] > 0 for x in runs)
    job = batch.DetectJob(str(bags / "motor.mcap"), "motor", str(tmp_path), None, 0, "both",
                          None)  # fmt: skip
    one = batch.detect_one(job)
    assert (tmp_path / "run=motor" / "part-0.parquet").is_file()
    assert one["rows"] == 7200 and len(one["metric_rows"]) == 8  # 4 robots x 2 channels
    assert not any(isinstance(v, pd.DataFrame) and len(v) > 100 for v in one.values())


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--workers", "2"], "need --out DIR"),
        (["--executor", "dask"], "need --out DIR"),
    ],
)
def test_one_file_output_keeps_todays_behaviour(bags, tmp_path, args, needle):
    out = tmp_path / "x.parquet"
    r = runner.invoke(app, ["detect", str(bags / "motor.mcap"), "--out", str(out), *args])
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and needle in r.stderr
    assert not out.exists()


def test_ingest_many_bags_one_table_each(bags, tmp_path):
    out = tmp_path / "tel"
    r = runner.invoke(app, ["ingest", str(bags), "--out", str(out), "--workers", "1", "--json"])
    assert r.exit_code == 1, r.output
    doc = json.loads(r.stdout)
    assert [x["status"] for x in doc["runs"]] == ["failed", "ok", "ok", "ok"]
    assert sorted(p.name for p in out.iterdir()) == [
        "_summary.json", "complete-h1-ros1.parquet", "motor.parquet", "sensor-rosbag2.parquet",
    ]  # fmt: skip
    assert doc["runs"][2]["messages"] == 21615 and doc["runs"][2]["rows"] == 3600


def test_a_peer_is_fitted_once_and_every_run_detected_with_it(bags, tmp_path):
    """``--detector iforest --train`` with ``--out DIR``: one fit in the driver, the fitted
    forest on two workers; every partition names it with one fingerprint, the runs'
    detections are the one-file form's, and ``--train`` is an input ``--out`` may not be."""
    import pyarrow.parquet as pq

    peer = ["--detector", "iforest", "--train", str(bags / "sensor-rosbag2"),
            "--set", "n_estimators=10", "--set", "max_samples=64"]  # fmt: skip
    good = [str(bags / "complete-h1-ros1.bag"), str(bags / "motor.mcap")]  # run-name order
    out = tmp_path / "det"
    r = runner.invoke(app, ["detect", *good, *peer, "--out", str(out), "--workers", "2",
                            "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["detector"] == "iforest" and doc["failed"] == 0
    summary = json.loads((out / batch.SUMMARY).read_text(encoding="utf-8"))
    fp = summary["settings"]["training_fingerprint"]
    assert summary["detector"]["detector"] == "iforest" and fp
    assert summary["detector"]["params"]["n_estimators"] == 10
    _, metas, runs = read_dataset(out)
    assert runs == ["complete-h1-ros1", "motor"]
    for m in metas:
        assert m["aapd.detector"] == "iforest"
        assert json.loads(m["aapd.training"])["fingerprint"] == fp
    one = tmp_path / "one.parquet"
    r1 = runner.invoke(app, ["detect", *good, *peer, "--out", str(one), "--json"])
    assert r1.exit_code == 0, r1.output
    assert json.loads(pq.read_metadata(one).metadata[b"aapd.training"])["fingerprint"] == fp
    joined, _, _ = read_dataset(out)
    pd.testing.assert_frame_equal(joined, read_timeline(one)[0])
    for dest in (str(bags / "sensor-rosbag2"), str(tmp_path / "new")):  # refused before work
        r2 = runner.invoke(app, ["detect", good[0], "--detector", "gbm", "--out", dest])
        assert r2.exit_code == 2 and len(r2.stderr.strip().splitlines()) == 1, r2.output
    r3 = runner.invoke(app, ["detect", good[0], *peer, "--out", str(bags / "sensor-rosbag2")])
    assert r3.exit_code == 2 and "input" in r3.stderr, r3.output
    assert not (tmp_path / "new").exists()


def test_profile_and_d_est_reach_the_dataset(bags, tmp_path):
    from aapd_tools.model.profiles import profile_config

    out = tmp_path / "det"
    args = ["detect", str(bags / "motor.mcap"), "--out", str(out), "--workers", "1", "--json"]
    r = runner.invoke(app, [*args, "--profile", "tuned"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    summary = json.loads((out / "_summary.json").read_text(encoding="utf-8"))
    assert summary["settings"]["config_hash"] == profile_config("tuned").config_hash()
    robots = pd.read_csv(out / "_robots.csv")
    hit = robots[robots["detections"] > 0]
    assert len(hit) and hit["d_est"].between(0.0, 1.0).all()
    assert robots.loc[robots["detections"] == 0, "d_est"].isna().all()
    got = [row["d_est"] for row in doc["robots"]]
    assert [g is None for g in got] == list(robots["d_est"].isna())
    assert [g for g in got if g is not None] == pytest.approx(list(hit["d_est"]))
    joined, _, _ = read_dataset(out)
    assert joined["d_est"].notna().any()
    assert all("d_est_rho" in m for m in doc["metrics"].values())
    bad = runner.invoke(app, [*args, "--force", "--profile", "tuned", "--config", "c.toml"])
    assert bad.exit_code == 2 and bad.stderr.startswith("error: ")

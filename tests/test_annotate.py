"""``aapd detect --annotate``: input messages copied as is, plus the detection topics."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from typer.testing import CliRunner

from aapd_tools.annotate import ANNOTATE_RECORD, annotate
from aapd_tools.cli.main import app
from aapd_tools.errors import OutputError
from aapd_tools.ingest import ingest
from aapd_tools.model.detect import run_detection
from aapd_tools.rosio.well_known import TYPE_DETECTION
from aapd_tools.telemetry import write_table

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "fixtures"
MCAP_IN = FIXTURES / "motor.mcap"
ROS2_IN = FIXTURES / "sensor-rosbag2"
ROS1_IN = FIXTURES / "complete-h1-ros1.bag"


def _detect(path: Path):
    ing = ingest([path])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tl = run_detection(ing.telemetry, run=path.name).timeline
    return ing, tl


@pytest.fixture(scope="module")
def motor():
    return _detect(MCAP_IN)


def _messages(path: Path, *, decode: bool = False, topics=None):
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()] if decode else [])
        if decode:
            it = reader.iter_decoded_messages(topics=topics)
            return [(c.topic, m.log_time, m.data, d) for _, c, m, d in it]
        return [(c.topic, m.log_time, m.publish_time, m.data) for _, c, m in reader.iter_messages()]


def _expected(tl: pd.DataFrame, start: int) -> list[tuple]:
    rows = tl[tl["computed"]]
    out = []
    for r in rows.itertuples(index=False):
        diag = "" if pd.isna(r.diagnosis) else str(r.diagnosis)
        out.append((f"/{r.robot}/aapd/detection", int(r.t_ns) + start, str(r.channel),
                    bool(r.detected), bool(r.onset), float(r.x), diag, float(r.d_est)))  # fmt: skip
    return sorted(out, key=lambda e: (e[0], e[1], e[2]))


def _decoded_detections(path: Path) -> list[tuple]:
    out = []
    with path.open("rb") as f:
        names = [c.topic for c in make_reader(f).get_summary().channels.values()]
    wanted = [n for n in names if n.endswith("/aapd/detection")]
    for topic, t, _, d in _messages(path, decode=True, topics=wanted):
        if topic.endswith("/aapd/detection"):
            stamp = d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec
            assert stamp == t
            out.append((topic, t, d.channel, d.detected, d.onset, d.x, d.diagnosis, d.d_est))
    return sorted(out, key=lambda e: (e[0], e[1], e[2]))


def _same(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x[:5] == y[:5] and x[6] == y[6]
        assert (np.isnan(x[5]) and np.isnan(y[5])) or x[5] == y[5]
        assert (np.isnan(x[7]) and np.isnan(y[7])) or x[7] == y[7]  # the severity estimate


def test_mcap_input_copied_as_is_plus_detections(tmp_path, motor):
    ing, tl = motor
    out = tmp_path / "a.mcap"
    res = annotate(MCAP_IN, tl, out, timeline_meta={"aapd.order": "0"})
    assert res.mode == "copy" and res.start_ns == ing.report.start_ns
    before = _messages(MCAP_IN)
    after = _messages(out)
    assert res.input_messages == len(before) == ing.report.messages
    copied = [m for m in after if not m[0].endswith("/aapd/detection")]
    assert sorted(copied) == sorted(before)  # topic, log/publish time, bytes all kept
    assert res.detection_messages == len(after) - len(before) == int(tl["computed"].sum())
    _same(_decoded_detections(out), _expected(tl, res.start_ns))
    assert int(tl["onset"].sum()) >= 1  # the fixture has real detections
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        names = [m.name for m in reader.iter_metadata()]
    assert "aapd" in names and ANNOTATE_RECORD in names
    types = {summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert TYPE_DETECTION in types
    with MCAP_IN.open("rb") as f:
        src = make_reader(f).get_summary()

    def chans(s):
        return {
            (c.topic, c.message_encoding, tuple(sorted(c.metadata.items())),
             s.schemas[c.schema_id].data)
            for c in s.channels.values()
        }  # fmt: skip

    assert chans(src) <= chans(summary)


def test_rosbags_reads_annotated_file_and_ingest_round_trips(tmp_path, motor):
    ing, tl = motor
    out = tmp_path / "a.mcap"
    annotate(MCAP_IN, tl, out)
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == "/tb3_0/aapd/detection"]
        assert conns and conns[0].msgtype == TYPE_DETECTION
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
        assert reader.message_count == ing.report.messages + int(tl["computed"].sum())
    want = tl[(tl["robot"] == "tb3_0") & tl["computed"]]
    assert sorted(m.onset for m in msgs) == sorted(want["onset"].tolist())
    again = ingest([out])
    pd.testing.assert_frame_equal(again.telemetry, ing.telemetry)


def test_rosbag2_folder_copied(tmp_path):
    ing, tl = _detect(ROS2_IN)
    out = tmp_path / "a.mcap"
    res = annotate(ROS2_IN, tl, out)
    assert res.mode == "copy" and res.input_messages == ing.report.messages
    _same(_decoded_detections(out), _expected(tl, ing.report.start_ns))


def test_ros1_input_written_as_standard_topics(tmp_path):
    ing, tl = _detect(ROS1_IN)
    out = tmp_path / "a.mcap"
    res = annotate(ROS1_IN, tl, out)
    assert res.mode == "telemetry" and res.start_ns == ing.report.start_ns
    _same(_decoded_detections(out), _expected(tl, ing.report.start_ns))
    topics = {m[0] for m in _messages(out)}
    assert {"/tb3_0/odom", "/tb3_0/battery_state", "/tb3_0/aapd/detection"} <= topics
    again = ingest([out])
    pd.testing.assert_frame_equal(again.telemetry, ing.telemetry)


def test_parquet_input_and_shifted_clock(tmp_path, motor):
    ing, tl = motor
    table = tmp_path / "t.parquet"
    write_table(ing.telemetry, table, meta=ing.meta)
    start = 1_600_000_000 * 10**9  # a real recording's clock, before BAG_EPOCH_NS
    out = tmp_path / "a.mcap"
    res = annotate(table, tl, out, start_ns=start)
    assert res.mode == "telemetry" and res.start_ns == start
    _same(_decoded_detections(out), _expected(tl, start))
    odom = [d for _, _, _, d in _messages(out, decode=True, topics=["/tb3_1/odom"])]
    assert odom[0].header.stamp.sec == start // 10**9  # header stamps moved with the clock
    again = ingest([out])
    pd.testing.assert_frame_equal(again.telemetry, ing.telemetry)


def test_refusals(tmp_path, motor):
    _, tl = motor
    out = tmp_path / "a.mcap"
    annotate(MCAP_IN, tl, out)
    with pytest.raises(OutputError, match="exists"):
        annotate(MCAP_IN, tl, out)
    annotate(MCAP_IN, tl, out, force=True)  # --force replaces
    with pytest.raises(OutputError, match="already has topic"):
        annotate(out, tl, tmp_path / "b.mcap")
    assert not (tmp_path / "b.mcap").exists()
    two = pd.concat([tl, tl.assign(run=pd.Categorical(["x"] * len(tl)))], ignore_index=True)
    two["run"] = pd.Categorical(two["run"].astype(object), categories=pd.Index(
        sorted(set(two["run"].astype(object))), dtype=object))  # fmt: skip
    with pytest.raises(OutputError, match="runs"):
        annotate(MCAP_IN, two, tmp_path / "c.mcap")


def test_truncated_mcap_copies_complete_records(tmp_path, motor):
    _, tl = motor
    cut = tmp_path / "cut.mcap"
    data = MCAP_IN.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    res = annotate(cut, tl, tmp_path / "a.mcap")
    assert res.warnings and "truncated" in res.warnings[0]
    assert 0 < res.input_messages < len(_messages(MCAP_IN))
    assert len(_decoded_detections(tmp_path / "a.mcap")) == res.detection_messages


def test_cli_detect_annotate(tmp_path):
    runner = CliRunner()
    bag = tmp_path / "motor.mcap"
    shutil.copy(MCAP_IN, bag)
    out = tmp_path / "a.mcap"
    r = runner.invoke(app, ["detect", str(bag), "--out", str(tmp_path / "d.parquet"),
                            "--annotate", str(out), "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert out.is_file() and _decoded_detections(out)
    args = ["detect", str(bag), str(ROS1_IN), "--out", str(tmp_path / "e.parquet")]
    r = runner.invoke(app, [*args, "--annotate", str(tmp_path / "b.mcap")])
    assert r.exit_code == 2
    assert "error: --annotate takes exactly one input" in r.output

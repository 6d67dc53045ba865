"""Every bag-like entry of the shared peer data: ingested, or refused with one error line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import PEER
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.errors import IngestError
from aapd_tools.ingest import TopicMap, ingest

BAG_SUFFIXES = (".mcap", ".bag", ".db3")


def bag_like(root: Path) -> list[Path]:
    if not root.is_dir():
        return []
    out = []
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in BAG_SUFFIXES:
            out.append(p)
        elif p.is_dir() and any(
            c.suffix in (".mcap", ".db3") or c.name == "metadata.yaml" for c in p.iterdir()
        ):
            out.append(p)
    return out


ENTRIES = bag_like(PEER)


CONFORMANCE = [e for e in ENTRIES if "conformance" in e.parts]
OTHERS = [e for e in ENTRIES if "conformance" not in e.parts]


def check_cli(runner: CliRunner, entry: Path, out: Path) -> int:
    res = runner.invoke(app, ["ingest", str(entry), "--out", str(out)])
    rel = entry.relative_to(PEER)
    assert res.exception is None or isinstance(res.exception, SystemExit), (rel, res.exception)
    assert res.exit_code in (0, 2), (rel, res.output)
    if res.exit_code == 2:
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), (rel, res.stderr)
        assert entry.name in lines[0], (rel, lines[0])
        assert not out.exists()
    else:
        assert out.is_file()
    return res.exit_code


@pytest.mark.skipif(not ENTRIES, reason="peer data folder is absent")
def test_every_peer_bag_ingests_or_fails_in_one_line(tmp_path):
    runner = CliRunner()
    codes = [check_cli(runner, e, tmp_path / f"t{i}.parquet") for i, e in enumerate(OTHERS)]
    # ingested: test1/test2, the rosbags-rs pair (folder + storage files)
    assert codes.count(0) >= 6
    assert codes.count(2) >= 40


@pytest.mark.skipif(not CONFORMANCE, reason="conformance files are absent")
def test_every_conformance_file_is_refused_in_one_line(tmp_path):
    # the CLI costs ~50 ms per call (typer builds the app): a sample through it, all
    # through the library (same error path: IngestError -> one line)
    runner = CliRunner()
    for i, e in enumerate(CONFORMANCE[::40]):
        assert check_cli(runner, e, tmp_path / f"c{i}.parquet") == 2
    for e in CONFORMANCE:
        with pytest.raises(IngestError) as err:
            ingest([e])
        assert e.name in str(err.value)
        assert "\n" not in str(err.value)


def test_husky_and_jackal_odometry_tables(peer):
    for rel, duration, robot in (
        ("robot_localization/test/test1.bag", 395.3, "husky_velocity_controller"),
        ("robot_localization/test/test2.bag", 61.2, "jackal_velocity_controller"),
    ):
        res = ingest([peer / rel])
        t = res.telemetry
        assert t["robot"].unique().tolist() == [robot]
        assert abs(len(t) - duration * 6) <= 6
        for c in ("x", "y", "theta", "v", "omega"):
            assert t[c].notna().all()
        for c in ("power", "battery", "gamma", "d_l", "d_r", "d_s", "state"):
            assert t[c].isna().all(), c
        assert 0 < t["moving"].mean() <= 1
        assert any("no battery topic" in w for w in res.report.warnings)


def test_turtlebot3_demo_needs_a_topic_map(peer):
    """Without a map its PoseStamped /location is a pose-only robot (v, ω derived, issue
    26); the map names the recorded twist instead."""
    bag = peer / "ros_amr_interop/massrobotics_amr_sender/sample/rosbag/rosbag_demo.bag"
    bare = ingest([bag])
    assert bare.telemetry["robot"].unique().tolist() == ["rosbag_demo"]
    assert any("derived from the pose /location" in w for w in bare.report.warnings)
    tmap = TopicMap(
        robots={
            "tb3": {
                "pose": "/location",
                "twist": "/velocity",
                "cmd_vel": "/velocity",
                "battery": "/battery",
            }
        }
    )
    res = ingest([bag], topic_map=tmap)
    t = res.telemetry
    assert t["robot"].unique().tolist() == ["tb3"]
    assert abs(len(t) - 111.4 * 6) <= 6
    assert t["power"].isna().all()  # current is 0 in every message: never invented
    assert any("power unavailable" in w for w in res.report.warnings)
    assert any("0..100" in w for w in res.report.warnings)
    b = t["battery"].dropna()
    assert len(b) > 0.95 * len(t)
    assert ((b > 0.5) & (b <= 1)).all()
    assert np.isfinite(t["theta"]).all()
    assert res.report.robots["tb3"]["power"].startswith("unavailable")

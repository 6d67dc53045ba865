"""Streamed ingest (`IngestRun` with spilled columns, ``aapd ingest``) equals the in-memory one.

The table read back, its metadata, the report and every warning, on our own bags (every
format, a split recording given in reverse order), an odd recording (late joiner, gap,
stamps out of order and repeated, NaN, a 0..100 battery, no battery) and peer bags, with
decode blocks from one per reader batch (many block boundaries) to the default.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import odom, robot_msgs, write_mcap
from hypothesis import given, settings
from hypothesis import strategies as st

from aapd_tools.errors import IngestError
from aapd_tools.ingest import ingest, load_topic_map
from aapd_tools.ingest.collect import FLUSH_BYTES
from aapd_tools.ingest.core import IngestRun, moving_meta, table_of
from aapd_tools.model.timeline import read_timeline
from aapd_tools.telemetry import read_table, write_table
from aapd_tools.warnlog import WarningLog
from aapd_tools.workflows.detect import detect_files
from aapd_tools.workflows.ingest import ingest_files

ODOM = "nav_msgs/msg/Odometry"
FLUSHES = (1, 5_000, FLUSH_BYTES)


def reference(paths: list[Path], out: Path, tmap: Path | None = None):
    """The in-memory ingest written as ``aapd ingest`` wrote it before it streamed."""
    res = ingest(paths, topic_map=load_topic_map(tmap) if tmap else None)
    log = WarningLog()
    log.extend(res.report.warnings)
    meta = dict(res.meta)
    meta.setdefault("aapd.source", ", ".join(str(p) for p in paths))
    meta |= moving_meta(res.report) | log.meta()
    write_table(res.telemetry, out, meta=meta)
    return res, meta, log.lines


def check_same(paths: list[Path], tmp: Path, flush: int, tmap: Path | None = None) -> None:
    res, ref_meta, ref_lines = reference(paths, tmp / "ref.parquet", tmap)
    log = WarningLog()
    out = tmp / f"s{flush}.parquet"
    got, meta = ingest_files(paths, out, topic_map=tmap, force=True, log=log, flush_bytes=flush)
    table, stored = read_table(out)
    ref_table, ref_stored = read_table(tmp / "ref.parquet")
    pd.testing.assert_frame_equal(table, ref_table)
    pd.testing.assert_frame_equal(table, res.telemetry)
    pd.testing.assert_frame_equal(got.events, res.events)
    assert stored == ref_stored
    assert meta == ref_meta
    assert got.meta == res.meta
    assert got.report.to_dict() == res.report.to_dict()
    assert log.lines == ref_lines
    assert got.rows == len(res.telemetry)


def odd_recording(folder: Path) -> list[Path]:
    """Two parts of one odd recording, the later part first (file order ≠ time order)."""
    a = robot_msgs("tb3_0", 90, values=lambda k: (0.1 * k, 0.2, 0.01 * k, 0.2, np.nan
                                                  if k == 40 else 0.1))  # fmt: skip
    late = robot_msgs("tb3_1", 50, k0=30, current=-0.25, pct=55.0)  # joins late, 0..100
    gap = [m for m in robot_msgs("tb3_2", 90, with_battery=False) if not
           (m[1] == ODOM and 40 <= (m[2] - a[0][2]) * 6 // 10**9 < 55)]  # fmt: skip
    msgs = sorted(a + late + gap, key=lambda m: m[2])
    odoms = [i for i, m in enumerate(msgs) if m[1] == ODOM and m[0] == "/tb3_0/odom"]
    msgs[odoms[10]], msgs[odoms[11]] = msgs[odoms[11]], msgs[odoms[10]]  # out of order
    dup = msgs[odoms[20]]
    msgs.insert(odoms[20], (dup[0], ODOM, dup[2], odom(99.0, 0, 0, 0, 0)))  # repeated time
    half = len(msgs) // 2
    first = write_mcap(folder / "odd_0.mcap", msgs[:half])
    second = write_mcap(folder / "odd_1.mcap", msgs[half:], compression="lz4")
    return [second, first]


@pytest.mark.parametrize("flush", FLUSHES)
def test_odd_split_recording_streams_to_the_same_table(tmp_path, flush):
    parts = odd_recording(tmp_path)
    check_same(parts, tmp_path, flush)
    warnings = " | ".join(ingest(parts).report.warnings)  # the oddities are all there
    for word in ("joins late", "0..100", "out of time order", "duplicate", "NaN", "no fresh"):
        assert word in warnings, word


@settings(max_examples=6, deadline=None)
@given(flush=st.integers(1, 40_000))
def test_any_block_size_gives_the_same_columns(tmp_path_factory, flush):
    folder = tmp_path_factory.mktemp("odd")
    parts = odd_recording(folder)
    res = ingest(parts)
    with IngestRun(parts, spill=True, flush_bytes=flush) as run:
        run.read()
        pieces = [table_of([f]) for f in run.frames()]
        events, report = run.finish()
    whole = table_of([p.assign(robot=p["robot"].astype(object),
                               state=p["state"].astype(object).where(p["state"].notna(), None))
                      for p in pieces])  # fmt: skip
    pd.testing.assert_frame_equal(whole, res.telemetry)
    pd.testing.assert_frame_equal(events, res.events)
    assert report.to_dict() == res.report.to_dict()
    assert len(pieces) == 3 and all(p["robot"].nunique() == 1 for p in pieces)


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2", "rosbag1"])
def test_our_bags_stream_to_the_same_table(sim_bags, tmp_path, fmt):
    check_same([sim_bags[fmt]], tmp_path, 20_000)


def test_non_overlapping_clocks_are_refused_and_nothing_written(tmp_path):
    a = write_mcap(tmp_path / "a.mcap", robot_msgs("r", 12))
    late = [(t, ty, s + 3600 * 10**9, m) for t, ty, s, m in robot_msgs("r", 12)]
    b = write_mcap(tmp_path / "b.mcap", late)
    out = tmp_path / "t.parquet"
    with pytest.raises(IngestError, match="clocks do not overlap"):
        ingest_files([a, b], out)
    assert not out.exists()
    with pytest.raises(IngestError, match="no odometry"):
        ingest_files([write_mcap(tmp_path / "c.mcap", [m for m in robot_msgs("r", 5)
                                                       if m[1] != ODOM])], out)  # fmt: skip
    assert not out.exists()
    assert not list(tmp_path.glob(".t.parquet*"))  # no temporary file left


PEER_BAGS = [
    "robot_localization/test/test1.bag",  # ROS 1, 395 s
    "rosbags-rs/tests/test_bags/test_bag_mcap",  # rosbag2 folder, mcap storage
    "rosbags-rs/tests/test_bags/test_bag_sqlite3",  # rosbag2 folder, db3 storage
]


@pytest.mark.parametrize("rel", PEER_BAGS)
def test_peer_bags_stream_to_the_same_table(peer, tmp_path, rel):
    path = peer / rel
    if not path.exists():
        pytest.skip(f"{rel} is absent")
    try:
        ingest([path])
    except IngestError:  # refused in memory: refused the same way, nothing written
        with pytest.raises(IngestError):
            ingest_files([path], tmp_path / "t.parquet")
        assert not (tmp_path / "t.parquet").exists()
        return
    check_same([path], tmp_path, 30_000)


def test_peer_bag_with_a_topic_map(peer, tmp_path):
    bag = peer / "ros_amr_interop/massrobotics_amr_sender/sample/rosbag/rosbag_demo.bag"
    if not bag.exists():
        pytest.skip("the TurtleBot3 demo bag is absent")
    tmap = tmp_path / "map.toml"
    tmap.write_text(
        '[robots.tb3]\npose = "/location"\ntwist = "/velocity"\ncmd_vel = "/velocity"\n'
        'battery = "/battery"\n',
        encoding="utf-8",
    )
    check_same([bag], tmp_path, 10_000, tmap)


def test_detect_streams_a_split_folder(tmp_path):
    folder = tmp_path / "odd"
    folder.mkdir()
    odd_recording(folder)  # two parts in one rosbag2-style folder (no metadata.yaml)
    res = detect_files([folder], tmp_path / "s.parquet")
    ref = detect_files([folder], tmp_path / "m.parquet", stream=False)
    assert res.timeline is None and ref.timeline is not None
    got, meta = read_timeline(tmp_path / "s.parquet")
    want, ref_meta = read_timeline(tmp_path / "m.parquet")
    pd.testing.assert_frame_equal(got, want)
    assert meta == ref_meta and res.warnings == ref.warnings and res.robots == ref.robots
    assert any("joins late" in w for w in res.warnings)


def test_detect_streams_a_robot_on_another_clock(tmp_path):
    """30 years between two robots of one bag: the chunks between them are skipped (not
    ~10^8 empty chunks), and the result is the in-memory one."""
    year = 365 * 24 * 3600 * 10**9
    later = [(t, ty, s + 30 * year, m) for t, ty, s, m in robot_msgs("tb3_1", 40)]
    bag = write_mcap(tmp_path / "mixed.mcap", robot_msgs("tb3_0", 40) + robot_msgs("tb3_2", 40)
                     + later)  # fmt: skip
    res = detect_files([bag], tmp_path / "s.parquet")
    ref = detect_files([bag], tmp_path / "m.parquet", stream=False)
    assert res.timeline is None
    pd.testing.assert_frame_equal(read_timeline(tmp_path / "s.parquet")[0],
                                  read_timeline(tmp_path / "m.parquet")[0])  # fmt: skip
    assert res.warnings == ref.warnings and res.robots == ref.robots

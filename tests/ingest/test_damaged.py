"""Damaged files (random byte flips, cuts): an IngestError or a table, never a traceback."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import robot_msgs, write_mcap

from aapd_tools.errors import AapdError
from aapd_tools.ingest import ingest


def mutations(data: bytes, n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        b = bytearray(data)
        for pos in rng.integers(0, len(b), size=int(rng.integers(1, 20))):
            b[pos] = int(rng.integers(0, 256))
        if rng.random() < 0.3:
            b = b[: int(rng.integers(0, len(b)))]
        yield bytes(b)


def check_all(path, data: bytes, n: int, seed: int) -> int:
    ok = 0
    for b in mutations(data, n, seed):
        path.write_bytes(b)
        try:
            res = ingest([path])
        except AapdError:
            continue
        ok += 1
        assert len(res.telemetry) > 0
    return ok


def test_damaged_mcap(tmp_path):
    src = write_mcap(tmp_path / "src.mcap", robot_msgs("r", 40), compression="zstd")
    ok = check_all(tmp_path / "bad.mcap", src.read_bytes(), 120, seed=1)
    assert ok > 10  # most single flips land in message payloads: still a table


def test_damaged_rosbag1(sim_run, tmp_path):
    from aapd_tools.rosio.write import write_bag

    t = sim_run.telemetry
    small = t[(t.t_ns < 3 * 10**9) & t.robot.isin(["tb3_0", "tb3_1"])].reset_index(drop=True)
    src = write_bag(small, sim_run.events.iloc[:0], tmp_path / "src.bag", fmt="rosbag1")
    ok = check_all(tmp_path / "bad.bag", src.read_bytes(), 40, seed=2)
    # rosbags refuses a bag whose index or connection records are hit (most of this small
    # bag: they hold the message definitions twice); flips in message payloads give a table
    assert ok >= 1


def test_damaged_db3(peer, tmp_path):
    src = peer / "rosbags-rs/tests/test_bags/test_bag_sqlite3/test_bag_sqlite3.db3"
    if not src.is_file():
        pytest.skip("peer db3 absent")
    ok = check_all(tmp_path / "bad.db3", src.read_bytes(), 40, seed=3)
    assert ok > 5  # flips in message blobs still give a table; SQLite refuses damaged pages

"""Recordings on different clocks (issue 11, defect 1): refused together, bounded alone.

Bags are written with mcap's own writer (`helpers`): a wall-clock recording (2020)
and a sim-clock one (from 47 s), as the robot_localization Husky and Jackal bags are.
"""

from __future__ import annotations

import re
import tracemalloc

import numpy as np
import pytest
from helpers import EPOCH, robot_msgs, write_mcap
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.errors import IngestError
from aapd_tools.ingest import ingest
from aapd_tools.ingest.resample import absent_runs, fresh_grid, grid_span, hold, runs, span_index
from aapd_tools.telemetry import grid_index, grid_ns

SIM_START = 47_580_000_000  # ns: a sim clock, as test2.bag's
YEAR_NS = 365 * 24 * 3600 * 10**9


def _shifted(msgs, shift):
    return [(topic, typ, t + shift, obj) for topic, typ, t, obj in msgs]


def _bag(path, robot, n, shift=0, k0=0):
    return write_mcap(path, _shifted(robot_msgs(robot, n, k0=k0), shift))


def test_bags_on_different_clocks_are_refused_in_one_line(tmp_path):
    wall = _bag(tmp_path / "husky.mcap", "husky", 60)
    sim = _bag(tmp_path / "jackal.mcap", "jackal", 60, shift=SIM_START - EPOCH)
    with pytest.raises(IngestError) as err:
        ingest([wall, sim])
    text = str(err.value)
    assert "\n" not in text and "do not overlap" in text
    assert "husky.mcap from 2020-09-13" in text  # the wall clock as a date
    assert "jackal.mcap from t = 47.58 s" in text  # the sim clock in seconds
    assert "aapd detect" in text  # what to do instead
    out = tmp_path / "both.parquet"
    res = CliRunner().invoke(app, ["ingest", str(wall), str(sim), "--out", str(out)])
    assert res.exit_code == 2 and res.stderr.count("\n") == 1 and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["husky.mcap", "jackal.mcap"]


def test_parts_of_one_recording_still_join(tmp_path):
    a = _bag(tmp_path / "part_0.mcap", "tb3_0", 60)
    b = _bag(tmp_path / "part_1.mcap", "tb3_0", 60, k0=60)  # continues a, 1/6 s later
    t = ingest([a, b]).telemetry
    assert len(t) == 120 and t["t_ns"].is_monotonic_increasing
    c = _bag(tmp_path / "overlap.mcap", "tb3_1", 60, k0=30)
    assert set(ingest([a, c]).telemetry["robot"]) == {"tb3_0", "tb3_1"}


def test_a_robot_on_another_clock_in_one_bag_costs_no_memory(tmp_path):
    """One robot at the epoch, one 30 years later, in one bag: bounded rows, no
    negative times, a warning that they never meet, and detect runs on it."""
    msgs = robot_msgs("tb3_0", 40) + _shifted(robot_msgs("tb3_1", 40), 30 * YEAR_NS)
    bag = write_mcap(tmp_path / "mixed.mcap", sorted(msgs, key=lambda m: m[2]))
    tracemalloc.start()
    res = ingest([bag])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 50 * 2**20  # the 30 years of absent samples would be ~10^11 rows
    t = res.telemetry
    assert (t["t_ns"] >= 0).all() and len(t) == 80
    assert any("overlaps no other robot" in w for w in res.report.warnings)
    for w in res.report.warnings:
        assert not re.search(r"t = -\d", w), w
    out = tmp_path / "det.parquet"
    r = CliRunner().invoke(app, ["detect", str(bag), "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert out.is_file()


def test_grid_arithmetic_does_not_overflow_on_wall_clocks():
    t = np.array([1_625_525_130_357_239_385, 9 * 10**18])  # 2021, and near int64's end
    k = grid_index(t)
    assert (k > 0).all()
    assert (np.abs(grid_ns(k) - t) <= 10**9 // 12).all()
    rng = np.random.default_rng(0)
    small = rng.integers(-(10**15), 10**15, 10_000)
    assert np.array_equal(grid_index(small), (small * 6 + 10**9 // 2) // 10**9)


def test_fresh_grid_is_the_held_grid():
    """The bounded row grid equals the grid points `hold` marks valid over first..last."""
    rng = np.random.default_rng(4)
    for _ in range(200):
        t = np.unique(rng.integers(0, 40 * 10**9, rng.integers(1, 30)))
        gap = int(rng.integers(0, 3 * 10**9))
        k0, k1 = span_index(int(t[0]), int(t[-1]))
        full = grid_span(int(t[0]), int(t[-1]))
        valid = hold(t, full, gap)[1]
        got = fresh_grid(t, gap, k0, k1)
        assert np.array_equal(got, grid_index(full[valid]))
        assert absent_runs(got, k0, k1) == [(a + k0, b + k0) for a, b in runs(~valid)]

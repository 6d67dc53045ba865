"""What the user reads: their own text intact, unknowns shown as unknown, never blank.

Recordings are simulated here; the ground truth is removed from a copy to stand for a
real robot's recording, and its γ from another, so the sensor channel cannot run.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import aapd

from aapd_tools.rosio.write import write_bag
from aapd_tools.sim import simulate
from aapd_tools.telemetry import write_table


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("read")
    run = simulate("single-degrading", seed=21, robots=4, duration_s=200)[0]
    blind = run.telemetry.copy()
    blind[["d_l", "d_r", "d_s"]] = np.nan
    blind["gamma"] = np.nan
    return {
        "bag": write_bag(run.telemetry, run.events, root / "run.mcap", fmt="mcap",
                         meta=run.parquet_meta()),
        "blind": write_table(blind, root / "blind.parquet"),
    }  # fmt: skip


def test_brackets_in_the_users_names_print_as_they_are(capsys, made, tmp_path):
    tmap = tmp_path / "map.toml"
    tmap.write_text('[robot_ids]\ntb3_0 = "tb3[left]"\ntb3_1 = "r[1]"\n')
    code, out, err = aapd(capsys, "detect", made["bag"], "--topic-map", tmap,
                           "--out", tmp_path / "d.parquet")  # fmt: skip
    assert code == 0, err
    assert "tb3[left]" in out and "r[1]" in out


def test_no_ground_truth_is_unknown_not_zero_and_a_channel_that_never_ran_says_so(
    capsys, made, tmp_path
):
    det = tmp_path / "d.parquet"
    code, out, err = aapd(capsys, "detect", made["blind"], "--out", det)
    assert code == 0
    assert "sensor: never ran (the input has no handshake distance γ" in out
    rep = tmp_path / "rep"
    code, out, err = aapd(capsys, "report", det, "--out", rep, "--json")
    assert code == 0, err
    md = (rep / "report.md").read_text()
    rows = [ln for ln in md.splitlines() if ln.startswith("| d | blind | tb3_")]
    assert len(rows) == 4
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        faulty_s, tp, fp = cells[6], cells[11], cells[12]
        assert (faulty_s, tp, fp) == ("–", "–", "–"), row  # cannot be counted: not 0
    assert "_sensor: never ran on these inputs" in md
    assert json.loads(out)["warnings"]


LFS = (
    "version https://git-lfs.github.com/spec/v1\n"
    "oid sha256:4d7a214614ab2935c943f9e0ff69d22eadbb8f32b1258daaa5e2ca24d17e2393\n"
    "size 12345678\n"
)


@pytest.mark.parametrize("name", ["run.mcap", "run.bag", "run.db3", "run.parquet"])
@pytest.mark.parametrize("command", ["ingest", "detect"])
def test_a_git_lfs_pointer_says_it_is_one(capsys, tmp_path, name, command):
    p = tmp_path / name
    p.write_text(LFS)
    out = tmp_path / ("t.parquet" if command == "ingest" else "d.parquet")
    code, _, err = aapd(capsys, command, p, "--out", out)
    assert code == 2 and not out.exists()
    (line,) = err.strip().splitlines()
    assert "a Git LFS pointer, not the recording itself" in line, line
    assert "git lfs pull" in line and "12345678 bytes" in line


def test_false_alarms_per_robot_hour_are_a_figure_of_the_report(capsys, made, tmp_path):
    det, rep = tmp_path / "d.parquet", tmp_path / "rep"
    assert aapd(capsys, "detect", made["bag"], "--out", det)[0] == 0
    assert aapd(capsys, "report", det, "--out", rep)[0] == 0
    md = (rep / "report.md").read_text()
    assert re.search(r"\| FP onsets per healthy robot-hour \| \d+\.\d\d \|", md), md[:3000]
    head = next(ln for ln in md.splitlines() if ln.startswith("| scenario | order |"))
    assert "FP/robot-h" in head

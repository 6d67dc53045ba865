"""A folder of separate recordings is never one recording; split files of one stay one.

Recordings are made here with the simulator and the project's writers; split files are
made the way a rosbag2 recorder makes them (every channel registered in each split, the
stream cut at one instant) with the mcap library's own reader and writer, and a crashed
recorder's last split is a file cut short (no summary, no footer).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from helpers import aapd
from mcap.reader import make_reader
from mcap.writer import Writer

from aapd_tools.ingest import ingest
from aapd_tools.model.timeline import read_timeline
from aapd_tools.rosio.read.parts import separate_reason
from aapd_tools.rosio.write import write_bag
from aapd_tools.sim import simulate
from aapd_tools.telemetry import read_table
from aapd_tools.workflows.recordings import expand_recordings, split_folders


def _split(src: Path, folder: Path, cuts_s: list[float], *, stem: str = "bag") -> list[Path]:
    """``src`` cut at ``cuts_s`` (s after its first message) into ``stem_0.mcap``, ...:
    every schema and channel registered in each part, as a rosbag2 recorder's splits."""
    folder.mkdir(parents=True, exist_ok=True)
    with src.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        msgs = list(reader.iter_messages())
    t0 = min(m.log_time for _, _, m in msgs)
    bounds = [t0 + round(c * 1e9) for c in cuts_s]
    paths = []
    for k in range(len(bounds) + 1):
        lo = bounds[k - 1] if k else -1
        hi = bounds[k] if k < len(bounds) else 1 << 63
        path = folder / f"{stem}_{k}.mcap"
        with path.open("wb") as out:
            w = Writer(out)
            w.start(profile="ros2", library="test-split")
            sids = {sid: w.register_schema(s.name, s.encoding, s.data)
                    for sid, s in summary.schemas.items()}  # fmt: skip
            cids = {cid: w.register_channel(c.topic, c.message_encoding,
                                            sids.get(c.schema_id, 0), c.metadata)
                    for cid, c in summary.channels.items()}  # fmt: skip
            for _, ch, m in msgs:
                if lo <= m.log_time < hi:
                    w.add_message(cids[ch.id], m.log_time, m.data, m.publish_time, m.sequence)
            w.finish()
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict[str, Path]:
    """``sep/``: three replicates of one scenario (separate recordings, all from t = 0);
    ``whole.mcap`` and ``split/``: one recording and its three split files."""
    root = tmp_path_factory.mktemp("folders")
    sep = root / "sep"
    sep.mkdir()
    for i, run in enumerate(simulate("single-degrading", seed=11, robots=4, duration_s=60,
                                     replicates=3)):  # fmt: skip
        write_bag(run.telemetry, run.events, sep / f"rep-{i}.mcap", fmt="mcap",
                  meta=run.parquet_meta())  # fmt: skip
    run = simulate("single-degrading", seed=12, robots=4, duration_s=180)[0]
    whole = write_bag(run.telemetry, run.events, root / "whole.mcap", fmt="mcap",
                      meta=run.parquet_meta())  # fmt: skip
    _split(whole, root / "split", [60.0, 120.0])
    return {"root": root, "sep": sep, "whole": whole, "split": root / "split"}


def test_separate_recordings_are_told_apart_from_split_files(made):
    sep = sorted(made["sep"].glob("*.mcap"))
    assert "clocks overlap" in (separate_reason(sep) or "")
    assert separate_reason(sorted(made["split"].glob("*.mcap"))) is None
    # the same files out of order do not follow on
    parts = sorted(made["split"].glob("*.mcap"))
    assert "overlap" in (separate_reason([parts[1], parts[0]]) or "")
    # a gap bigger than a split's cut: two halves of a recording with the middle missing
    assert "do not follow on" in (separate_reason([parts[0], parts[2]]) or "")


def test_one_table_from_a_folder_of_separate_recordings_is_refused(capsys, made, tmp_path):
    out = tmp_path / "t.parquet"
    code, stdout, err = aapd(capsys, "ingest", made["sep"], "--out", out)
    assert code == 2 and not out.exists() and stdout == ""
    (line,) = err.strip().splitlines()
    assert line.startswith("error: ") and "3 separate recordings" in line
    assert "--out FOLDER" in line and "rep-0.mcap" in line


def test_detect_runs_each_separate_recording_on_its_own(capsys, made, tmp_path):
    out = tmp_path / "det.parquet"
    code, _, err = aapd(capsys, "detect", made["sep"], "--out", out, "--json")
    assert code == 0, err
    assert "duplicate log times" not in err and "no metadata.yaml" not in err
    tl, _ = read_timeline(out)
    assert sorted(tl["run"].astype(str).unique()) == ["rep-0", "rep-1", "rep-2"]
    # each run equals that file detected alone
    alone = tmp_path / "alone.parquet"
    code, _, _ = aapd(capsys, "detect", made["sep"] / "rep-1.mcap", "--out", alone)
    one = read_timeline(alone)[0].drop(columns=["run"], errors="ignore")
    mine = tl[tl["run"] == "rep-1"].drop(columns=["run"]).reset_index(drop=True)
    cols = [c for c in one.columns if c in mine.columns]
    pd.testing.assert_frame_equal(mine[cols], one[cols].reset_index(drop=True),
                                  check_categorical=False)  # fmt: skip


def test_split_files_without_metadata_stay_one_recording(capsys, made, tmp_path):
    out = tmp_path / "t.parquet"
    code, _, err = aapd(capsys, "ingest", made["split"], "--out", out)
    assert code == 0, err
    assert "split files of one recording" in err and "duplicate" not in err
    merged = read_table(out)[0]
    whole = ingest([made["whole"]]).telemetry
    pd.testing.assert_frame_equal(merged.reset_index(drop=True), whole.reset_index(drop=True))
    # the many-recordings form: one run, named after the folder
    recs = expand_recordings([made["split"]])
    assert [r.run for r in recs] == ["split"]
    assert split_folders([made["split"]]) == [made["split"]]


def test_a_crashed_recorders_last_split_is_still_one_recording(capsys, made, tmp_path):
    crashed = tmp_path / "crashed"
    parts = _split(made["whole"], crashed, [60.0, 120.0])
    data = parts[-1].read_bytes()
    parts[-1].write_bytes(data[: len(data) * 2 // 3])  # no summary, no footer
    assert separate_reason(parts) is None
    out = tmp_path / "t.parquet"
    code, _, err = aapd(capsys, "ingest", crashed, "--out", out, "--json")
    assert code == 0, err
    warnings = json.loads(capsys.readouterr().out or "{}").get("warnings", []) or err
    assert "truncated" in str(warnings) or "truncated" in err


def test_a_folder_mixing_both_kinds(capsys, made, tmp_path):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for p in sorted(made["sep"].glob("*.mcap"))[:2]:
        (mixed / p.name).write_bytes(p.read_bytes())
    _split(made["whole"], mixed / "splitrec", [90.0])  # split files, no metadata.yaml
    write_bag(*_tables(made["whole"]), mixed / "bag2", fmt="rosbag2")  # a rosbag2 folder
    runs = [r.run for r in expand_recordings([mixed])]
    assert runs == ["bag2", "rep-0", "rep-1", "splitrec"]
    assert [p.stem if p.is_file() else p.name for p in split_folders([mixed])] == runs
    # one recording beside a rosbag2 folder is still two recordings
    (mixed / "rep-1.mcap").unlink()
    assert [p.name for p in split_folders([mixed])] == ["bag2", "rep-0.mcap", "splitrec"]
    (mixed / "rep-1.mcap").write_bytes((made["sep"] / "rep-1.mcap").read_bytes())
    out = tmp_path / "det.parquet"
    code, _, err = aapd(capsys, "detect", mixed, "--out", out)
    assert code == 0, err
    assert sorted(read_timeline(out)[0]["run"].astype(str).unique()) == runs
    code, _, err = aapd(capsys, "ingest", mixed, "--out", tmp_path / "one.parquet")
    assert code == 2 and "separate recordings" in err


def _tables(bag: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    got = ingest([bag])
    return got.telemetry, got.events

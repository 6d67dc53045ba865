"""Streaming detection (time chunks) = the in-memory pass, frame for frame; its bad inputs."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from synth import streamed_matches_in_memory, synthetic_table
from typer.testing import CliRunner

from aapd_tools import telemetry_chunks
from aapd_tools.cli.main import app
from aapd_tools.errors import ModelError, TelemetryError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import concat_timelines, run_detection
from aapd_tools.model.repertoire import build_repertoire
from aapd_tools.model.stream import stream_detection
from aapd_tools.model.timeline import read_timeline
from aapd_tools.telemetry import COLUMNS, _to_arrow, write_table
from aapd_tools.telemetry_chunks import TelemetryChunks
from aapd_tools.workflows import stream_detect
from aapd_tools.workflows.detect import detect_files


def _ragged(seed: int) -> pd.DataFrame:
    """6 robots, 400 s: tb3_02 joins at 100 s, everyone is absent 200-230 s, tb3_04 drops
    out 250-300 s, tb3_03 has no power for its first 5 s and no γ for 5 s later."""
    t = synthetic_table(6, 400.0, seed=seed, fault_at_s=40.0)
    s = t["t_ns"].to_numpy() / 1e9
    r = t["robot"].astype(str).to_numpy()
    drop = ((r == "tb3_02") & (s < 100)) | ((s > 200) & (s < 230))
    drop |= (r == "tb3_04") & (s > 250) & (s < 300)
    t = t[~drop].reset_index(drop=True)
    s, r = t["t_ns"].to_numpy() / 1e9, t["robot"].astype(str).to_numpy()
    t.loc[(r == "tb3_03") & (s < 5), "power"] = np.nan
    t.loc[(r == "tb3_03") & (s > 120) & (s < 125), "gamma"] = np.nan
    return t


@pytest.fixture(scope="module")
def ragged(tmp_path_factory):
    d = tmp_path_factory.mktemp("stream")
    tables = {s: _ragged(s) for s in (3, 8)}
    paths = {s: write_table(t, d / f"rec{s}.parquet") for s, t in tables.items()}
    return tables, paths


@pytest.mark.parametrize("chunk", [50, 997, 3600])
def test_streamed_timeline_equals_in_memory(ragged, chunk):
    tables, paths = ragged
    ref = run_detection(tables[3], candidates=False, run="rec3").timeline
    assert ref["onset"].any() and ref["computed"].sum() > 50
    assert ref["d_est"].notna().any()  # severity's windows reach across chunks too
    pieces: list[pd.DataFrame] = []
    with TelemetryChunks.open(paths[3], chunk_samples=chunk) as src:
        stream_detection(src, pieces.append, run="rec3")
    assert [p["robot"].astype(str).unique().tolist() for p in pieces] == [
        [r] for r in sorted(tables[3]["robot"].astype(str).unique())
    ]
    pd.testing.assert_frame_equal(concat_timelines(pieces), ref)


def test_rows_per_write_hands_over_whole_robots_in_runs(ragged):
    tables, paths = ragged
    ref = run_detection(tables[3], candidates=False, run="rec3").timeline
    per_robot = ref.groupby("robot", observed=True).size()
    want = int(per_robot.iloc[0]) + 1  # every piece but the last: two robots or more
    pieces: list[pd.DataFrame] = []
    with TelemetryChunks.open(paths[3], chunk_samples=997) as src:
        stream_detection(src, pieces.append, run="rec3", rows_per_write=want)
    robots = [p["robot"].astype(str).unique().tolist() for p in pieces]
    flat = [r for rs in robots for r in rs]
    assert flat == sorted(tables[3]["robot"].astype(str).unique())  # each robot whole, once
    assert 1 < len(pieces) < len(per_robot)
    assert all(len(p) >= want for p in pieces[:-1])
    assert all(len(p[p["robot"] != r[-1]]) < want for p, r in zip(pieces, robots, strict=True))
    pd.testing.assert_frame_equal(concat_timelines(pieces), ref)


def test_streamed_lpf_order1_equals_in_memory(ragged):
    tables, paths = ragged
    cfg = ModelConfig(lpf=True)
    res = run_detection(tables[8], cfg)
    assert res.candidates
    rep = build_repertoire(
        res.candidates, order=1, config=cfg, channels=res.plan.channels, dims=res.plan.dims
    )
    ref = run_detection(tables[3], cfg, rep, candidates=False, run="r").timeline
    pieces: list[pd.DataFrame] = []
    with TelemetryChunks.open(paths[3], chunk_samples=401) as src:
        stream_detection(src, pieces.append, cfg, rep, run="r")
    pd.testing.assert_frame_equal(concat_timelines(pieces), ref)


def test_detect_files_streams_to_the_same_file_and_summary(ragged, tmp_path, monkeypatch):
    _, paths = ragged
    inputs = [paths[8], paths[3]]  # not in run order: the file keeps the input order
    res, want = streamed_matches_in_memory(inputs, tmp_path)  # in memory = streamed
    assert pq.ParquetFile(tmp_path / "streamed.parquet").metadata.num_row_groups == 2  # one per run
    monkeypatch.setattr(stream_detect, "FLUSH_ROWS", 1)  # every robot written (and summed) alone
    each = detect_files(inputs, tmp_path / "each.parquet")
    assert pq.ParquetFile(tmp_path / "each.parquet").metadata.num_row_groups == 12
    pd.testing.assert_frame_equal(read_timeline(tmp_path / "each.parquet")[0], want)
    assert each.robots == res.robots and each.metrics == res.metrics


def test_streamed_local_suppression_scope_equals_in_memory(ragged, tmp_path):
    t = ragged[0][8].copy()
    rng = np.random.default_rng(18)  # the robots wander a 6 × 6 m arena
    codes = t["robot"].cat.codes.to_numpy()
    start = rng.uniform(1, 5, (6, 2))[codes]
    t["x"], t["y"] = (start + 0.02 * rng.standard_normal((len(t), 2)).cumsum(0)).T
    path = write_table(t, tmp_path / "walk.parquet")
    cfg = ModelConfig(suppression_scope="range", comm_range_m=2.0)
    ref = run_detection(t, cfg, candidates=False, run="walk").timeline
    assert not ref.equals(run_detection(t, candidates=False, run="walk").timeline)
    pieces: list[pd.DataFrame] = []
    with TelemetryChunks.open(path, chunk_samples=613, positions=True) as src:
        stream_detection(src, pieces.append, cfg, run="walk")
    pd.testing.assert_frame_equal(concat_timelines(pieces), ref)


def test_streamed_file_carries_the_warnings(tmp_path):
    """Stored input warnings, the model's and the judgement lines reach the file's
    metadata and the result as the in-memory pass gives them (two inputs: prefixed)."""
    short = synthetic_table(4, 120.0, seed=2, fault_at_s=40.0)  # 2 computations: not judged
    short["gamma"] = np.nan  # the sensor channel runs on d_p, p_E only: a model warning
    stored = {"aapd.warnings": json.dumps(["ingest said this"])}
    a = write_table(short, tmp_path / "a.parquet", meta=stored)
    b = write_table(synthetic_table(3, 120.0, seed=4), tmp_path / "b.parquet")
    res = detect_files([a, b], tmp_path / "s.parquet")
    ref = detect_files([a, b], tmp_path / "m.parquet", stream=False)
    assert res.timeline is None and ref.timeline is not None
    assert res.warnings == ref.warnings
    assert "a: ingest said this" in res.warnings
    assert any(w.startswith("a: ") and "γ" in w for w in res.warnings)
    assert any(w.startswith("b: too little to judge") for w in res.warnings)
    assert not res.judged and not ref.judged
    got, meta = read_timeline(tmp_path / "s.parquet")
    want, ref_meta = read_timeline(tmp_path / "m.parquet")
    pd.testing.assert_frame_equal(got, want)
    assert meta == ref_meta and json.loads(meta["aapd.warnings"]) == res.warnings


def test_batches_out_of_order_across_batches_are_refused(ragged, tmp_path, monkeypatch):
    t = ragged[0][3]
    # tb3_01's rows before tb3_00's, in two row groups each sorted on its own
    first = _to_arrow(t[t["robot"] == "tb3_01"], COLUMNS, None)
    second = _to_arrow(t[t["robot"] == "tb3_00"], COLUMNS, None)
    path = tmp_path / "bad.parquet"
    with pq.ParquetWriter(path, first.schema) as w:
        w.write_table(first)
        w.write_table(second)
    monkeypatch.setattr(telemetry_chunks, "BATCH_ROWS", 1000)
    with pytest.raises(TelemetryError, match="must be sorted"):
        TelemetryChunks.open(path)
    # and a robot whose times go back across a batch boundary
    a = _to_arrow(t[t["robot"] == "tb3_00"], COLUMNS, None)
    path = tmp_path / "back.parquet"
    with pq.ParquetWriter(path, a.schema) as w:
        w.write_table(a.slice(0, 1500))
        w.write_table(a.slice(1000, 600))
    with pytest.raises(TelemetryError, match="increase strictly"):
        TelemetryChunks.open(path)


def test_bad_inputs_one_line_errors(tmp_path):
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"PAR1 not really")
    r = CliRunner().invoke(app, ["detect", str(junk), "--out", str(tmp_path / "o.parquet")])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "junk.parquet" in lines[0]
    assert not (tmp_path / "o.parquet").exists()
    one = write_table(synthetic_table(1, 120.0, seed=5, faulty=None), tmp_path / "one.parquet")
    with pytest.raises(ModelError), TelemetryChunks.open(one) as src:
        stream_detection(src, lambda df: None)
    off = synthetic_table(3, 60.0, seed=1)
    off["t_ns"] = off["t_ns"] + 50_000_000  # 50 ms off the grid
    path = write_table(off, tmp_path / "off.parquet")
    with pytest.raises(ModelError, match="6 Hz grid"), TelemetryChunks.open(path) as src:
        stream_detection(src, lambda df: None)

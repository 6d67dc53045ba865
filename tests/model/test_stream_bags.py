"""``detect`` on bags streams (ingest one robot at a time -> time chunks) = the in-memory pass.

The detections file, its metadata, the summary, the metrics and every warning, for an
MCAP file, a split recording (a rosbag2 folder of two MCAP parts, no metadata.yaml) and a
telemetry Parquet file in one call, with small decode blocks and chunks (many boundaries).
"""

from __future__ import annotations

import pandas as pd
import pytest
from synth import streamed_matches_in_memory, synthetic_table

from aapd_tools import telemetry_chunks
from aapd_tools.errors import IngestError, ModelError
from aapd_tools.ingest import collect
from aapd_tools.rosio.write import write_bag
from aapd_tools.telemetry import empty_events, write_table
from aapd_tools.workflows.detect import detect_files


def _recording(seed: int) -> pd.DataFrame:
    """5 robots, 300 s: tb3_01 joins at 60 s, tb3_03 is absent 150-170 s."""
    t = synthetic_table(5, 300.0, seed=seed, fault_at_s=40.0)
    s = t["t_ns"].to_numpy() / 1e9
    r = t["robot"].astype(str).to_numpy()
    drop = ((r == "tb3_01") & (s < 60)) | ((r == "tb3_03") & (s > 150) & (s < 170))
    return t[~drop].reset_index(drop=True)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    bag = write_bag(_recording(3), empty_events(), d / "one.mcap", fmt="mcap", meta={"seed": 3})
    split = d / "split"
    split.mkdir()
    t = _recording(5)
    half = t["t_ns"] < 150 * 10**9
    for k, part in enumerate((t[half], t[~half])):
        write_bag(part.reset_index(drop=True), empty_events(), split / f"split_{k}.mcap",
                  fmt="mcap", meta={"seed": 5})  # fmt: skip
    table = write_table(_recording(8), d / "tab.parquet")
    return [bag, split, table]


@pytest.mark.parametrize("sizes", [(None, None), (2_000, 97)])
def test_detect_bags_streams_to_the_same_file(inputs, tmp_path, monkeypatch, sizes):
    flush, chunk = sizes
    if flush is not None:
        monkeypatch.setattr(collect, "FLUSH_BYTES", flush)
        monkeypatch.setattr(telemetry_chunks, "CHUNK_SAMPLES", chunk)
    res, got = streamed_matches_in_memory(inputs, tmp_path)
    assert sorted(got["run"].unique()) == ["one", "split", "tab"]
    lines = " | ".join(res.warnings)
    assert "one: robot tb3_01: joins late" in lines
    assert "split: " in lines and "no metadata.yaml" in lines  # the split folder's warning
    assert "no fresh pose/twist" in lines


def test_bad_bags_fail_as_in_memory(tmp_path):
    t = synthetic_table(3, 60.0, seed=1)
    bag = write_bag(t, empty_events(), tmp_path / "a.mcap", fmt="mcap")
    for stream in (True, False):
        out = tmp_path / f"d{stream}.parquet"
        with pytest.raises(ModelError, match="no such file or folder"):
            detect_files([bag, tmp_path / "missing.mcap"], out, stream=stream)
        empty = tmp_path / "empty.mcap"
        empty.write_bytes(b"")
        with pytest.raises(IngestError, match="empty"):
            detect_files([bag, empty], out, stream=stream)
        assert not out.exists()
    one = synthetic_table(1, 60.0, seed=1)
    solo = write_bag(one, empty_events(), tmp_path / "solo.mcap", fmt="mcap")
    with pytest.raises(ModelError, match="solo"):
        detect_files([solo], tmp_path / "x.parquet")

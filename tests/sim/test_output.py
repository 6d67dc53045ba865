"""Output step: Parquet replicate files, identical bytes per seed, format registry."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from aapd_tools.errors import SimError
from aapd_tools.sim import WRITERS, OutputFormat, get_writer, simulate, write_replicate
from aapd_tools.sim.output import events_path
from aapd_tools.telemetry import read_events, read_meta, read_table


@pytest.fixture(scope="module")
def result():
    return simulate("sudden", seed=9, robots=3, duration_s=20)[0]


def test_parquet_round_trip(tmp_path: Path, result) -> None:
    path = write_replicate(result, tmp_path / "run.parquet")
    assert path == tmp_path / "run.parquet"
    assert events_path(path) == tmp_path / "run.events.parquet"
    tel, meta = read_table(path)
    ev, _ = read_events(events_path(path))
    for col in ("t_ns", "x", "y", "v", "omega", "power", "gamma", "battery", "d_l", "moving"):
        pd.testing.assert_series_equal(tel[col], result.telemetry[col])
    assert list(tel["state"].astype(str)) == list(result.telemetry["state"].astype(str))
    assert list(ev["kind"].astype(str)) == list(result.events["kind"].astype(str))
    assert meta["aapd.source"] == "aapd-sim" and meta["aapd.seed"] == "9"
    scenario = json.loads(meta["aapd.scenario"])
    assert scenario["name"] == "sudden" and scenario["params"]["robots"] == 3
    assert read_meta(events_path(path))["aapd.seed"] == "9"


def test_same_seed_same_bytes(tmp_path: Path) -> None:
    paths = []
    for i in range(2):
        res = simulate("foraging", seed=5, duration_s=30)[0]
        paths.append(write_replicate(res, tmp_path / f"r{i}.parquet"))
    assert paths[0].read_bytes() == paths[1].read_bytes()
    assert events_path(paths[0]).read_bytes() == events_path(paths[1]).read_bytes()


def test_writers_registry() -> None:
    assert WRITERS[OutputFormat.parquet] is write_replicate
    assert get_writer("parquet") is write_replicate
    with pytest.raises(SimError, match="unknown output format 'xml'"):
        get_writer("xml")


def test_missing_bag_writer_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    from aapd_tools.sim import output

    for fmt in ("mcap", "rosbag2", "rosbag1"):
        monkeypatch.delitem(output.WRITERS, output.OutputFormat(fmt))
        with pytest.raises(SimError, match=f"format {fmt} is not available"):
            get_writer(fmt)


def test_bag_writers_registry():
    from aapd_tools.sim import output

    assert set(output.BAG_WRITERS) == {
        OutputFormat.mcap,
        OutputFormat.rosbag2,
        OutputFormat.rosbag1,
    }
    with pytest.raises(AttributeError):
        _ = output.NOT_THERE

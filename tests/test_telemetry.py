"""The telemetry table contract: validate() names the first bad column; Parquet round trip."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aapd_tools import telemetry
from aapd_tools.errors import OutputError, TelemetryError


def make_table(n_robots: int = 2, n: int = 12) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    robots = [f"tb3_{i}" for i in range(n_robots)]
    rows = n_robots * n
    return pd.DataFrame(
        {
            "t_ns": np.tile(telemetry.grid_ns(np.arange(n)), n_robots),
            "robot": pd.Categorical(
                np.repeat(robots, n), categories=pd.Index(robots, dtype=object)
            ),
            "x": rng.uniform(0, 10, rows),
            "y": rng.uniform(0, 10, rows),
            "theta": rng.uniform(-np.pi, np.pi, rows),
            "v": rng.uniform(0, 0.22, rows),
            "omega": rng.uniform(-2, 2, rows),
            "power": rng.uniform(0, 1 / 300, rows),
            "gamma": np.full(rows, 4.0),
            "battery": np.full(rows, np.inf),
            "moving": np.ones(rows, dtype=bool),
            "d_l": rng.uniform(0.75, 1, rows),
            "d_r": rng.uniform(0.75, 1, rows),
            "d_s": np.full(rows, np.nan),
            "state": pd.Categorical(
                ["explore"] * rows, categories=pd.Index(["explore"], dtype=object)
            ),
        }
    )


def test_valid_table_passes():
    telemetry.validate(make_table())
    telemetry.validate(telemetry.empty_table())


@pytest.mark.parametrize(
    ("mutate", "column"),
    [
        (lambda df: df.drop(columns="gamma"), "gamma"),
        (lambda df: df.assign(v=df["v"].astype(np.float32)), "v"),
        (lambda df: df.assign(robot=df["robot"].astype(object)), "robot"),
        (lambda df: df.assign(x=np.where(np.arange(len(df)) == 3, np.nan, df["x"])), "x"),
        (lambda df: df.assign(extra=1.0), "extra"),
        (lambda df: df.assign(d_l=df["d_l"] + 1.0), "d_l"),
        (lambda df: df.iloc[::-1].reset_index(drop=True), "t_ns"),
    ],
)
def test_validate_names_the_first_bad_column(mutate, column):
    with pytest.raises(TelemetryError, match=repr(column)):
        telemetry.validate(mutate(make_table()))


def test_first_bad_column_in_contract_order():
    df = make_table().drop(columns=["state", "x"])
    with pytest.raises(TelemetryError, match="'x'"):
        telemetry.validate(df)


def test_unsorted_robots_rejected():
    df = make_table()
    df = pd.concat([df[df.robot == "tb3_1"], df[df.robot == "tb3_0"]], ignore_index=True)
    with pytest.raises(TelemetryError, match="'robot'"):
        telemetry.validate(df)


def test_parquet_round_trip_keeps_values_nulls_and_metadata(tmp_path):
    df = make_table()
    path = telemetry.write_table(
        df, tmp_path / "t.parquet", meta={"scenario": {"n": 2}, "seed": "7"}
    )
    back, meta = telemetry.read_table(path)
    pd.testing.assert_frame_equal(back, df, check_categorical=False)
    assert meta["aapd.scenario"] == '{"n": 2}'
    assert meta["aapd.seed"] == "7"
    assert meta["aapd.sample_rate_hz"] == "6"
    assert np.isinf(back["battery"]).all()
    assert back["d_s"].isna().all()


def test_write_is_deterministic(tmp_path):
    df = make_table()
    a = telemetry.write_table(df, tmp_path / "a.parquet").read_bytes()
    b = telemetry.write_table(df, tmp_path / "b.parquet").read_bytes()
    assert a == b


def test_existing_output_refused_unless_force(tmp_path):
    path = tmp_path / "t.parquet"
    path.write_bytes(b"keep me")
    with pytest.raises(OutputError, match="exists"):
        telemetry.write_table(make_table(), path)
    assert path.read_bytes() == b"keep me"
    telemetry.write_table(make_table(), path, force=True)
    telemetry.read_table(path)


def test_failed_write_leaves_no_file(tmp_path):
    bad = make_table().drop(columns="v")
    with pytest.raises(TelemetryError):
        telemetry.write_table(bad, tmp_path / "t.parquet")
    assert list(tmp_path.iterdir()) == []


def test_reading_garbage_is_an_error(tmp_path):
    path = tmp_path / "junk.parquet"
    path.write_bytes(b"not parquet at all")
    with pytest.raises(TelemetryError, match="not a readable Parquet"):
        telemetry.read_table(path)


def test_grid_is_exact_and_invertible():
    k = np.arange(0, 6 * 3600)
    t = telemetry.grid_ns(k)
    assert t[6] == 1_000_000_000
    assert t[6 * 900] == 900_000_000_000
    np.testing.assert_array_equal(telemetry.grid_index(t), k)

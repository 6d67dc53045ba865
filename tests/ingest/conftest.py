"""Fixtures for the ingester tests (`peer`, `sim_run`: tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def sim_bags(sim_run, tmp_path_factory) -> dict[str, Path]:
    """The replicate written in every bag format by the simulator's writer."""
    from aapd_tools.rosio.write import write_bag

    d = tmp_path_factory.mktemp("bags")
    names = {"mcap": "run.mcap", "rosbag2": "run_rosbag2", "rosbag1": "run.bag"}
    return {
        fmt: write_bag(
            sim_run.telemetry, sim_run.events, d / name, fmt=fmt, meta=sim_run.parquet_meta()
        )
        for fmt, name in names.items()
    }

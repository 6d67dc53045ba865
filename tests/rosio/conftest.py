"""Fixtures for the rosio tests (`peer`, `sim_run`: tests/conftest.py)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def sim_mcap(sim_run, tmp_path_factory) -> Path:
    """The replicate written as MCAP."""
    from aapd_tools.rosio.write import write_bag

    path = tmp_path_factory.mktemp("bags") / "run.mcap"
    return write_bag(
        sim_run.telemetry, sim_run.events, path, fmt="mcap", meta=sim_run.parquet_meta()
    )

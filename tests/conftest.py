"""Fixtures every test folder shares; plain helpers are in tests/helpers.py."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import PEER


@pytest.fixture
def peer() -> Path:
    """The shared peer data folder (skip when it is absent)."""
    if not PEER.is_dir():
        pytest.skip(f"peer data folder {PEER} is absent")
    return PEER


@pytest.fixture(scope="session")
def sim_run():
    """One small simulated replicate (4 robots, 60 s, foraging: events and states)."""
    from aapd_tools.sim import simulate

    return simulate("foraging", seed=1, robots=4, duration_s=60)[0]

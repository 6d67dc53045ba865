"""Start lines: the paper's placement for every swarm that fits, `fitting_start_y` for
larger ones (docs/decisions.md, "Placing a 500-robot swarm")."""

from __future__ import annotations

import numpy as np
import pytest

from aapd_tools.errors import SimError
from aapd_tools.sim import make_arena, simulate
from aapd_tools.sim.models import RobotModel
from aapd_tools.sim.swarm import START_PITCH_M, fitting_start_y

ARENA = make_arena("empty")
RAD = RobotModel().radius_m


@pytest.mark.parametrize(("n", "want"), [(2, 2.0), (20, 2.0), (231, 2.0), (232, 2.35), (500, 4.7)])
def test_fitting_start_y_is_the_papers_until_the_lines_are_full(n: int, want: float) -> None:
    assert fitting_start_y(n, ARENA, RAD) == want


def test_a_500_robot_swarm_refused_at_the_papers_start_runs_at_the_fitting_one() -> None:
    with pytest.raises(SimError, match=r"500 robots do not fit .*--set start_y=4\.7 fits"):
        simulate("single-degrading", seed=1, robots=500, duration_s=1.0)
    over = {"start_y": str(fitting_start_y(500, ARENA, RAD))}
    res = simulate("single-degrading", seed=1, robots=500, duration_s=1.0, overrides=over)[0]
    first = res.telemetry.groupby("robot", observed=True).first()  # the start positions
    assert len(first) == 500
    assert first["y"].min() >= 2 * RAD - 1e-9 and first["y"].max() == pytest.approx(4.7)
    assert first["x"].min() >= 2 * RAD - 1e-9 and first["x"].max() <= 10 - 2 * RAD + 1e-9
    xy = first[["x", "y"]].to_numpy()
    gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(500) * 9
    assert gaps.min() == pytest.approx(START_PITCH_M)  # 16 lines 0.3 m apart, none overlap
    assert np.unique(first["y"].round(6)).size == 16


def test_too_many_robots_for_any_start_y_say_so() -> None:
    with pytest.raises(SimError, match="too many"):
        simulate("single-degrading", seed=1, robots=1100, duration_s=1.0)

"""AapdPolicy's oracle channels: ground-truth recalls on a channel no monitor watches."""

from __future__ import annotations

import numpy as np
import pytest

from aapd_tools.errors import ConfigError
from aapd_tools.reproduce.closed_loop import AapdPolicy
from aapd_tools.sim.policy import Recall, Sample


def _sample(k: int, d_s: list[float], d_m: float = 0.9, recalled=None, lost=None) -> Sample:
    z = np.zeros(3)
    return Sample(
        t_ns=k * 10**9 // 6, k=k, robots=("tb3_0", "tb3_1", "tb3_2"),
        x=z, y=z, theta=z, v=z, omega=z, power=z, gamma=z, battery=z + 1,
        moving=np.ones(3, bool), d_l=z + d_m, d_r=z + d_m, d_s=np.array(d_s),
        state=np.zeros(3, np.int8),
        recalled=np.zeros(3, bool) if recalled is None else np.array(recalled),
        lost=np.zeros(3, bool) if lost is None else np.array(lost),
    )  # fmt: skip


def test_sensor_oracle_recalls_below_d0_once_until_repaired() -> None:
    pol = AapdPolicy(3, channels=("motor",), oracle={"sensor": 0.7})
    assert list(pol.decide(0, _sample(0, [0.9, 0.9, 0.9]))) == []
    out = list(pol.decide(1, _sample(1, [0.69, 0.9, 0.7])))
    assert out == [Recall(0, "sensor", False)]  # strictly below d0, as OracleMaintenance
    # on its way home: not recalled again
    assert list(pol.decide(2, _sample(2, [0.68, 0.9, 0.7], recalled=[True, False, False]))) == []
    # repaired (d_S reset, flag down): nothing pending, nothing new
    assert list(pol.decide(3, _sample(3, [1.0, 0.9, 0.7]))) == []
    assert pol.pending[0] == 0
    assert [(r.robot, r.channel, r.diagnosis) for r in pol.recalls] == [(0, "sensor", None)]


def test_lost_robots_are_not_recalled_and_motor_oracle_works() -> None:
    pol = AapdPolicy(3, channels=("sensor",), oracle={"motor": 0.75})
    out = list(pol.decide(0, _sample(0, [1, 1, 1], d_m=0.5, lost=[False, True, False])))
    assert out == [Recall(0, "motor", False), Recall(2, "motor", False)]


@pytest.mark.parametrize(
    "kw",
    [
        {"channels": ("motor", "sensor"), "oracle": {"sensor": 0.7}},  # both monitored
        {"channels": ("motor",), "oracle": {"wheels": 0.7}},
        {"channels": ("motor",), "oracle": {"sensor": 1.5}},
    ],
)
def test_bad_oracle_channels_are_refused(kw) -> None:
    with pytest.raises(ConfigError):
        AapdPolicy(3, **kw)

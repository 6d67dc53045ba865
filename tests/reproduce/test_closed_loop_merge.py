"""A detection on the other channel joins a pending return-to-base recall."""

from __future__ import annotations

import numpy as np
import pytest

from aapd_tools.model.monitor import Computation
from aapd_tools.reproduce.closed_loop import AapdPolicy
from aapd_tools.sim.policy import Recall, Sample


class _Scripted(AapdPolicy):
    """The monitor's computations come from a script, one list per call."""

    def __init__(self, script, **kw) -> None:
        super().__init__(3, **kw)
        self.script = list(script)
        self.repaired: list[tuple[int, int]] = []

    def _next_due(self) -> int:
        return 1  # flush (and read the script) every sample

    def _flush(self):
        assert super()._flush() == []  # the real monitor: no computation this early
        return self.script.pop(0) if self.script else []

    def _repair(self, i: int, bits: int) -> None:
        self.repaired.append((i, bits))
        super()._repair(i, bits)


def _comp(robot: str, channel: str) -> tuple[str, Computation]:
    return channel, Computation(0, robot, channel, True, True, 1, 0, 1.5, None, ())


def _sample(k: int, recalled: list[bool]) -> Sample:
    z = np.zeros(3)
    return Sample(
        t_ns=k * 10**9 // 6, k=k, robots=("tb3_0", "tb3_1", "tb3_2"),
        x=z, y=z, theta=z, v=z, omega=z, power=z, gamma=z, battery=z + 1,
        moving=np.ones(3, bool), d_l=z + 0.5, d_r=z + 0.5, d_s=z + 0.5,
        state=np.zeros(3, np.int8), recalled=np.array(recalled), lost=np.zeros(3, bool),
    )  # fmt: skip


@pytest.mark.parametrize("merge", [True, False])
def test_second_channel_detection_while_pending(merge: bool) -> None:
    script = [[_comp("tb3_0", "motor")], [_comp("tb3_0", "sensor"), _comp("tb3_0", "motor")], []]
    pol = _Scripted(script, merge_pending=merge)
    assert list(pol.decide(0, _sample(0, [False] * 3))) == [Recall(0, "motor", False)]
    assert pol.pending[0] == 1
    # on its way home the sensor is detected too (the motor again: not a new recall)
    out = list(pol.decide(1, _sample(1, [True, False, False])))
    if merge:
        assert out == [Recall(0, "sensor", False)]
        assert pol.pending[0] == 3
    else:
        assert out == []
        assert pol.pending[0] == 1
    # arrival: the simulator's recall flag falls and the monitor is repaired
    assert list(pol.decide(2, _sample(2, [False] * 3))) == []
    assert pol.repaired == [(0, 3 if merge else 1)]
    assert pol.pending[0] == 0
    assert [r.channel for r in pol.recalls] == (["motor", "sensor"] if merge else ["motor"])

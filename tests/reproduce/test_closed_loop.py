"""The closed loop: the AAPD monitor as the simulator's maintenance policy."""

from __future__ import annotations

import numpy as np
import pytest

from aapd_tools.model.config import ModelConfig
from aapd_tools.reproduce.closed_loop import AapdPolicy, AapdPolicyFactory
from aapd_tools.sim import simulate
from aapd_tools.sim.policy import MaintenancePolicy


class _StepPolicy(AapdPolicy):
    """Reference: feed the monitor sample by sample (no block buffering)."""

    def _next_due(self) -> int:
        return 1


def _run(factory, *, robots=5, duration=160.0, fault="H1"):
    res = simulate(
        "complete-failure",
        seed=3,
        replicates=1,
        robots=robots,
        duration_s=duration,
        overrides={"fault": fault},
        policy_factory=factory,
    )[0]
    return res, factory.made[0]


def test_policy_satisfies_the_simulator_protocol():
    pol = AapdPolicy(4, channels=("motor",))
    assert isinstance(pol, MaintenancePolicy)


def test_h1_robot_is_recalled_reset_and_its_repertoire_cleared():
    factory = AapdPolicyFactory(channels=("motor",), instant=True)
    res, pol = _run(factory)
    assert pol.recalls, "a robot with both motors dead must be detected"
    first = pol.recalls[0]
    assert first.robot == 0 and first.channel == "motor"
    assert first.d_l == 0.0 and first.d_r == 0.0
    assert first.t_ns >= 299 * 10**9 // 6  # nothing before W is full (sample 300)
    tel = res.telemetry
    r0 = tel[tel["robot"] == "tb3_0"]
    after = r0[r0["t_ns"] > first.t_ns]
    assert (after["d_l"] > 0.5).all(), "instant reset restores the initial coefficients"
    ev = res.events
    assert ((ev["kind"] == "repaired") & (ev["robot"] == "tb3_0")).any()
    # the repair cleared X: no population survives the reset
    assert pol.monitors["motor"].n_populations("motor")[0] <= 2


def _recalls_fed_in_blocks_and_by_sample(config=None):
    """The recalls (t_ns, robot, channel) of the policy fed in blocks and of the same
    policy fed sample by sample, on one H1 run of 220 s, both channels, instant reset."""
    cfg = config or ModelConfig()
    fast = AapdPolicyFactory(config=cfg, channels=("motor", "sensor"), instant=True)
    _, p_fast = _run(fast, duration=220.0)
    slow_made = {}

    def slow(scenario, k):
        pol = _StepPolicy(scenario.robots, config=cfg, channels=("motor", "sensor"), instant=True)
        slow_made[k] = pol
        return pol

    slow.made = slow_made  # type: ignore[attr-defined]
    _, p_slow = _run(slow, duration=220.0)
    return ([(r.t_ns, r.robot, r.channel) for r in p_fast.recalls],
            [(r.t_ns, r.robot, r.channel) for r in p_slow.recalls])  # fmt: skip


def test_block_feeding_gives_the_same_recalls_as_sample_by_sample():
    fast, slow = _recalls_fed_in_blocks_and_by_sample()
    assert fast == slow
    assert fast


def test_return_to_base_repairs_after_arrival_not_at_the_recall():
    factory = AapdPolicyFactory(channels=("motor",), instant=False)
    res, pol = _run(factory, fault="H2", duration=200.0)
    assert pol.recalls
    ev = res.events
    rec = ev[(ev["kind"] == "recalled") & (ev["robot"] == "tb3_0")]
    rep = ev[(ev["kind"] == "repaired") & (ev["robot"] == "tb3_0")]
    assert len(rec) >= 1
    if len(rep):
        assert rep["t_ns"].iloc[0] > rec["t_ns"].iloc[0]


@pytest.mark.parametrize("bad", [0, 1])
def test_a_swarm_needs_two_robots(bad):
    from aapd_tools.errors import ModelError

    with pytest.raises(ModelError):
        AapdPolicy(bad)


def test_recall_channel_bits():
    pol = AapdPolicy(3, channels=("motor", "sensor"), instant=True)
    assert np.all(pol.pending == 0)


def test_stride_variant_block_feeding_equals_sample_by_sample():
    # a stride of 30 on both channels: the policy's block scheduler must stop at every
    # stride boundary, and a repaired robot's schedule waits for a full W again
    cfg = ModelConfig.from_dict({"motor": {"stride": 30}, "sensor": {"stride": 60}})
    got, slow = _recalls_fed_in_blocks_and_by_sample(cfg)
    assert got == slow
    # H1 is recalled at the first computation, as in the paper's model: the first step
    # after a full W is a whole one
    paper = AapdPolicyFactory(channels=("motor", "sensor"), instant=True)
    _, p_paper = _run(paper, duration=220.0)
    assert got and got[0] == (p_paper.recalls[0].t_ns, 0, "motor")

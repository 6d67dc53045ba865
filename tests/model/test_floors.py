"""Quality floors on seeded simulator scenarios (docs/design.md §5).

Pooled = time-pooled over replicates: time(detected ∧ faulty) / time(faulty), counted
from each robot's first computation (metrics.py, d0 = 0.75).
"""

from __future__ import annotations

import functools

import pytest
from helpers import pooled

from aapd_tools import sim
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.profiles import profile_config
from aapd_tools.model.repertoire import build_repertoire

pytestmark = pytest.mark.slow

REPLICATES = 10
DIMS = {"motor": ("v", "omega", "power"), "sensor": ("gamma",)}


@functools.cache
def _tables(scenario: str, seed: int, replicates: int, **overrides: str) -> tuple:
    res = sim.simulate(scenario, seed=seed, replicates=replicates, overrides=overrides)
    return tuple(r.telemetry for r in res)


def _detect(tables, channels, repertoire=None, config=None):
    return [
        run_detection(t, config, repertoire, channels=channels, run=f"r{i}").timeline
        for i, t in enumerate(tables)
    ]


@pytest.mark.parametrize(("channel", "floor"), [("motor", 0.2), ("sensor", 0.4)])
def test_single_degrading_zeroth_order(channel, floor):
    tables = _tables("single-degrading", 11, REPLICATES, channel=channel)
    got = pooled(_detect(tables, (channel,)), channel)
    assert got["psi_f"] <= 0.05, got
    assert got["psi_t"] >= floor, got


@pytest.mark.parametrize(
    ("channel", "psi_t", "delta"), [("motor", 0.85, 0.65), ("sensor", 0.75, 0.6)]
)
def test_tuned_profile_catches_earlier_than_the_paper(channel, psi_t, delta):
    # the committed tuned profile (docs/decisions.md, "Tuned profile") on the seeded
    # scenario above (pooled Ψ_T / δ_TP measured 2026-12-24: motor .92 / .70 against the
    # paper's .70 / .49, sensor .85 / .66 against .47 / .54): earlier and more, in budget
    tables = _tables("single-degrading", 11, REPLICATES, channel=channel)
    paper = pooled(_detect(tables, (channel,)), channel)
    tuned = pooled(_detect(tables, (channel,), config=profile_config("tuned")), channel)
    assert tuned["psi_f"] <= 0.02, tuned
    assert tuned["psi_t"] >= psi_t and tuned["delta_tp"] >= delta, tuned
    assert tuned["psi_t"] > paper["psi_t"] and tuned["delta_tp"] > paper["delta_tp"], paper


@pytest.mark.parametrize(("channel", "psi_t"), [("motor", 0.7), ("sensor", 0.5)])
def test_tuned_profile_keeps_false_alarms_down_when_half_the_swarm_drops(channel, psi_t):
    # five of ten robots drop to 2/3 at 5 min (Fig. 11), seed 13 (no tune read it): the
    # profile's motor stage held this Ψ_F ≤ 0.01 on training seeds (`aapd tune --sudden 5`);
    # measured 2026-12-24: motor Ψ_T .80 / Ψ_F .001, sensor .70 / .007 (paper: .07, .02 / 0)
    tables = _tables("sudden", 13, 6, sudden_robots=5)
    paper = pooled(_detect(tables, (channel,)), channel)
    tuned = pooled(_detect(tables, (channel,), config=profile_config("tuned")), channel)
    assert tuned["psi_f"] <= 0.02 and tuned["psi_t"] >= psi_t, tuned
    assert tuned["psi_t"] > paper["psi_t"], paper


def test_first_order_at_least_as_good_as_zeroth():
    test = _tables("single-degrading", 11, REPLICATES, channel="motor")
    train = _tables("training", 23, 6)
    cands = [
        c
        for i, t in enumerate(train)
        for c in run_detection(t, channels=("motor",), run=f"train{i}").candidates
    ]
    y1 = build_repertoire(cands, order=1, config=ModelConfig(), channels=("motor",), dims=DIMS)
    assert y1.size("motor") > 0
    zero = pooled(_detect(test, ("motor",)), "motor")
    first = pooled(_detect(test, ("motor",), y1), "motor")
    assert first["psi_f"] <= 0.05, first
    assert first["psi_t"] >= zero["psi_t"], (zero, first)
    assert first["delta_tp"] >= zero["delta_tp"], (zero, first)


@pytest.mark.parametrize(
    ("fault", "channel"),
    [
        pytest.param("H1", "motor", id="H1"),
        pytest.param("H2", "motor", id="H2"),
        pytest.param("H3", "sensor", id="H3"),
    ],
)
def test_complete_failures(fault, channel):
    tables = _tables("complete-failure", 31, REPLICATES, fault=fault)
    got = pooled(_detect(tables, (channel,)), channel)
    assert got["psi_f"] <= 0.05, got
    assert got["psi_t"] >= 0.8, got


def test_dead_sensor_literal_nest_range_is_the_weaker_reading():
    """The literal Algorithm 1 reading (nests seen within the degraded r) hides H3 more.

    With ``nest_range=sensing`` a robot with d_S = 0 never approaches a nest, wanders away
    from the foraging traffic and its γ swings up to r_max; the default (nests seen at
    r_max, `aapd_tools.sim.scenario.Scenario.nest_range`) keeps it among the others.
    """
    tables = _tables("complete-failure", 31, REPLICATES, fault="H3")
    literal = _tables("complete-failure", 31, REPLICATES, fault="H3", nest_range="sensing")
    got = pooled(_detect(tables, ("sensor",)), "sensor")
    lit = pooled(_detect(literal, ("sensor",)), "sensor")
    assert got["psi_t"] > lit["psi_t"], (got, lit)

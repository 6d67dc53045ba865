"""Scenarios: the paper's named set-ups, --set parsing and validation."""

from __future__ import annotations

import math

import pytest

from aapd_tools.errors import ConfigError, SimError
from aapd_tools.sim import SCENARIOS, Scenario, ScenarioError, get_scenario
from aapd_tools.sim.runner import resolve

NAMES = (
    "d0-sweep",
    "training",
    "single-degrading",
    "swarm-size",
    "multi-degrading",
    "diagnosis",
    "complete-failure",
    "sudden",
    "foraging",
)


def test_scenario_names_are_design_names() -> None:
    assert tuple(SCENARIOS) == NAMES
    for name, factory in SCENARIOS.items():
        sc = factory()
        assert isinstance(sc, Scenario)
        assert sc.name == name
        assert type(sc.name) is str  # the plain word in metadata, not the enum member
        assert sc.duration_s == 900.0


def test_paper_setups() -> None:
    assert get_scenario("training").degradation_prob == (0.05, 0.15)
    assert get_scenario("training").p_max == math.inf
    single = get_scenario("single-degrading")
    assert (single.robots, single.n_degrading, single.channel) == (10, 1, "motor")
    assert single.degrading_range == (0.9, 1.0) and single.healthy_range == (0.75, 1.0)
    forage = get_scenario("foraging")
    assert forage.p_max == 1.0 and forage.n_degrading is None
    assert forage.maintenance == "oracle" and forage.degradation_prob == (0.01, 0.15)
    assert get_scenario("d0-sweep").maintenance == "oracle"
    assert get_scenario("complete-failure").fault == "H1"
    sudden = get_scenario("sudden")
    assert sudden.sudden_time_s == 300 and sudden.sudden_factor == pytest.approx(2 / 3)


def test_set_parsing() -> None:
    sc = get_scenario(
        "single-degrading",
        {
            "healthy_range": "0.85",
            "channel": "sensor",
            "degradation_prob": "0.05,0.15",
            "p_max": "inf",
            "algorithm": "lpf",
            "arena": "constrained",
            "lost_when_immobile": "false",
            "n_degrading": "all",
            "robots": "12",
        },
    )
    assert sc.healthy_range == (0.85, 1.0)
    assert sc.channel == "sensor"
    assert sc.degradation_prob == (0.05, 0.15)
    assert sc.p_max == math.inf
    assert sc.algorithm == "LPF" and sc.arena == "constrained"
    assert sc.lost_when_immobile is False
    assert sc.n_degrading is None and sc.robots == 12
    assert get_scenario("complete-failure", {"fault": "h2"}).fault == "H2"
    assert get_scenario("foraging", {"d0": "0.6"}).d0 == 0.6
    assert get_scenario("foraging", {"degradation_prob": "0.1"}).degradation_prob == (0.1, 0.1)
    assert get_scenario("foraging", {"channel": "both"}).channel == "all"


def test_to_dict_is_json_able() -> None:
    import json

    d = get_scenario("training").to_dict()
    assert d["p_max"] == "inf" and d["healthy_range"] == [0.75, 1.0]
    assert json.loads(json.dumps(d)) == d


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        ({"nope": "1"}, "unknown scenario key 'nope'"),
        ({"robots": "0"}, "robots"),
        ({"robots": "ten"}, "cannot parse"),
        ({"duration_s": "0"}, "duration_s"),
        ({"duration_s": "-5"}, "duration_s"),
        ({"algorithm": "XPF"}, "algorithm"),
        ({"arena": "maze"}, "arena"),
        ({"healthy_range": "0.9,0.8"}, "healthy_range"),
        ({"healthy_range": "1.5"}, "healthy_range"),
        ({"n_degrading": "11"}, "n_degrading"),
        ({"fault": "H4"}, "fault"),
        ({"d0": "2"}, "d0"),
        ({"p_max": "-1"}, "p_max"),
        ({"lost_when_immobile": "maybe"}, "cannot parse"),
        ({"avoid_cone_deg": "0"}, "avoid_cone_deg"),
    ],
)
def test_bad_overrides(overrides: dict[str, str], match: str) -> None:
    with pytest.raises(ScenarioError, match=match) as info:
        get_scenario("single-degrading", overrides)
    assert isinstance(info.value, SimError) and isinstance(info.value, ConfigError)


def test_unknown_scenario() -> None:
    with pytest.raises(SimError, match="unknown scenario 'nope'"):
        get_scenario("nope")


def test_resolve_caps_counts_at_robots() -> None:
    sc = resolve("multi-degrading", robots=2)
    assert sc.robots == 2 and sc.n_degrading == 2
    sc = resolve("sudden", robots=1, duration_s=10)
    assert sc.sudden_robots == 1 and sc.duration_s == 10 and sc.steps == 60
    with pytest.raises(SimError, match="robots"):
        resolve("foraging", robots=0)
    with pytest.raises(SimError, match="duration_s"):
        resolve("foraging", duration_s=0)

"""Scenarios: every parameter of one simulated experiment, and the paper's named set-ups.

`Scenario` is a frozen, validated dataclass; `SCENARIOS` maps the names of
docs/design.md §7 to factories returning the paper's set-up for that experiment.
``--set key=value`` becomes `Scenario.with_overrides`, which parses strings to each
field's type.

Robot order: robot index 0 is the paper's R_1. "Which robots degrade" is the first
``n_degrading`` robots (R_1 … R_k), likewise for complete failures and sudden drops.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from aapd_tools.errors import ConfigError, SimError
from aapd_tools.sim.arena import ArenaKind
from aapd_tools.units import SAMPLE_RATE_HZ
from aapd_tools.vocab import (
    Algorithm,
    AvoidMode,
    BatteryRule,
    Coefficients,
    Fault,
    Maintenance,
    NestRange,
    RangeNoise,
    ScenarioName,
    choices,
)

__all__ = [
    "SCENARIOS",
    "Scenario",
    "ScenarioError",
    "ScenarioFactory",
    "get_scenario",
]

INF = math.inf


class ScenarioError(SimError, ConfigError):
    """A scenario parameter is unknown or out of range (a `SimError` and a `ConfigError`)."""


def _range(lo: float, hi: float = 1.0) -> tuple[float, float]:
    return (float(lo), float(hi))


#: Choices of the string-valued fields (the values stay plain strings).
CHOICES: dict[str, tuple[str, ...]] = {
    "algorithm": choices(Algorithm),
    "arena": choices(ArenaKind),
    "channel": choices(Coefficients),
    "fault": choices(Fault),
    "maintenance": choices(Maintenance),
    "range_noise": choices(RangeNoise),
    "nest_range": choices(NestRange),
    "battery_rule": choices(BatteryRule),
    "avoid_mode": choices(AvoidMode),
}

#: Range fields where a single number x means (x, 1) (initial coefficient ranges); for the
#: other range fields a single number x means (x, x).
_UPPER_ONE = ("healthy_range", "degrading_range")


@dataclass(frozen=True)
class Scenario:
    """All parameters of one simulated experiment (units in the attribute names).

    Defaults are the paper's set-up (§Experimental Test-Bed, §Problem Definition and
    Parameter Tuning); where the paper is silent the choice is ours, cited to
    docs/design.md §7 or to its entry in docs/decisions.md.

    Attributes:
        name: scenario name (one of `SCENARIOS`, or any label).
        robots: swarm size N ≥ 1; robots are named tb3_0 … tb3_{N−1}.
        duration_s: simulated time (s) > 0.
        algorithm: ``GPF`` (Algorithm 1) or ``LPF`` (Algorithm 2).
        arena: ``empty`` or ``constrained``.
        p_max: battery capacity P_max: 1 or ``inf`` (no depletion, battery column inf).
        healthy_range: (lo, hi) of the static coefficients of non-degrading robots,
            drawn uniformly once per coefficient. ``--set healthy_range=0.85`` means
            (0.85, 1).
        degrading_range: (lo, hi) of the initial coefficients of degrading robots.
        degradation_prob: (lo, hi) of each degrading robot's per-coefficient probability
            of a 0.01 drop per simulated second, drawn once per robot and coefficient
            (a single number p means exactly p).
        degradation_period_s: the degradation clock: how often (s) each coefficient may
            drop by 0.01 with its probability, rounded to whole samples. 1 (default): per
            simulated second, as printed; 1/6: per 6 Hz sample, a labelled reading of
            the paper's Table 2 pairs (docs/decisions.md, "Degradation clock").
        n_degrading: how many robots (the first ones) degrade; None = all.
        channel: which coefficients degrade: ``motor`` (d_l, d_r), ``sensor`` (d_S) or
            ``all``. The degrading robots' other coefficients are static, drawn from
            ``degrading_range``.
        fault: complete failure of the first ``fault_robots`` robots from
            ``fault_time_s``: H1 d_l = d_r = 0; H2 d_l = 0 (d_r from the robot's draw
            in (0.75, 1]); H3 d_S = 0; ``none``.
        fault_robots: number of robots with the complete failure.
        fault_time_s: when the complete failure is injected (s).
        sudden_robots: number of robots (the first ones) whose coefficients drop at
            ``sudden_time_s`` to ``sudden_factor`` times their initial value.
        sudden_time_s: time of the sudden drop (s).
        sudden_factor: factor of the sudden drop (2/3 in the paper).
        maintenance: built-in policy when no policy factory is given: ``none``,
            ``oracle`` (recall to base when any coefficient < d0, the Fig. 5 baseline)
            or ``oracle-instant`` (reset in place).
        d0: oracle threshold.
        range_noise: noise on the sensing range drawn ``per-sample`` (default) or once
            ``per-robot`` (docs/design.md §7).
        nest_range: how far a robot sees a resource nest (Algorithm 1 "Distance to
            nearest Resource Nest ≤ r"): ``r_max`` (default, 4 m whatever d_S) or
            ``sensing`` (its own degraded range r of Eq. (6), a labelled variant)
            (docs/decisions.md, "Nest sighting range").
        wheel_lag_s: time constant τ (s) of a first-order lag of each wheel's speed and
            motor power toward the commanded u·Eq. (4) and u·Eq. (3), α = 1 − exp(−dt/τ)
            per sample; wheels start at rest. 0 (default): no lag, as in the paper.
            Labelled calibration variant (docs/decisions.md, "Wheel lag and held noise").
        noise_period_s: how long each draw of the 5 % Gaussian noise (wheel speeds,
            powers, range r) is held, rounded to whole samples; 0 (default) draws afresh
            every sample. The random stream is the same either way. Labelled
            calibration variant (docs/decisions.md, "Wheel lag and held noise").
        battery_low: battery-low threshold (fraction of P_max): 0.25, about 2.5× the
            energy a healthy robot needs to drive home from the farthest nest
            (docs/decisions.md, "Battery-low rule").
        battery_rule: when the battery is "low" (Algorithm 1 "Battery low"; the paper
            gives no rule): ``fixed`` (default) P < ``battery_low``; ``range`` (labelled
            variant) also when P < ``battery_margin`` · E_home, the energy to drive
            straight home at the robot's own averaged speed v̂ and power P̂, measured
            while it steers forward (docs/decisions.md, "Battery-low rule").
        battery_margin: the range rule's margin (≥ 1), 2.5 as in the fixed choice.
        battery_ema_s: the range rule's averaging time constant (s) > 0.
        lost_when_immobile: a robot outside the base whose wheels both manage less
            than ``immobile_speed`` is lost (stops, becomes an obstacle). Off for
            complete-failure runs, where the failed robot keeps running its controller.
        immobile_speed: the immobility threshold (m/s); 0.011 = 5 % of v_max, i.e.
            both d_{l,r} below ≈ 0.2.
        avoid_distance: "Object Distance ≤ 0.5 m" of both algorithms (m).
        avoid_cone_deg: half-angle of the frontal sector the obstacle sensor watches
            (±60°, so a robot that turned away from a wall does not keep seeing it
            beside itself).
        avoid_commit_s: after turning clear, drive straight this long before the other
            behaviours resume (breaks approach/avoid oscillation at nests).
        avoid_mode: the avoidance manoeuvre: ``basic`` (labelled variant) turns in place
            away from the obstacle side until the ±``avoid_cone_deg`` sector is clear,
            then commits straight; ``escape`` (default) escalates a turn re-triggered
            within ``avoid_memory_s`` (same direction, until the wider exit sector is
            clear, then holding the heading reached), which ends the livelock of a
            lopsided robot beside a wall (docs/decisions.md, "Avoidance manoeuvre").
        avoid_memory_s: ``escape``: a turn starting this soon (s) after the previous
            one ended is escalated (0.5 s, 3 samples; 0 disables escalation, so
            ``escape`` = ``basic``) (docs/decisions.md, "Escape memory").
        avoid_exit_cone_deg: ``escape``: half-angle of the sector an escalated turn
            must clear (120°, the obstacle at least 30° behind abeam; < 135° so a robot
            in a corner can still clear both walls).
        turn_effort: wheel effort |u| when turning in place (avoid, deploy, explore).
        steer_gain: proportional gain of the heading controller (approach, return).
        gpf_collect_m: GPF collects within this distance of a nest centre (0.75 m).
        lpf_collect_m: LPF collects within this distance of a nest centre (0.5 m).
        lpf_link_m: LPF "distance to closest networked node ≤ 3 m": a networked robot
            farther than this from every networked node (and the base) waits and
            relays; chain links themselves use the sensing ranges r.
        explore_turn_rate_hz: LPF random explore: rate of random turns (per s).
        explore_turn_max_s: LPF random explore: a turn lasts U(0, this) seconds.
        service_time_s: time spent at base being repaired/recharged (0 = instant).
        start_y: robots start evenly spaced along y = start_y about x = 5, facing +y.
        start_spacing_m: largest spacing of the start line (shrunk to fit N).
        seed_offset: added to the run seed (lets one scenario vary its seed set).
    """

    name: str = "custom"
    robots: int = 10
    duration_s: float = 900.0
    algorithm: str = "GPF"
    arena: str = "empty"
    p_max: float = INF
    healthy_range: tuple[float, float] = (0.75, 1.0)
    degrading_range: tuple[float, float] = (0.9, 1.0)
    degradation_prob: tuple[float, float] = (0.01, 0.15)
    degradation_period_s: float = 1.0
    n_degrading: int | None = 1
    channel: str = "all"
    fault: str = "none"
    fault_robots: int = 1
    fault_time_s: float = 0.0
    sudden_robots: int = 0
    sudden_time_s: float = 300.0
    sudden_factor: float = 2.0 / 3.0
    maintenance: str = "none"
    d0: float = 0.75
    range_noise: str = "per-sample"
    nest_range: str = "r_max"
    wheel_lag_s: float = 0.0
    noise_period_s: float = 0.0
    battery_low: float = 0.25
    battery_rule: str = "fixed"
    battery_margin: float = 2.5
    battery_ema_s: float = 10.0
    lost_when_immobile: bool = True
    immobile_speed: float = 0.011
    avoid_distance: float = 0.5
    avoid_cone_deg: float = 60.0
    avoid_commit_s: float = 1.0
    avoid_mode: str = "escape"
    avoid_memory_s: float = 0.5
    avoid_exit_cone_deg: float = 120.0
    turn_effort: float = 0.5
    steer_gain: float = 1.5
    gpf_collect_m: float = 0.75
    lpf_collect_m: float = 0.5
    lpf_link_m: float = 3.0
    explore_turn_rate_hz: float = 0.2
    explore_turn_max_s: float = 1.5
    service_time_s: float = 0.0
    start_y: float = 2.0
    start_spacing_m: float = 0.6
    seed_offset: int = field(default=0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", str(self.name))  # a ScenarioName as its plain word
        for name, allowed in CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                msg = f"scenario {name}={value!r}: must be one of {', '.join(allowed)}"
                raise ScenarioError(msg)
        if not isinstance(self.robots, int) or self.robots < 1:
            msg = f"scenario robots={self.robots!r}: N must be an integer ≥ 1"
            raise ScenarioError(msg)
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            msg = f"scenario duration_s={self.duration_s!r}: must be > 0"
            raise ScenarioError(msg)
        if not (self.p_max == INF or (math.isfinite(self.p_max) and self.p_max > 0)):
            msg = f"scenario p_max={self.p_max!r}: must be > 0 or inf"
            raise ScenarioError(msg)
        for name in ("healthy_range", "degrading_range", "degradation_prob"):
            lo, hi = getattr(self, name)
            if not (0.0 <= lo <= hi <= 1.0):
                msg = f"scenario {name}=({lo}, {hi}): need 0 ≤ lo ≤ hi ≤ 1"
                raise ScenarioError(msg)
        counts = {
            "n_degrading": self.n_degrading,
            "fault_robots": self.fault_robots,
            "sudden_robots": self.sudden_robots,
        }
        for name, value in counts.items():
            if value is None:
                continue
            if value < 0 or value > self.robots:
                msg = f"scenario {name}={value}: must lie in [0, robots={self.robots}]"
                raise ScenarioError(msg)
        unit = {"d0": self.d0, "sudden_factor": self.sudden_factor}
        for name, value in unit.items():
            if not (0.0 <= value <= 1.0):
                msg = f"scenario {name}={value}: must lie in [0, 1]"
                raise ScenarioError(msg)
        positive = (
            "avoid_distance",
            "turn_effort",
            "steer_gain",
            "gpf_collect_m",
            "lpf_collect_m",
            "lpf_link_m",
            "explore_turn_max_s",
            "battery_ema_s",
            "degradation_period_s",
        )
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                msg = f"scenario {name}={value!r}: must be > 0"
                raise ScenarioError(msg)
        if not (math.isfinite(self.battery_margin) and self.battery_margin >= 1):
            msg = f"scenario battery_margin={self.battery_margin!r}: must be ≥ 1"
            raise ScenarioError(msg)
        if self.turn_effort > 1:
            msg = f"scenario turn_effort={self.turn_effort}: must lie in (0, 1]"
            raise ScenarioError(msg)
        nonneg = (
            "battery_low",
            "immobile_speed",
            "avoid_commit_s",
            "avoid_memory_s",
            "explore_turn_rate_hz",
            "service_time_s",
            "fault_time_s",
            "sudden_time_s",
            "start_spacing_m",
            "wheel_lag_s",
            "noise_period_s",
        )
        for name in nonneg:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                msg = f"scenario {name}={value!r}: must be ≥ 0"
                raise ScenarioError(msg)
        if not (0 < self.avoid_cone_deg <= 180):
            msg = f"scenario avoid_cone_deg={self.avoid_cone_deg}: must lie in (0, 180]"
            raise ScenarioError(msg)
        if not (self.avoid_cone_deg <= self.avoid_exit_cone_deg <= 180):
            msg = (
                f"scenario avoid_exit_cone_deg={self.avoid_exit_cone_deg}: must lie in "
                f"[avoid_cone_deg={self.avoid_cone_deg}, 180]"
            )
            raise ScenarioError(msg)
        if not (0 < self.start_y < 10):
            msg = f"scenario start_y={self.start_y}: must lie inside the arena (0, 10)"
            raise ScenarioError(msg)

    # -- overrides -------------------------------------------------------------------

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The names ``--set`` accepts (every field)."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def with_overrides(self, overrides: Mapping[str, Any] | None) -> Scenario:
        """A copy with fields replaced; string values are parsed to the field's type.

        Args:
            overrides: {field name: value}; values may be strings (``"0.85"``,
                ``"inf"``, ``"true"``, ``"0.05,0.15"``, ``"all"``) or typed values.

        Raises:
            ScenarioError: an unknown key (named in the message), an unparsable value,
                or a value the validation rejects.
        """
        if not overrides:
            return self
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key not in fields:
                msg = f"unknown scenario key {key!r} (known: {', '.join(fields)})"
                raise ScenarioError(msg)
            changes[key] = _parse(key, getattr(self, key), value)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able parameters (inf as the string ``"inf"``, ranges as lists)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and math.isinf(value):
                value = "inf"
            elif isinstance(value, tuple):
                value = list(value)
            out[f.name] = value
        return out

    @property
    def steps(self) -> int:
        """Number of 6 Hz samples: k = 0 … steps − 1 with t = k/6 s < duration_s."""
        return max(1, math.ceil(self.duration_s * SAMPLE_RATE_HZ - 1e-9))


def _parse(key: str, current: Any, value: Any) -> Any:
    if not isinstance(value, str):
        if isinstance(value, list):
            value = tuple(value)
        if isinstance(current, tuple) and isinstance(value, int | float):  # as for "0.08"
            value = _range(value, 1.0 if key in _UPPER_ONE else value)
        return value
    text = value.strip()
    try:
        if key == "n_degrading":
            return None if text.lower() in ("all", "none", "") else int(text)
        if isinstance(current, bool):
            low = text.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if isinstance(current, int):
            return int(text)
        if isinstance(current, float):
            return float(text)
        if isinstance(current, tuple):
            parts = [p for p in text.replace(":", ",").split(",") if p.strip()]
            nums = [float(p) for p in parts]
            if len(nums) == 1:
                hi = 1.0 if key in _UPPER_ONE else nums[0]
                return _range(nums[0], hi)
            if len(nums) == 2:
                return _range(nums[0], nums[1])
            raise ValueError(text)
    except ValueError:
        msg = f"scenario {key}={value!r}: cannot parse as {type(current).__name__}"
        raise ScenarioError(msg) from None
    if key in ("algorithm",):
        return text.upper()
    if key == "fault" and text.lower() != "none":
        return text.upper()
    if key == "channel" and text == "both":
        return "all"
    return text


#: A factory returning a scenario's default set-up.
ScenarioFactory = Callable[[], Scenario]


def _d0_sweep() -> Scenario:
    """Fig. 5: N = 10 GPF, empty, P = 1, all robots degrade (1-15 %), oracle at d0."""
    return Scenario(
        name=ScenarioName.d0_sweep,
        p_max=1.0,
        n_degrading=None,
        degrading_range=(1.0, 1.0),
        maintenance="oracle",
    )


def _training() -> Scenario:
    """Training set: R1 degrades all coefficients with 5-15 %, others static (0.75, 1)."""
    return Scenario(name=ScenarioName.training, degradation_prob=(0.05, 0.15))


def _single() -> Scenario:
    """Table 2 / Fig. 6: R1 from (0.9, 1) degrades one channel with 1-15 %."""
    return Scenario(name=ScenarioName.single_degrading, channel="motor")


def _swarm_size() -> Scenario:
    """Fig. 7: as single-degrading for 2 ≤ N ≤ 10 (``--robots``), healthy (0.75, 1]."""
    return Scenario(name=ScenarioName.swarm_size, channel="motor")


def _multi() -> Scenario:
    """Fig. 8: 1-10 robots degrade (``--set n_degrading=K``), the rest static."""
    return Scenario(name=ScenarioName.multi_degrading, channel="motor", n_degrading=3)


def _diagnosis() -> Scenario:
    """Fig. 9: R1 motor degradation; the closed loop plugs the monitor in."""
    return Scenario(name=ScenarioName.diagnosis, channel="motor")


def _complete() -> Scenario:
    """Fig. 10: R1 with complete failure H1/H2/H3 from the start, others (0.75, 1)."""
    return Scenario(
        name=ScenarioName.complete_failure,
        n_degrading=0,
        fault="H1",
        lost_when_immobile=False,
    )


def _sudden() -> Scenario:
    """Fig. 11: all static (0.75, 1); K robots drop to 2/3 at 5 min."""
    return Scenario(name=ScenarioName.sudden, n_degrading=0, sudden_robots=3)


def _foraging() -> Scenario:
    """Figs. 12-14: all robots degrade (1-15 %), P = 1, oracle baseline at d0."""
    return Scenario(
        name=ScenarioName.foraging,
        p_max=1.0,
        n_degrading=None,
        degrading_range=(1.0, 1.0),
        maintenance="oracle",
    )


#: One factory per `aapd_tools.vocab.ScenarioName` (its members are the keys).
SCENARIOS: Mapping[str, ScenarioFactory] = {
    ScenarioName.d0_sweep: _d0_sweep,
    ScenarioName.training: _training,
    ScenarioName.single_degrading: _single,
    ScenarioName.swarm_size: _swarm_size,
    ScenarioName.multi_degrading: _multi,
    ScenarioName.diagnosis: _diagnosis,
    ScenarioName.complete_failure: _complete,
    ScenarioName.sudden: _sudden,
    ScenarioName.foraging: _foraging,
}


def get_scenario(scenario: str | Scenario, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Resolve a scenario name (or pass a `Scenario` through) and apply overrides.

    Raises:
        ScenarioError: unknown name or bad override.
    """
    if isinstance(scenario, Scenario):
        base = scenario
    else:
        factory = SCENARIOS.get(scenario)
        if factory is None:
            msg = f"unknown scenario {scenario!r} (known: {', '.join(SCENARIOS)})"
            raise ScenarioError(msg)
        base = factory()
    return base.with_overrides(overrides)

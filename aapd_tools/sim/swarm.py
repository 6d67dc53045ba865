"""A batch's swarm: its mutable per-robot arrays and the constants a step reads.

`SwarmState` holds every per-robot array of a batch, shape [rep, robot] (coefficients
[rep, 3, robot]); the step functions (`aapd_tools.sim.step_numpy`, the reference, and
`aapd_tools.sim.step_numba`, the compiled default) update it in place and write sample k
into the record arrays (`aapd_tools.sim.recording`). `StepConstants` packs the scenario,
robot model and arena numbers a step needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from aapd_tools.errors import SimError
from aapd_tools.sim.arena import Arena
from aapd_tools.sim.models import RobotModel, sensing_power
from aapd_tools.sim.scenario import Scenario
from aapd_tools.units import SAMPLE_PERIOD_S
from aapd_tools.vocab import Algorithm, AvoidMode, BatteryRule, NestRange, RangeNoise

__all__ = ["START_PITCH_M", "StepConstants", "SwarmState", "fitting_start_y"]

START_PITCH_M = 0.3  # m, closest start spacing and line distance (bodies 0.2 m wide)


def _start_lines(n: int, arena: Arena, radius_m: float) -> tuple[int, int, float]:
    """(robots per start line, lines, usable line width m) for ``n`` robots."""
    width = arena.size_m - 4 * radius_m
    per_line = min(n, int(width / START_PITCH_M) + 1)
    return per_line, -(-n // per_line), width


def fitting_start_y(n: int, arena: Arena, radius_m: float) -> float:
    """The smallest ``start_y`` (m, in steps of 0.05 m from the paper's 2.0 m) whose start
    lines hold ``n`` robots: 2.0 when they fit there (N ≤ 231 in the 10 m arena).

    A swarm larger than the paper's start area needs ``--set start_y=…`` (a scenario
    setting): its lines then reach further into the arena (docs/decisions.md, "Placing a
    500-robot swarm"). Only the arena's edge is checked, as for the paper's lines.
    """
    _, lines, _ = _start_lines(n, arena, radius_m)
    k = 0
    while _behind(2.0 + 0.05 * k, lines) < 2 * radius_m:
        k += 1
    return round(2.0 + 0.05 * k, 2)


def _behind(start_y: float, lines: int) -> float:
    """y (m) of the last start line behind ``start_y``."""
    return start_y - (lines - 1) * START_PITCH_M


def _first_order_alpha(tau_s: float) -> float:
    """α = 1 − exp(−dt/τ): the fraction of the way a first-order lag (or exponential
    average) of time constant ``tau_s`` moves toward its target in one sample."""
    return 1.0 - math.exp(-SAMPLE_PERIOD_S / tau_s)


def _healthy_estimate(m: RobotModel, reps: int, robots: int) -> np.ndarray:
    """[rep, 2, robot]: v (m/s) and ΔP (fraction of P_max per s) of a healthy robot
    (d = 1) driving straight (Eq. (4), Eq. (3) and Eq. (5)), the starting v̂, P̂ of
    `Scenario.battery_rule` ``range``."""
    v = m.v_max / (1.0 + math.exp(-5.0))
    p = float(sensing_power(m)) + 2.0 * m.motor_share * m.dp_max / (1.0 + math.exp(-1.1))
    out = np.empty((reps, 2, robots))
    out[:, 0] = v
    out[:, 1] = p
    return out


@dataclass
class SwarmState:
    """Per-robot arrays of a batch (updated in place by a step)."""

    x: np.ndarray  # [rep, robot] m
    y: np.ndarray  # [rep, robot] m
    th: np.ndarray  # [rep, robot] rad
    bat: np.ndarray  # [rep, robot] P
    d: np.ndarray  # [rep, 3, robot] d_l, d_r, d_S
    d_init: np.ndarray  # [rep, 3, robot]
    z_robot: np.ndarray  # [rep, robot] per-robot range noise draw
    carrying: np.ndarray  # [rep, robot] bool
    lost: np.ndarray  # [rep, robot] bool
    dead: np.ndarray  # [rep, robot] bool (battery depleted)
    recall: np.ndarray  # [rep, robot] int8 bits: 1 motor, 2 sensor
    st: np.ndarray  # [rep, robot] int8 controller state after the step
    turning_prev: np.ndarray  # [rep, robot] bool
    avoid_dir: np.ndarray  # [rep, robot] ±1 (left positive)
    commit: np.ndarray  # [rep, robot] int32 steps of straight driving left
    turn_left: np.ndarray  # [rep, robot] int32 LPF explore-turn steps left
    turn_dir: np.ndarray  # [rep, robot] ±1
    deploy_h: np.ndarray  # [rep, robot] rad
    service: np.ndarray  # [rep, robot] int32 steps of service left
    flags: np.ndarray  # [rep, robot] int8 event bits (recording.EV_*) of the last step
    rep_bits: np.ndarray  # [rep, robot] int8 channels repaired in the last step
    wheel: np.ndarray | None = None  # [rep, 4, robot] lagged v_l, v_r (m/s), ΔP_l, ΔP_r
    bat_est: np.ndarray | None = None  # [rep, 2, robot] own v̂ (m/s), P̂ (battery_rule)
    # Scenario.avoid_mode escape: samples since the last avoid turn ended (frozen while
    # turning); heading (rad) the commit leg after an escalated turn holds, NaN: none
    avoid_ago: np.ndarray | None = None  # [rep, robot] int32
    commit_h: np.ndarray | None = None  # [rep, robot] rad

    @classmethod
    def start(cls, sc: Scenario, arena: Arena, model: RobotModel, d_init, z_robot):
        """Robots evenly spaced along y = start_y about x = 5, facing +y (the nests).

        The line spacing is ``start_spacing_m`` or less to fit the arena; a swarm too
        large for one line at 0.3 m spacing fills further lines 0.3 m behind it.

        Raises:
            SimError: the swarm does not fit between start_y and the arena's edge.
        """
        R, _, N = d_init.shape
        rad = model.radius_m
        pitch = START_PITCH_M
        per_line, lines, width = _start_lines(N, arena, rad)
        if _behind(sc.start_y, lines) < 2 * rad:
            fit = fitting_start_y(N, arena, rad)
            hint = f"--set start_y={fit:g} fits them" if fit < arena.size_m else "too many"
            msg = f"{N} robots do not fit on start lines behind y = {sc.start_y} m ({hint})"
            raise SimError(msg)
        spacing = min(sc.start_spacing_m, width / max(per_line - 1, 1))
        col = np.arange(N) % per_line
        row = np.arange(N) // per_line
        n_row = np.minimum(per_line, N - row * per_line)  # robots on each robot's line
        x0 = 5.0 + (col - (n_row - 1) / 2) * spacing
        y0 = sc.start_y - row * pitch

        def zeros(dtype):
            return np.zeros((R, N), dtype)

        return cls(
            x=np.broadcast_to(x0, (R, N)).copy(),
            y=np.broadcast_to(y0, (R, N)).astype(float),
            th=np.full((R, N), np.pi / 2),
            bat=np.full((R, N), float(sc.p_max)),
            d=d_init.copy(),
            d_init=d_init,
            z_robot=z_robot,
            carrying=zeros(bool),
            lost=zeros(bool),
            dead=zeros(bool),
            recall=zeros(np.int8),
            st=zeros(np.int8),
            turning_prev=zeros(bool),
            avoid_dir=np.ones((R, N)),
            commit=zeros(np.int32),
            turn_left=zeros(np.int32),
            turn_dir=np.ones((R, N)),
            deploy_h=np.full((R, N), np.pi / 2),
            service=zeros(np.int32),
            flags=zeros(np.int8),
            rep_bits=zeros(np.int8),
            wheel=np.zeros((R, 4, N)),
            bat_est=_healthy_estimate(model, R, N),
            avoid_ago=np.full((R, N), 1 << 20, np.int32),
            commit_h=np.full((R, N), np.nan),
        )


@dataclass(frozen=True)
class StepConstants:
    """Numbers a step needs (m, s, rad; see `Scenario` and `RobotModel`)."""

    lpf: bool
    finite: bool
    per_robot_noise: bool
    lost_when_immobile: bool
    nest_r_max: bool
    p_max: float
    r_max: float
    nf: float
    rad: float
    axle: float
    v_max: float
    dp_motor: float
    ps_base: float
    avoid_d: float
    cos_cone: float
    touch_m: float
    bump_m: float
    commit_steps: int
    service_steps: int
    turn_p: float
    turn_max: int
    turn_effort: float
    gain: float
    collect_m: float
    link_m: float
    battery_low: float
    immobile: float
    size: float
    base_y: float
    nests: np.ndarray  # [3, 2]
    walls: np.ndarray  # [W, 4]
    corridors: np.ndarray  # [C]
    corridor_bottom: float
    corridor_top: float
    lag_a: float = 1.0  # wheel lag: fraction α of the way to the target per sample (1: none)
    # Scenario.battery_rule: (range rule on 1/0, margin, EMA fraction per sample)
    bat_rule: tuple[float, float, float] = (0.0, 2.5, 1.0)
    # Scenario.avoid_mode: (escape on 1/0, memory in samples, cos of the exit cone)
    avoid_esc: tuple[float, float, float] = (0.0, 3.0, -0.5)

    @cached_property
    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """(float constants, int constants) in the order `step_numba` unpacks them."""
        fp = np.array(
            [self.r_max, self.nf, self.rad, self.axle, self.v_max, self.dp_motor,
             self.ps_base, self.avoid_d, self.cos_cone, self.touch_m, self.bump_m,
             self.turn_p, self.turn_effort, self.gain, self.collect_m, self.link_m,
             self.battery_low, self.immobile, self.size, self.base_y,
             self.p_max if self.finite else 0.0, self.corridor_bottom, self.corridor_top]
        )  # fmt: skip
        ip = np.array(
            [self.lpf, self.finite, self.per_robot_noise, self.lost_when_immobile,
             self.commit_steps, self.service_steps, self.turn_max, self.nest_r_max],
            dtype=np.int64
        )  # fmt: skip
        return fp, ip

    @classmethod
    def make(cls, sc: Scenario, arena: Arena, m: RobotModel) -> StepConstants:
        """Constants of one scenario in one arena with one robot model."""
        lpf = sc.algorithm == Algorithm.LPF
        bump = 2 * m.radius_m + 0.05  # centre distance at which bodies touch (+ margin)
        return cls(
            lpf=lpf,
            finite=math.isfinite(sc.p_max),
            per_robot_noise=sc.range_noise == RangeNoise.per_robot,
            lost_when_immobile=sc.lost_when_immobile,
            nest_r_max=sc.nest_range == NestRange.r_max,
            p_max=float(sc.p_max),
            r_max=m.r_max,
            nf=m.noise_frac,
            rad=m.radius_m,
            axle=m.axle_m,
            v_max=m.v_max,
            dp_motor=m.motor_share * m.dp_max,
            ps_base=float(sensing_power(m)),
            avoid_d=sc.avoid_distance,
            cos_cone=math.cos(math.radians(sc.avoid_cone_deg)),
            touch_m=bump + 0.05,  # objects this close are felt outside the sensor cone
            bump_m=bump,
            commit_steps=round(sc.avoid_commit_s / SAMPLE_PERIOD_S),
            service_steps=round(sc.service_time_s / SAMPLE_PERIOD_S),
            turn_p=sc.explore_turn_rate_hz * SAMPLE_PERIOD_S,
            turn_max=max(1, round(sc.explore_turn_max_s / SAMPLE_PERIOD_S)),
            turn_effort=sc.turn_effort,
            gain=sc.steer_gain,
            collect_m=sc.lpf_collect_m if lpf else sc.gpf_collect_m,
            link_m=sc.lpf_link_m,
            battery_low=sc.battery_low,
            immobile=sc.immobile_speed,
            size=arena.size_m,
            base_y=arena.base_y_m,
            nests=arena.nest_array,
            walls=arena.wall_array,
            corridors=np.asarray(arena.corridors_x, dtype=float),
            corridor_bottom=arena.corridor_y[0],
            corridor_top=arena.corridor_y[1],
            lag_a=_first_order_alpha(sc.wheel_lag_s) if sc.wheel_lag_s > 0 else 1.0,
            bat_rule=(
                float(sc.battery_rule == BatteryRule.range),
                float(sc.battery_margin),
                _first_order_alpha(sc.battery_ema_s),
            ),
            avoid_esc=(
                float(sc.avoid_mode == AvoidMode.escape),
                float(round(sc.avoid_memory_s / SAMPLE_PERIOD_S)),
                math.cos(math.radians(sc.avoid_exit_cone_deg)),
            ),
        )

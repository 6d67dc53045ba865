"""The simulator's mutable state and per-step constants, shared by both step engines.

`SwarmState` holds every per-robot array of a batch, shape [rep, robot] (coefficients
[rep, 3, robot]); the step functions (`aapd_tools.sim.step_numpy`, the reference, and
`aapd_tools.sim.step_numba`, the compiled default) update it in place and write sample k
into the record arrays [rep, step, robot]. `StepConstants` packs the scenario, robot
model and arena numbers a step needs.

Event flags: a step reports what happened to each robot as bits in ``flags`` [rep,
robot] (`EV_*`); the engine turns them into events rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aapd_tools.sim.arena import Arena
from aapd_tools.sim.models import RobotModel, sensing_power
from aapd_tools.sim.scenario import Scenario

__all__ = [
    "EV_COLLECT",
    "EV_DEPOSIT",
    "EV_LOST_BATTERY",
    "EV_LOST_IMMOBILE",
    "EV_RECHARGE_ARRIVE",
    "EV_RECHARGE_EMPTY",
    "EV_REPAIR",
    "REC_FLOAT",
    "StepConstants",
    "SwarmState",
]

DT = 1.0 / 6.0

EV_COLLECT = 1
EV_DEPOSIT = 2
EV_REPAIR = 4  # detail: ``rep_bits`` (1 motor, 2 sensor, 3 all)
EV_RECHARGE_ARRIVE = 8
EV_RECHARGE_EMPTY = 16
EV_LOST_BATTERY = 32
EV_LOST_IMMOBILE = 64

#: Float record columns, in the order of the record array's first axis.
REC_FLOAT = ("x", "y", "theta", "v", "omega", "power", "gamma", "battery", "d_l", "d_r", "d_s")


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
    flags: np.ndarray  # [rep, robot] int8 event bits of the last step
    rep_bits: np.ndarray  # [rep, robot] int8 channels repaired in the last step

    @classmethod
    def start(cls, sc: Scenario, arena: Arena, model: RobotModel, d_init, z_robot):
        """Robots evenly spaced along y = start_y about x = 5, facing +y (the nests)."""
        R, _, N = d_init.shape
        rad = model.radius_m
        spacing = min(sc.start_spacing_m, (arena.size_m - 4 * rad) / max(N - 1, 1))
        x0 = 5.0 + (np.arange(N) - (N - 1) / 2) * spacing

        def zeros(dtype):
            return np.zeros((R, N), dtype)

        return cls(
            x=np.broadcast_to(x0, (R, N)).copy(),
            y=np.full((R, N), float(sc.start_y)),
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
        )


@dataclass(frozen=True)
class StepConstants:
    """Numbers a step needs (m, s, rad; see `Scenario` and `RobotModel`)."""

    lpf: bool
    finite: bool
    per_robot_noise: bool
    lost_when_immobile: bool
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

    @classmethod
    def make(cls, sc: Scenario, arena: Arena, m: RobotModel) -> StepConstants:
        """Constants of one scenario in one arena with one robot model."""
        lpf = sc.algorithm == "LPF"
        bump = 2 * m.radius_m + 0.05  # centre distance at which bodies touch (+ margin)
        return cls(
            lpf=lpf,
            finite=math.isfinite(sc.p_max),
            per_robot_noise=sc.range_noise == "per-robot",
            lost_when_immobile=sc.lost_when_immobile,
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
            commit_steps=round(sc.avoid_commit_s / DT),
            service_steps=round(sc.service_time_s / DT),
            turn_p=sc.explore_turn_rate_hz * DT,
            turn_max=max(1, round(sc.explore_turn_max_s / DT)),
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
        )

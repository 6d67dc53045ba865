"""The kinematic swarm simulator: replicates stepped together, batch-first [rep, robot].

One step per 6 Hz sample (dt = 1/6 s), for every replicate at once: sense (sensing
range ``equ:range_2``, handshake γ, obstacles, nests, LPF network), choose each robot's
behaviour by the priority order of Algorithm alg_fo (GPF) or alg_fo_2 (LPF), turn it
into wheel efforts u_{l,r} ∈ [−1, 1], apply the fault model (wheel speed
``equ:velocity`` and motor power ``equ:power_wheels`` scaled by |u|, plus ``equ:P_S``),
record the sample, drain the battery, integrate the pose (blocked by walls and robot
bodies); then degrade the coefficients at whole seconds and ask the maintenance policy.
The step itself lives in `aapd_tools.sim.step_numba` (compiled, default) and
`aapd_tools.sim.step_numpy` (the whole-array reference); both compute the same.

Recorded per sample k (t = k/6 s): the pose at t, v and ω from the wheel speeds over
[t, t + dt) (what wheel odometry reports, also when the body is blocked), ΔP, γ, the
battery P before this step's drain, ``moving`` (any wheel commanded), d_{l,r,S} and the
state.

Randomness: replicate k of run seed s uses ``numpy.random.default_rng(SeedSequence(s,
spawn_key=(k,)))``; each replicate draws its initial coefficients, its degradation
events and its per-step noise from its own generator, in fixed-size chunks, so a
replicate's result does not depend on which replicates share its batch.

γ (DESIGN.md §7): for robot i, the smallest distance to a robot j that senses i
(distance ≤ r_j) while i does not sense j (distance > r_i); r_max when there is none
(candidates farther than r_max are ignored, so γ ≤ r_max). Robots whose battery is
depleted neither sense nor are sensed; their γ is null and their ΔP is 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from aapd_tools.errors import SimError
from aapd_tools.sim import step_numpy
from aapd_tools.sim.arena import make_arena
from aapd_tools.sim.models import RobotModel
from aapd_tools.sim.policy import (
    MaintenancePolicy,
    NoMaintenance,
    OracleMaintenance,
    Recall,
    Sample,
    below_d0,
)
from aapd_tools.sim.scenario import Scenario
from aapd_tools.sim.state import (
    EV_COLLECT,
    EV_DEPOSIT,
    EV_LOST_BATTERY,
    EV_LOST_IMMOBILE,
    EV_RECHARGE_ARRIVE,
    EV_RECHARGE_EMPTY,
    EV_REPAIR,
    REC_FLOAT,
    StepConstants,
    SwarmState,
)

__all__ = ["DT", "ENGINES", "Batch", "PolicyFactory", "replicate_rng", "run_batch"]

DT = 1.0 / 6.0  # s, one 6 Hz sample
CHUNK = 360  # steps of noise drawn at a time (60 s), fixed so draws do not depend on R
N_NORMAL = 6  # z: v_l, v_r, ΔP_l, ΔP_r, ΔP_S, r
N_UNIFORM = 4  # u: explore-turn start, explore-turn length, turn side, deploy heading
ENGINES = ("numba", "numpy")

#: Channel -> coefficient rows (0 = d_l, 1 = d_r, 2 = d_S).
CHANNEL_ROWS = {"motor": (0, 1), "sensor": (2,), "all": (0, 1, 2)}
_BIT = {"motor": 1, "sensor": 2, "all": 3}

#: Builds one replicate's policy: (scenario, replicate index) -> policy.
PolicyFactory = Callable[[Scenario, int], MaintenancePolicy]


def replicate_rng(seed: int, replicate: int) -> np.random.Generator:
    """The generator of replicate ``replicate`` of a run seeded ``seed``."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(replicate),))
    return np.random.default_rng(ss)


@dataclass
class Batch:
    """Raw output of `run_batch`: recorded arrays [rep, step, robot] and event lists.

    Attributes:
        rec: column name -> array [rep, step, robot] (``state`` as int8 codes).
        events: per replicate, a list of (k, robot index, kind, detail).
    """

    rec: dict[str, np.ndarray]
    events: list[list[tuple[int, int, str, str]]] = field(default_factory=list)


def _builtin_policy(scenario: Scenario) -> MaintenancePolicy:
    if scenario.maintenance == "oracle":
        return OracleMaintenance(scenario.d0)
    if scenario.maintenance == "oracle-instant":
        return OracleMaintenance(scenario.d0, instant=True)
    return NoMaintenance()


def _initial_draws(scenario: Scenario, rng: np.random.Generator, n: int, seconds: int):
    """One replicate's initial coefficients, per-robot range noise and degradation drops."""
    u_h = rng.random((3, n))
    u_d = rng.random((3, n))
    u_p = rng.random((3, n))
    z_robot = rng.standard_normal(n)
    u_drop = rng.random((seconds, 3, n))
    k_deg = n if scenario.n_degrading is None else scenario.n_degrading
    lo, hi = scenario.healthy_range
    d = lo + (hi - lo) * u_h  # [3, robot]
    lo, hi = scenario.degrading_range
    d[:, :k_deg] = (lo + (hi - lo) * u_d)[:, :k_deg]
    lo, hi = scenario.degradation_prob
    prob = np.zeros((3, n))
    rows = list(CHANNEL_ROWS[scenario.channel])
    prob[rows, :k_deg] = (lo + (hi - lo) * u_p)[rows, :k_deg]
    drops = u_drop < prob  # [second, 3, robot]
    return d, z_robot, drops


_DETAIL = np.array(["", "motor", "sensor", "all"], dtype=object)
#: Event flag -> (kind, detail) in the order events of one sample are written.
_FLAG_EVENTS = (
    (EV_COLLECT, "collected", ""),
    (EV_DEPOSIT, "deposited", ""),
    (EV_REPAIR, "repaired", None),  # detail from rep_bits
    (EV_RECHARGE_ARRIVE, "recharged", ""),
    (EV_RECHARGE_EMPTY, "recharged", ""),
    (EV_LOST_BATTERY, "lost", "battery"),
    (EV_LOST_IMMOBILE, "lost", "immobile"),
)


def run_batch(
    scenario: Scenario,
    seeds: Sequence[tuple[int, int]],
    *,
    policies: Sequence[MaintenancePolicy] | None = None,
    model: RobotModel | None = None,
    engine: str = "numba",
) -> Batch:
    """Simulate several replicates of one scenario together.

    Per sample k: one step (`step_numba.step`, or the reference `step_numpy.step` with
    ``engine="numpy"``) records sample k and advances the swarm to k + 1; then events
    are written, the coefficients degrade at whole seconds, scheduled faults apply, and
    the maintenance policy decides on sample k (its recalls act from sample k + 1;
    instant resets show in sample k + 1).

    Args:
        scenario: the experiment.
        seeds: (run seed, replicate index) of each replicate in the batch.
        policies: one maintenance policy per replicate (default: the scenario's
            built-in ``maintenance``).
        model: robot constants (default `RobotModel()`).
        engine: ``numba`` (compiled, default) or ``numpy`` (reference).

    Returns:
        The recorded arrays and events.

    Raises:
        SimError: unknown engine, or a policy recalls a robot that does not exist.
    """
    if engine not in ENGINES:
        msg = f"unknown simulator engine {engine!r} (known: {', '.join(ENGINES)})"
        raise SimError(msg)
    step = _numba_step() if engine == "numba" else step_numpy.step
    m = model or RobotModel()
    sc = scenario
    arena = make_arena(sc.arena)
    R, N, S = len(seeds), sc.robots, sc.steps
    seconds = math.ceil(S * DT) + 1
    rngs = [replicate_rng(s + sc.seed_offset, k) for s, k in seeds]
    if policies is None:
        policies = [_builtin_policy(sc) for _ in seeds]
    oracle = all(isinstance(p, OracleMaintenance) for p in policies)
    call_policy = not oracle and not all(isinstance(p, NoMaintenance) for p in policies)
    if oracle:
        oracles = [p for p in policies if isinstance(p, OracleMaintenance)]  # (all of them)
        oracle_d0 = np.array([p.d0 for p in oracles])[:, None]
        oracle_instant = np.array([p.instant for p in oracles])[:, None]

    inits = [_initial_draws(sc, g, N, seconds) for g in rngs]
    d_init = np.stack([i[0] for i in inits])  # [rep, 3, robot]
    z_robot = np.stack([i[1] for i in inits])  # [rep, robot]
    drops = np.stack([i[2] for i in inits])  # [rep, second, 3, robot]
    c = StepConstants.make(sc, arena, m)
    s = SwarmState.start(sc, arena, m, d_init, z_robot)
    d = s.d
    fault_k = math.ceil(sc.fault_time_s / DT - 1e-9) if sc.fault != "none" else -1
    sudden_k = math.ceil(sc.sudden_time_s / DT - 1e-9) if sc.sudden_robots else -1
    names = tuple(f"tb3_{i}" for i in range(N))

    recf = np.empty((len(REC_FLOAT), R, S, N))  # [column, rep, step, robot]
    recm = np.empty((R, S, N), bool)
    recs = np.empty((R, S, N), np.int8)
    events: list[list[tuple[int, int, str, str]]] = [[] for _ in range(R)]

    def emit(k: int, mask: np.ndarray, kind: str, detail: str | np.ndarray = "") -> None:
        for r, i in zip(*np.nonzero(mask), strict=True):
            det = detail if isinstance(detail, str) else str(detail[r, i])
            events[r].append((k, int(i), kind, det))

    def apply_faults(k: int) -> None:
        if k == fault_k:
            f = sc.fault_robots
            if sc.fault in ("H1", "H2"):
                d[:, 0, :f] = 0.0
            if sc.fault == "H1":
                d[:, 1, :f] = 0.0
            if sc.fault == "H3":
                d[:, 2, :f] = 0.0
            mask = np.zeros((R, N), bool)
            mask[:, :f] = True
            emit(k, mask, "fault", sc.fault)
        if k == sudden_k:
            f = sc.sudden_robots
            d[:, :, :f] = d_init[:, :, :f] * sc.sudden_factor
            mask = np.zeros((R, N), bool)
            mask[:, :f] = True
            emit(k, mask, "fault", "sudden")

    def reset(bits: np.ndarray) -> None:
        """Repair coefficients to their initial values (and recharge) where bits say."""
        mot = (bits & 1).astype(bool)
        sen = (bits & 2).astype(bool)
        d[:, 0] = np.where(mot, d_init[:, 0], d[:, 0])
        d[:, 1] = np.where(mot, d_init[:, 1], d[:, 1])
        d[:, 2] = np.where(sen, d_init[:, 2], d[:, 2])
        if c.finite:
            s.bat[...] = np.where(bits > 0, sc.p_max, s.bat)

    apply_faults(0)
    zn = un = np.empty((0, R, 0, N))  # [chunk, rep, draws, robot], drawn per CHUNK steps
    # Scenario.noise_period_s: hold each noise draw this many samples (1: fresh each)
    hold = max(1, round(sc.noise_period_s / DT)) if sc.noise_period_s > 0 else 1
    z_held = np.empty(0)
    for k in range(S):
        j = k % CHUNK
        if j == 0:
            n_ = min(CHUNK, S - k)
            # [chunk, rep, 6 | 4, robot]: each step's slice is C-contiguous
            zn = np.stack([g.standard_normal((CHUNK, N_NORMAL, N))[:n_] for g in rngs], 1)
            un = np.stack([g.random((CHUNK, N_UNIFORM, N))[:n_] for g in rngs], 1)
        zk = zn[j]
        if hold > 1:
            if k % hold == 0:
                z_held = zk.copy()
            zk = z_held
        step(k, s, c, zk, un[j], recf, recm, recs)

        # -- events of sample k ----------------------------------------------------------
        if s.flags.any():
            for bit, kind, detail in _FLAG_EVENTS:
                mask = (s.flags & bit) > 0
                if mask.any():
                    emit(k, mask, kind, _DETAIL[s.rep_bits] if detail is None else detail)

        # -- degradation once per simulated second; scheduled faults ---------------------
        if (k + 1) % 6 == 0:
            d -= 0.01 * drops[:, (k + 1) // 6 - 1]
            np.maximum(d, 0.0, out=d)
        apply_faults(k + 1)

        # -- maintenance policy: decides on sample k ---------------------------------------
        if oracle:
            dk = recf[8:11, :, k]  # [3, rep, robot]: d_l, d_r, d_S at sample k
            mot, sen = below_d0(dk[0], dk[1], dk[2], oracle_d0)  # [rep, robot] each
            new = (mot | sen) & (s.recall == 0) & ~s.lost
            if new.any():
                bits = np.where(new, mot * 1 + sen * 2, 0).astype(np.int8)
                emit(k, new, "recalled", _DETAIL[bits])
                instant = np.where(oracle_instant, bits, 0).astype(np.int8)
                emit(k, instant > 0, "repaired", _DETAIL[instant])
                reset(instant)
                s.recall[...] = np.where(oracle_instant, s.recall, s.recall | bits)
        elif call_policy:
            t_ns = (k * 1_000_000_000) // 6
            for ri, pol in enumerate(policies):
                sample = Sample(
                    t_ns=t_ns,
                    k=k,
                    robots=names,
                    x=recf[0, ri, k],
                    y=recf[1, ri, k],
                    theta=recf[2, ri, k],
                    v=recf[3, ri, k],
                    omega=recf[4, ri, k],
                    power=recf[5, ri, k],
                    gamma=recf[6, ri, k],
                    battery=recf[7, ri, k],
                    moving=recm[ri, k],
                    d_l=recf[8, ri, k],
                    d_r=recf[9, ri, k],
                    d_s=recf[10, ri, k],
                    state=recs[ri, k],
                    recalled=s.recall[ri] > 0,
                    lost=s.lost[ri],
                )
                for rc in pol.decide(t_ns, sample) or ():
                    _one_recall(k, ri, rc, s, sc, events)

    for ev in events:
        ev.sort(key=lambda e: e[0])
    rec = {name: recf[i] for i, name in enumerate(REC_FLOAT)}
    rec["moving"] = recm
    rec["state"] = recs
    return Batch(rec=rec, events=events)


def _numba_step():
    from aapd_tools.sim.step_numba import step

    return step


def _one_recall(k: int, ri: int, rc: Recall, s: SwarmState, sc: Scenario, events) -> None:
    n = s.x.shape[1]
    i = int(rc.robot)
    if not 0 <= i < n:
        msg = f"maintenance policy recalled robot {i}, but the swarm has {n} robots"
        raise SimError(msg)
    if s.lost[ri, i]:
        return
    bit = _BIT.get(rc.channel, 3)
    if rc.instant:
        rows = list(CHANNEL_ROWS[rc.channel])
        s.d[ri, rows, i] = s.d_init[ri, rows, i]
        if math.isfinite(sc.p_max):
            s.bat[ri, i] = sc.p_max
        events[ri].append((k, i, "recalled", rc.channel))
        events[ri].append((k, i, "repaired", rc.channel))
        return
    if s.recall[ri, i] & bit == bit:
        return
    s.recall[ri, i] |= bit
    events[ri].append((k, i, "recalled", rc.channel))

"""The kinematic swarm simulator: replicates stepped together, batch-first [rep, robot].

One step per 6 Hz sample (dt = 1/6 s), for every replicate at once: sense (sensing
range r, Eq. (6); handshake γ, obstacles, nests, LPF network), choose each robot's
behaviour by the priority order of Algorithm 1 (GPF) or Algorithm 2 (LPF), turn it
into wheel efforts u_{l,r} ∈ [−1, 1], apply the fault model (wheel speed, Eq. (4), and
motor power, Eq. (3), scaled by |u|, plus ΔP_S, Eq. (5)), record the sample, drain the
battery, integrate the pose (blocked by walls and robot bodies); then degrade the
coefficients at whole seconds and ask the maintenance policy.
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

γ (the handshake of §Implementation of the AAPD Model on SRS, made exact in
docs/design.md §7): for robot i, the smallest distance to a robot j that senses i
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
from aapd_tools.sim.arena import Arena, make_arena
from aapd_tools.sim.models import RobotModel
from aapd_tools.sim.policy import (
    MaintenancePolicy,
    NoMaintenance,
    OracleMaintenance,
    Recall,
    Sample,
    below_d0,
)
from aapd_tools.sim.recording import (
    EV_COLLECT,
    EV_DEPOSIT,
    EV_LOST_BATTERY,
    EV_LOST_IMMOBILE,
    EV_RECHARGE_ARRIVE,
    EV_RECHARGE_EMPTY,
    EV_REPAIR,
    REC_BATTERY,
    REC_D_L,
    REC_D_R,
    REC_D_S,
    REC_FLOAT,
    REC_GAMMA,
    REC_OMEGA,
    REC_POWER,
    REC_THETA,
    REC_V,
    REC_X,
    REC_Y,
)
from aapd_tools.sim.scenario import Scenario
from aapd_tools.sim.swarm import StepConstants, SwarmState
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S, SAMPLE_RATE_HZ
from aapd_tools.vocab import Coefficients, Engine, Fault, Maintenance, choices

__all__ = ["ENGINES", "Batch", "PolicyFactory", "replicate_rng", "run_batch"]

#: Steps of noise drawn at a time (60 s): part of the random streams' layout, fixed so
#: the draws do not depend on how many replicates share a batch.
CHUNK = 360
N_NORMAL = 6  # z: v_l, v_r, ΔP_l, ΔP_r, ΔP_S, r
N_UNIFORM = 4  # u: explore-turn start, explore-turn length, turn side, deploy heading
ENGINES = choices(Engine)

#: Channel (`Coefficients`) -> coefficient rows (0 = d_l, 1 = d_r, 2 = d_S).
CHANNEL_ROWS: dict[str, tuple[int, ...]] = {
    Coefficients.motor: (0, 1),
    Coefficients.sensor: (2,),
    Coefficients.all: (0, 1, 2),
}
#: Channel -> recall bits (1 motor, 2 sensor).
_BIT: dict[str, int] = {Coefficients.motor: 1, Coefficients.sensor: 2, Coefficients.all: 3}

#: Builds one replicate's policy: (scenario, replicate index) -> policy.
PolicyFactory = Callable[[Scenario, int], MaintenancePolicy]

#: One step engine: (k, state, constants, z, u, recf, recm, recs) -> None.
StepFunction = Callable[..., None]

#: Events of one replicate: (k, robot index, kind, detail).
Events = list[tuple[int, int, str, str]]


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
    events: list[Events] = field(default_factory=list)


def _builtin_policy(scenario: Scenario) -> MaintenancePolicy:
    if scenario.maintenance == Maintenance.oracle:
        return OracleMaintenance(scenario.d0)
    if scenario.maintenance == Maintenance.oracle_instant:
        return OracleMaintenance(scenario.d0, instant=True)
    return NoMaintenance()


def drop_every(scenario: Scenario) -> int:
    """Samples per tick of the degradation clock (6 = per second; ≥ 1)."""
    return max(1, round(scenario.degradation_period_s / SAMPLE_PERIOD_S))


def _initial_draws(scenario: Scenario, rng: np.random.Generator, n: int, seconds: int):
    """One replicate's initial coefficients, per-robot range noise and degradation drops
    (``seconds``: ticks of the degradation clock drawn)."""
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
    step = _step_function(engine)
    m = model or RobotModel()
    sc = scenario
    arena = make_arena(sc.arena)
    rngs = [replicate_rng(s + sc.seed_offset, k) for s, k in seeds]
    if policies is None:
        policies = [_builtin_policy(sc) for _ in seeds]
    maintain = _maintenance(policies, sc.robots)
    run = _Run.start(sc, arena, m, rngs)
    c = StepConstants.make(sc, arena, m)
    noise = _Noise(rngs, sc)
    run.apply_faults(0)
    for k in range(sc.steps):
        z, u = noise.at(k)
        step(k, run.s, c, z, u, run.recf, run.recm, run.recs)
        run.flag_events(k)
        run.degrade(k)
        run.apply_faults(k + 1)
        maintain(run, k)  # decides on sample k
    return run.batch()


def _step_function(engine: str) -> StepFunction:
    """The step of ``engine``; the numba kernel is imported (and compiled) on first use.

    Raises:
        SimError: unknown engine.
    """
    if engine not in ENGINES:
        msg = f"unknown simulator engine {engine!r} (known: {', '.join(ENGINES)})"
        raise SimError(msg)
    if engine == Engine.numba:
        from aapd_tools.sim.step_numba import step

        return step
    return step_numpy.step


@dataclass
class _Run:
    """One batch in progress: the swarm, its records and events, and the scheduled changes.

    ``recf`` is [column, rep, step, robot] (`aapd_tools.sim.recording`), ``recm`` and
    ``recs`` [rep, step, robot]; ``drops`` [rep, second, 3, robot] are the degradation
    events drawn up front; ``fault_k`` / ``sudden_k`` the samples of the scheduled
    complete failure and sudden drop (−1: none).
    """

    sc: Scenario
    s: SwarmState
    drops: np.ndarray
    recf: np.ndarray
    recm: np.ndarray
    recs: np.ndarray
    events: list[Events]
    fault_k: int
    sudden_k: int

    @classmethod
    def start(
        cls, sc: Scenario, arena: Arena, m: RobotModel, rngs: Sequence[np.random.Generator]
    ) -> _Run:
        """Draw each replicate's initial values, place the swarm, allocate the records."""
        R, N, S = len(rngs), sc.robots, sc.steps
        every = drop_every(sc)
        # (the per-second count is written as it always was, so its draws stay the same)
        events = (
            math.ceil(S * SAMPLE_PERIOD_S) + 1 if every == SAMPLE_RATE_HZ else -(-S // every) + 1
        )
        inits = [_initial_draws(sc, g, N, events) for g in rngs]
        d_init = np.stack([i[0] for i in inits])  # [rep, 3, robot]
        z_robot = np.stack([i[1] for i in inits])  # [rep, robot]
        drops = np.stack([i[2] for i in inits])  # [rep, second, 3, robot]
        return cls(
            sc=sc,
            s=SwarmState.start(sc, arena, m, d_init, z_robot),
            drops=drops,
            recf=np.empty((len(REC_FLOAT), R, S, N)),
            recm=np.empty((R, S, N), bool),
            recs=np.empty((R, S, N), np.int8),
            events=[[] for _ in range(R)],
            fault_k=_sample_at(sc.fault_time_s) if sc.fault != Fault.none else -1,
            sudden_k=_sample_at(sc.sudden_time_s) if sc.sudden_robots else -1,
        )

    def emit(self, k: int, mask: np.ndarray, kind: str, detail: str | np.ndarray = "") -> None:
        """Add a (k, robot, kind, detail) event where ``mask`` [rep, robot] is set."""
        for r, i in zip(*np.nonzero(mask), strict=True):
            det = detail if isinstance(detail, str) else str(detail[r, i])
            self.events[r].append((k, int(i), kind, det))

    def flag_events(self, k: int) -> None:
        """The events the step of sample k flagged, in `_FLAG_EVENTS` order."""
        s = self.s
        if s.flags.any():
            for bit, kind, detail in _FLAG_EVENTS:
                mask = (s.flags & bit) > 0
                if mask.any():
                    self.emit(k, mask, kind, _DETAIL[s.rep_bits] if detail is None else detail)

    def degrade(self, k: int) -> None:
        """At each tick of the degradation clock (every whole simulated second by default,
        `Scenario.degradation_period_s`), drop the coefficients drawn to drop by 0.01."""
        every = drop_every(self.sc)
        if (k + 1) % every == 0:
            d = self.s.d
            d -= 0.01 * self.drops[:, (k + 1) // every - 1]
            np.maximum(d, 0.0, out=d)

    def apply_faults(self, k: int) -> None:
        """The scheduled complete failure and sudden drop, when sample k is theirs."""
        sc, d = self.sc, self.s.d
        R, N = self.s.x.shape
        if k == self.fault_k:
            f = sc.fault_robots
            if sc.fault in (Fault.H1, Fault.H2):
                d[:, 0, :f] = 0.0
            if sc.fault == Fault.H1:
                d[:, 1, :f] = 0.0
            if sc.fault == Fault.H3:
                d[:, 2, :f] = 0.0
            mask = np.zeros((R, N), bool)
            mask[:, :f] = True
            self.emit(k, mask, "fault", sc.fault)
        if k == self.sudden_k:
            f = sc.sudden_robots
            d[:, :, :f] = self.s.d_init[:, :, :f] * sc.sudden_factor
            mask = np.zeros((R, N), bool)
            mask[:, :f] = True
            self.emit(k, mask, "fault", "sudden")

    def reset(self, bits: np.ndarray) -> None:
        """Repair coefficients to their initial values (and recharge) where bits say."""
        s, d = self.s, self.s.d
        mot = (bits & 1).astype(bool)
        sen = (bits & 2).astype(bool)
        d[:, 0] = np.where(mot, s.d_init[:, 0], d[:, 0])
        d[:, 1] = np.where(mot, s.d_init[:, 1], d[:, 1])
        d[:, 2] = np.where(sen, s.d_init[:, 2], d[:, 2])
        if math.isfinite(self.sc.p_max):
            s.bat[...] = np.where(bits > 0, self.sc.p_max, s.bat)

    def sample(self, ri: int, k: int, t_ns: int, robots: tuple[str, ...]) -> Sample:
        """Replicate ``ri``'s recorded values at sample k, as a policy sees them."""
        recf, s = self.recf, self.s
        return Sample(
            t_ns=t_ns,
            k=k,
            robots=robots,
            x=recf[REC_X, ri, k],
            y=recf[REC_Y, ri, k],
            theta=recf[REC_THETA, ri, k],
            v=recf[REC_V, ri, k],
            omega=recf[REC_OMEGA, ri, k],
            power=recf[REC_POWER, ri, k],
            gamma=recf[REC_GAMMA, ri, k],
            battery=recf[REC_BATTERY, ri, k],
            moving=self.recm[ri, k],
            d_l=recf[REC_D_L, ri, k],
            d_r=recf[REC_D_R, ri, k],
            d_s=recf[REC_D_S, ri, k],
            state=self.recs[ri, k],
            recalled=s.recall[ri] > 0,
            lost=s.lost[ri],
        )

    def batch(self) -> Batch:
        """The finished records by column name and the events in time order."""
        for ev in self.events:
            ev.sort(key=lambda e: e[0])
        rec = {name: self.recf[i] for i, name in enumerate(REC_FLOAT)}
        rec["moving"] = self.recm
        rec["state"] = self.recs
        return Batch(rec=rec, events=self.events)


def _sample_at(t_s: float) -> int:
    """The first sample at or after ``t_s`` seconds."""
    return math.ceil(t_s / SAMPLE_PERIOD_S - 1e-9)


class _Noise:
    """The per-step noise of a batch: z [rep, 6, robot] normal and u [rep, 4, robot]
    uniform draws, from each replicate's own generator, drawn `CHUNK` steps at a time.

    `Scenario.noise_period_s` holds each normal draw that many samples (rounded; the
    draws of the held samples are drawn and discarded, so the streams stay the same).
    """

    def __init__(self, rngs: Sequence[np.random.Generator], sc: Scenario) -> None:
        self.rngs, self.robots, self.steps = rngs, sc.robots, sc.steps
        period = sc.noise_period_s
        self.hold = max(1, round(period / SAMPLE_PERIOD_S)) if period > 0 else 1
        empty = np.empty((0, len(rngs), 0, sc.robots))  # [chunk, rep, draws, robot]
        self.zn, self.un, self.z_held = empty, empty, np.empty(0)

    def at(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(z, u) of sample k; samples must be asked for in order from 0."""
        j = k % CHUNK
        if j == 0:
            n_, N = min(CHUNK, self.steps - k), self.robots
            # [chunk, rep, 6 | 4, robot]: each step's slice is C-contiguous
            rngs = self.rngs
            self.zn = np.stack([g.standard_normal((CHUNK, N_NORMAL, N))[:n_] for g in rngs], 1)
            self.un = np.stack([g.random((CHUNK, N_UNIFORM, N))[:n_] for g in rngs], 1)
        zk = self.zn[j]
        if self.hold > 1:
            if k % self.hold == 0:
                self.z_held = zk.copy()
            zk = self.z_held
        return zk, self.un[j]


#: A maintenance step: (run, k) -> None, after the step of sample k.
Maintain = Callable[[_Run, int], None]


def _maintenance(policies: Sequence[MaintenancePolicy], robots: int) -> Maintain:
    """How the batch is maintained: the batched oracle when every policy is the built-in
    oracle, nothing when none maintains, else each replicate's policy called per sample."""
    if all(isinstance(p, OracleMaintenance) for p in policies):
        return _BatchedOracle([p for p in policies if isinstance(p, OracleMaintenance)])
    if all(isinstance(p, NoMaintenance) for p in policies):
        return _no_maintenance
    return _PerReplicate(policies, robots)


def _no_maintenance(run: _Run, k: int) -> None:
    """Nobody is recalled (the offline experiments)."""


class _BatchedOracle:
    """`OracleMaintenance` of every replicate at once, on the [rep, robot] arrays."""

    def __init__(self, oracles: Sequence[OracleMaintenance]) -> None:
        self.d0 = np.array([p.d0 for p in oracles])[:, None]  # [rep, 1]
        self.instant = np.array([p.instant for p in oracles])[:, None]  # [rep, 1]

    def __call__(self, run: _Run, k: int) -> None:
        """Recall (or reset in place) robots whose coefficients at sample k are below d0."""
        recf, s = run.recf, run.s
        d_l, d_r, d_s = recf[REC_D_L, :, k], recf[REC_D_R, :, k], recf[REC_D_S, :, k]
        mot, sen = below_d0(d_l, d_r, d_s, self.d0)  # [rep, robot] each
        new = (mot | sen) & (s.recall == 0) & ~s.lost
        if new.any():
            bits = np.where(new, mot * 1 + sen * 2, 0).astype(np.int8)
            run.emit(k, new, "recalled", _DETAIL[bits])
            instant = np.where(self.instant, bits, 0).astype(np.int8)
            run.emit(k, instant > 0, "repaired", _DETAIL[instant])
            run.reset(instant)
            s.recall[...] = np.where(self.instant, s.recall, s.recall | bits)


class _PerReplicate:
    """Each replicate's own policy, asked once per sample with that replicate's `Sample`."""

    def __init__(self, policies: Sequence[MaintenancePolicy], robots: int) -> None:
        self.policies = policies
        self.robots = tuple(f"tb3_{i}" for i in range(robots))

    def __call__(self, run: _Run, k: int) -> None:
        """Apply the recalls each policy decides on sample k."""
        t_ns = (k * NS_PER_S) // SAMPLE_RATE_HZ
        for ri, pol in enumerate(self.policies):
            sample = run.sample(ri, k, t_ns, self.robots)
            for rc in pol.decide(t_ns, sample) or ():
                _one_recall(k, ri, rc, run.s, run.sc, run.events)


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

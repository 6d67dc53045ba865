"""The kinematic swarm simulator: replicates stepped together, batch-first [rep, robot].

One step per 6 Hz sample (dt = 1/6 s). Per step, for every replicate at once: sense
(sensing range ``equ:range_2``, handshake γ, obstacles, nests, LPF network), choose each
robot's behaviour by the priority order of Algorithm alg_fo (GPF) or alg_fo_2 (LPF),
turn it into wheel efforts u_{l,r} ∈ [−1, 1], apply the fault model (wheel speed
``equ:velocity`` and motor power ``equ:power_wheels`` scaled by |u|, plus ``equ:P_S``),
record the sample, ask the maintenance policy, drain the battery, integrate the pose
(blocked by walls and robot bodies) and degrade the coefficients once per second.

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

from aapd_tools.sim.arena import make_arena
from aapd_tools.sim.controllers import (
    boundary_obstacles,
    heading_command,
    lpf_network,
    return_target,
    wrap,
)
from aapd_tools.sim.models import RobotModel, motor_power, sensing_power, wheel_speed
from aapd_tools.sim.policy import (
    MaintenancePolicy,
    NoMaintenance,
    OracleMaintenance,
    Recall,
    Sample,
)
from aapd_tools.sim.scenario import Scenario
from aapd_tools.sim.states import State

_LOST, _SERVICE, _WAIT = int(State.lost), int(State.service), int(State.wait)
_AVOID, _RET, _DEPLOY = int(State.avoid), int(State.ret), int(State.deploy)
_COLLECT, _APPROACH, _EXPLORE = int(State.collect), int(State.approach), int(State.explore)

__all__ = ["DT", "Batch", "PolicyFactory", "replicate_rng", "run_batch"]

DT = 1.0 / 6.0  # s, one 6 Hz sample
CHUNK = 360  # steps of noise drawn at a time (60 s), fixed so draws do not depend on R
N_NORMAL = 6  # z: v_l, v_r, ΔP_l, ΔP_r, ΔP_S, r
N_UNIFORM = 4  # u: explore-turn start, explore-turn length, turn side, deploy heading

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
    """One replicate's initial coefficients, probabilities, per-robot noise and drops."""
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


def run_batch(
    scenario: Scenario,
    seeds: Sequence[tuple[int, int]],
    *,
    policies: Sequence[MaintenancePolicy] | None = None,
    model: RobotModel | None = None,
) -> Batch:
    """Simulate several replicates of one scenario together.

    Args:
        scenario: the experiment.
        seeds: (run seed, replicate index) of each replicate in the batch.
        policies: one maintenance policy per replicate (default: the scenario's
            built-in ``maintenance``).
        model: robot constants (default `RobotModel()`).

    Returns:
        The recorded arrays and events.
    """
    m = model or RobotModel()
    sc = scenario
    arena = make_arena(sc.arena)
    R, N, S = len(seeds), sc.robots, sc.steps
    seconds = math.ceil(S * DT) + 1
    rngs = [replicate_rng(s + sc.seed_offset, k) for s, k in seeds]
    if policies is None:
        policies = [_builtin_policy(sc) for _ in seeds]
    oracle = all(isinstance(p, OracleMaintenance) for p in policies)
    oracle_d0 = np.array([p.d0 for p in policies]) if oracle else None  # type: ignore[union-attr]
    oracle_instant = np.array([p.instant for p in policies]) if oracle else None  # type: ignore[union-attr]
    call_policy = not oracle and not all(isinstance(p, NoMaintenance) for p in policies)

    inits = [_initial_draws(sc, g, N, seconds) for g in rngs]
    d_init = np.stack([i[0] for i in inits])  # [rep, 3, robot]
    z_robot = np.stack([i[1] for i in inits])  # [rep, robot]
    drops = np.stack([i[2] for i in inits])  # [rep, second, 3, robot]
    d = d_init.copy()  # [rep, 3, robot]

    # -- constants -------------------------------------------------------------------
    lpf = sc.algorithm == "LPF"
    finite = math.isfinite(sc.p_max)
    rad = m.radius_m
    nf = m.noise_frac
    cos_cone = math.cos(math.radians(sc.avoid_cone_deg))
    commit_steps = round(sc.avoid_commit_s / DT)
    service_steps = round(sc.service_time_s / DT)
    turn_p = sc.explore_turn_rate_hz * DT
    turn_max = max(1, round(sc.explore_turn_max_s / DT))
    collect_m = sc.lpf_collect_m if lpf else sc.gpf_collect_m
    nests = arena.nest_array  # [3, 2]
    walls = arena.wall_array  # [W, 4]
    base_y = arena.base_y_m
    diag = np.where(np.eye(N, dtype=bool), np.inf, 0.0)  # [robot, robot]
    ps_base = float(sensing_power(m))
    fault_k = math.ceil(sc.fault_time_s / DT - 1e-9) if sc.fault != "none" else -1
    sudden_k = math.ceil(sc.sudden_time_s / DT - 1e-9) if sc.sudden_robots else -1
    names = tuple(f"tb3_{i}" for i in range(N))
    bump_m = 2 * rad + 0.05  # m, centre distance at which bodies touch (+ margin)
    touch_m = bump_m + 0.05  # m, objects this close are felt outside the sensor cone

    # -- state [rep, robot] ------------------------------------------------------------
    spacing = min(sc.start_spacing_m, (arena.size_m - 4 * rad) / max(N - 1, 1))
    x = np.broadcast_to(5.0 + (np.arange(N) - (N - 1) / 2) * spacing, (R, N)).copy()
    y = np.full((R, N), float(sc.start_y))
    th = np.full((R, N), np.pi / 2)
    bat = np.full((R, N), float(sc.p_max))
    carrying = np.zeros((R, N), bool)
    lost = np.zeros((R, N), bool)
    dead = np.zeros((R, N), bool)
    recall = np.zeros((R, N), np.int8)  # bit 1 motor, bit 2 sensor
    st = np.zeros((R, N), np.int8)
    turning_prev = np.zeros((R, N), bool)
    avoid_dir = np.ones((R, N))
    commit = np.zeros((R, N), np.int32)
    turn_left = np.zeros((R, N), np.int32)
    turn_dir = np.ones((R, N))
    deploy_h = np.full((R, N), np.pi / 2)
    service = np.zeros((R, N), np.int32)

    rec = {
        name: np.empty((R, S, N))
        for name in ("x", "y", "theta", "v", "omega", "power", "gamma", "battery")
    }
    rec.update({n_: np.empty((R, S, N)) for n_ in ("d_l", "d_r", "d_s")})
    rec["moving"] = np.empty((R, S, N), bool)
    rec["state"] = np.empty((R, S, N), np.int8)
    events: list[list[tuple[int, int, str, str]]] = [[] for _ in range(R)]

    def emit(k: int, mask: np.ndarray, kind: str, detail: str | np.ndarray = "") -> None:
        for r, i in zip(*np.nonzero(mask), strict=True):
            det = detail if isinstance(detail, str) else str(detail[r, i])
            events[r].append((k, int(i), kind, det))

    def apply_faults(k: int) -> bool:
        if k not in (fault_k, sudden_k):
            return False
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
        return True

    def reset(mask_bits: np.ndarray) -> None:
        """Repair coefficients to their initial values where the recall bits say."""
        mot = (mask_bits & 1).astype(bool)
        sen = (mask_bits & 2).astype(bool)
        d[:, 0] = np.where(mot, d_init[:, 0], d[:, 0])
        d[:, 1] = np.where(mot, d_init[:, 1], d[:, 1])
        d[:, 2] = np.where(sen, d_init[:, 2], d[:, 2])

    def recall_detail(bits: np.ndarray) -> np.ndarray:
        return np.array(["", "motor", "sensor", "all"], dtype=object)[bits]

    apply_faults(0)
    dirty = True
    vb = pb = None
    zn = un = None
    for k in range(S):
        j = k % CHUNK
        if j == 0:
            n_ = min(CHUNK, S - k)
            zn = np.stack([g.standard_normal((CHUNK, N_NORMAL, N))[:n_] for g in rngs])
            un = np.stack([g.random((CHUNK, N_UNIFORM, N))[:n_] for g in rngs])
        z = zn[:, j]  # [rep, 6, robot]
        u = un[:, j]  # [rep, 4, robot]
        dl, dr, ds = d[:, 0], d[:, 1], d[:, 2]  # [rep, robot]

        # -- sense -------------------------------------------------------------------
        zr = z_robot if sc.range_noise == "per-robot" else z[:, 5]
        r = m.r_max * np.sqrt(ds) * (1.0 + nf * zr)  # equ:range_2, [rep, robot]
        np.maximum(r, 0.0, out=r)
        r[dead] = -1.0
        dxr = x[:, None, :] - x[:, :, None]  # [rep, i, j]: x_j - x_i
        dyr = y[:, None, :] - y[:, :, None]
        dist = np.hypot(dxr, dyr) + diag  # [rep, robot, robot]
        cand = (dist <= r[:, None, :]) & (dist > r[:, :, None])  # j senses i, i not j
        gamma = np.where(cand, dist, m.r_max).min(axis=-1)  # [rep, robot]

        c = np.cos(th)
        s = np.sin(th)
        cc = c[:, :, None]
        ss = s[:, :, None]
        fwd = dxr * cc + dyr * ss  # [rep, i, j] along i's heading
        lat = dyr * cc - dxr * ss  # left of i positive
        hit = (dist - rad <= sc.avoid_distance) & (fwd >= dist * cos_cone)
        hit |= (dist < touch_m) & (fwd > 0.0)  # touching bodies ahead are felt anywhere
        side = np.where(hit, lat, 0.0).sum(-1)
        obst = hit.any(-1)
        px, py = boundary_obstacles(x, y, arena)  # [rep, robot, 4 + W]
        wdx = px - x[..., None]
        wdy = py - y[..., None]
        wd = np.hypot(wdx, wdy)
        wfwd = wdx * cc + wdy * ss
        whit = (wd <= sc.avoid_distance) & (wfwd >= wd * cos_cone)
        whit |= (wd < touch_m - rad) & (wfwd > 0.0)
        side += np.where(whit, wdy * cc - wdx * ss, 0.0).sum(-1)
        obst |= whit.any(-1)

        ndx = nests[:, 0] - x[..., None]  # [rep, robot, 3]
        ndy = nests[:, 1] - y[..., None]
        nd2 = ndx * ndx + ndy * ndy
        near = nd2.argmin(-1)  # [rep, robot]
        dn = np.sqrt(nd2.min(-1))
        in_base = y <= base_y

        # -- decide (priority order of alg_fo / alg_fo_2) -----------------------------
        active = ~lost & (service == 0)
        if lpf:
            reach = np.minimum(r, sc.lpf_link_m)
            roots = y - base_y <= reach  # the base is a node: its edge within reach
            net = lpf_network(dist, reach, roots, ~dead)
            waiting = active & ~net
            free = active & net
        else:
            waiting = np.zeros((R, N), bool)
            free = active
        turning = free & obst
        new_turn = turning & ~turning_prev
        avoid_dir = np.where(new_turn, np.where(side > 0, -1.0, 1.0), avoid_dir)
        commit = np.where(turning_prev & ~turning & free, commit_steps, commit)
        committed = free & ~turning & (commit > 0)
        avoiding = turning | committed
        low = bat < sc.battery_low if finite else np.zeros((R, N), bool)
        want_home = carrying | low | (recall > 0)
        returning = free & ~avoiding & want_home
        arrive = returning & in_base
        deploying = free & ~avoiding & ~want_home & (st == _DEPLOY)
        rest = free & ~avoiding & ~want_home & ~deploying
        collecting = rest & (dn <= collect_m)
        approaching = rest & ~collecting & (dn <= r)
        exploring = rest & ~collecting & ~approaching

        state = np.full((R, N), _LOST, np.int8)
        state[service > 0] = _SERVICE
        state[waiting] = _WAIT
        state[avoiding] = _AVOID
        state[returning] = _RET
        state[deploying] = _DEPLOY
        state[collecting] = _COLLECT
        state[approaching] = _APPROACH
        state[exploring] = _EXPLORE

        # headings: approach -> nearest nest, return -> waypoint, deploy -> deploy_h
        tx, ty = return_target(x, y, arena)
        nx_ = nests[near, 0]
        ny_ = nests[near, 1]
        tx = np.where(approaching, nx_, tx)
        ty = np.where(approaching, ny_, ty)
        target = np.where(deploying, deploy_h, np.arctan2(ty - y, tx - x))
        err = wrap(target - th)
        ul, ur = heading_command(err, gain=sc.steer_gain, turn_effort=sc.turn_effort)
        ul = np.where(returning | approaching | deploying, ul, 0.0)
        ur = np.where(returning | approaching | deploying, ur, 0.0)
        te = sc.turn_effort
        ul = np.where(turning, -avoid_dir * te, ul)
        ur = np.where(turning, avoid_dir * te, ur)
        straight = committed | collecting
        if lpf:
            start = exploring & (turn_left == 0) & (u[:, 0] < turn_p)
            turn_left = np.where(start, 1 + (u[:, 1] * turn_max).astype(np.int32), turn_left)
            turn_dir = np.where(start, np.where(u[:, 2] < 0.5, -1.0, 1.0), turn_dir)
            spin = exploring & (turn_left > 0)
            ul = np.where(spin, -turn_dir * te, ul)
            ur = np.where(spin, turn_dir * te, ur)
            straight |= exploring & ~spin
            turn_left = np.where(spin, turn_left - 1, np.where(exploring, turn_left, 0))
        else:
            straight |= exploring
        ul = np.where(straight, 1.0, ul)
        ur = np.where(straight, 1.0, ur)

        # -- fault model: equ:velocity, equ:power_wheels, equ:P_S --------------------
        if dirty:
            vb = wheel_speed(d[:, :2], m)  # [rep, 2, robot] at full effort
            pb = motor_power(d[:, :2], m)
            dirty = False
        vl = ul * vb[:, 0] * (1.0 + nf * z[:, 0])
        vr = ur * vb[:, 1] * (1.0 + nf * z[:, 1])
        power = (
            np.abs(ul) * pb[:, 0] * (1.0 + nf * z[:, 2])
            + np.abs(ur) * pb[:, 1] * (1.0 + nf * z[:, 3])
            + ps_base * (1.0 + nf * z[:, 4])
        )
        power[dead] = 0.0
        v = 0.5 * (vl + vr)
        omega = (vr - vl) / m.axle_m
        gamma[dead] = np.nan

        # -- record sample k ----------------------------------------------------------
        rec["x"][:, k] = x
        rec["y"][:, k] = y
        rec["theta"][:, k] = th
        rec["v"][:, k] = v
        rec["omega"][:, k] = omega
        rec["power"][:, k] = power
        rec["gamma"][:, k] = gamma
        rec["battery"][:, k] = bat
        rec["moving"][:, k] = (ul != 0.0) | (ur != 0.0)
        rec["d_l"][:, k] = dl
        rec["d_r"][:, k] = dr
        rec["d_s"][:, k] = ds
        rec["state"][:, k] = state

        # -- events of this sample: collect and arrivals at base -----------------------
        if collecting.any():
            carrying |= collecting
            emit(k, collecting, "collected")
        if arrive.any():
            emit(k, arrive & carrying, "deposited")
            carrying &= ~arrive
            rep_bits = np.where(arrive, recall, 0).astype(np.int8)
            emit(k, rep_bits > 0, "repaired", recall_detail(rep_bits))
            reset(rep_bits)
            dirty = True
            if finite:
                charge = arrive & (low | (rep_bits > 0))
                emit(k, charge, "recharged")
                bat = np.where(charge, sc.p_max, bat)
            recall = np.where(arrive, 0, recall).astype(np.int8)
            service = np.where(arrive, service_steps, service)
            deploy_h = np.where(arrive, np.pi / 4 + u[:, 3] * (np.pi / 2), deploy_h)
            st = np.where(arrive, _DEPLOY, state).astype(np.int8)
        else:
            st = state
        done = deploying & (np.abs(err) < 0.2)
        st = np.where(done, _EXPLORE, st).astype(np.int8)
        service = np.where(service > 0, service - 1, 0)
        turning_prev = turning
        commit = np.where(committed, commit - 1, commit)

        # -- maintenance policy ------------------------------------------------------
        if oracle:
            mot = np.minimum(dl, dr) < oracle_d0[:, None]
            sen = ds < oracle_d0[:, None]
            bits = (mot * 1 + sen * 2).astype(np.int8)
            new = (bits & ~recall).astype(bool) & ~lost & (recall == 0)
            if new.any():
                bits = np.where(new, bits, 0).astype(np.int8)
                _apply_recalls(k, bits, oracle_instant[:, None] & new, emit, recall_detail)
                instant = np.where(oracle_instant[:, None], bits, 0).astype(np.int8)
                reset(instant)
                dirty = True
                if finite:
                    bat = np.where(instant > 0, sc.p_max, bat)
                recall = np.where(oracle_instant[:, None], recall, recall | bits)
                recall = recall.astype(np.int8)
        elif call_policy:
            t_ns = (k * 1_000_000_000) // 6
            for ri, pol in enumerate(policies):
                sample = Sample(
                    t_ns=t_ns,
                    k=k,
                    robots=names,
                    x=rec["x"][ri, k],
                    y=rec["y"][ri, k],
                    theta=rec["theta"][ri, k],
                    v=rec["v"][ri, k],
                    omega=rec["omega"][ri, k],
                    power=rec["power"][ri, k],
                    gamma=rec["gamma"][ri, k],
                    battery=rec["battery"][ri, k],
                    moving=rec["moving"][ri, k],
                    d_l=rec["d_l"][ri, k],
                    d_r=rec["d_r"][ri, k],
                    d_s=rec["d_s"][ri, k],
                    state=rec["state"][ri, k],
                    recalled=recall[ri] > 0,
                    lost=lost[ri],
                )
                for rc in pol.decide(t_ns, sample) or ():
                    _one_recall(k, ri, rc, N, lost, recall, d, d_init, bat, sc, events)
                    dirty = True

        # -- battery, loss -----------------------------------------------------------
        if finite:
            bat = bat - power * DT
            empty = (bat <= 0.0) & ~dead
            if empty.any():
                home = empty & in_base
                emit(k, home, "recharged")
                bat = np.where(home, sc.p_max, bat)
                gone = empty & ~in_base & ~lost
                emit(k, gone, "lost", "battery")
                lost |= empty & ~in_base
                dead |= empty & ~in_base
                bat = np.where(dead, 0.0, bat)
        if sc.lost_when_immobile:
            stuck = (vb.max(axis=1) < sc.immobile_speed) & ~in_base & ~lost
            if stuck.any():
                emit(k, stuck, "lost", "immobile")
                lost |= stuck
        st = np.where(lost, _LOST, st).astype(np.int8)

        # -- motion: integrate, blocked by walls and robot bodies -----------------------
        mid = th + 0.5 * DT * omega
        nx = x + DT * v * np.cos(mid)
        ny = y + DT * v * np.sin(mid)
        th = wrap(th + DT * omega)
        # the enclosure: slide along it; inner walls and bodies: block the move
        nx = np.clip(nx, rad, arena.size_m - rad)
        ny = np.clip(ny, rad, arena.size_m - rad)
        block = np.zeros((R, N), bool)
        if len(walls):
            block |= (
                (nx[..., None] > walls[:, 0] - rad)
                & (nx[..., None] < walls[:, 2] + rad)
                & (ny[..., None] > walls[:, 1] - rad)
                & (ny[..., None] < walls[:, 3] + rad)
            ).any(-1)
        # bodies do not overlap: block a move that brings the centres closer than 2 radii
        # (first-order distance change −(fwd/dist)·step; only near pairs matter)
        stepm = (DT * v)[:, :, None]
        block |= ((dist < bump_m) & (dist - fwd * stepm / dist < 2 * rad)).any(-1)
        x = np.where(block, x, nx)
        y = np.where(block, y, ny)

        # -- degradation once per simulated second; scheduled faults ---------------------
        if (k + 1) % 6 == 0:
            sec = (k + 1) // 6 - 1
            d -= 0.01 * drops[:, sec]
            np.maximum(d, 0.0, out=d)
            dirty = True
        dirty |= apply_faults(k + 1)

    for ev in events:
        ev.sort(key=lambda e: e[0])
    return Batch(rec=rec, events=events)


def _apply_recalls(k, bits, instant, emit, detail) -> None:
    emit(k, bits > 0, "recalled", detail(bits))
    emit(k, instant & (bits > 0), "repaired", detail(bits))


def _one_recall(k, ri, rc: Recall, n, lost, recall, d, d_init, bat, sc, events) -> None:
    i = int(rc.robot)
    if not 0 <= i < n:
        from aapd_tools.errors import SimError

        msg = f"maintenance policy recalled robot {i}, but the swarm has {n} robots"
        raise SimError(msg)
    if lost[ri, i]:
        return
    bit = _BIT.get(rc.channel, 3)
    if rc.instant:
        rows = list(CHANNEL_ROWS[rc.channel])
        d[ri, rows, i] = d_init[ri, rows, i]
        if math.isfinite(sc.p_max):
            bat[ri, i] = sc.p_max
        events[ri].append((k, i, "recalled", rc.channel))
        events[ri].append((k, i, "repaired", rc.channel))
        return
    if recall[ri, i] & bit == bit:
        return
    recall[ri, i] |= bit
    events[ri].append((k, i, "recalled", rc.channel))

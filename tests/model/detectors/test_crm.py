"""The CRM as its authors' code computes it (docs/decisions.md, "CRM readings").

Expected decisions are reasoned from the model's equations (`crm_kernel`'s docstring),
not read from the kernel's output: for one FV presented alone on an APC of density A,
the balance conditions of a steady state holding both cell kinds,

    k_pe·P_e·3A/(W + 1) = k_de,    k_pr·P_r·3A/(W + 1) = k_dr,

with P_e = (1 − s(1 − x))², P_r = (2 − s·x)·s·x, s = W/(W + 1) the share of sites taken
and x the effectors' share of the W cells, are solved here by `_balance`: they have a
solution (a tolerant state, x < 1/2) only for A above about 2.74·10⁻³ (1.37 robots at
2·10⁻³ per robot); below, the only steady state is effectors alone, W = E* = 3A·k_pe/k_de
− 1 (5 for one robot), which R cells cannot invade (k_pr·P_r·3A/(W + 1) < k_dr): attacked.
Several FVs couple through the affinity a = exp(−HD/0.9) (0.33, 0.11, 0.036, 0.012,
0.0039, 0.0013 at HD 1…6), so a clone sees about Σ_j a_ij·A_j; the cases below are chosen
with that sum clear of 2.74·10⁻³, or symmetric so that equal decisions are forced.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from aapd_tools.errors import ConfigError
from aapd_tools.model.detectors import CrmDetector, CrmParams, make_detector
from aapd_tools.model.detectors.crm_kernel import (
    ATTACK,
    DONT_KNOW,
    NOT_PRESENTED,
    TOLERATE,
    _integrate,
    affinity,
    crm_decide,
)
from aapd_tools.model.detectors.windows import SwarmWindow

P = CrmParams()
AFF = affinity(6, P.cross_affinity)
ROBOT = P.apc_scale  # APC density of one robot
A_CRIT = 2.74e-3


def _balance(a: float) -> tuple[float, float] | None:
    """(E, R) of the tolerant steady state of one FV alone at APC density a (the lower-W
    root of the two balance conditions, module docstring), None if there is none."""
    w = np.logspace(-3, 3, 200_001)
    s, g = w / (w + 1), 3 * a / (w + 1)
    t = P.k_de / (P.k_pe * g)  # (1 − s(1 − x))² at the effectors' balance
    ok = t <= 1
    x = np.where(ok, 1 - (1 - np.sqrt(np.where(ok, t, 1.0))) / s, np.nan)
    ok &= (x > 0) & (x < 1)
    u = s * x
    f = np.where(ok, P.k_pr * (2 - u) * u * g - P.k_dr, np.nan)  # R's net rate there
    sign = np.sign(f)
    cross = np.flatnonzero(ok[:-1] & ok[1:] & (sign[:-1] != sign[1:]))
    if not len(cross):
        return None
    i = cross[0]
    return float(w[i] * x[i]), float(w[i] * (1 - x[i]))


def _run(dist: dict[int, float], e=None, r=None, params: CrmParams = P):
    """One observer's CRM run on {FV: robots}: (states [64], E_w [64], R_w [64], e, r)."""
    apc = np.zeros((1, 64))
    for fv, n in dist.items():
        apc[0, fv] += n * params.apc_scale
    e = np.zeros((1, 64)) if e is None else e
    r = np.zeros((1, 64)) if r is None else r
    states = crm_decide(e, r, apc, AFF, params.seed_cells, params.kernel())
    return states[0], AFF @ e[0], AFF @ r[0], e, r


def _fv(bits) -> int:
    return sum(1 << b for b in bits)


# -- affinity -----------------------------------------------------------------------------
@pytest.mark.parametrize("hd", range(7))
def test_affinity_is_exp_minus_hd_over_0_9_at_every_hamming_distance(hd):
    assert AFF[0, _fv(range(hd))] == pytest.approx(math.exp(-hd / 0.9), rel=1e-14, abs=0)
    assert AFF[_fv(range(hd)), 0] == AFF[0, _fv(range(hd))]


def test_affinity_is_dense_and_a_function_of_the_hamming_distance():
    assert AFF.shape == (64, 64)
    assert (AFF > 0).all()
    i, j = np.meshgrid(np.arange(64), np.arange(64), indexing="ij")
    np.testing.assert_array_equal(AFF, AFF[0, i ^ j])
    assert affinity(6, 0.3)[0, 7] == pytest.approx(math.exp(-3 / 6 / 0.3), rel=1e-14)


# -- the stop rule ------------------------------------------------------------------------
def _deriv_ref(e, r, apc):
    """The kernel docstring's derivative, vectorised (every clone binds every APC)."""
    pres = apc > 0
    a, aff = apc[pres], AFF[pres]
    w, we, wr = aff @ (e + r), aff @ e, aff @ r
    ratio = 3 * a * w / (w + 1) / w
    ce, cr = ratio * we, ratio * wr
    pe = (cr - 3 * a) ** 2 / (9 * a * a)
    pr = (6 * a - ce) * ce / (9 * a * a)
    bound = (e + r) > P.dead
    de = P.k_pe * e * (aff.T @ (ratio * pe)) * bound - P.k_de * e
    dr = P.k_pr * r * (aff.T @ (ratio * pr)) * bound - P.k_dr * r
    return de, dr


def _first_step(e, r, apc):
    """The first step's increments and the stop rule's figure, by hand (h starts at 1)."""
    de0, dr0 = _deriv_ref(e, r, apc)
    eu, ru = np.maximum(e + de0, 0), np.maximum(r + dr0, 0)
    de1, dr1 = _deriv_ref(eu, ru, apc)
    he, hr = e + 0.5 * (de0 + de1), r + 0.5 * (dr0 + dr1)
    diff = max(np.abs(he - eu)[he >= 0].max(), np.abs(hr - ru)[hr >= 0].max())
    h = min(max(math.sqrt(P.err / diff), P.h_min), P.h_max)
    inc = np.stack([h * de0, h * dr0], axis=1).ravel()  # E0, R0, E1, R1, … (the clones' order)
    prev = np.stack([e, r], axis=1).ravel()
    keep = (prev + inc >= 0) & (prev > 0)
    big = np.flatnonzero(keep)[np.argmax(np.abs(inc[keep]))]
    rel = np.abs(inc[keep]) / prev[keep] * 100
    return abs(inc[big]) / prev[big] * 100, rel.max()


def test_the_run_stops_when_the_largest_absolute_increment_moves_by_at_most_stop_percent():
    """Clone 0 is large (E 300, R 300) on one robot's APC, clone 63 small (E 0.1, R 0.01)
    on nine robots' (affinity 0.0013 between them): the largest absolute increment is
    clone 0's (its cells die at k_de, k_dr), the largest relative one clone 63's (its
    effectors proliferate on a nearly empty APC); the run must stop after one step exactly
    when ``stop`` is at or above the former's per cent, whatever the latter."""
    e, r, apc = np.zeros(64), np.zeros(64), np.zeros(64)
    e[0], r[0], e[63], r[63] = 300.0, 300.0, 0.1, 0.01
    apc[0], apc[63] = ROBOT, 9 * ROBOT
    perc, rel_max = _first_step(e, r, apc)
    assert rel_max > 10 * perc  # the two rules differ here
    for stop, one_step in ((perc * (1 + 1e-9), True), (perc * (1 - 1e-9), False)):
        p = P.kernel()
        p[9] = stop
        steps = _integrate(e.copy(), r.copy(), apc, AFF, p)
        assert (steps == 1) is one_step, (stop, perc, steps)


def test_a_step_without_an_error_estimate_is_not_taken_and_the_run_ends():
    """With every rate 0 the derivative is 0: Heun and Euler agree exactly, so each step
    halves h without moving the populations, and the stall counter ends the run."""
    p = P.kernel()
    p[1:5] = 0.0
    e, r, apc = np.zeros(64), np.zeros(64), np.zeros(64)
    e[5], r[5], apc[5] = 3.0, 1.0, ROBOT
    steps = _integrate(e, r, apc, AFF, p)
    assert e[5] == 3.0 and r[5] == 1.0
    # h: 1 → 2⁻²⁰ ≈ 10⁻⁶ = h_min in 20 halvings, then stalls at h_min until the counter
    # (10⁻², divided by 10 each stall) reaches 10⁻¹⁰: a few dozen steps, not t_int's.
    assert 20 < steps < 60


# -- the three states ---------------------------------------------------------------------
def test_dont_know_when_e_and_r_are_within_1e_3():
    """Rates 0 keep the seeded cells as they are: 10 E and 10 R seeded give |E_w − R_w| = 0
    ≤ 10⁻³ (don't know); 0.002 more effectors put it beyond (attack), 0.002 more
    regulatory cells too (tolerate); an FV that is not presented has no state."""
    p = CrmParams(k_pe=1e-300, k_de=1e-300, k_pr=1e-300, k_dr=1e-300)
    s, ew, rw, _, _ = _run({9: 1}, params=p)
    assert s[9] == DONT_KNOW and abs(ew[9] - rw[9]) <= 1e-3
    assert (s[np.arange(64) != 9] == NOT_PRESENTED).all()
    for extra, want in ((0.0005, DONT_KNOW), (0.002, ATTACK), (-0.002, TOLERATE)):
        e, r = np.zeros((1, 64)), np.zeros((1, 64))
        (e if extra > 0 else r)[0, 9] = abs(extra)
        assert _run({9: 1}, e, r, params=p)[0][9] == want, extra


def test_dont_know_counts_as_tolerate_in_the_vote():
    """Every FV a don't know (rates 0): no observer votes attack, the counts say why."""
    det = CrmDetector(CrmParams(k_pe=1e-300, k_de=1e-300, k_pr=1e-300, k_dr=1e-300))
    win = _window([[0] * 10] * 4 + [[63] * 10])
    scores = _scores(det, win)
    assert (scores == 0).all()
    tally = det.fv_states_["motor"]
    assert tally["attack"] == 0 and tally["tolerate"] == 0 and tally["dont_know"] > 0


# -- cases reasoned from the equations ----------------------------------------------------
@pytest.mark.parametrize("robots", [1, 2, 9])
def test_one_fv_alone_reaches_the_steady_state_the_balance_conditions_give(robots):
    """One robot (A = 2·10⁻³ < 2.74·10⁻³): no tolerant state; effectors alone at E* = 5,
    R dies: attacked. Two and nine robots: the balance conditions' state (E 0.72, R 1.57;
    E 0.27, R 3.16), reached from the seed (10 E, 10 R): tolerated."""
    a = robots * ROBOT
    s, ew, rw, _, _ = _run({0: robots})
    want = _balance(a)
    if robots == 1:
        assert want is None
        assert ew[0] == pytest.approx(3 * a * P.k_pe / P.k_de - 1, rel=0.01)
        assert rw[0] < 1e-3 and s[0] == ATTACK
    else:
        assert want is not None and want[0] < want[1]
        assert (ew[0], rw[0]) == pytest.approx(want, rel=0.01)
        assert s[0] == TOLERATE


def test_a_lone_fv_three_bits_from_nine_alike_is_attacked():
    """The lone FV's clone sees 2·10⁻³ + 0.036·18·10⁻³ = 2.65·10⁻³ < 2.74·10⁻³: no tolerant
    state, attacked; its R_w is then about the nine's clone's R (3.16, by the balance
    conditions) times 0.036. The nine's clone sees 18.07·10⁻³: tolerated."""
    lone = _fv(range(3))
    s, _, rw, _, _ = _run({0: 9, lone: 1})
    assert s[0] == TOLERATE and s[lone] == ATTACK
    r_nine = _balance(9 * ROBOT)[1]
    assert rw[lone] == pytest.approx(AFF[0, lone] * r_nine, rel=0.1)


def test_a_lone_fv_one_bit_from_nine_alike_is_tolerated():
    """One bit away the nine's clone binds the lone FV's APC with 0.33: the lone clone
    sees 2·10⁻³ + 0.33·18·10⁻³ = 7.9·10⁻³, far above 2.74·10⁻³: bridged, tolerated (the
    dense affinity's tolerance of near neighbours)."""
    s, _, _, _, _ = _run({0: 9, 1: 1})
    assert s[0] == TOLERATE and s[1] == TOLERATE


def test_two_groups_of_five_are_decided_alike_and_tolerated():
    """FV 0 and FV 7 (HD 3), five robots each: XOR with 7 maps the system onto itself, so
    both FVs reach the same E_w, R_w; each sees 10·10⁻³ + 0.036·10·10⁻³ > 2.74·10⁻³:
    tolerated."""
    s, ew, rw, _, _ = _run({0: 5, 7: 5})
    assert ew[0] == pytest.approx(ew[7], rel=1e-9) and rw[0] == pytest.approx(rw[7], rel=1e-9)
    assert s[0] == TOLERATE and s[7] == TOLERATE


def test_twenty_scattered_fvs_are_decided_alike_and_tolerated():
    """The 20 FVs with three bits set, one robot each: a permutation of the bits maps any
    of them to any other and keeps Hamming distances, so all reach the same E_w, R_w. Each
    has 9 others at HD 2, 9 at HD 4, 1 at HD 6: its clone sees 2·10⁻³·(1 + 9·0.108 +
    9·0.0117 + 0.0013) = 4.2·10⁻³ > 2.74·10⁻³: all tolerated (with an affinity 0 beyond
    HD 1 each would be alone at 2·10⁻³ and attacked)."""
    fvs = [_fv(c) for c in itertools.combinations(range(6), 3)]
    s, ew, rw, _, _ = _run(dict.fromkeys(fvs, 1))
    np.testing.assert_allclose(ew[fvs], ew[fvs[0]], rtol=1e-9)
    np.testing.assert_allclose(rw[fvs], rw[fvs[0]], rtol=1e-9)
    assert (s[fvs] == TOLERATE).all()


def test_a_drifting_robot_with_populations_persisting():
    """Nine robots stay at FV 0; the tenth drifts over ten CRM runs, populations kept
    between runs: HD 0, 0, 1, 1, 3, 3, 4, 4, 6, 6 from the norm. At HD 0 it is one of ten
    (tolerated); at HD 1 bridged (7.9·10⁻³, as above); at HD ≥ 3 its clone sees at most
    2.65·10⁻³ (attacked) — each run reseeds and integrates until the stop rule, so the
    earlier deviant clones, no longer presented, do not hold its R up. The norm is
    tolerated throughout (≥ 18·10⁻³)."""
    path = [0, 0, 1, 1, 3, 3, 4, 4, 6, 6]
    want = [TOLERATE] * 4 + [ATTACK] * 6
    e = r = None
    for hd, w in zip(path, want, strict=True):
        dev = _fv(range(hd))
        s, _, _, e, r = _run({0: 9, dev: 1} if hd else {0: 10}, e, r)
        assert s[0] == TOLERATE, hd
        assert s[dev] == w, hd


# -- robots presented as 1/10-robot blocks ------------------------------------------------
_SIDES = np.array([-1, -1, 1, 1, 1, 1])  # motor: a bit is set beyond the cut on this side


def _window(fvs: list[list[int]]) -> SwarmWindow:
    """A window whose robots show the given FV in each of their ten blocks (cuts 0.5)."""
    bits = (np.array(fvs)[:, :, None] >> np.arange(6)) & 1  # [robot, block, 6]
    feats = np.where(bits == 1, (_SIDES > 0) * 1.0, (_SIDES < 0) * 1.0)
    n = len(fvs)
    return SwarmWindow(0, np.ones(n, bool), np.ones(n, bool), feats.astype(float))


def _scores(det: CrmDetector, win: SwarmWindow) -> np.ndarray:
    det.cuts_["motor"] = np.full(6, 0.5)
    det.start_run("motor", win.feats.shape[0])
    return det.window_scores("motor", win)


@pytest.mark.parametrize("filtered", [False, True])
@pytest.mark.parametrize(("deviant_blocks", "detected"), [(10, True), (6, True), (5, False)])
def test_twenty_robots_as_blocks(filtered, deviant_blocks, detected):
    """19 robots show FV 0 in all ten blocks, robot 19 shows FV 63 in its last
    ``deviant_blocks`` (a fault begun inside W). Presented as 1/10-robot blocks, FV 63 has
    APC density deviant_blocks/10 · 2·10⁻³ ≤ 2·10⁻³ and affinity 0.0013 to FV 0: alone,
    below 2.74·10⁻³, attacked (E* = 3A·k_pe/k_de − 1 > 0 for 6 or more blocks); FV 0 (18+
    robots) tolerated. An observer votes attack when more than half of the robot's blocks
    are attacked: 6 and 10 blocks are, 5 are not. With the authors' filter the ten blocks
    are ten runs, FV 63 a whole robot in those it shows: attacked there; same votes."""
    fvs = [[0] * 10 for _ in range(19)] + [[0] * (10 - deviant_blocks) + [63] * deviant_blocks]
    det = CrmDetector(CrmParams(filter_before_vote=filtered))
    scores = _scores(det, _window(fvs))
    assert (scores[:19] == 0).all()
    assert scores[19] == (1.0 if detected else 0.0)
    assert det.fv_states_["motor"]["attack"] > 0


# -- the frozen config --------------------------------------------------------------------
def test_defaults_are_the_authors_values():
    """The authors' constructor and #defines (docs/decisions.md, "CRM readings")."""
    want = {"seed_cells": 10.0, "apc_scale": 2e-3, "sites": 3.0, "k_pe": 1e-3, "k_de": 1e-6,
            "k_pr": 0.7e-3, "k_dr": 1e-6, "cross_affinity": 0.15, "t_int": 5e7, "err": 1e-2,
            "h_max": 5e5, "h_min": 1e-6, "stop": 1e-3, "dead": 1e-3, "dont_know": 1e-3}  # fmt: skip
    assert {k: getattr(P, k) for k in want} == want
    # FILTER_BEFORE_VOTE is #defined at 68844ba, but here the filter is the labelled option
    # (held-out Ψ_F over budget with it): the 1/10-robot blocks are the default
    assert P.filter_before_vote is False


def test_bad_parameters_are_refused():
    with pytest.raises(ConfigError, match="filter_before_vote"):
        make_detector("crm", {"filter_before_vote": "yes"})
    with pytest.raises(ConfigError, match="cross_affinity"):
        make_detector("crm", {"cross_affinity": 0})

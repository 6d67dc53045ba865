"""The cross-regulation model's T-cell dynamics, compiled (numba): one observer, one CRM run.

Tarapore, Christensen & Timmis, PLOS ONE 2017 (doi 10.1371/journal.pone.0182058), its
"T cells in excess" form as the authors' code computes it (docs/decisions.md, "CRM
readings"): feature vectors (FVs) of n_f bits index 2^n_f clonotypes; an FV sensed on n
robots presents APCs of density A = n·scale with 3 binding sites each; every clonotype i
binds every APC j with affinity a_ij = exp(−(1/k)·HD(i, j)/n_f) (k = 0.15 for n_f = 6:
exp(−HD/0.9); a dense 2^n_f × 2^n_f matrix, `affinity`). With T cells in excess the
conjugates are at their quasi-steady state (k_on = k_off): W_j = Σ_i a_ij (E_i + R_i),
C_j = 3A_j·W_j/(W_j + 1); clone i's effector and regulatory conjugates on j are
(C_j/W_j)·a_ij·E_i and (C_j/W_j)·a_ij·R_i (none for a clone with E_i + R_i ≤ 10⁻³); on
APC j with CE_j, CR_j in total, an effector proliferates with P_e = (CR_j − 3A_j)²/(9A_j²)
and a regulatory cell with P_r = (6A_j − CE_j)·CE_j/(9A_j²):

    dE_i/dt = k_pe Σ_j P_e,j·CE_ij − k_de·E_i,    dR_i/dt = k_pr Σ_j P_r,j·CR_ij − k_dr·R_i.

Each run adds the seed (10 E, 10 R) to every clonotype whose FV is presented and
integrates (Heun's error estimate over the populations Heun leaves non-negative, explicit
Euler step, h ← h·sqrt(err/|Heun − Euler|) within [h_min, h_max]; a step whose estimate
is 0 halves h and is not taken) until t_int, or until the population with the largest
absolute increment of a step moves by ≤ ``stop`` per cent of its value; a clonotype with
E + R ≤ 10⁻³ dies (if every one dies, the run restarts from its seeded state with h_max
/ 10). A presented FV is attacked when E_w = Σ_i a_ij E_i exceeds R_w = Σ_i a_ij R_i,
tolerated when it does not, and "don't know" when E_w + R_w ≤ 10⁻³ or |E_w − R_w| ≤ 10⁻³.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ATTACK", "DONT_KNOW", "NOT_PRESENTED", "TOLERATE", "affinity", "crm_decide",
           "warm_up"]  # fmt: skip

#: `crm_decide`'s states of an FV (the authors' 1, 2 and 0; −1: not presented).
ATTACK, TOLERATE, DONT_KNOW, NOT_PRESENTED = 1, 2, 0, -1


@njit(cache=True)
def _deriv(e, r, alive, apc, pres, aff, p, de, dr):  # pragma: no cover - compiled
    sites, kpe, kde, kpr, kdr, dead = p[0], p[1], p[2], p[3], p[4], p[10]
    k = e.shape[0]
    m = pres.shape[0]
    ratio = np.zeros(m)
    pe = np.zeros(m)
    pr = np.zeros(m)
    for q in range(m):
        j = pres[q]
        a = apc[j]
        w = 0.0
        we = 0.0
        wr = 0.0
        for i in range(k):
            if alive[i]:
                w += aff[j, i] * (e[i] + r[i])
                we += aff[j, i] * e[i]
                wr += aff[j, i] * r[i]
        if w <= 0.0:
            continue
        c = sites * a * w / (w + 1.0)
        ratio[q] = c / w
        ce = ratio[q] * we
        cr = ratio[q] * wr
        den = 9.0 * a * a
        pe[q] = (cr - 3.0 * a) * (cr - 3.0 * a) / den
        pr[q] = (6.0 * a - ce) * ce / den
    for i in range(k):
        if not alive[i]:
            de[i] = 0.0
            dr[i] = 0.0
            continue
        ge = 0.0
        gr = 0.0
        if e[i] + r[i] > dead:  # a clone at the death bound holds no conjugates
            for q in range(m):
                b = ratio[q] * aff[pres[q], i]
                ge += b * pe[q]
                gr += b * pr[q]
        de[i] = kpe * ge * e[i] - kde * e[i]
        dr[i] = kpr * gr * r[i] - kdr * r[i]


@njit(cache=True)
def _integrate(e, r, apc, aff, p):  # pragma: no cover - compiled
    t_int, err, h_max0, h_min, stop, dead = p[5], p[6], p[7], p[8], p[9], p[10]
    k = e.shape[0]
    pres = np.flatnonzero(apc > 0.0)
    alive = (e + r) > 0.0
    e0 = e.copy()
    r0 = r.copy()
    alive0 = alive.copy()
    de0 = np.zeros(k)
    dr0 = np.zeros(k)
    de1 = np.zeros(k)
    dr1 = np.zeros(k)
    eu = np.zeros(k)
    ru = np.zeros(k)
    t = 0.0
    h = 1.0
    h_max = h_max0
    stall = err  # the authors' stall counter: divided by 10 at each stall, stop at 1e-10
    prev0 = False
    perc = np.inf
    steps = 0
    while t < t_int:
        steps += 1
        _deriv(e, r, alive, apc, pres, aff, p, de0, dr0)
        for i in range(k):
            eu[i] = max(e[i] + h * de0[i], 0.0)
            ru[i] = max(r[i] + h * dr0[i], 0.0)
        _deriv(eu, ru, alive, apc, pres, aff, p, de1, dr1)
        diff = -1.0
        for i in range(k):
            if not alive[i]:
                continue
            he = e[i] + 0.5 * h * (de0[i] + de1[i])
            if he >= 0.0:
                diff = max(diff, abs(he - eu[i]))
            hr = r[i] + 0.5 * h * (dr0[i] + dr1[i])
            if hr >= 0.0:
                diff = max(diff, abs(hr - ru[i]))
        if diff <= 0.0:  # no error estimate: halve the step, do not take it
            if prev0 and h == h_min:
                if stall <= 1e-10:
                    break
                stall /= 10.0
                prev0 = False
                continue
            h = max(h / 2.0, h_min)
            prev0 = True
            continue
        prev0 = False
        h = min(max(h * np.sqrt(err / diff), h_min), h_max)
        big = -1.0
        n_alive = 0
        for i in range(k):
            if not alive[i]:
                continue
            inc = h * de0[i]
            prev = e[i]
            e[i] += inc
            if e[i] < 0.0:
                e[i] = 0.0
            elif abs(inc) > big:
                big = abs(inc)
                perc = big / prev * 100.0 if prev > 0.0 else np.inf
            inc = h * dr0[i]
            prev = r[i]
            r[i] += inc
            if r[i] < 0.0:
                r[i] = 0.0
            elif abs(inc) > big:
                big = abs(inc)
                perc = big / prev * 100.0 if prev > 0.0 else np.inf
            if e[i] + r[i] <= dead:
                e[i] = 0.0
                r[i] = 0.0
                alive[i] = False
            else:
                n_alive += 1
        if n_alive == 0:  # every clone died: restart from the seeded state, smaller steps
            e[:] = e0
            r[:] = r0
            alive[:] = alive0
            t = 0.0
            h = 1.0
            prev0 = False
            h_max /= 10.0
            if h_max < h_min:
                break
            continue
        if perc <= stop:
            break
        t += h
    return steps


@njit(cache=True)
def crm_decide(e, r, apc, aff, seed, p):  # pragma: no cover - compiled
    """Seed, integrate and decide for every observer (rows of e, r, apc; updated in place).

    Args:
        e, r: [observer, 2^n_f] effector and regulatory densities (state kept between
            runs; 0 where a clonotype is absent).
        apc: [observer, 2^n_f] APC density of each FV (0: not presented).
        aff: [2^n_f, 2^n_f] affinity of APC j (row) and clonotype i (column).
        seed: cells of each kind added to a presented FV's clonotype.
        p: sites, k_pe, k_de, k_pr, k_dr, t_int, err, h_max, h_min, stop, dead, dont_know.

    Returns:
        [observer, 2^n_f] int8: ATTACK, TOLERATE or DONT_KNOW where the FV is presented,
        NOT_PRESENTED elsewhere.
    """
    n_o, k = e.shape
    dead, dk = p[10], p[11]
    out = np.full((n_o, k), -1, dtype=np.int8)
    for o in range(n_o):
        for j in range(k):
            if apc[o, j] > 0.0:
                e[o, j] += seed
                r[o, j] += seed
            elif e[o, j] + r[o, j] <= dead:
                e[o, j] = 0.0
                r[o, j] = 0.0
        if not (apc[o] > 0.0).any():
            continue
        _integrate(e[o], r[o], apc[o], aff, p)
        for j in range(k):
            if apc[o, j] <= 0.0:
                continue
            we = 0.0
            wr = 0.0
            for i in range(k):
                we += aff[j, i] * e[o, i]
                wr += aff[j, i] * r[o, i]
            if we + wr <= dk or abs(we - wr) <= dk:
                out[o, j] = 0
            elif we > wr:
                out[o, j] = 1
            else:
                out[o, j] = 2
    return out


def affinity(n_bits: int, k: float) -> np.ndarray:
    """[2^n, 2^n] a_ij = exp(−(1/k)·HD(i, j)/n): every clonotype binds every APC."""
    fv = np.arange(1 << n_bits)
    x = fv[:, None] ^ fv[None, :]
    hd = np.zeros(x.shape, dtype=np.int64)
    for b in range(n_bits):
        hd += (x >> b) & 1
    return np.ascontiguousarray(np.exp(-(1.0 / k) * hd / n_bits))


def warm_up() -> None:
    """Compile the kernel on a tiny input."""
    aff = affinity(2, 0.15)
    e = np.zeros((1, 4))
    r = np.zeros((1, 4))
    apc = np.array([[2e-3, 0.0, 0.0, 0.0]])
    p = np.array([3.0, 1e-3, 1e-6, 0.7e-3, 1e-6, 1e3, 1e-2, 5e5, 1e-6, 1e-3, 1e-3, 1e-3])
    crm_decide(e, r, apc, aff, 10.0, p)

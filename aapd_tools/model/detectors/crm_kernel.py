"""The cross-regulation model's T-cell dynamics, compiled (numba): one observer, one decision.

Tarapore, Christensen & Timmis, PLOS ONE 2017 (doi 10.1371/journal.pone.0182058), its
"T cells in excess" form (docs/decisions.md, "CRM readings"): feature vectors (FVs) of
n_f bits index 2^n_f clonotypes; an FV sensed on n robots presents APCs of density
A = n·scale with 3 binding sites each; clonotype i binds APC j with affinity a_ij = 1
when their Hamming distance is ≤ 1 (HD/n_f < 2/6 for n_f = 6), else 0. With T cells in
excess the conjugates are at their quasi-steady state (k_on = k_off):
W_j = Σ_i a_ij (E_i + R_i), C_j = 3A_j·W_j/(W_j + 1), clone i's effector and regulatory
conjugates on j are (C_j/W_j)·a_ij·E_i and (C_j/W_j)·a_ij·R_i; on APC j with CE_j, CR_j
in total, an effector proliferates with P_e = (CR_j − 3A_j)²/(9A_j²) (no regulatory
cell on the other two sites) and a regulatory cell with P_r = (6A_j − CE_j)·CE_j/(9A_j²)
(an effector on at least one of them):

    dE_i/dt = k_pe Σ_j P_e,j·CE_ij − k_de·E_i,    dR_i/dt = k_pr Σ_j P_r,j·CR_ij − k_dr·R_i.

Each decision adds the seed (10 E, 10 R) to every clonotype whose FV is presented and
integrates (Heun's error estimate, explicit Euler step, step adapted as
h ← h·sqrt(err/|Heun − Euler|) within [h_min, h_max]) until t_int or until no population
changes by more than ``conv`` per cent in a step; a clonotype with E + R ≤ 10⁻³ dies.
An FV is attacked when the affinity-weighted effectors exceed the regulatory cells.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["crm_decide", "warm_up"]


@njit(cache=True)
def _deriv(e, r, apc, nbr, sites, kpe, kde, kpr, kdr, de, dr):  # pragma: no cover - compiled
    k = e.shape[0]
    n_nb = nbr.shape[1]
    ratio = np.zeros(k)
    pe = np.zeros(k)
    pr = np.zeros(k)
    for j in range(k):
        a = apc[j]
        if a <= 0.0:
            continue
        w = 0.0
        we = 0.0
        wr = 0.0
        for q in range(n_nb):
            i = nbr[j, q]
            w += e[i] + r[i]
            we += e[i]
            wr += r[i]
        if w <= 0.0:
            continue
        c = sites * a * w / (w + 1.0)
        ratio[j] = c / w
        ce = ratio[j] * we
        cr = ratio[j] * wr
        den = 9.0 * a * a
        pe[j] = (cr - 3.0 * a) * (cr - 3.0 * a) / den
        pr[j] = (6.0 * a - ce) * ce / den
    for i in range(k):
        ge = 0.0
        gr = 0.0
        for q in range(n_nb):
            j = nbr[i, q]
            ge += ratio[j] * pe[j]
            gr += ratio[j] * pr[j]
        de[i] = kpe * ge * e[i] - kde * e[i]
        dr[i] = kpr * gr * r[i] - kdr * r[i]


@njit(cache=True)
def _integrate(e, r, apc, nbr, p):  # pragma: no cover - compiled
    sites, kpe, kde, kpr, kdr, t_int, err, h_max, h_min, conv, dead = (
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10])  # fmt: skip
    k = e.shape[0]
    de0 = np.zeros(k)
    dr0 = np.zeros(k)
    de1 = np.zeros(k)
    dr1 = np.zeros(k)
    eu = np.zeros(k)
    ru = np.zeros(k)
    t = 0.0
    h = 1.0
    steps = 0
    while t < t_int:
        steps += 1
        _deriv(e, r, apc, nbr, sites, kpe, kde, kpr, kdr, de0, dr0)
        for i in range(k):
            eu[i] = max(e[i] + h * de0[i], 0.0)
            ru[i] = max(r[i] + h * dr0[i], 0.0)
        _deriv(eu, ru, apc, nbr, sites, kpe, kde, kpr, kdr, de1, dr1)
        diff = 0.0
        for i in range(k):
            he = max(e[i] + 0.5 * h * (de0[i] + de1[i]), 0.0)
            hr = max(r[i] + 0.5 * h * (dr0[i] + dr1[i]), 0.0)
            diff = max(diff, abs(he - eu[i]), abs(hr - ru[i]))
        h = h * np.sqrt(err / diff) if diff > 0.0 else h * 0.5
        h = min(max(h, h_min), h_max)
        perc = 0.0
        for i in range(k):
            inc_e = h * de0[i]
            inc_r = h * dr0[i]
            if e[i] > 0.0:
                perc = max(perc, abs(inc_e) / e[i])
            if r[i] > 0.0:
                perc = max(perc, abs(inc_r) / r[i])
            e[i] = max(e[i] + inc_e, 0.0)
            r[i] = max(r[i] + inc_r, 0.0)
            if e[i] + r[i] <= dead:
                e[i] = 0.0
                r[i] = 0.0
        t += h
        if perc * 100.0 <= conv:
            break
    return steps


@njit(cache=True)
def crm_decide(e, r, apc, nbr, seed, p):  # pragma: no cover - compiled
    """Seed, integrate and decide for every observer (rows of e, r, apc; updated in place).

    Args:
        e, r: [observer, 2^n_f] effector and regulatory densities (state kept between
            decisions).
        apc: [observer, 2^n_f] APC density of each FV (0: not presented).
        nbr: [2^n_f, n_f + 1] the FVs within Hamming distance 1 of each FV (itself first).
        seed: cells of each kind added to a presented FV's clonotype.
        p: sites, k_pe, k_de, k_pr, k_dr, t_int, err, h_max, h_min, conv, dead.

    Returns:
        [observer, 2^n_f] bool: the FV is presented and attacked.
    """
    n_o, k = e.shape
    out = np.zeros((n_o, k), dtype=np.bool_)
    for o in range(n_o):
        for j in range(k):
            if apc[o, j] > 0.0:
                e[o, j] += seed
                r[o, j] += seed
        _integrate(e[o], r[o], apc[o], nbr, p)
        for j in range(k):
            if apc[o, j] <= 0.0:
                continue
            we = 0.0
            wr = 0.0
            for q in range(nbr.shape[1]):
                i = nbr[j, q]
                we += e[o, i]
                wr += r[o, i]
            out[o, j] = we > wr
    return out


def neighbours(n_bits: int) -> np.ndarray:
    """[2^n, n + 1] each FV and the FVs one bit away (affinity 1 at Hamming distance ≤ 1)."""
    fv = np.arange(1 << n_bits)
    cols = [fv] + [fv ^ (1 << b) for b in range(n_bits)]
    return np.ascontiguousarray(np.stack(cols, axis=1).astype(np.int64))


def warm_up() -> None:
    """Compile the kernel on a tiny input."""
    nbr = neighbours(2)
    e = np.zeros((1, 4))
    r = np.zeros((1, 4))
    apc = np.array([[2e-3, 0.0, 0.0, 0.0]])
    p = np.array([3.0, 1e-3, 1e-6, 0.7e-3, 1e-6, 1e3, 1e-2, 5e5, 1e-6, 1e-7, 1e-3])
    crm_decide(e, r, apc, nbr, 10.0, p)


__all__ += ["neighbours"]

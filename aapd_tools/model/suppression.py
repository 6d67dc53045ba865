"""The suppression term of Eq. (2), Σ_{j≠self} m(p_i, W_j), for big swarms (numba).

At a computation every population of every robot is scored against the N − 1 other
windows, so this term is O(N²) per computation and most of the model's time at
N ≥ 100 (docs/decisions.md, "Batched suppression kernel", has the profile).
`kernels.spec_one` sums each offset's residual in one dependency chain; `spec_pair`
lists the offsets that pass the sum bound first and then sums their residuals four at a
time, each in its own chain, adding the same terms in the same order as `spec_one`
(dimension outer, sample inner, G over offsets in offset order), so each m(p_i, W_j) is
`spec_one`'s bit for bit. `spec_lanes` (joint reading, k = 0: the paper's window
matching) runs over the offsets instead, on W laid out by phase (`WindowSet.phases`), so
one pass adds the same sample to every offset's chain in SIMD lanes; it replaces
`spec_pair` in the suppression sum wherever it applies (docs/decisions.md, "Suppression
over offsets in SIMD lanes").

`suppression` keeps the monitor's decisions and makes them cheaper:

- lower-bound proof: |a − b| ≤ |a − μ_a| + |μ_a − μ_b| + |μ_b − b| bounds each
  offset's residual from above by D_W + D_p + |S_W − S_p| (D: absolute deviation from
  the segment mean, S: the segment sum), so G(o) ≥ G(s − that bound) and m(p, W_j)
  has a lower bound from numbers computed once per window (`WindowSet`) and once per
  paratope. When the bounds of the others already sum past the limit (the population
  cannot survive), it is removed without a residual; 1e-9 of each bound absorbs
  rounding.
- otherwise the exact values are computed in the order of today's pruning (the most
  similar windows by mean first), and the sum stops as `kernels.update` always did,
  once the exact sum exceeds the limit (or the exact sum plus the bounds of the rest
  does, by more than the margin); a survivor's sum is taken in index order over the
  exact values, as before.

No decision depends on the bounds except through a proof, so the populations, their x
and the detections are the same as the one-pair-at-a-time kernel's
(tests/model/test_suppression.py holds them to it on random swarms, the fixture goldens
do not move).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["WindowSet", "spec_lanes", "spec_pair", "suppression", "window_set"]

_LB_EPS = 1e-9  # taken off every lower bound (rounding of D, S and the residuals)
_EPS = 1e-9  # the sum bound's rounding margin (as in `kernels`)
_LANES = 8  # `spec_lanes` runs over offsets in multiples of this (AVX-512 doubles)


class WindowSet(NamedTuple):
    """Every robot's W at one computation, laid out for `suppression` (arrays).

    Attributes:
        windows: [R, dim, |W|] the windows.
        cwindows: [R, dim, |W| + 1] their prefix sums.
        dev: [dim, n_full, R] D_W(o) = Σ_n |W[o + n] − S_W(o)/l| per full-overlap offset.
        sums: [dim, n_full, R] S_W(o) = Σ_n W[o + n].
        phases: [R, dim, g, Q] W[g·q + φ] at [φ, q] (zero past |W|), the layout
            `spec_lanes` reads: sample n of every offset o = g·io is then one run
            [φ = n mod g, n div g + io] over io.
        tsums: [R, dim, n_full] ``sums`` robot first (`spec_lanes` reads one robot's).
    """

    windows: np.ndarray
    cwindows: np.ndarray
    dev: np.ndarray
    sums: np.ndarray
    phases: np.ndarray
    tsums: np.ndarray


def window_set(windows: np.ndarray, cwindows: np.ndarray, l: int, g: int) -> WindowSet:
    """Lay out windows [R, dim, |W|] for paratopes of l samples and offset step g."""
    n_r, dim, big = windows.shape
    n_full = (big - l) // g + 1 if big >= l else 0
    dev = np.empty((dim, n_full, n_r))
    sums = np.empty((dim, n_full, n_r))
    _deviations(windows, cwindows, l, g, dev, sums)
    q = -(-big // g) + _LANES  # room for the last run of lanes
    pad = np.zeros((n_r, dim, q * g))
    pad[:, :, :big] = windows
    phases = np.ascontiguousarray(pad.reshape(n_r, dim, q, g).transpose(0, 1, 3, 2))
    tsums = np.ascontiguousarray(sums.transpose(2, 0, 1))
    return WindowSet(windows, cwindows, dev, sums, phases, tsums)


@njit(cache=True)
def _deviations(windows, cwindows, l, g, dev, sums):
    """`WindowSet.dev` and `.sums` ([dim, n_full, R]) of every full-overlap offset."""
    n_r, dim = windows.shape[0], windows.shape[1]
    for j in range(n_r):
        for d in range(dim):
            for io in range(dev.shape[1]):
                o = io * g
                sw = cwindows[j, d, o + l] - cwindows[j, d, o]  # spec_one's sum bound term
                mu = sw / l
                acc = 0.0
                for n in range(l):
                    acc += abs(windows[j, d, o + n] - mu)
                sums[d, io, j] = sw
                dev[d, io, j] = acc


@njit(cache=True)
def _passing(a, b, ca, cb, s, g, n_off, joint, todo, r):
    """`spec_pair`'s first step: full-overlap offsets passing the sum bound go in ``todo``
    (their count is returned); ``r`` gets inf for the others and the residual of a
    partial overlap (computed here, as `spec_one` does)."""
    dim = a.shape[0]
    len_a = a.shape[1]
    len_b = b.shape[1]
    lim = s * dim if joint else s
    nt = 0
    for io in range(n_off):
        o = io * g
        eta = max(min(len_b, len_a - o), 0)
        oc = min(o, len_a)
        lb = 0.0
        for d in range(dim):
            term = abs((ca[d, oc + eta] - ca[d, oc]) - cb[d, eta])
            if joint:
                lb += term
                continue
            r[d * n_off + io] = np.inf
            if term < s + _EPS:
                if eta == len_b:
                    todo[nt] = d * n_off + io
                    nt += 1
                else:
                    x = 0.0
                    for n in range(eta):
                        x += abs(a[d, o + n] - b[d, n])
                    r[d * n_off + io] = x
        if joint:
            r[io] = np.inf
            if lb < lim + _EPS:
                if eta == len_b:
                    todo[nt] = io
                    nt += 1
                else:
                    x = 0.0
                    for d in range(dim):
                        for n in range(eta):
                            x += abs(a[d, o + n] - b[d, n])
                    r[io] = x
    return nt


@njit(cache=True)
def spec_pair(a, b, ca, cb, s, g, k, joint, todo, r):
    """m(A, B) of Eq. (1) (mean over offsets), equal to ``kernels.spec_one`` bit for bit.

    A [dim, L_A] is the longer (C order), B [dim, L_B]; ``ca``/``cb`` their prefix sums.
    ``todo`` (int64) and ``r`` (float) are scratch of ≥ |κ|·dim entries. The offsets
    (per dimension, for the per-dimension reading) that pass `spec_one`'s sum bound are
    listed first, then their residuals are summed four at a time, each in its own
    chain in `spec_one`'s order, so the additions overlap instead of waiting on each
    other; G is then added in offset order. A residual that reaches the limit gives
    G = 0 as in `spec_one` (its early exit only skips the rest of that sum).
    """
    dim = a.shape[0]
    len_a = a.shape[1]
    len_b = b.shape[1]
    tau = len_a - len_b + k + 1
    n_off = (tau - 1) // g + 1
    lim = s * dim if joint else s
    rows = 1 if joint else dim
    nt = _passing(a, b, ca, cb, s, g, n_off, joint, todo, r)
    af = a.ravel()
    bf = b.ravel()
    ula = np.uint64(len_a)  # unsigned indices: no negative-index wraparound to check
    ulb = np.uint64(len_b)
    d_lo = 0
    d_hi = dim
    i = 0
    while i < nt:
        m = min(4, nt - i)
        e0 = todo[i]
        e1 = todo[i + 1] if m > 1 else e0
        e2 = todo[i + 2] if m > 2 else e0
        e3 = todo[i + 3] if m > 3 else e0
        if not joint:  # entries are (dimension, offset); one dimension each
            d0 = e0 // n_off
            d1 = e1 // n_off
            d2 = e2 // n_off
            d3 = e3 // n_off
            a0 = np.uint64(d0 * len_a + (e0 % n_off) * g)
            a1 = np.uint64(d1 * len_a + (e1 % n_off) * g)
            a2 = np.uint64(d2 * len_a + (e2 % n_off) * g)
            a3 = np.uint64(d3 * len_a + (e3 % n_off) * g)
            b0 = np.uint64(d0 * len_b)
            b1 = np.uint64(d1 * len_b)
            b2 = np.uint64(d2 * len_b)
            b3 = np.uint64(d3 * len_b)
            x0 = 0.0
            x1 = 0.0
            x2 = 0.0
            x3 = 0.0
            for n in range(len_b):
                un = np.uint64(n)
                x0 += abs(af[a0 + un] - bf[b0 + un])
                x1 += abs(af[a1 + un] - bf[b1 + un])
                x2 += abs(af[a2 + un] - bf[b2 + un])
                x3 += abs(af[a3 + un] - bf[b3 + un])
        else:
            o0 = np.uint64(e0 * g)
            o1 = np.uint64(e1 * g)
            o2 = np.uint64(e2 * g)
            o3 = np.uint64(e3 * g)
            x0 = 0.0
            x1 = 0.0
            x2 = 0.0
            x3 = 0.0
            for d in range(d_lo, d_hi):
                ud = np.uint64(d)
                ba = ud * ula
                bb = ud * ulb
                for n in range(len_b):
                    un = np.uint64(n)
                    bv = bf[bb + un]
                    x0 += abs(af[ba + o0 + un] - bv)
                    x1 += abs(af[ba + o1 + un] - bv)
                    x2 += abs(af[ba + o2 + un] - bv)
                    x3 += abs(af[ba + o3 + un] - bv)
                if x0 >= lim and x1 >= lim and x2 >= lim and x3 >= lim:
                    break  # G = 0 in all four (spec_one's early exit)
        r[e0] = x0
        if m > 1:
            r[e1] = x1
        if m > 2:
            r[e2] = x2
        if m > 3:
            r[e3] = x3
        i += m
    tot = 0.0
    for row in range(rows):
        acc = 0.0
        for io in range(n_off):
            x = r[row * n_off + io]
            if x < lim:
                gv = s - x / dim if joint else s - x
                if gv > 0.0:
                    acc += gv
        tot += acc / n_off
    return tot if joint else tot / dim


@njit(cache=True)
def lane_table(l, g, q):
    """`spec_lanes`' start of sample n in a `WindowSet.phases` row: (n mod g)·Q + n div g."""
    tab = np.empty(l, dtype=np.uint64)
    for n in range(l):
        tab[n] = (n % g) * q + n // g
    return tab


@njit(cache=True)
def spec_lanes(wph, tsw, p, cp, s, g, n_off, tab, r, lbv):
    """m(W, p) of Eq. (1), joint reading, every offset a full overlap (k = 0): equal to
    ``kernels.spec_one`` (and `spec_pair`) bit for bit.

    ``wph`` [dim, g, Q] is W in `WindowSet.phases` layout, ``tsw`` [dim, n_off] its
    segment sums (`WindowSet.tsums`), ``tab`` `lane_table`; ``r`` [≥ n_off + 8] and
    ``lbv`` [≥ n_off] are scratch. The offsets
    between the first and the last that pass `spec_one`'s sum bound are summed side by
    side: for each sample n (dimension outer, sample inner, as `spec_one`) one
    contiguous run over the offsets adds |W[o + n] − p[n]| to each offset's residual,
    ten samples per pass (written out: the additions stay in `spec_one`'s order, one
    chain per offset), so the run compiles to SIMD lanes. An offset that fails the sum
    bound, or whose residual reaches s·dim, gives G = 0 as in `spec_one` (a partial
    residual only grows, so stopping once every residual has reached it is exact).
    """
    dim = p.shape[0]
    l = p.shape[1]
    lim = s * dim
    for io in range(n_off):
        lbv[io] = 0.0
    for d in range(dim):  # the sum bound of every offset, in lanes too
        sp = cp[d, l]
        for io in range(n_off):
            lbv[io] += abs(tsw[d, io] - sp)
    lo = n_off
    hi = 0
    for io in range(n_off):
        if lbv[io] < lim + _EPS:
            lo = min(lo, io)
            hi = io + 1
    if hi == 0:
        return 0.0
    top = lo + (hi - lo + _LANES - 1) // _LANES * _LANES
    for io in range(lo, top):
        r[io] = 0.0
    flat = wph.ravel()
    pf = p.ravel()
    ugq = np.uint64(g * wph.shape[2])
    ul = np.uint64(l)
    for d in range(dim):
        ud = np.uint64(d)
        n = 0
        while n + 10 <= l:  # unsigned indices: no negative-index wraparound to check
            i0 = ud * ul + np.uint64(n)
            b0, b1, b2, b3, b4 = pf[i0], pf[i0 + 1], pf[i0 + 2], pf[i0 + 3], pf[i0 + 4]
            b5, b6, b7, b8, b9 = pf[i0 + 5], pf[i0 + 6], pf[i0 + 7], pf[i0 + 8], pf[i0 + 9]
            s0 = ud * ugq + tab[n]
            s1 = ud * ugq + tab[n + 1]
            s2 = ud * ugq + tab[n + 2]
            s3 = ud * ugq + tab[n + 3]
            s4 = ud * ugq + tab[n + 4]
            s5 = ud * ugq + tab[n + 5]
            s6 = ud * ugq + tab[n + 6]
            s7 = ud * ugq + tab[n + 7]
            s8 = ud * ugq + tab[n + 8]
            s9 = ud * ugq + tab[n + 9]
            for io in range(lo, top):
                u = np.uint64(io)
                x = r[u] + abs(flat[s0 + u] - b0)
                x = x + abs(flat[s1 + u] - b1)
                x = x + abs(flat[s2 + u] - b2)
                x = x + abs(flat[s3 + u] - b3)
                x = x + abs(flat[s4 + u] - b4)
                x = x + abs(flat[s5 + u] - b5)
                x = x + abs(flat[s6 + u] - b6)
                x = x + abs(flat[s7 + u] - b7)
                x = x + abs(flat[s8 + u] - b8)
                r[u] = x + abs(flat[s9 + u] - b9)
            n += 10
        while n < l:
            bv = pf[ud * ul + np.uint64(n)]
            s0 = ud * ugq + tab[n]
            for io in range(lo, top):
                u = np.uint64(io)
                r[u] = r[u] + abs(flat[s0 + u] - bv)
            n += 1
        if d < dim - 1:
            live = False
            for io in range(lo, hi):
                live = live or r[io] < lim
            if not live:
                return 0.0  # every G is 0 (spec_one's early exit)
    acc = 0.0
    for io in range(lo, hi):
        x = r[io]
        if x < lim and lbv[io] < lim + _EPS:
            gv = s - x / dim
            if gv > 0.0:
                acc += gv
    return acc / n_off


@njit(cache=True)
def _lower_bounds(p, cp, dev, sums, s, n_off, joint, u, out):
    """A lower bound of m(W_j, p) for every robot j into ``out`` [R] (module docstring).

    Offsets with a partial overlap (k > 0) count as G ≥ 0. ``u`` is scratch [R].
    """
    dim = p.shape[0]
    len_p = p.shape[1]
    n_full = dev.shape[1]
    n_r = dev.shape[2]
    for j in range(n_r):
        out[j] = 0.0
    sp = np.empty(dim)
    dp = np.empty(dim)
    for d in range(dim):
        sp[d] = cp[d, len_p]
        mu = sp[d] / len_p
        acc = 0.0
        for n in range(len_p):
            acc += abs(p[d, n] - mu)
        dp[d] = acc
    for io in range(n_full):
        if joint:
            for j in range(n_r):
                u[j] = 0.0
            for d in range(dim):
                for j in range(n_r):
                    u[j] += dev[d, io, j] + dp[d] + abs(sums[d, io, j] - sp[d])
            for j in range(n_r):
                gv = s - u[j] / dim
                if gv > 0.0:
                    out[j] += gv
        else:
            for d in range(dim):
                for j in range(n_r):
                    gv = s - (dev[d, io, j] + dp[d] + abs(sums[d, io, j] - sp[d]))
                    if gv > 0.0:
                        out[j] += gv / dim
    for j in range(n_r):
        lb = out[j] / n_off - _LB_EPS
        out[j] = lb if lb > 0.0 else 0.0


@njit(cache=True)
def suppression(p, cp, windows, ws_cw, ws_dev, ws_sums, ws_ph, ws_ts, others, s_w, g_w, k_w,
                joint, limit, prune):  # fmt: skip
    """Σ_j m(p, W_j) over ``others`` (index order), or -1 when x_i is sure to fall below 0.

    Args:
        p, cp: the paratope [dim, l] and its prefix sums.
        windows, ws_cw, ws_dev, ws_sums, ws_ph, ws_ts: the `WindowSet` of this computation.
        others: rows whose W suppress.
        limit: with ``prune``, a sum above it removes the population (-1 is returned).
    """
    n_o = others.shape[0]
    dim = p.shape[0]
    len_p = p.shape[1]
    len_w = windows.shape[2]
    n_r = windows.shape[0]
    n_off = (len_w - len_p + k_w) // g_w + 1
    vals = np.empty(n_o)
    margin = _LB_EPS * (1.0 + abs(limit))
    lbs = np.zeros(n_o)
    lb_total = 0.0
    if prune and limit < np.inf:
        lb_all = np.empty(n_r)
        scratch = np.empty(n_r)
        _lower_bounds(p, cp, ws_dev, ws_sums, s_w, n_off, joint, scratch, lb_all)
        for jj in range(n_o):
            lbs[jj] = lb_all[others[jj]]
            lb_total += lbs[jj]
        if lb_total > limit + margin:
            return -1.0
        key = np.empty(n_o)
        for jj in range(n_o):
            j = others[jj]
            dist = 0.0
            for d in range(dim):
                dist += abs(ws_cw[j, d, len_w] / len_w - cp[d, len_p] / len_p)
            key[jj] = dist
        order = np.argsort(key)
    else:
        order = np.arange(n_o)
    todo = np.empty(n_off * dim, dtype=np.int64)  # spec_pair scratch
    r = np.empty(n_off * dim + _LANES)
    lanes = joint and (n_off - 1) * g_w + len_p <= len_w  # every offset a full overlap
    tab = lane_table(len_p, g_w, ws_ph.shape[3])
    lbs_scr = np.empty(n_off)
    acc = 0.0  # exact sum in pruning order (the order kernels.update used)
    rest = lb_total  # bounds of the windows not yet scored
    for jj in range(n_o):
        ii = order[jj]
        j = others[ii]
        if lanes:
            v = spec_lanes(ws_ph[j], ws_ts[j], p, cp, s_w, g_w, n_off, tab, r, lbs_scr)
        else:
            v = spec_pair(windows[j], p, ws_cw[j], cp, s_w, g_w, k_w, joint, todo, r)
        vals[ii] = v
        acc += v
        rest -= lbs[ii]
        if prune and acc > limit:
            return -1.0
        if prune and acc + rest > limit + margin:
            return -1.0
    tot = 0.0
    for jj in range(n_o):
        tot += vals[jj]
    return tot

"""Compiled (numba) kernels for Eq. (1) and Eq. (2), the model's hot loops.

They compute exactly what `aapd_tools.model.matching.specificity` computes, and skip
only work whose result is known without doing it:

- sum bound: |Σ A[o:o+η] − Σ B[0:η]| ≤ Σ |A − B| per dimension, from prefix sums
  computed once per window per computation; an offset whose bound is ≥ s (plus 1e-9 for
  rounding of the prefix sums) has G = 0 and is skipped;
- early exit: a residual that reaches s (per dimension; s·dim for the joint reading)
  while being summed has G = 0;
- population pruning (Eq. (2)): max m(p_i, Y) ≤ s_Y, so if x_i + m_self·(1 + k1·s_Y) − k3
  minus the suppression summed so far is already < 0, x_i is removed whatever the rest
  would add; its exact x is never needed (removed populations leave no trace).

Paratope vs Y (`spec_rows`, used by `update`): one paratope against every ŷ at once, with
Y stored transposed ([dim, l, n_y], ŷ last) so the innermost loop runs over ŷ and
compiles to SIMD lanes; each lane adds the same terms in the same order as `spec_one`,
so every m(p, ŷ_j) is bit-for-bit `spec_one`'s. A paratope's max_j m(p_i, ŷ_j) and its
argmax never change during a run (p_i and Y are fixed), so `update` computes them once per
population (the first computation it reaches the Y term) and the monitor keeps them
beside X (``y_known``, ``y_arg``, ``y_val``).

The first call compiles (``cache=True`` keeps the machine code in ``__pycache__``);
`warm_up` triggers it on tiny inputs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from aapd_tools.model.suppression import lane_table, spec_lanes, spec_pair, suppression, window_set

__all__ = [
    "admit",
    "admit_all",
    "may_reach",
    "prefix",
    "rows_layout",
    "spec_bound",
    "spec_one",
    "spec_rows",
    "update",
    "update_robots",
    "warm_up",
]

_EPS = 1e-9


def prefix(a: np.ndarray) -> np.ndarray:
    """Prefix sums along the last axis: [..., L] -> [..., L + 1] with a leading 0."""
    a = np.asarray(a, dtype=np.float64)
    out = np.zeros((*a.shape[:-1], a.shape[-1] + 1))
    np.cumsum(a, axis=-1, out=out[..., 1:])
    return out


def rows_layout(y: np.ndarray) -> np.ndarray:
    """Y [n_y, dim, l] -> [dim, l, n_y] (C-contiguous), the layout `spec_rows` reads."""
    return np.ascontiguousarray(np.asarray(y, dtype=np.float64).transpose(1, 2, 0))


@njit(cache=True)
def spec_one(a, b, ca, cb, s, g, k, joint, use_max):
    """m(A, B) of Eq. (1); A [dim, L_A] is the longer (A = p when equal), B [dim, L_B].

    ``ca``/``cb`` are their prefix sums [dim, L + 1]. ``use_max`` reduces offsets by max.
    """
    dim = a.shape[0]
    len_a = a.shape[1]
    len_b = b.shape[1]
    tau = len_a - len_b + k + 1
    n_off = (tau - 1) // g + 1
    acc = np.zeros(dim)  # per-dimension sum (or max) of G over offsets
    jacc = 0.0
    for io in range(n_off):
        o = io * g
        eta = max(min(len_b, len_a - o), 0)
        oc = min(o, len_a)  # past A's end (k > L_B): no overlap, keep the prefix index in range
        if joint:
            lb = 0.0
            for d in range(dim):
                lb += abs((ca[d, oc + eta] - ca[d, oc]) - cb[d, eta])
            lim = s * dim
            if lb >= lim + _EPS:
                continue
            r = 0.0
            hit = False
            for d in range(dim):
                for n in range(eta):
                    r += abs(a[d, o + n] - b[d, n])
                if r >= lim:
                    hit = True
                    break
            if hit:
                continue
            gv = s - r / dim
            if gv > 0.0:
                if use_max:
                    jacc = max(jacc, gv)
                else:
                    jacc += gv
        else:
            for d in range(dim):
                lb = abs((ca[d, oc + eta] - ca[d, oc]) - cb[d, eta])
                if lb >= s + _EPS:
                    continue
                r = 0.0
                for n in range(eta):
                    r += abs(a[d, o + n] - b[d, n])
                    if r >= s:
                        break
                gv = s - r
                if gv > 0.0:
                    if use_max:
                        acc[d] = max(acc[d], gv)
                    else:
                        acc[d] += gv
    if joint:
        return jacc if use_max else jacc / n_off
    tot = 0.0
    for d in range(dim):
        tot += acc[d] if use_max else acc[d] / n_off
    return tot / dim


@njit(cache=True)
def spec_bound(a, b, ca, cb, s, g, k, joint, use_max):
    """An upper bound of `spec_one` from the sum bound alone (no residuals)."""
    dim = a.shape[0]
    len_a = a.shape[1]
    len_b = b.shape[1]
    tau = len_a - len_b + k + 1
    n_off = (tau - 1) // g + 1
    tot = 0.0
    dmax = np.zeros(dim)  # per-dimension max over offsets (per-dimension "max" reading)
    for io in range(n_off):
        o = io * g
        eta = max(min(len_b, len_a - o), 0)
        oc = min(o, len_a)  # past A's end (k > L_B): no overlap, keep the prefix index in range
        if joint:
            lb = 0.0
            for d in range(dim):
                lb += abs((ca[d, oc + eta] - ca[d, oc]) - cb[d, eta])
            gv = s - lb / dim
            if gv > 0.0:
                tot = max(tot, gv) if use_max else tot + gv
        else:
            acc = 0.0
            for d in range(dim):
                gv = s - abs((ca[d, oc + eta] - ca[d, oc]) - cb[d, eta])
                if gv > 0.0:
                    acc += gv
                    dmax[d] = max(dmax[d], gv)
            tot += acc / dim
    if not joint and use_max:
        # m = mean_d max_o G_d(o): bound each dimension's max, then average
        return dmax.sum() / dim + _EPS
    return (tot if use_max else tot / n_off) + _EPS


@njit(cache=True)
def spec_rows(a, bt, n_b, s, g, k, joint, out):
    """m(A, B_j) of Eq. (1) (mean over offsets) for every j < ``n_b`` into ``out``.

    A [dim, L_A] is the longer or equal one (A = p); ``bt`` [dim, L_B, ≥ n_b] holds the
    B_j with j last (`rows_layout`). Each value equals `spec_one`'s bit for bit: the
    residual of lane j sums |A − B_j| in `spec_one`'s order, and the terms `spec_one`
    skips (sum bound, early exit) are exactly those whose G it sets to 0.
    """
    dim = a.shape[0]
    len_a = a.shape[1]
    len_b = bt.shape[1]
    tau = len_a - len_b + k + 1
    n_off = (tau - 1) // g + 1
    acc = np.zeros((1 if joint else dim, n_b))  # [1 | dim, n_b] sum of G over offsets
    r = np.empty(n_b)  # [n_b] residual at this offset
    lim = s * dim
    for io in range(n_off):
        o = io * g
        eta = max(min(len_b, len_a - o), 0)
        for d in range(dim):
            if d == 0 or not joint:
                r[:] = 0.0
            for n in range(eta):
                av = a[d, o + n]
                for j in range(n_b):
                    r[j] += abs(av - bt[d, n, j])
            if not joint:
                for j in range(n_b):
                    gv = s - r[j]  # r ≥ s (spec_one's early exit) gives gv ≤ 0
                    if gv > 0.0:
                        acc[d, j] += gv
        if joint:
            for j in range(n_b):
                if r[j] < lim:  # spec_one: r ≥ s·dim -> G = 0
                    gv = s - r[j] / dim
                    if gv > 0.0:
                        acc[0, j] += gv
    for j in range(n_b):
        if joint:
            out[j] = acc[0, j] / n_off
        else:
            tot = 0.0
            for d in range(dim):
                tot += acc[d, j] / n_off
            out[j] = tot / dim


@njit(cache=True)
def may_reach(a, b, ca, cb, s, g, k, joint, target):
    """False only when m(A, B) (mean over offsets) is surely below ``target``.

    Starts from the sum bound of every offset's G and replaces the bounds by exact G
    offset by offset; stops as soon as the bound of the mean falls below ``target``,
    or a residual being summed is already large enough to make it fall. A margin of
    1e-9 absorbs rounding, so True may also mean "within rounding of ``target``".
    """
    dim = a.shape[0]
    len_a = a.shape[1]
    len_b = b.shape[1]
    tau = len_a - len_b + k + 1
    n_off = (tau - 1) // g + 1
    nt = 1 if joint else dim
    ub = np.empty((n_off, nt))  # [offset, 1 | dim] bound of G
    tot = 0.0
    for io in range(n_off):
        o = io * g
        eta = max(min(len_b, len_a - o), 0)
        oc = min(o, len_a)  # past A's end (k > L_B): no overlap, keep the prefix index in range
        for d in range(dim):
            lb = abs((ca[d, oc + eta] - ca[d, oc]) - cb[d, eta]) - _EPS
            if joint:
                ub[io, 0] = lb if d == 0 else ub[io, 0] + lb
            else:
                gv = s - lb
                ub[io, d] = gv if gv > 0.0 else 0.0
                tot += ub[io, d]
        if joint:
            gv = s - ub[io, 0] / dim
            ub[io, 0] = gv if gv > 0.0 else 0.0
            tot += ub[io, 0]
    slack = tot - target * n_off * nt + _EPS  # the pair is out once slack < 0
    if slack < 0.0:
        return False
    for io in range(n_off):
        o = io * g
        eta = max(min(len_b, len_a - o), 0)
        if joint:
            ubo = ub[io, 0]
            if ubo <= 0.0:
                continue
            # out when G < ubo − slack, i.e. r > dim·(s − ubo + slack)
            rstop = dim * (s - ubo + slack) if ubo > slack else np.inf
            r = 0.0
            for d in range(dim):
                for n in range(eta):
                    r += abs(a[d, o + n] - b[d, n])
                if r > rstop:
                    return False
            gv = s - r / dim
            slack -= ubo - (gv if gv > 0.0 else 0.0)
        else:
            for d in range(dim):
                ubo = ub[io, d]
                if ubo <= 0.0:
                    continue
                rstop = s - ubo + slack if ubo > slack else np.inf
                r = 0.0
                for n in range(eta):
                    r += abs(a[d, o + n] - b[d, n])
                    if r > rstop:
                        return False
                gv = s - r
                slack -= ubo - (gv if gv > 0.0 else 0.0)
        if slack < 0.0:
            return False
    return True


@njit(cache=True)
def admit(p, cp, members, cmembers, count, s, g, k, u, joint, use_max):
    """True when no member j < count has m(p, member_j) > u (A = p: equal lengths).

    A member whose `spec_bound` is ≤ u has m ≤ u and is passed over without its
    residuals; so is one `may_reach` rules out (u = 1.2 of s = 1.5 needs near-identical
    paratopes, so most are ruled out after a few offsets).
    """
    for j in range(count):
        if spec_bound(p, members[j], cp, cmembers[j], s, g, k, joint, use_max) <= u:
            continue
        if not use_max and not may_reach(p, members[j], cp, cmembers[j], s, g, k, joint, u):
            continue
        if spec_one(p, members[j], cp, cmembers[j], s, g, k, joint, use_max) > u:
            return False
    return True


@njit(cache=True)
def admit_all(buf, pos, robots, length, pops, cpops, xs, ids, count, next_id, s, g, k, u,
              joint, use_max):  # fmt: skip
    """Offer each robot's last block as a candidate paratope to its X (u test).

    Args:
        buf: [R, dim, cap] sample buffers; ``pos`` [R] their filled lengths.
        robots: rows whose block just completed.
        length: l.
        pops, cpops, xs, ids: X of every robot, [R, cap_x, dim, l] (prefix sums
            [R, cap_x, dim, l + 1]), populations and ids [R, cap_x]; ``count``/``next_id``
            [R] updated in place. The caller guarantees room for one more per robot.
    """
    dim = buf.shape[1]
    for ii in range(robots.shape[0]):
        r = robots[ii]
        end = pos[r]
        p = np.ascontiguousarray(buf[r, :, end - length : end])
        cp = np.zeros((dim, length + 1))
        for d in range(dim):
            acc = 0.0
            for n in range(length):
                acc += p[d, n]
                cp[d, n + 1] = acc
        if admit(p, cp, pops[r], cpops[r], count[r], s, g, k, u, joint, use_max):
            c = count[r]
            pops[r, c] = p
            cpops[r, c] = cp
            xs[r, c] = 0.0
            ids[r, c] = next_id[r]
            next_id[r] += 1
            count[r] = c + 1


@njit(cache=True)
def update(pops, cpops, xs, n, windows, cwindows, ws_dev, ws_sums, ws_ph, ws_ts, self_i, others,
           yt, n_y, s_w, g_w, k_w, s_y, g_y, k_y, k1, k2hat, k3, joint, prune, y_known, y_arg,
           y_val, y_best, y_max):  # fmt: skip
    """One Eq. (2) step for one robot's X, compacting survivors in place.

    Args:
        pops: [cap, dim, l] paratopes (first ``n`` used), ``cpops`` prefix sums,
            ``xs`` [cap] populations.
        windows: [R, dim, |W|] every robot's W, ``cwindows`` their prefix sums.
        ws_dev, ws_sums, ws_ph, ws_ts: the windows' deviations, sums, phase layout and
            robot-first sums (`suppression.WindowSet`).
        self_i: this robot's row in ``windows``; ``others``: rows whose W suppress.
        yt: repertoire Y in `rows_layout` [dim, l, ≥ n_y] (first ``n_y`` ŷ used).
        y_known, y_arg, y_val: [cap] per population (old order): its best-matching ŷ
            and m are known from an earlier computation (read only).
        y_best, y_max: [cap] outputs: best-matching ŷ (-1 if none > 0) and its m, for
            the survivors in their new order (exact: the caller may store them as
            ``y_arg``/``y_val`` with ``y_known`` set).

    Returns:
        keep [n] bool (x_i ≥ 0 after the step); ``xs`` holds the new values of survivors
        (the caller compacts paratopes and ids with ``keep``).
    """
    keep = np.zeros(n, dtype=np.bool_)
    newx = np.zeros(n)
    yb = np.full(n, -1, dtype=np.int64)
    ym = np.zeros(n)
    y_cap = s_y if n_y > 0 else 0.0
    mrow = np.empty(max(n_y, 1))  # [n_y] m(p_i, ŷ_j)
    wself = windows[self_i]
    cself = cwindows[self_i]
    n_off = (windows.shape[2] - pops.shape[2] + k_w) // g_w + 1
    todo = np.empty(n_off * pops.shape[1], dtype=np.int64)  # spec_pair scratch
    rbuf = np.empty(n_off * pops.shape[1] + 8)
    lbv = np.empty(n_off)
    lanes = joint and (n_off - 1) * g_w + pops.shape[2] <= windows.shape[2]  # all full overlaps
    tab = lane_table(pops.shape[2], g_w, ws_ph.shape[3])
    for i in range(n):
        p = pops[i]
        cp = cpops[i]
        if lanes:
            ms = spec_lanes(ws_ph[self_i], ws_ts[self_i], p, cp, s_w, g_w, n_off, tab, rbuf, lbv)
        else:
            ms = spec_pair(wself, p, cself, cp, s_w, g_w, k_w, joint, todo, rbuf)
        ub = xs[i] + ms * (1.0 + k1 * y_cap) - k3  # max m(p, Y) <= s_Y
        if prune and ub < 0.0:
            continue
        limit = ub / k2hat if k2hat > 0.0 else np.inf
        supp = suppression(p, cp, windows, cwindows, ws_dev, ws_sums, ws_ph, ws_ts, others, s_w,
                           g_w, k_w, joint, limit, prune)  # fmt: skip
        if supp < 0.0:
            continue
        base = xs[i] + ms - k2hat * supp - k3
        # the Y term: survival needs best >= need; max m(p, Y) ≤ s_Y
        need = 0.0
        if prune and base < 0.0:
            need = -base / (ms * k1) if ms * k1 > 0.0 else np.inf
            if need > y_cap:
                continue  # cannot survive whatever Y gives
        best = 0.0
        arg = -1
        if n_y > 0 and y_known[i]:
            best = y_val[i]
            arg = y_arg[i]
        elif n_y > 0:
            spec_rows(p, yt, n_y, s_y, g_y, k_y, joint, mrow)
            for j in range(n_y):  # the first ŷ of the largest m > 0
                if mrow[j] > best:
                    best = mrow[j]
                    arg = j
        if prune and base < 0.0 and best < need:
            continue  # cannot survive; its exact value is not needed
        xi = xs[i] + ms * (1.0 + k1 * best) - k2hat * supp - k3
        newx[i] = xi
        keep[i] = xi >= 0.0
        yb[i] = arg
        ym[i] = best
    m = 0
    for i in range(n):
        if keep[i]:
            xs[m] = newx[i]
            y_best[m] = yb[i]
            y_max[m] = ym[i]
            m += 1
    return keep


@njit(cache=True)
def update_robots(rows, k2hats, optr, oidx, pops, cpops, xs, ids, count, y_known, y_arg, y_val,
                  windows, cwindows, ws_dev, ws_sums, ws_ph, ws_ts, yt, n_y, s_w, g_w, k_w, s_y,
                  g_y, k_y, k1, k3, joint):  # fmt: skip
    """`update` for every robot computing at this sample, compacting X in place.

    Args:
        rows: [c] the robots that compute; ``k2hats`` [c] their k̂2.
        optr, oidx: robot ``rows[i]``'s others are ``oidx[optr[i]:optr[i + 1]]`` (rows
            of ``windows``, increasing).
        pops, cpops, xs, ids, count, y_known, y_arg, y_val: the channel's X of every
            robot ([R, cap, …]); survivors are compacted to the front, their best ŷ and
            its m stored (``y_known`` set), ``count`` updated.
        windows … joint: as `update` (with pruning).
    """
    cap = xs.shape[1]
    y_best = np.empty(max(cap, 1), dtype=np.int64)
    y_max = np.empty(max(cap, 1))
    for ii in range(rows.shape[0]):
        r = rows[ii]
        n = count[r]
        others = oidx[optr[ii] : optr[ii + 1]]
        keep = update(pops[r], cpops[r], xs[r], n, windows, cwindows, ws_dev, ws_sums, ws_ph,
                      ws_ts, r, others, yt, n_y, s_w, g_w, k_w, s_y, g_y, k_y, k1, k2hats[ii], k3,
                      joint, True, y_known[r], y_arg[r], y_val[r], y_best, y_max)  # fmt: skip
        m = 0
        for i in range(n):
            if keep[i]:
                if m != i:
                    pops[r, m] = pops[r, i]
                    cpops[r, m] = cpops[r, i]
                    ids[r, m] = ids[r, i]
                m += 1
        for i in range(m):
            y_arg[r, i] = y_best[i]
            y_val[r, i] = y_max[i]
            y_known[r, i] = True
        for i in range(m, cap):
            y_known[r, i] = False
        count[r] = m


def warm_up() -> None:
    """Compile (or load from cache) every kernel on tiny inputs."""
    a = np.zeros((2, 4, 3, 4))  # [R, cap, dim, l]
    ca = prefix(a)
    w = np.zeros((2, 3, 8))
    cw = prefix(w)
    i64 = np.int64
    for joint in (True, False):
        spec_one(w[0], a[0, 0], cw[0], ca[0, 0], 1.0, 1, 0, joint, False)
        spec_bound(a[0, 0], a[0, 1], ca[0, 0], ca[0, 1], 1.0, 1, 2, joint, False)
        may_reach(a[0, 0], a[0, 1], ca[0, 0], ca[0, 1], 1.0, 1, 2, joint, 0.5)
        admit(a[0, 0], ca[0, 0], a[0], ca[0], 1, 1.0, 1, 2, 0.5, joint, False)
        admit_all(
            w.copy(), np.array([8, 8], dtype=i64), np.array([0], dtype=i64), 4, a.copy(),
            ca.copy(), np.zeros((2, 4)), np.zeros((2, 4), dtype=i64), np.zeros(2, dtype=i64),
            np.zeros(2, dtype=i64), 1.0, 1, 2, 0.5, joint, True,
        )  # fmt: skip
        spec_rows(a[0, 0], rows_layout(a[0]), 2, 1.0, 1, 2, joint, np.zeros(2))
        ws = window_set(w, cw, 4, 1)
        update_robots(
            np.array([0], dtype=i64), np.array([0.1]), np.array([0, 1], dtype=i64),
            np.array([1], dtype=i64), a.copy(), ca.copy(), np.ones((2, 4)),
            np.zeros((2, 4), dtype=i64), np.ones(2, dtype=i64), np.zeros((2, 4), dtype=np.bool_),
            np.zeros((2, 4), dtype=i64), np.zeros((2, 4)), w, cw, ws.dev, ws.sums, ws.phases,
            ws.tsums,
            rows_layout(a[0]), 1, 1.0, 1, 0, 1.0, 1, 2, 0.1, 0.1, joint,
        )  # fmt: skip
        update(
            a[0].copy(), ca[0].copy(), np.zeros(4), 1, w, cw, ws.dev, ws.sums, ws.phases, ws.tsums,
            0, np.array([1], dtype=i64),
            rows_layout(a[0]), 1, 1.0, 1, 0, 1.0, 1, 2, 0.1, 0.1, 0.1, joint, True,
            np.zeros(4, dtype=np.bool_), np.zeros(4, dtype=i64), np.zeros(4),
            np.zeros(4, dtype=i64), np.zeros(4),
        )  # fmt: skip

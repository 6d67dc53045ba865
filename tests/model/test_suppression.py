"""The batched suppression kernel gives exactly what the one-pair-at-a-time kernel gave.

`spec_pair` must equal `kernels.spec_one` bit for bit; `suppression` must return the
index-order sum of `spec_one` (or -1 only when that sum exceeds the limit); and
`update_robots` over random swarms must leave the same X (populations, x, ids) as the old
per-robot step written here with `spec_one` (Eq. (2) at order 0, the reference).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aapd_tools.model import kernels
from aapd_tools.model.suppression import lane_table, spec_lanes, spec_pair, suppression, window_set


def _swarm(seed: int, n_r: int, dim: int, l: int, big: int, cap: int):
    """Windows [R, dim, |W|] with a common trend plus noise; X of each robot near them."""
    rng = np.random.default_rng(seed)
    base = 0.5 + 0.2 * np.sin(np.linspace(0, 6, big))[None, :] * rng.uniform(0.5, 1.5, (dim, 1))
    spread = rng.uniform(0.0, 0.15)
    w = np.clip(base[None] + spread * rng.standard_normal((n_r, dim, big)), 0, 1)
    pops = np.empty((n_r, cap, dim, l))
    for r in range(n_r):
        for i in range(cap):
            o = rng.integers(0, big - l + 1)
            pops[r, i] = np.clip(w[r, :, o : o + l] + 0.1 * rng.standard_normal((dim, l)), 0, 1)
    xs = rng.uniform(-0.5, 1.5, (n_r, cap))
    return w, pops, xs


def _old_step(pops, xs, n, windows, self_i, others, s, g, k, k1, k2hat, k3, joint):
    """Eq. (2) at order 0 as the one-pair kernel computed it: survivors and their new x."""
    cw = kernels.prefix(windows)
    keep, newx = [], []
    for i in range(n):
        p, cp = pops[i], kernels.prefix(pops[i])
        ms = kernels.spec_one(windows[self_i], p, cw[self_i], cp, s, g, k, joint, False)
        supp = 0.0
        for j in others:
            supp += kernels.spec_one(windows[j], p, cw[j], cp, s, g, k, joint, False)
        xi = xs[i] + ms * (1.0 + k1 * 0.0) - k2hat * supp - k3
        if xi >= 0.0:
            keep.append(i)
            newx.append(xi)
    return keep, newx


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**31),
    st.sampled_from([1, 3]),
    st.integers(3, 8),
    st.integers(1, 4),
    st.integers(0, 3),
    st.floats(0.2, 6.0),
    st.booleans(),
)
def test_spec_pair_and_unpruned_sum_are_spec_one_bit_for_bit(seed, dim, l, g, k, s, joint):
    w, pops, _ = _swarm(seed, 6, dim, l, 5 * l, 3)
    cw = kernels.prefix(w)
    n_off = (w.shape[2] - l + k) // g + 1
    todo = np.empty(n_off * dim, dtype=np.int64)
    r = np.empty(n_off * dim)
    r2, lbv = np.empty(n_off + 8), np.empty(n_off)
    ws = window_set(w, cw, l, g)
    others = np.array([0, 2, 3, 5], dtype=np.int64)
    for p in pops[1]:
        cp = kernels.prefix(p)
        want = [kernels.spec_one(w[j], p, cw[j], cp, s, g, k, joint, False) for j in range(6)]
        got = [spec_pair(w[j], p, cw[j], cp, s, g, k, joint, todo, r) for j in range(6)]
        assert got == want  # exact
        if joint and k == 0:  # every offset a full overlap: the SIMD-lane kernel too
            tab = lane_table(l, g, ws.phases.shape[3])
            lanes = [spec_lanes(ws.phases[j], ws.tsums[j], p, cp, s, g, n_off, tab, r2, lbv)
                     for j in range(6)]  # fmt: skip
            assert lanes == want
        total = 0.0
        for j in others:
            total += want[j]
        got_sum = suppression(p, cp, w, cw, ws.dev, ws.sums, ws.phases, ws.tsums, others, s, g,
                              k, joint, np.inf, False)  # fmt: skip
        assert got_sum == total
        for frac in (0.3, 0.9, 1.0, 1.1, 3.0):
            limit = total * frac
            pruned = suppression(p, cp, w, cw, ws.dev, ws.sums, ws.phases, ws.tsums, others, s,
                                 g, k, joint, limit, True)  # fmt: skip
            if pruned < 0.0:
                assert total > limit * (1.0 - 1e-9) - 1e-9  # removed only when it must be
            else:
                assert pruned == total


def _lanes_case(seed: int, dim: int, l: int, g: int, s_per_sample: float):
    """(spec_lanes, spec_one) for a paratope of one robot against five windows."""
    w, pops, _ = _swarm(seed, 5, dim, l, 4 * l + 3 * g, 4)
    cw = kernels.prefix(w)
    s = s_per_sample * l
    ws = window_set(w, cw, l, g)
    n_off = (w.shape[2] - l) // g + 1
    tab = lane_table(l, g, ws.phases.shape[3])
    r, lbv = np.empty(n_off + 8), np.empty(n_off)
    out = []
    for p in pops[0]:
        cp = kernels.prefix(p)
        for j in range(5):
            want = kernels.spec_one(w[j], p, cw[j], cp, s, g, 0, True, False)
            got = spec_lanes(ws.phases[j], ws.tsums[j], p, cp, s, g, n_off, tab, r, lbv)
            out.append((got, want))
    return out


@settings(max_examples=80, deadline=None)
@given(
    st.integers(0, 2**31),
    st.sampled_from([1, 2, 3]),
    st.integers(1, 41),
    st.integers(1, 7),
    st.floats(0.02, 1.0),
)
def test_spec_lanes_is_spec_one_bit_for_bit(seed, dim, l, g, s_per_sample):
    """The SIMD-lane kernel (joint, k = 0): every offset's G, the sum-bound skip, the early
    exit and the ten-sample passes with their remainder (l from 1 to 41)."""
    for got, want in _lanes_case(seed, dim, l, g, s_per_sample):
        assert got == want  # exact


def test_spec_lanes_sees_both_zero_and_positive_matches():
    """The paper's shape (l = 30, g = 5, three dimensions) over thresholds from tight to
    loose: equal to spec_one, with matches that score 0 and matches that score > 0."""
    vals = []
    for seed, s_per in enumerate((0.02, 0.05, 0.1, 0.2)):
        vals += _lanes_case(seed, 3, 30, 5, s_per)
    assert all(got == want for got, want in vals)
    assert any(w == 0.0 for _, w in vals) and any(w > 0.0 for _, w in vals)


@pytest.mark.parametrize(
    ("seed", "dim", "joint", "k", "l"),
    [(1, 3, True, 0, 6), (2, 3, False, 0, 6), (3, 1, True, 0, 6), (4, 3, True, 2, 6),
     (5, 1, False, 1, 6), (6, 3, True, 0, 23), (7, 1, True, 0, 30)],
)  # fmt: skip
def test_update_robots_equals_the_one_pair_kernel_on_random_swarms(seed, dim, joint, k, l):
    n_r, big, cap, g = 24, 6 * l, 12, 2
    s = 3.0 * l / 6
    w, pops, xs = _swarm(seed, n_r, dim, l, big, cap)
    cw = kernels.prefix(w)
    rng = np.random.default_rng(seed + 100)
    count = rng.integers(0, cap + 1, n_r).astype(np.int64)
    rows = np.flatnonzero(rng.random(n_r) < 0.7).astype(np.int64)
    others = [np.array([j for j in range(n_r) if j != r], dtype=np.int64) for r in rows]
    optr = np.zeros(rows.size + 1, dtype=np.int64)
    np.cumsum([o.size for o in others], out=optr[1:])
    oidx = np.concatenate(others)
    k1, k2, k3 = 0.24, 0.1, 0.4
    k2hats = k2 * 9.0 / np.diff(optr).astype(float)
    ids = np.tile(np.arange(cap, dtype=np.int64), (n_r, 1))
    want = {}
    for ii, r in enumerate(rows):
        want[int(r)] = _old_step(pops[r], xs[r], int(count[r]), w, int(r), others[ii],
                                 s, g, k, k1, float(k2hats[ii]), k3, joint)  # fmt: skip
    p2, x2, c2 = pops.copy(), xs.copy(), count.copy()
    ws = window_set(w, cw, l, g)
    yk = np.zeros((n_r, cap), dtype=np.bool_)
    ya = np.zeros((n_r, cap), dtype=np.int64)
    yv = np.zeros((n_r, cap))
    yt = kernels.rows_layout(np.zeros((1, dim, l)))
    kernels.update_robots(rows, k2hats, optr, oidx, p2, kernels.prefix(pops), x2, ids, c2, yk,
                          ya, yv, w, cw, ws.dev, ws.sums, ws.phases, ws.tsums, yt, 0, s, g, k, 1.0,
                          1, 0, k1, k3, joint)  # fmt: skip
    removed = kept = 0
    for r in range(n_r):
        if r not in want:
            assert c2[r] == count[r] and np.array_equal(x2[r], xs[r])
            continue
        keep, newx = want[r]
        assert c2[r] == len(keep)
        assert ids[r, : len(keep)].tolist() == keep
        assert x2[r, : len(keep)].tolist() == newx  # exact
        assert np.array_equal(p2[r, : len(keep)], pops[r, keep])
        kept += len(keep)
        removed += int(count[r]) - len(keep)
    assert kept > 0 and removed > 0  # both outcomes exercised

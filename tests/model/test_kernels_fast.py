"""The fast kernel paths give exactly what the plain ones give (speed only, same results).

`spec_rows` (one paratope against every ŷ in SIMD lanes) must equal `spec_one` bit for
bit, `may_reach` must never rule out a pair that reaches the target, `admit` must agree
with the scalar reference, and an order-1 pass (Y term cached per population) must match
the numpy reference engine.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from synth import synthetic_table

from aapd_tools.model import kernels
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.matching import specificity
from aapd_tools.model.repertoire import build_repertoire

unit = st.floats(0.0, 1.0, allow_nan=False, width=64)
params = st.tuples(st.floats(0.1, 6.0), st.integers(1, 4), st.integers(0, 5))


@st.composite
def one_vs_many(draw):
    """A [dim, L_A] and n ≥ 1 rows [n, dim, L_B] with L_A ≥ L_B, near A or not."""
    dim = draw(st.integers(1, 3))
    lb = draw(st.integers(1, 10))
    la = lb + draw(st.integers(0, 6))
    n = draw(st.integers(1, 7))
    a = draw(arrays(np.float64, (dim, la), elements=unit))
    noise = draw(arrays(np.float64, (n, dim, lb), elements=st.floats(-0.1, 0.1, width=64)))
    far = draw(arrays(np.float64, (n, dim, lb), elements=unit))
    mix = draw(arrays(np.bool_, (n, 1, 1)))
    b = np.where(mix, far, np.clip(a[None, :, :lb] + noise, 0.0, 1.0))
    return a, b


@settings(max_examples=80, deadline=None)
@given(one_vs_many(), params, st.booleans())
def test_spec_rows_is_spec_one_bit_for_bit(ab, prm, joint):
    a, b = ab
    s, g, k = prm
    out = np.full(b.shape[0] + 2, -1.0)
    kernels.spec_rows(a, kernels.rows_layout(b), b.shape[0], s, g, k, joint, out)
    ca = kernels.prefix(a)
    want = [kernels.spec_one(a, q, ca, kernels.prefix(q), s, g, k, joint, False) for q in b]
    assert out[: b.shape[0]].tolist() == want  # exact, not approximate
    assert (out[b.shape[0] :] == -1.0).all()  # writes only the first n


@settings(max_examples=80, deadline=None)
@given(one_vs_many(), params, st.booleans(), st.floats(0.0, 1.0))
def test_may_reach_never_rules_out_a_pair_that_reaches(ab, prm, joint, frac):
    a, b = ab
    s, g, k = prm
    ca = kernels.prefix(a)
    for q in b:
        m = specificity(a, q, s=s, g=g, k=k, joint=joint)
        cq = kernels.prefix(q)
        for target in (m, m * frac, m + 1e-6):
            if m >= target:
                assert kernels.may_reach(a, q, ca, cq, s, g, k, joint, target)
        if not kernels.may_reach(a, q, ca, cq, s, g, k, joint, s * frac):
            assert m < s * frac


@settings(max_examples=60, deadline=None)
@given(one_vs_many(), st.floats(0.1, 3.0), st.booleans(), st.booleans(), st.floats(0.3, 1.0))
def test_admit_equals_the_scalar_u_test(ab, s, joint, use_max, ufrac):
    a, b = ab
    a = a[:, : b.shape[2]].copy()  # the u test compares equally long paratopes
    u = s * ufrac
    reduce = "max" if use_max else "mean"
    want = not any(specificity(a, q, s=s, g=1, k=3, joint=joint, reduce=reduce) > u for q in b)
    got = kernels.admit(a, kernels.prefix(a), b, kernels.prefix(b), b.shape[0], s, 1, 3, u,
                        joint, use_max)  # fmt: skip
    assert got == want


@pytest.mark.parametrize("matching", ["joint", "per-dimension"])
def test_order_one_pass_matches_the_numpy_engine(matching):
    cfg = ModelConfig(matching=matching)
    train = [synthetic_table(6, 200.0, seed=s, fault_at_s=30.0) for s in (11, 12)]
    cands = [c for i, t in enumerate(train) for c in run_detection(t, cfg, run=f"a{i}").candidates]
    dims = {"motor": ("v", "omega", "power"), "sensor": ("gamma",)}
    y = build_repertoire(cands, order=1, config=cfg, channels=("motor", "sensor"), dims=dims)
    assert y.size("motor") >= 3 and y.size("sensor") >= 1
    table = synthetic_table(6, 250.0, seed=13, fault_at_s=40.0)
    fast = run_detection(table, cfg, y)
    ref = run_detection(table, cfg, y, engine="numpy")
    pd.testing.assert_frame_equal(fast.timeline, ref.timeline, rtol=1e-10)
    assert fast.timeline["detected"].any()
    above = [(c.t_ns, c.robot, a) for c in fast.computations for a in c.above]
    above_ref = [(c.t_ns, c.robot, a) for c in ref.computations for a in c.above]
    assert len(above) == len(above_ref) > 0
    assert any(a.y_best >= 0 and a.y_max > 0 for _, _, a in above)  # Y is used
    for (t1, r1, a1), (t2, r2, a2) in zip(above, above_ref, strict=True):
        assert (t1, r1, a1.population_id, a1.y_best) == (t2, r2, a2.population_id, a2.y_best)
        assert a1.y_max == pytest.approx(a2.y_max, abs=1e-12)
        assert a1.x == pytest.approx(a2.x, rel=1e-10)
    # a population that survives several computations keeps its (cached) best ŷ
    seen: dict[tuple[str, str, int], tuple[int, float]] = {}
    repeats = 0
    for c in fast.computations:
        for a in c.above:
            key = (c.robot, c.channel, a.population_id)
            if key in seen:
                assert seen[key] == (a.y_best, a.y_max)
                repeats += 1
            seen[key] = (a.y_best, a.y_max)
    assert repeats > 0

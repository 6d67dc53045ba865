"""The earliness limit: a held-out plain recomputation, hand cases, properties, the JSON."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synth import timeline_case

from aapd_tools.model.earliness import LIMIT_DELTAS, curve_key, ideal_psi_t
from aapd_tools.model.metrics import MetricsConfig, compute_metrics, earliness_limit, summarise
from aapd_tools.report.synthetic import synthetic_timeline

# -- an independent, plain implementation (loops over groups, no shared code) ----------


def _plain_ideal(g: pd.DataFrame, delta: float, d0: float, count_from) -> float | None:
    """Ψ_T of the ideal detector on one (run, robot, channel) group, or None if undefined.

    Straight from the definition: fire at the first computed row with d_true ≤ δ, stay on;
    count from the first computed row (or every row); faulty where d_true ≤ d0.
    """
    g = g.sort_values("t_ns")
    comp = g["computed"].to_numpy(dtype=bool)
    sev = g["d_true"].to_numpy(dtype=float, na_value=np.nan)
    i = np.arange(len(g))
    start = 0 if count_from == 0 else (int(np.argmax(comp)) if comp.any() else len(g))
    fires = np.flatnonzero(comp & (sev <= delta))
    on = i >= fires[0] if len(fires) else np.zeros(len(g), bool)
    faulty = (i >= start) & (sev <= d0)
    return None if faulty.sum() == 0 else float((faulty & on).sum() / faulty.sum())


def _plain_summary(tl: pd.DataFrame, d0: float = 0.75, count_from="first-computation"):
    """{channel: (psi_t_limit, {δ key: median ideal Ψ_T})}, group by group."""
    out = {}
    for ch in ("motor", "sensor"):
        sub = tl[tl["channel"].astype(str) == ch]
        if len(sub) == 0:
            continue
        groups = [g for _, g in sub.groupby(["run", "robot"], observed=True)]
        deltas = []
        for g in groups:
            g = g.sort_values("t_ns")
            comp = g["computed"].to_numpy()
            first = np.argmax(comp) if comp.any() else len(g)
            counted = np.arange(len(g)) >= (0 if count_from == 0 else first)
            on = g["onset"].to_numpy() & counted
            d = g["d_true"].to_numpy(dtype=float)
            deltas += [v for v in d[on] if v <= d0]
        dtp = float(np.median(deltas)) if deltas else math.nan

        def median_at(delta, groups=groups):
            vals = [_plain_ideal(g, delta, d0, count_from) for g in groups]
            vals = [v for v in vals if v is not None]
            return float(np.median(vals)) if vals else math.nan

        limit = median_at(dtp) if math.isfinite(dtp) else math.nan
        out[ch] = (limit, {curve_key(d): median_at(d) for d in LIMIT_DELTAS})
    return out


def _agree(a: float, b: float, tol: float = 0.02) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol


@pytest.fixture(scope="module")
def simulated() -> pd.DataFrame:
    """AAPD order 0 on two seeded single-degrading runs per channel (held-out seed 9101)."""
    from aapd_tools.model.config import ModelConfig, ModelWarning
    from aapd_tools.model.detect import run_detection
    from aapd_tools.sim import simulate

    parts = []
    for ch in ("motor", "sensor"):
        res = simulate("single-degrading", seed=9101, replicates=2, overrides={"channel": ch})
        for k, r in enumerate(res):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ModelWarning)
                det = run_detection(r.telemetry, ModelConfig(), None, (ch,), f"{ch}/r{k}")
            parts.append(det.timeline)
    tl = pd.concat(parts, ignore_index=True)
    for c in ("run", "robot", "channel", "diagnosis"):
        tl[c] = tl[c].astype(str).astype("category") if c != "diagnosis" else tl[c]
    tl["diagnosis"] = pd.Categorical(tl["diagnosis"].astype(object))
    return tl


@pytest.mark.parametrize("count_from", ["first-computation", 0])
def test_held_out_plain_recomputation_agrees(simulated, count_from):
    cfg = MetricsConfig(count_from=count_from)
    got = earliness_limit(simulated, cfg)
    want = _plain_summary(simulated, count_from=count_from)
    assert set(got) == set(want) == {"motor", "sensor"}
    for ch, (limit, curve) in want.items():
        assert math.isfinite(limit), "R1 is caught in these runs"
        assert _agree(got[ch]["psi_t_limit"], limit), (ch, got[ch]["psi_t_limit"], limit)
        assert set(got[ch]["psi_t_limit_curve"]) == set(curve)
        for k, v in curve.items():
            assert _agree(got[ch]["psi_t_limit_curve"][k], v), (ch, k)
        # a wearing robot: the frontier rises with δ, and the ideal at d0 catches nearly all
        ys = [got[ch]["psi_t_limit_curve"][curve_key(d)] for d in LIMIT_DELTAS]
        assert all(a >= b - 1e-12 for a, b in itertools.pairwise(ys))
        assert ys[0] > 0.8


def test_hand_computed_ramp():
    # d_true falls 1.0 -> 0.0 over 100 samples; computations at 0, 10, 20, ...
    t = 100
    d = np.linspace(1.0, 0.0, t)
    tl = synthetic_timeline(
        {"sensor": np.zeros((1, 1, t), bool)},
        d_s=d[None, None],
        first_computation=0,
        period=10,
    )
    m = compute_metrics(tl)
    faulty = np.flatnonzero(d <= 0.75)  # samples 25..99
    # δ = 0.55: first computation with d ≤ 0.55 is sample 50 (d = 0.4949...)
    want = np.sum(faulty >= 50) / len(faulty)
    got = ideal_psi_t(m.rows, m.limit, [0.55, 0.75, 0.09, -1.0])[0]
    assert got[0] == pytest.approx(want)
    assert got[1] == pytest.approx(np.sum(faulty >= 30) / len(faulty))
    assert got[2] == 0.0  # the last computation (sample 90) has d = 0.0909 > 0.09
    assert got[3] == 0.0
    s = m.summary["sensor"]
    assert math.isnan(s["psi_t_limit"])  # a silent detector has no δ_TP
    assert s["psi_t_limit_curve"]["0.55"] == pytest.approx(want)
    assert s["n"]["psi_t_limit"] == 0


def test_the_ideal_detector_itself_sits_on_the_frontier():
    # a detector that behaves exactly like the ideal at δ = 0.5 scores its limit
    rng = np.random.default_rng(3)
    t, n_rob = 400, 5
    rates = rng.uniform(0.001, 0.004, n_rob)
    d = np.clip(0.95 - rates[:, None] * np.arange(t)[None, :], 0, 1)[None]  # [1, rob, t]
    k = np.arange(t)
    comp = (k >= 20) & ((k - 20) % 20 == 0)
    fire = np.array([k[comp & (row <= 0.5)][0] if (comp & (row <= 0.5)).any() else t
                     for row in d[0]])  # fmt: skip
    det = (k[None, :] >= fire[:, None])[None]
    tl = synthetic_timeline(
        {"motor": det}, d_l=d, d_r=np.ones_like(d), first_computation=20, period=20, hold=False
    )
    m = compute_metrics(tl)
    ideal = ideal_psi_t(m.rows, m.limit, [0.5])[:, 0]
    np.testing.assert_allclose(ideal, m.rows["psi_t"].to_numpy(dtype=float))
    s = m.summary["motor"]
    assert s["psi_t_limit"] == pytest.approx(s["psi_t"], abs=1e-12)
    assert s["delta_tp"] <= 0.5


@settings(max_examples=25, deadline=None)
@given(timeline_case(), st.sampled_from(["first-computation", 0]))
def test_matches_the_plain_loops_on_any_table(case, count_from):
    sev, det, first, period, d0 = case
    tl = synthetic_timeline(
        {"motor": det, "sensor": det}, d_l=sev, d_r=sev, d_s=sev,
        first_computation=first, period=period,
    )  # fmt: skip
    m = compute_metrics(tl, d0=d0, count_from=count_from)
    want = _plain_summary(tl, d0=d0, count_from=count_from)
    for ch, (limit, curve) in want.items():
        s = m.summary[ch]
        assert _agree(s["psi_t_limit"], limit, 1e-9)
        for key, v in curve.items():
            assert _agree(s["psi_t_limit_curve"][key], v, 1e-9)
    ideal = ideal_psi_t(m.rows, m.limit, LIMIT_DELTAS)
    defined = m.rows["psi_t"].notna().to_numpy()
    assert np.isnan(ideal[~defined]).all()
    v = ideal[defined]
    assert ((v >= 0) & (v <= 1)).all()
    assert (np.diff(v, axis=1) <= 1e-12).all()  # LIMIT_DELTAS fall, so Ψ_T does too


def test_subsets_and_tags_use_their_own_rows():
    # two runs: one wears fast (ideal high at 0.5), one slowly (ideal low): a subset of
    # rows reads its own limit, tagged copies match by tag
    t = 300
    k = np.arange(t)
    d = np.stack([np.clip(0.9 - 0.01 * k, 0, 1), np.clip(0.9 - 0.0025 * k, 0, 1)])[:, None]
    tl = synthetic_timeline({"sensor": np.zeros_like(d, bool)}, d_s=d, first_computation=0,
                            period=10)  # fmt: skip
    m = compute_metrics(tl)
    per_row = ideal_psi_t(m.rows, m.limit, [0.5])[:, 0]
    assert per_row[0] > per_row[1] > 0
    for i in (0, 1):
        rows = m.rows.iloc[[i]]
        lim = m.limit[m.limit["run"] == rows["run"].iloc[0]]
        s = summarise(rows, m.onsets.iloc[:0], MetricsConfig(), lim)["sensor"]
        assert s["psi_t_limit_curve"]["0.50"] == pytest.approx(per_row[i])
    a, b = m.rows.assign(file="a"), m.rows.assign(file="b")
    la, lb = m.limit.assign(file="a"), m.limit.iloc[:0].assign(file="b")  # b: no profile rows
    both = ideal_psi_t(pd.concat([a, b]), pd.concat([la, lb]), [0.5])[:, 0]
    np.testing.assert_allclose(both, [*per_row, 0.0, 0.0])


def test_without_a_profile_the_limit_is_undefined_and_json_is_clean():
    import json

    from aapd_tools.model.metrics import jsonable

    d = np.r_[np.ones(30), np.full(30, 0.5)]
    tl = synthetic_timeline({"motor": (d < 1)[None, None]}, d_l=d[None, None],
                            d_r=np.ones((1, 1, 60)), first_computation=0, period=10)  # fmt: skip
    m = compute_metrics(tl)
    s = summarise(m.rows, m.onsets, MetricsConfig())["motor"]
    assert math.isnan(s["psi_t_limit"])
    assert all(math.isnan(v) for v in s["psi_t_limit_curve"].values())
    doc = json.loads(json.dumps(m.to_json(), allow_nan=False))
    got = doc["summary"]["motor"]
    assert got["psi_t_limit"] == pytest.approx(1.0)  # fires at sample 30, faulty from 30
    assert list(got["psi_t_limit_curve"]) == [f"{d:.2f}" for d in LIMIT_DELTAS]
    assert json.dumps(jsonable(s), allow_nan=False)

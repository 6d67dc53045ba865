"""Metrics on synthetic timelines: hand-computed numbers, properties, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synth import timeline_case

from aapd_tools.errors import ConfigError, TelemetryError
from aapd_tools.model.metrics import (
    MetricsConfig,
    compute_metrics,
    has_ground_truth,
    summarise,
    true_category,
)
from aapd_tools.report.synthetic import synthetic_timeline

T = 60  # samples per run in the small cases


def _one(values, n_run=1, n_rob=1):
    return np.broadcast_to(np.asarray(values, dtype=float), (n_run, n_rob, T)).copy()


def test_hand_computed_single_robot():
    # d_true 1 for 30 samples, then 0.5; detection (held) from sample 40 on
    d = np.r_[np.ones(30), np.full(30, 0.5)]
    raw = np.zeros(T, bool)
    raw[40:] = True
    tl = synthetic_timeline(
        {"motor": _one(raw).astype(bool)},
        d_l=_one(d),
        d_r=_one(np.ones(T)),
        first_computation=20,
        period=10,
    )
    m = compute_metrics(tl)
    row = m.rows.iloc[0]
    # counted from sample 20: healthy 20..29 (10), faulty 30..59 (30), detected 40..59 (20)
    assert row["time_s"] == pytest.approx(40 / 6)
    assert row["time_faulty_s"] == pytest.approx(30 / 6)
    assert row["psi_t"] == pytest.approx(20 / 30)
    assert row["psi_f"] == 0.0
    # F1 = 2TP / (2TP + FN + FP) = 40 / (40 + 10)
    assert row["fbeta"] == pytest.approx(0.8)
    assert row["onsets"] == 1 and row["tp_onsets"] == 1 and row["fp_onsets"] == 0
    assert row["delta_first"] == 0.5
    assert row["first_onset_s"] == pytest.approx(40 / 6, abs=1e-9)
    s = m.summary["motor"]
    assert s["psi_t"] == pytest.approx(2 / 3)
    assert s["delta_tp"] == 0.5 and s["delta_all"] == 0.5
    assert s["tp_onsets"] == 1 and s["fp_onsets"] == 0
    assert s["diagnosis"]["categories"]["left"] == 1  # d_l ≤ d0 < d_r at the onset
    # F2 weighs recall: 5·20 / (5·20 + 4·10 + 0)
    m2 = compute_metrics(tl, beta=2.0)
    assert m2.rows.iloc[0]["fbeta"] == pytest.approx(100 / 140)


def test_count_from_first_computation_vs_zero():
    # detected over the whole run (verbatim, no hold), faulty from sample 0 to 29
    d = np.r_[np.full(30, 0.5), np.ones(30)]
    tl = synthetic_timeline(
        {"sensor": np.ones((1, 1, T), bool)},
        d_s=_one(d),
        first_computation=20,
        period=20,
        hold=False,
    )
    first = compute_metrics(tl).rows.iloc[0]
    whole = compute_metrics(tl, count_from=0).rows.iloc[0]
    assert first["time_faulty_s"] == pytest.approx(10 / 6)  # samples 20..29
    assert whole["time_faulty_s"] == pytest.approx(30 / 6)
    assert first["psi_f"] == 1.0 and whole["psi_f"] == 1.0
    # the onset at sample 0 lies before the first computation: counted only from 0
    assert first["onsets"] == 0 and whole["onsets"] == 1
    assert compute_metrics(tl, count_from="0").config.count_from == 0


def test_medians_pool_and_iqr_over_robots_and_runs():
    n_run, n_rob = 2, 3
    d = np.ones((n_run, n_rob, T))
    d[:, 0, 30:] = 0.5  # robot 0 degrades in every run
    raw = np.zeros((n_run, n_rob, T), bool)
    raw[0, 0, 30:] = True  # caught in run 0 only
    raw[1, 2, 50:] = True  # a false positive in run 1
    tl = synthetic_timeline({"motor": raw}, d_l=d, d_r=d, first_computation=0, period=10)
    m = compute_metrics(tl)
    s = m.summary["motor"]
    assert s["n"]["psi_t"] == 2  # only the degrading robot's rows
    assert s["psi_t"] == pytest.approx(0.5)  # median of {1, 0}
    assert s["iqr"]["psi_t"] == [pytest.approx(0.25), pytest.approx(0.75)]
    assert s["n"]["psi_f"] == 6
    assert s["psi_f"] == 0.0
    assert s["psi_f_degrading"] == 0.0
    assert s["pooled"]["psi_t"] == pytest.approx(0.5)
    assert s["pooled"]["psi_f"] == pytest.approx(10 / (6 * 60 - 2 * 30))
    assert s["tp_onsets"] == 1 and s["fp_onsets"] == 1
    assert s["delta_tp"] == 0.5 and s["delta_all"] == pytest.approx(0.75)
    assert s["runs"] == 2 and s["robots"] == 6


def test_diagnosis_accuracy_with_and_without_false_positives():
    n_rob = 4
    d_l = np.ones((1, n_rob, T))
    d_r = np.ones((1, n_rob, T))
    d_l[0, 0], d_r[0, 0] = 0.5, 0.5  # both
    d_l[0, 1] = 0.5  # left
    d_r[0, 2] = 0.5  # right
    # robot 3 healthy: a false-positive detection
    raw = np.zeros((1, n_rob, T), bool)
    raw[..., 30:] = True
    labels = np.empty((1, n_rob, T), object)
    labels[0, 0], labels[0, 1], labels[0, 2], labels[0, 3] = (
        "both",  # correct
        "right",  # wrong
        "undiagnosed",  # not diagnosed
        "false-positive",  # correct, but an FP detection
    )
    tl = synthetic_timeline(
        {"motor": raw},
        d_l=d_l,
        d_r=d_r,
        diagnosis={"motor": labels},
        first_computation=0,
        period=10,
    )
    dg = compute_metrics(tl).summary["motor"]["diagnosis"]
    assert dg["diagnosed"] == 3 and dg["correct"] == 2
    assert dg["accuracy"] == pytest.approx(2 / 3)
    assert dg["diagnosed_without_fp"] == 2 and dg["correct_without_fp"] == 1
    assert dg["accuracy_without_fp"] == pytest.approx(0.5)
    assert dg["undiagnosed"] == 1
    assert dg["categories"] == {"both": 1, "left": 1, "right": 1, "false-positive": 1}


def test_true_category_cases():
    got = true_category(
        np.array([0.5, 0.5, 0.9, 0.9, 0.75, np.nan]),
        np.array([0.5, 0.9, 0.5, 0.9, 0.76, 0.5]),
    )
    assert list(got) == ["both", "left", "right", "false-positive", "left", None]


def test_no_ground_truth_gives_undefined_metrics_but_counts_onsets():
    raw = np.zeros((1, 2, T), bool)
    raw[0, 1, 40:] = True
    tl = synthetic_timeline({"motor": raw, "sensor": raw}, first_computation=0, period=10)
    assert not has_ground_truth(tl)
    m = compute_metrics(tl)
    assert not m.ground_truth
    assert m.rows["psi_t"].isna().all() and m.rows["psi_f"].isna().all()
    assert m.summary["motor"]["onsets"] == 1
    assert m.summary["motor"]["tp_onsets"] == 0 and m.summary["motor"]["fp_onsets"] == 0
    doc = m.to_json()
    assert doc["summary"]["sensor"]["psi_t"] is None
    json.dumps(doc, allow_nan=False)


def test_unsorted_table_gives_the_same_metrics():
    rng = np.random.default_rng(3)
    d = rng.uniform(0.3, 1.0, (2, 3, T))
    tl = synthetic_timeline(
        {"motor": d < 0.6, "sensor": d < 0.5},
        d_l=d,
        d_r=d,
        d_s=d,
        first_computation=5,
        period=7,
    )
    shuffled = tl.sample(frac=1.0, random_state=1).reset_index(drop=True)
    a, b = compute_metrics(tl), compute_metrics(shuffled)
    pd.testing.assert_frame_equal(a.rows, b.rows)
    pd.testing.assert_frame_equal(a.onsets, b.onsets)


def test_summarise_of_concatenated_rows_matches_whole():
    d = np.linspace(1, 0.2, T)[None, None, :].repeat(2, axis=1)
    tl = synthetic_timeline({"motor": d < 0.6}, d_l=d, d_r=d, first_computation=3, period=5)
    m = compute_metrics(tl)
    again = summarise(m.rows, m.onsets, m.config, m.limit)
    assert json.dumps(again, sort_keys=True, default=str) == json.dumps(
        m.summary, sort_keys=True, default=str
    )


def test_empty_timeline():
    from aapd_tools.model.timeline import empty_timeline

    m = compute_metrics(empty_timeline())
    assert m.summary == {} and len(m.rows) == 0 and not m.ground_truth


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"d0": 1.5}, "d0"),
        ({"d0": "x"}, "d0"),
        ({"beta": 0}, "beta"),
        ({"beta": math.inf}, "beta"),
        ({"count_from": "last"}, "count_from"),
        ({"count_from": 5}, "count_from"),
    ],
)
def test_bad_config(kwargs, word):
    with pytest.raises(ConfigError, match=word):
        MetricsConfig(**kwargs)


def test_bad_tables():
    with pytest.raises(TelemetryError, match="DataFrame"):
        compute_metrics([1, 2, 3])
    tl = synthetic_timeline({"motor": np.zeros((1, 1, T), bool)})
    with pytest.raises(TelemetryError, match="d_true"):
        compute_metrics(tl.drop(columns=["d_true"]))


# ---- properties -------------------------------------------------------------------


def _psi_ok(values: pd.Series) -> bool:
    v = values.to_numpy(dtype=float)
    return bool(np.all(np.isnan(v) | ((v >= 0) & (v <= 1))))


@settings(max_examples=40, deadline=None)
@given(timeline_case(), st.sampled_from(["first-computation", 0]))
def test_psi_in_unit_interval_or_undefined(case, count_from):
    sev, det, first, period, d0 = case
    tl = synthetic_timeline(
        {"motor": det, "sensor": det},
        d_l=sev,
        d_r=sev,
        d_s=sev,
        first_computation=first,
        period=period,
    )
    m = compute_metrics(tl, d0=d0, count_from=count_from)
    for name in ("psi_t", "psi_f", "fbeta"):
        assert _psi_ok(m.rows[name])
    for s in m.summary.values():
        for name in ("psi_t", "psi_f", "fbeta"):
            p = s["pooled"][name]
            assert (isinstance(p, float) and math.isnan(p)) or 0.0 <= p <= 1.0
        # a time-pooled ratio is a weighted mean of the per-row ratios
        rows = m.rows[m.rows["channel"] == "motor"]["psi_t"].dropna()
        if len(rows) and s is m.summary["motor"]:
            assert rows.min() - 1e-12 <= s["pooled"]["psi_t"] <= rows.max() + 1e-12
    assert (m.rows["tp_onsets"] + m.rows["fp_onsets"] <= m.rows["onsets"]).all()


@settings(max_examples=40, deadline=None)
@given(timeline_case(), st.sampled_from(["first-computation", 0]))
def test_oracle_detector_is_perfect(case, count_from):
    sev, _, first, period, d0 = case
    oracle = sev <= d0  # detected exactly while faulty
    tl = synthetic_timeline(
        {"motor": oracle},
        d_l=sev,
        d_r=sev,
        first_computation=first,
        period=period,
        hold=False,
    )
    m = compute_metrics(tl, d0=d0, count_from=count_from)
    r = m.rows
    faulty, healthy = r["time_faulty_s"] > 0, r["time_healthy_s"] > 0
    assert (r.loc[faulty, "psi_t"] == 1.0).all() and r.loc[~faulty, "psi_t"].isna().all()
    assert (r.loc[healthy, "psi_f"] == 0.0).all() and r.loc[~healthy, "psi_f"].isna().all()
    assert (r.loc[faulty, "fbeta"] == 1.0).all()
    s = m.summary["motor"]
    if faulty.any():
        assert s["psi_t"] == 1.0 and s["pooled"]["psi_t"] == 1.0 and s["fbeta"] == 1.0
    if healthy.any():
        assert s["psi_f"] == 0.0 and s["pooled"]["psi_f"] == 0.0
    assert s["fp_onsets"] == 0
    assert m.onsets["tp"].all() if len(m.onsets) else True


@settings(max_examples=30, deadline=None)
@given(timeline_case())
def test_silent_detector_scores_zero(case):
    sev, _, first, period, d0 = case
    never = np.zeros(sev.shape, bool)
    tl = synthetic_timeline(
        {"motor": never}, d_l=sev, d_r=sev, first_computation=first, period=period
    )
    m = compute_metrics(tl, d0=d0)
    r = m.rows
    faulty = r["time_faulty_s"] > 0
    assert (r.loc[faulty, "psi_t"] == 0.0).all()
    assert (r.loc[faulty, "fbeta"] == 0.0).all()  # F_β = 0 when there is something to find
    assert r.loc[~faulty, "fbeta"].isna().all()  # undefined when nothing to find
    assert m.summary["motor"]["onsets"] == 0


@settings(max_examples=30, deadline=None)
@given(timeline_case())
def test_time_counted_from_first_computation(case):
    sev, det, first, period, d0 = case
    tl = synthetic_timeline(
        {"motor": det}, d_l=sev, d_r=sev, first_computation=first, period=period, hold=False
    )
    m = compute_metrics(tl, d0=d0)
    n_t = sev.shape[-1]
    counted = max(n_t - first, 0)
    assert np.allclose(m.rows["time_s"], counted / 6)
    known = np.isfinite(sev[..., first:]).sum(axis=-1).reshape(-1)
    assert np.allclose(m.rows["time_faulty_s"] + m.rows["time_healthy_s"], known / 6)


def test_a_file_written_with_the_old_severity_column_reads_as_d_true(tmp_path):
    import pyarrow.parquet as pq

    from aapd_tools.model.timeline import read_timeline, write_timeline

    d = np.r_[np.ones(30), np.full(30, 0.5)]
    tl = synthetic_timeline(
        {"motor": _one(d < 1).astype(bool)}, d_l=_one(d), d_r=_one(np.ones(T)),
        first_computation=0, period=10,
    )  # fmt: skip
    path = write_timeline(tl, tmp_path / "new.parquet")
    table = pq.read_table(path)
    old = table.rename_columns(["severity" if n == "d_true" else n for n in table.column_names])
    pq.write_table(old, tmp_path / "old.parquet")
    back, _ = read_timeline(tmp_path / "old.parquet")
    pd.testing.assert_frame_equal(back, read_timeline(path)[0])
    assert compute_metrics(back).summary["motor"]["psi_t"] == 1.0

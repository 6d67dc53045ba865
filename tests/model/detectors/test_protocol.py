"""The detector protocol: budget thresholds, the decision clock, safe model files."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from aapd_tools.errors import ConfigError, ModelError
from aapd_tools.model.config import ModelWarning
from aapd_tools.model.detectors import (
    DETECTORS,
    AapdDetector,
    Detector,
    IForestDetector,
    make_detector,
    threshold_at_budget,
)
from aapd_tools.model.detectors.base import Decisions
from aapd_tools.model.detectors.store import load_detector, save_detector


def _dec(score, healthy):
    n = len(score)
    z = np.zeros(n)
    return Decisions(np.zeros(n, dtype=int), np.arange(n), np.asarray(score, float),
                     np.asarray(healthy, float), z, ("r",))  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-5, 5), st.integers(0, 300)), min_size=1, max_size=40),
    st.sampled_from([0.0, 0.01, 0.1, 0.5]),
)
def test_threshold_is_the_lowest_within_budget(pairs, budget):
    s = np.array([p[0] for p in pairs])
    h = np.array([p[1] for p in pairs], dtype=float)
    if h.sum() == 0:
        with pytest.raises(ModelError):
            threshold_at_budget([_dec(s, h)], budget)
        return
    t = threshold_at_budget([_dec(s, h)], budget)
    assert h[s > t].sum() / h.sum() <= budget + 1e-9
    lower = s[s < t] if np.isfinite(t) else s
    for c in np.unique(lower):  # any lower candidate breaks the budget
        assert h[s > c].sum() / h.sum() > budget - 1e-12


def test_every_detector_follows_the_protocol():
    for name in DETECTORS:
        det = make_detector(name)
        assert isinstance(det, Detector)
        assert det.name == name
        assert not det.fitted


@pytest.mark.parametrize(
    ("name", "params"),
    [("zscore", {"threshold": -1}), ("iforest", {"n_estimators": 0}), ("gbm", {"folds": 1}),
     ("crm", {"quantiles": [0.3]}), ("zscore", {"nope": 1}), ("nope", {})],
)  # fmt: skip
def test_bad_params_are_refused(name, params):
    with pytest.raises(ConfigError):
        make_detector(name, params)


def test_decisions_fall_on_aapds_computation_samples(h1_tables):
    t = h1_tables[0]
    a = AapdDetector().detect(t)
    with pytest.warns(ModelWarning, match="not calibrated"):
        z = make_detector("zscore").detect(t)
    for ch in ("motor", "sensor"):
        ka = a.loc[(a["channel"] == ch) & a["computed"], ["robot", "t_ns"]]
        kz = z.loc[(z["channel"] == ch) & z["computed"], ["robot", "t_ns"]]
        assert ka.astype(str).values.tolist() == kz.astype(str).values.tolist()


def test_no_look_ahead(fitted, h1_tables):
    """Decisions up to t use samples up to t only: cutting the run leaves them unchanged."""
    t = h1_tables[0]
    cut = t[t["t_ns"] < 200 * 10**9].reset_index(drop=True)
    for name, det in fitted.items():
        full, part = det.detect(t), det.detect(cut)
        keep = full["t_ns"] < 200 * 10**9
        assert (full.loc[keep, "detected"].to_numpy() == part["detected"].to_numpy()).all(), name


def test_needing_training_is_said(h1_tables):
    with pytest.raises(ModelError, match="needs training"):
        IForestDetector().detect(h1_tables[0])


@pytest.mark.parametrize("name", ["zscore", "iforest", "crm", "gbm", "aapd"])
def test_model_file_round_trip(name, fitted, training_runs, h1_tables, tmp_path):
    det = fitted.get(name) or AapdDetector().fit(training_runs)
    path = save_detector(det, tmp_path / f"{name}.model", inputs=["a", "b"])
    back = load_detector(path)
    assert back.name == name and back.training_["fingerprint"] == det.training_["fingerprint"]
    assert back.training_["inputs"] == ["a", "b"]
    t = h1_tables[1]
    assert back.detect(t).equals(det.detect(t))


class _Evil:
    def __reduce__(self):  # pragma: no cover - never called: loading is refused first
        return (print, ("pwned",))


def test_untrusted_estimator_types_are_refused(fitted, tmp_path):
    import skops.io as sio

    path = save_detector(fitted["iforest"], tmp_path / "m.model")
    bad = tmp_path / "bad.model"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item.endswith(".skops"):
                data = sio.dumps({"x": _Evil.__new__(_Evil)})
            zout.writestr(item, data)
    with pytest.raises(ModelError, match="untrusted"):
        load_detector(bad)


def test_a_pickle_is_not_a_model_file(tmp_path):
    import pickle

    p = tmp_path / "x.model"
    p.write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(ModelError, match="not a detector model file"):
        load_detector(p)


def test_a_crm_model_file_of_the_first_reading_asks_for_a_refit(fitted, tmp_path):
    """A crm saved before issue 25 holds ``conv`` (its old stop rule): refused, refit."""
    import json

    path = save_detector(fitted["crm"], tmp_path / "crm.model")
    old = tmp_path / "old.model"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(old, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item == "detector.json":
                meta = json.loads(data)
                meta["params"]["conv"] = 1e-7
                data = json.dumps(meta).encode()
            zout.writestr(item, data)
    with pytest.raises(ModelError, match="fit it again"):
        load_detector(old)

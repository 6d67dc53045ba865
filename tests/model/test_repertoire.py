"""Learned repertoires Y (build, leave-one-out, Parquet round trip, refusals) and labels."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from helpers import aapd_timeline
from synth import synthetic_table

from aapd_tools.errors import ModelError, OutputError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.diagnosis import label_from_log, label_from_truth, read_maintenance_log
from aapd_tools.model.repertoire import Candidate, Repertoire, build_repertoire, leave_one_out
from aapd_tools.model.training import gather_candidates, train_repertoire

DIMS = {"motor": ("v", "omega", "power"), "sensor": ("gamma",)}
CFG = ModelConfig()


def _cand(run, i, p, d=(0.5, 0.9, 1.0), channel="motor"):
    return Candidate(run, "tb3_0", channel, i * 10**9, i, 1.5, p, *d)


@pytest.fixture(scope="module")
def order0():
    tabs = [synthetic_table(6, 150.0, seed=s, fault_at_s=30.0) for s in (1, 2)]
    return tabs, [c for i, t in enumerate(tabs) for c in run_detection(t, run=f"r{i}").candidates]


def test_u_test_and_leave_one_out():
    rng = np.random.default_rng(0)
    base = 0.5 + 0.01 * rng.standard_normal((3, 30))
    far = np.clip(base + 0.4, 0, 1)
    cands = [_cand("a", 0, base), _cand("a", 1, base.copy()), _cand("b", 2, far)]
    y = build_repertoire(cands, order=1, config=CFG, channels=("motor",), dims=DIMS)
    assert y.size("motor") == 2  # the copy of `base` is refused (m = s > u)
    assert list(y.labels("motor")) == ["left", "left"]
    loo = leave_one_out(cands, ["a", "b"], order=1, config=CFG, channels=("motor",), dims=DIMS)
    assert loo["a"].size("motor") == 1 and set(loo["a"].info["motor"]["source_run"]) == {"b"}
    assert loo["b"].size("motor") == 1 and set(loo["b"].info["motor"]["source_run"]) == {"a"}
    with pytest.raises(ModelError):
        build_repertoire(cands, order=0, config=CFG, channels=("motor",), dims=DIMS)


def test_candidates_once_per_population_with_truth(order0):
    _, cands = order0
    ids = [(c.run, c.robot, c.channel, c.population_id) for c in cands]
    assert len(ids) == len(set(ids)) and cands
    assert all(c.x > CFG.F for c in cands)
    assert all(c.d_l == pytest.approx(0.3) for c in cands if c.channel == "motor")


def test_round_trip_and_refusals(order0, tmp_path):
    tabs, cands = order0
    y = build_repertoire(cands, order=1, config=CFG, channels=("motor", "sensor"), dims=DIMS)
    path = y.save(tmp_path / "y1.parquet")
    back = Repertoire.load(path)
    assert back.order == 1 and back.channels == ("motor", "sensor")
    for ch in back.channels:
        np.testing.assert_array_equal(back.paratopes[ch], y.paratopes[ch])
        assert list(back.labels(ch)) == list(y.labels(ch))
        np.testing.assert_array_equal(
            back.info[ch]["source_t_ns"].to_numpy(), y.info[ch]["source_t_ns"].to_numpy()
        )
    # a first-order run with it: the degrading robot's detections get a diagnosis
    tl = aapd_timeline(tabs[0], repertoire=back, run="r0")
    reference = aapd_timeline(tabs[0], repertoire=back, run="r0", engine="numpy")
    pd.testing.assert_frame_equal(tl, reference)
    diag = set(tl.loc[tl.onset & (tl.channel == "motor"), "diagnosis"].astype(str))
    assert diag and diag <= {"both", "left", "right", "false-positive", "undiagnosed"}
    with pytest.raises(OutputError, match="exists"):
        y.save(path)
    # refusals, with the reason
    motor_only = build_repertoire(cands, order=1, config=CFG, channels=("motor",), dims=DIMS)
    with pytest.raises(ModelError, match="cannot be used for sensor"):
        aapd_timeline(tabs[0], repertoire=motor_only)
    other = dataclasses.replace(back, model_version="0")
    with pytest.raises(ModelError, match="model version"):
        aapd_timeline(tabs[0], repertoire=other)
    with pytest.raises(ModelError, match="encoding"):
        aapd_timeline(tabs[0], config=ModelConfig(r_max=3.5), repertoire=back)
    no_power = synthetic_table(6, 120.0, seed=4, power=False)
    with pytest.warns(UserWarning), pytest.raises(ModelError, match="dimensions"):
        aapd_timeline(no_power, repertoire=back)
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"PAR1 nonsense")
    with pytest.raises(ModelError, match="not a readable"):
        Repertoire.load(bad)


def test_labels_from_truth():
    assert label_from_truth("motor", 0.7, 0.7, 1.0) == "both"
    assert label_from_truth("motor", 0.7, 0.8, 1.0) == "left"
    assert label_from_truth("motor", 0.8, 0.75, 1.0) == "right"
    assert label_from_truth("motor", 0.8, 0.9, 0.1) == "false-positive"
    assert label_from_truth("motor", np.nan, 0.9, 1.0) == "unlabelled"
    assert label_from_truth("sensor", 1.0, 1.0, 0.5) == "sensor"
    assert label_from_truth("sensor", 0.1, 0.1, 0.9) == "false-positive"


def test_labels_from_maintenance_log(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("robot,time_s,part\ntb3_1,400,left\ntb3_1,900,sensor\ntb3_2,100,both\n")
    recs = read_maintenance_log(log)
    assert label_from_log("motor", "tb3_1", 300.0, recs) == "left"
    assert label_from_log("motor", "tb3_1", 450.0, recs) == "false-positive"  # sensor repair
    assert label_from_log("sensor", "tb3_1", 450.0, recs) == "sensor"
    assert label_from_log("motor", "tb3_2", 150.0, recs) == "false-positive"  # before
    assert label_from_log("motor", "tb3_1", 300.0, recs, horizon_s=50) == "false-positive"
    log.write_text("robot,when,part\n")
    with pytest.raises(ModelError, match="columns"):
        read_maintenance_log(log)
    log.write_text("robot,time_s,part\ntb3_1,soon,left\n")
    with pytest.raises(ModelError, match="not a number"):
        read_maintenance_log(log)


def test_training_from_tables_equals_building_from_their_candidates(order0):
    tabs, cands = order0
    y = train_repertoire([(f"r{i}", t, CFG) for i, t in enumerate(tabs)], d0=0.7)
    want = build_repertoire(cands, order=1, config=CFG, channels=("motor", "sensor"),
                            dims=DIMS, d0=0.7)  # fmt: skip
    assert y.order == 1 and y.channels == want.channels and y.dims == want.dims
    for ch in want.channels:
        np.testing.assert_array_equal(y.paratopes[ch], want.paratopes[ch])
        pd.testing.assert_frame_equal(y.info[ch], want.info[ch])
    # tables whose motor dimensions differ cannot train one Y
    no_power = tabs[1].copy()
    no_power["power"] = np.nan
    runs = [("a", tabs[0], CFG), ("b", no_power, CFG)]
    with pytest.warns(UserWarning), pytest.raises(ModelError, match="b: motor dimensions"):
        gather_candidates(runs)

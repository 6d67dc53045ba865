"""The computation stride variant: a computation every stride samples on the latest |W|."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from helpers import aapd_timeline
from synth import synthetic_table, wide_samples

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import concat_timelines, run_detection
from aapd_tools.model.monitor import Monitor
from aapd_tools.model.stream import stream_detection
from aapd_tools.telemetry import write_table
from aapd_tools.telemetry_chunks import TelemetryChunks


def _stride(motor: int | None, sensor: int | None = None, **kw) -> ModelConfig:
    cfg = ModelConfig(**kw)
    return dataclasses.replace(
        cfg,
        motor=dataclasses.replace(cfg.motor, stride=motor),
        sensor=dataclasses.replace(cfg.sensor, stride=sensor),
    )


@pytest.fixture(scope="module")
def table():
    return synthetic_table(6, 200.0, seed=3, fault_at_s=40.0)


def test_stride_is_off_by_default_validated_and_round_trips():
    paper = ModelConfig()
    assert paper.motor.stride is None and paper.period("motor") == 300
    assert "stride" not in paper.to_dict()["motor"]
    cfg = ModelConfig.from_dict({"motor": {"stride": 30}, "sensor": {"stride": 60}})
    assert (cfg.period("motor"), cfg.period("sensor")) == (30, 60)
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.config_hash() != paper.config_hash()
    for bad in (0, -30, 301, 1.5, "30", True):
        with pytest.raises(ConfigError, match="stride"):
            ModelConfig.from_dict({"sensor": {"stride": bad}})


def test_schedule_first_at_full_window_then_every_stride(table):
    tl = run_detection(table, _stride(30, 150)).timeline
    for channel, stride in (("motor", 30), ("sensor", 150)):
        one = tl[(tl.robot == "tb3_01") & (tl.channel == channel)]
        k = np.flatnonzero(one["computed"].to_numpy())
        assert k[0] == 299 and (np.diff(k) == stride).all()
        assert k[-1] >= len(one) - stride


def test_stride_of_w_is_the_paper_and_the_engines_agree(table):
    paper = aapd_timeline(table)
    pd.testing.assert_frame_equal(aapd_timeline(table, _stride(300, 300)), paper)
    cfg = _stride(60, 30)
    a = aapd_timeline(table, cfg)
    assert not a.equals(paper)
    pd.testing.assert_frame_equal(a, aapd_timeline(table, cfg, engine="numpy"), rtol=1e-10)


def test_steps_are_scaled_by_stride_over_w_after_a_whole_first_step():
    # robot a turns at ω ≈ ω_max, b and c drive straight (the H1 case of test_monitor):
    # one paratope, m_self = s = 4, no suppression: the first computation (|W| new
    # samples) takes the paper's whole step 4 − k3, each later one (4 − k3)·stride/|W|
    n = 420
    t = np.arange(n, dtype=np.int64) * (10**9 // 6)
    omega = np.zeros((n, 3))
    omega[:, 0] = 2.7
    samples = {"v": np.full((n, 3), 0.2), "omega": omega, "power": np.full((n, 3), 0.002),
               "gamma": np.full((n, 3), 4.0)}  # fmt: skip
    whole = 4.0 - 1.2
    for stride in (30, 60):
        mon = Monitor(["a", "b", "c"], config=_stride(stride), channels=("motor",))
        out = [c for c in mon.feed(t[:400], samples_at(samples, 0, 400)) if c.robot == "a"]
        assert [c.t_ns for c in out] == [int(t[k]) for k in range(299, 400, stride)]
        assert all(c.detected for c in out)
        want = [whole + whole * stride / 300 * i for i in range(len(out))]
        np.testing.assert_allclose([c.x for c in out], want)
        assert mon.snapshot("motor").xs[0][0] == pytest.approx(want[-1])  # paper's units
        # a repaired robot's next computation is a whole step again, after a full W
        mon.repair("a")
        mon.feed(t[400:], samples_at(samples, 400, n))
        assert mon.next_computation("motor").due_in[0] == 300 - (n - 400)


def samples_at(samples, lo, hi):
    return {c: v[lo:hi] for c, v in samples.items()}


def test_streamed_stride_equals_in_memory(table, tmp_path):
    cfg = _stride(30, 90)
    ref = run_detection(table, cfg, candidates=False, run="r").timeline
    assert ref["onset"].any()
    path = write_table(table, tmp_path / "r.parquet")
    pieces: list[pd.DataFrame] = []
    with TelemetryChunks.open(path, chunk_samples=417) as src:
        stream_detection(src, pieces.append, cfg, run="r")
    pd.testing.assert_frame_equal(concat_timelines(pieces), ref)


def test_repair_waits_for_a_full_window_again(table):
    robots = sorted(table["robot"].astype(str).unique())
    mon = Monitor(robots, config=_stride(30), channels=("motor",))
    t, wide = wide_samples(table, robots)
    mon.feed(t[:400], {c: v[:400] for c, v in wide.items()})
    mon.repair(robots[2])
    nxt = mon.next_computation("motor")
    # the others computed at 299, 329, …, 389: 20 samples to the next; the repaired
    # robot needs a full W again
    assert nxt.due_in[2] == 300 and nxt.due_in[0] == 20
    out = mon.feed(t[400:720], {c: v[400:720] for c, v in wide.items()})
    k = [int(np.searchsorted(t, c.t_ns)) for c in out if c.robot == robots[2]]
    assert k == [699]

"""The Monitor and the offline pass: schedule, dynamics, engines, online = offline."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import aapd_timeline
from synth import synthetic_table, wide_samples

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import concat_timelines, run_detection
from aapd_tools.model.matching import specificity
from aapd_tools.model.monitor import Monitor
from aapd_tools.model.paratopes import normalise
from aapd_tools.model.timeline import validate_timeline


@pytest.fixture(scope="module")
def table():
    return synthetic_table(6, 200.0, seed=3, fault_at_s=40.0)


def test_schedule_first_computation_at_full_window_then_every_window(table):
    res = run_detection(table)
    tl = res.timeline
    validate_timeline(tl)
    one = tl[(tl.robot == "tb3_01") & (tl.channel == "motor")]
    k = np.flatnonzero(one["computed"].to_numpy())
    assert list(k) == [299, 599, 899, 1199]  # every 50 s on the 6 Hz grid (200 s run)
    assert not one["detected"].iloc[:299].any() and (one["n_populations"].iloc[:299] == 0).all()
    # state holds between computations
    det = one["detected"].to_numpy()
    assert (det[299:599] == det[299]).all()
    # the degrading robot is caught, the healthy ones are not
    caught = tl[tl.detected].groupby("robot", observed=True).size()
    assert set(caught.index.astype(str)) == {"tb3_00"}
    onsets = tl[tl.onset]
    assert (onsets["computed"]).all() and len(onsets) >= 1
    assert (tl.loc[tl.detected, "x"] > 1.0).all() and (
        tl.loc[tl.detected, "population_id"] >= 0
    ).all()
    assert set(onsets["diagnosis"].astype(str)) <= {"undiagnosed", "sensor"}
    # ground truth copied, d_true = min(d_l, d_r) for motor, d_s for sensor
    assert np.allclose(
        tl["d_true"], np.where(tl.channel == "motor", np.fmin(tl.d_l, tl.d_r), tl.d_s)
    )


def test_numpy_reference_engine_gives_the_same_timeline(table):
    a = aapd_timeline(table)
    b = aapd_timeline(table, engine="numpy")
    pd.testing.assert_frame_equal(a, b, rtol=1e-10)


def test_joint_reading_detects_a_flat_omega_the_printed_reading_suppresses():
    # robot a matches the others in v and ΔP, not in ω (docs/design.md §5, the H1 case)
    n = 300
    t = np.arange(n, dtype=np.int64) * (10**9 // 6)
    omega = np.zeros((n, 3))
    omega[:, 0] = 2.7  # ≈ ω_max: normalised 0.99 against 0.5
    samples = {
        "v": np.full((n, 3), 0.2),
        "omega": omega,
        "power": np.full((n, 3), 0.002),
        "gamma": np.full((n, 3), 4.0),
    }
    for matching, caught in (("joint", True), ("per-dimension", False)):
        mon = Monitor(["a", "b", "c"], config=ModelConfig(matching=matching))
        out = mon.feed(t, samples)
        motor_a = next(c for c in out if c.robot == "a" and c.channel == "motor")
        assert motor_a.detected is caught
        if caught:  # one paratope, m_self = s = 4, no suppression: x = 4 - k3
            assert motor_a.x == pytest.approx(4.0 - 1.2)


def test_step_equals_feed_and_dynamics_by_hand(table):
    robots = sorted(table["robot"].astype(str).unique())
    t, wide = wide_samples(table, robots, moving=True)
    cfg = ModelConfig()
    fed = Monitor(robots).feed(t, wide)
    stepped = Monitor(robots)
    comps = []
    for i in range(620):
        comps.extend(stepped.step(int(t[i]), {c: v[i] for c, v in wide.items()}))
    first = [c for c in fed if c.t_ns <= t[619]]
    assert [(c.robot, c.channel, c.n_populations, c.detected) for c in comps] == [
        (c.robot, c.channel, c.n_populations, c.detected) for c in first
    ]
    np.testing.assert_allclose([c.x for c in comps], [c.x for c in first], equal_nan=True)

    # Eq. (2) by hand for robot 1's first motor computation, from the scalar reference
    enc = np.stack(
        [normalise(c, wide[c][:300], cfg) for c in ("v", "omega", "power")], axis=0
    )  # [dim, T, robot]
    mon = Monitor(robots, channels=("motor",))
    mon.feed(t[:299], {c: v[:299] for c, v in wide.items()})
    paras = mon.snapshot("motor").paratopes[1]  # X of robot 1 before sample 299
    out = mon.feed(t[299:300], {c: v[299:300] for c, v in wide.items()})
    # the block ending at sample 299 joins X before the computation unless the u test
    # (A = the new block) finds a member with m > u
    new = enc[:, 270:300, 1]
    sim = cfg.similarity
    joins = all(specificity(new, p, s=sim.s, g=sim.g, k=sim.k, joint=True) <= cfg.u for p in paras)
    if joins:
        paras = np.concatenate([paras, new[None]])
    w = cfg.motor.window
    k2hat = cfg.motor.k2 * 9 / (len(robots) - 1)
    xs = []
    for p in paras:
        ms = specificity(p, enc[:, :, 1], s=w.s, g=w.g, k=w.k, joint=True)
        sup = sum(
            specificity(p, enc[:, :, j], s=w.s, g=w.g, k=w.k, joint=True)
            for j in range(len(robots))
            if j != 1
        )
        xs.append(ms - k2hat * sup - cfg.motor.k3)
    xs = np.array(xs)
    comp = next(c for c in out if c.robot == "tb3_01")
    assert comp.n_populations == int((xs >= 0).sum())
    after = mon.snapshot("motor")
    assert after.n_populations[1] == comp.n_populations
    np.testing.assert_allclose(np.sort(after.xs[1]), np.sort(xs[xs >= 0]))


def test_admission_u_test_drops_near_duplicates():
    robots = ["a", "b"]
    n = 600
    t = np.arange(n, dtype=np.int64) * (10**9 // 6)
    flat = {
        "v": np.full((n, 2), 0.2),
        "omega": np.zeros((n, 2)),
        "power": np.full((n, 2), 0.002),
        "gamma": np.full((n, 2), 4.0),
    }
    mon = Monitor(robots)
    mon.feed(t[:299], {c: v[:299] for c, v in flat.items()})
    # identical blocks: m(p, p) = s = 1.5 > u = 1.2 on every offset -> only the first joins
    assert list(mon.n_populations("motor")) == [1, 1]


def test_repair_clears_x_and_w(table):
    robots = sorted(table["robot"].astype(str).unique())
    t, wide = wide_samples(table, robots, moving=True)
    mon = Monitor(robots)
    mon.feed(t[:400], {c: v[:400] for c, v in wide.items()})
    assert mon.n_populations("motor")[0] > 0
    mon.repair("tb3_00", "motor")
    assert mon.n_populations("motor")[0] == 0 and mon.next_computation("motor").samples[0] == 0
    assert mon.n_populations("sensor")[0] > 0
    out = mon.feed(t[400:800], {c: v[400:800] for c, v in wide.items()})
    # the repaired robot computes again only after a full new window
    motor0 = [c for c in out if c.robot == "tb3_00" and c.channel == "motor"]
    assert [c.t_ns for c in motor0] == [t[699]]
    with pytest.raises(ModelError):
        mon.repair("nobody")


def test_too_few_robots_is_an_error():
    tab = synthetic_table(1, 60.0, seed=1, faulty=None)
    with pytest.raises(ModelError, match="at least 2 robots"):
        aapd_timeline(tab)


def test_missing_power_runs_motor_on_two_dims_with_warning():
    tab = synthetic_table(5, 120.0, seed=2, power=False)
    with pytest.warns(ModelWarning, match="power"):
        res = run_detection(tab)
    assert res.plan.dims["motor"] == ("v", "omega")
    assert set(res.timeline["channel"].astype(str)) == {"motor", "sensor"}


def test_missing_gamma_skips_sensor_and_says_why():
    tab = synthetic_table(5, 120.0, seed=2, gamma=False)
    with pytest.warns(
        ModelWarning, match="sensor channel cannot run: the input has no handshake distance"
    ):
        tl = aapd_timeline(tab)
    assert set(tl["channel"].astype(str)) == {"motor"}
    with pytest.raises(ModelError, match="sensor channel cannot run"):
        aapd_timeline(tab, channels=("sensor",))


def test_lpf_rule_defers_until_enough_robots_move(table):
    tab = table.copy()
    mov = tab["moving"].to_numpy().copy()
    robot = tab["robot"].astype(str).to_numpy()
    k = np.tile(np.arange(1200), 6)
    # only 3 others move until sample 400: the motor computation at 299 waits
    mov[(robot >= "tb3_03") & (k < 400)] = False
    tab["moving"] = mov
    tl = aapd_timeline(tab, ModelConfig(lpf=True))
    m1 = tl[(tl.robot == "tb3_01") & (tl.channel == "motor")]
    assert np.flatnonzero(m1["computed"].to_numpy())[0] == 400
    s1 = tl[(tl.robot == "tb3_01") & (tl.channel == "sensor")]
    assert np.flatnonzero(s1["computed"].to_numpy())[0] == 299  # sensor unaffected


def test_concat_keeps_categories(table):
    a = aapd_timeline(table, run="a", channels=("motor",))
    b = aapd_timeline(table, run="b", channels=("sensor",))
    both = concat_timelines([a, b])
    validate_timeline(both)
    assert len(both) == len(a) + len(b)
    assert list(both["run"].cat.categories) == ["a", "b"]


def test_a_robot_that_starts_late_keeps_its_own_schedule(table):
    robot = table["robot"].astype(str).to_numpy()
    k = np.tile(np.arange(1200), 6)
    late = table[~((robot == "tb3_05") & (k < 100))].reset_index(drop=True)
    tl = aapd_timeline(late)
    r5 = tl[(tl.robot == "tb3_05") & (tl.channel == "motor")]
    assert len(r5) == 1100
    assert list(np.flatnonzero(r5["computed"].to_numpy())) == [299, 599, 899]
    r1 = tl[(tl.robot == "tb3_01") & (tl.channel == "motor")]
    assert list(np.flatnonzero(r1["computed"].to_numpy())) == [299, 599, 899, 1199]
    # on the robots' common samples, a gap-free feed sample by sample agrees
    robots = sorted(set(robot))
    t, wide = wide_samples(late, robots, moving=True)
    present = ~np.isnan(wide["v"])
    mon = Monitor(robots)
    comps = []
    for i in range(t.size):
        comps.extend(
            mon.step(int(t[i]), {c: np.nan_to_num(v[i]) for c, v in wide.items()}, present[i])
        )
    res = run_detection(late)
    assert [(c.t_ns, c.robot, c.channel, c.n_populations) for c in comps] == [
        (c.t_ns, c.robot, c.channel, c.n_populations) for c in res.computations
    ]


def test_public_state_schedule_and_read_only_snapshot(table):
    robots = sorted(table["robot"].astype(str).unique())
    t, wide = wide_samples(table, robots, moving=True)
    mon = Monitor(robots)
    assert mon.samples_until_due() == 300
    mon.feed(t[:250], {c: v[:250] for c, v in wide.items()})
    mon.exclude("tb3_05", "sensor")
    nxt = mon.next_computation("motor")
    assert nxt.samples.tolist() == [250] * 6 and nxt.due_in.tolist() == [50] * 6
    assert mon.samples_until_due("motor") == 50
    assert not mon.next_computation("sensor").active[5]
    comps = mon.feed(t[250:300], {c: v[250:300] for c, v in wide.items()})
    assert {c.t_ns for c in comps} == {t[299]}
    assert mon.samples_until_due() == 300
    snap = mon.snapshot("motor")
    assert snap.robots == tuple(robots) and snap.dims == ("v", "omega", "power")
    assert snap.n_populations.tolist() == mon.n_populations("motor").tolist()
    assert snap.detected.tolist() == mon.detected("motor").tolist()
    for r, c in enumerate(
        sorted((c for c in comps if c.channel == "motor"), key=lambda c: c.robot)
    ):
        assert len(snap.xs[r]) == len(snap.ids[r]) == snap.paratopes[r].shape[0] == c.n_populations
        assert snap.paratopes[r].shape[1:] == (3, 30)
        if c.detected:
            assert c.population_id in snap.ids[r].tolist() and c.x == snap.xs[r].max()
    with pytest.raises(ValueError, match="read-only"):
        snap.xs[0][...] = 0.0
    with pytest.raises(ModelError, match="not monitored"):
        Monitor(robots, channels=("motor",)).snapshot("sensor")

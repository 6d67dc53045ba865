"""Odd input: late joiners, stamps out of order or repeated, NaN/inf, missing topics, gaps."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import EPOCH, battery, grid_t, odom, robot_msgs, twist, write_mcap

from aapd_tools.errors import ConfigError, IngestError
from aapd_tools.ingest import TopicMap, ingest, load_topic_map
from aapd_tools.telemetry import grid_ns, validate

ODOM = "nav_msgs/msg/Odometry"


def test_two_robots_one_late_values_and_power(tmp_path):
    msgs = robot_msgs("tb3_0", 60) + robot_msgs("tb3_1", 30, k0=24, current=-0.25, pct=55.0)
    msgs.sort(key=lambda m: m[2])
    res = ingest([write_mcap(tmp_path / "two.mcap", msgs)])
    t = res.telemetry
    validate(t)
    a, b = t[t.robot == "tb3_0"], t[t.robot == "tb3_1"]
    assert len(a) == 60 and len(b) == 30
    np.testing.assert_array_equal(b["t_ns"], grid_ns(np.arange(24, 54)))
    k = np.arange(60)
    np.testing.assert_allclose(a["x"], 0.1 * k)
    np.testing.assert_allclose(a["theta"], 0.01 * k, atol=1e-12)
    assert (a["v"] == 0.2).all() and (a["omega"] == 0.1).all()
    np.testing.assert_array_equal(a["moving"], k % 2 == 1)
    # ΔP = V (−I) / (V · Ah · 3600), with the float32 current of the message
    np.testing.assert_allclose(a["power"], 0.5 / (1.8 * 3600), rtol=1e-6)
    np.testing.assert_allclose(b["battery"], 0.55, rtol=1e-6)  # 0..100 detected
    assert any("tb3_1: joins late" in w for w in res.report.warnings)
    assert any("0..100" in w for w in res.report.warnings)
    assert res.meta == {"aapd.source": str(tmp_path / "two.mcap")}
    assert t[["gamma", "d_l", "d_r", "d_s", "state"]].isna().all().all()


def test_power_unavailable_when_current_is_zero_and_no_battery(tmp_path):
    msgs = robot_msgs("a", 12, current=0.0) + robot_msgs("b", 12, with_battery=False)
    res = ingest([write_mcap(tmp_path / "p.mcap", sorted(msgs, key=lambda m: m[2]))])
    t = res.telemetry
    assert t["power"].isna().all()
    assert t.loc[t.robot == "a", "battery"].notna().all()
    assert t.loc[t.robot == "b", "battery"].isna().all()
    assert res.report.robots["a"]["power"].startswith("unavailable")
    assert any("robot a: power unavailable" in w for w in res.report.warnings)
    assert any("robot b: no battery topic" in w for w in res.report.warnings)


def test_out_of_order_duplicates_and_nan_are_reported(tmp_path):
    msgs = robot_msgs("r", 30, with_battery=False)
    odoms = [m for m in msgs if m[1] == ODOM]
    other = [m for m in msgs if m[1] != ODOM]
    odoms[10], odoms[11] = odoms[11], odoms[10]  # out of order
    odoms.insert(20, (odoms[20][0], ODOM, odoms[20][2], odom(99.0, 0, 0, 0, 0)))  # dup, first
    odoms[5] = (odoms[5][0], ODOM, odoms[5][2], odom(np.nan, 0, 0, np.inf, 0))
    res = ingest([write_mcap(tmp_path / "odd.mcap", odoms + other)])
    t = res.telemetry
    w = " | ".join(res.report.warnings)
    assert "out of time order" in w
    assert "1 duplicate log times" in w
    assert "NaN/inf" in w
    assert len(t) == 30  # the NaN sample is held over from the previous one (age 1/6 s)
    assert t["x"].iloc[5] == pytest.approx(0.4)
    assert t["x"].iloc[20] == pytest.approx(2.0)  # the later duplicate wins
    assert (np.diff(t["t_ns"]) > 0).all()


def test_a_gap_in_odometry_leaves_rows_out(tmp_path):
    msgs = [
        m
        for m in robot_msgs("r", 60, with_battery=False)
        if not 20 <= (m[2] - EPOCH) * 6 // 10**9 < 40
    ]
    res = ingest([write_mcap(tmp_path / "gap.mcap", msgs)])
    t = res.telemetry
    # hold limit 0.5 s: three grid samples after the last message are still held
    assert len(t) == 60 - 20 + 3
    assert any("rows absent" in w for w in res.report.warnings)
    assert res.report.robots["r"]["gap_rows"] == 17


def test_bare_topics_take_the_file_stem_and_map_renames(tmp_path):
    msgs = [("/odom", ODOM, t, odom(1.0, 2.0, 0.0, 0.0, 0.0)) for t in grid_t(12)]
    msgs += [("/cmd_vel", "geometry_msgs/msg/Twist", t, twist(0.0, 0.0)) for t in grid_t(12)]
    path = write_mcap(tmp_path / "burger.mcap", msgs, compression="lz4")
    assert ingest([path]).telemetry["robot"].unique().tolist() == ["burger"]
    tmap = TopicMap(robot_ids={"burger": "tb3_9"})
    res = ingest([path], topic_map=tmap)
    assert res.telemetry["robot"].unique().tolist() == ["tb3_9"]
    assert not res.telemetry["moving"].any()


def test_no_odometry_is_an_error_naming_the_file(tmp_path):
    msgs = [
        ("/battery", "sensor_msgs/msg/BatteryState", t, battery(11.0, -1.0, 0.5)) for t in grid_t(5)
    ]
    path = write_mcap(tmp_path / "nobody.mcap", msgs)
    with pytest.raises(IngestError, match=r"nobody\.mcap: no odometry"):
        ingest([path])


def test_field_override_and_unknown_map_keys(tmp_path):
    msgs = robot_msgs("r", 12, with_battery=False)
    path = write_mcap(tmp_path / "f.mcap", msgs)
    res = ingest([path], topic_map=TopicMap(fields={"v": "pose.pose.position.x"}))
    np.testing.assert_allclose(res.telemetry["v"], res.telemetry["x"])
    res = ingest([path], topic_map=TopicMap(fields={"v": "twist.nope"}))
    assert (res.telemetry["v"] == 0.2).all()  # the default field, and a warning
    assert any("fields.v = 'twist.nope' is not a field" in w for w in res.report.warnings)
    bad = tmp_path / "bad.toml"
    for text, key in (
        ('[robots.r]\nodometry = "/odom"\n', "robots.r.odometry"),
        ('[fields]\nspeed = "a.b"\n', "fields.speed"),
        ("[resample]\ngap_s = -1\n", "resample.gap_s"),
        ("[colours]\n", "colours"),
        ("[robots\n", "not valid TOML"),
    ):
        bad.write_text(text)
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_topic_map(bad)
    good = tmp_path / "good.toml"
    good.write_text('[robots.tb3]\nodom = "/r/odom"\n[options]\nauto = false\n')
    res = ingest([path], topic_map=load_topic_map(good))
    assert res.telemetry["robot"].unique().tolist() == ["tb3"]
    assert any("moving derived from odometry" in w for w in res.report.warnings)


def test_garbage_and_missing_inputs_are_errors(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    with pytest.raises(IngestError, match=r"junk\.mcap: not a bag"):
        ingest([junk])
    with pytest.raises(IngestError, match="no such file"):
        ingest([tmp_path / "missing.bag"])
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    with pytest.raises(IngestError, match="empty_dir"):
        ingest([empty])

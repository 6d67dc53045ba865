"""Pose-only robots (v, ω from the pose) and root-level topics beside robots (issue 26)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import STORE, grid_t, odom, write_mcap

from aapd_tools.ingest import ingest
from aapd_tools.ingest.derive import twist_from_pose
from aapd_tools.model.detect import run_detection
from aapd_tools.sim.foreign import write_drones
from aapd_tools.telemetry import read_table, write_table


def _pose(x: float, y: float, z: float, yaw: float) -> object:
    t = STORE.types
    hdr = t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](0, 0), "map")
    q = t["geometry_msgs/msg/Quaternion"](0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2))
    pose = t["geometry_msgs/msg/Pose"](t["geometry_msgs/msg/Point"](x, y, z), q)
    return t["geometry_msgs/msg/PoseStamped"](hdr, pose)


def test_centred_difference_on_noisy_pose() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0, 60 * 20) * (10**9 // 20)  # 20 Hz
    x = 0.3 * t / 1e9 + rng.normal(0, 0.005, t.size)
    grid = np.arange(6, 60 * 6 - 6) * 10**9 // 6
    v, w = twist_from_pose(t, x, np.zeros(t.size), None, np.zeros(t.size), grid)
    assert abs(np.median(v) - 0.3) < 0.003 and np.std(v) < 0.015  # noise ≈ √2·σ / 1 s
    assert np.all(np.abs(w) < 1e-12)
    back = twist_from_pose(t, -x, np.zeros(t.size), None, np.zeros(t.size), grid)[0]
    assert np.median(back) < -0.29  # moving backwards: negative v


def test_climbing_drone_has_3d_speed(tmp_path: Path) -> None:
    msgs = []
    for r in ("d1", "d2"):
        for k, tn in enumerate(grid_t(600)):
            z = 1.0 + 0.1 * k / 6 if r == "d1" else 1.0
            x = 0.0 if r == "d1" else 0.2 * k / 6
            msgs.append((f"/{r}/pose", "geometry_msgs/msg/PoseStamped", tn, _pose(x, 0.0, z, 0.0)))
    res = ingest([write_mcap(tmp_path / "d.mcap", msgs)])
    t = res.telemetry
    v1 = t.loc[t["robot"] == "d1", "v"].to_numpy()
    v2 = t.loc[t["robot"] == "d2", "v"].to_numpy()
    assert abs(np.median(v1) - 0.1) < 1e-6 and abs(np.median(v2) - 0.2) < 1e-6
    assert any("v and omega derived from the pose /d1/pose" in w for w in res.report.warnings)
    z1 = t.loc[t["robot"] == "d1", "z"].to_numpy()
    np.testing.assert_allclose(z1[:3], [1.0, 1.0 + 0.1 / 6, 1.0 + 0.2 / 6])  # z kept
    out = tmp_path / "d.parquet"
    write_table(t, out)
    assert "z" in read_table(out)[0].columns


def test_pose_only_swarm_slow_drone_found(tmp_path: Path) -> None:
    bag = write_drones(tmp_path / "drones.mcap", n_robots=6, duration_s=600.0, slow=3,
                       fault_s=240.0, seed=11)  # fmt: skip
    table = ingest([bag]).telemetry
    assert sorted(set(table["robot"].astype(str))) == [f"drone_{i}" for i in range(1, 7)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tl = run_detection(table, None, None, ["motor"], candidates=False).timeline
    slow = tl[tl["robot"] == "drone_4"]
    assert slow.loc[slow["t_ns"] > 240e9, "detected"].any()
    assert not slow.loc[slow["t_ns"] < 240e9, "detected"].any()
    healthy = tl[tl["robot"] != "drone_4"].groupby("robot", observed=True)["detected"].mean()
    assert (healthy <= 0.02).all(), healthy.to_dict()


@pytest.mark.parametrize("root", ["/gazebo_odom", "/odom"])
def test_root_level_odometry_is_not_a_robot(tmp_path: Path, root: str) -> None:
    msgs = []
    for k, tn in enumerate(grid_t(120)):
        o = odom(0.01 * k, 0.0, 0.0, 0.1, 0.0)
        msgs.append(("/elektron/mobile_base_controller/odom", "nav_msgs/msg/Odometry", tn, o))
        msgs.append((root, "nav_msgs/msg/Odometry", tn, o))
    res = ingest([write_mcap(tmp_path / "one.mcap", msgs)])
    assert set(res.telemetry["robot"].astype(str)) == {"elektron"}
    assert "z" not in res.telemetry.columns  # Odometry robots: the paper's table
    assert any(w.startswith(f"{root}: a root-level") and "left out" in w
               for w in res.report.warnings)  # fmt: skip
    alone = [m for m in msgs if m[0] == root]
    res = ingest([write_mcap(tmp_path / "bare.mcap", alone)])  # alone: the file's robot
    assert set(res.telemetry["robot"].astype(str)) == {"bare"}


def test_transform_stamped_robots(tmp_path: Path) -> None:
    t = STORE.types
    msgs = []
    for r, speed in (("m1", 0.1), ("m2", 0.2)):
        for k, tn in enumerate(grid_t(360)):
            hdr = t["std_msgs/msg/Header"](t["builtin_interfaces/msg/Time"](0, 0), "world")
            tf = t["geometry_msgs/msg/Transform"](
                t["geometry_msgs/msg/Vector3"](speed * k / 6, 0.0, 0.5),
                t["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
            )
            msg = t["geometry_msgs/msg/TransformStamped"](hdr, "base", tf)
            msgs.append((f"/{r}/mocap", "geometry_msgs/msg/TransformStamped", tn, msg))
    table = ingest([write_mcap(tmp_path / "tf.mcap", msgs)]).telemetry
    v = table.groupby("robot", observed=True)["v"].median()
    np.testing.assert_allclose(v.to_numpy(), [0.1, 0.2], atol=1e-6)


def test_mapped_field_absent_says_so(tmp_path: Path) -> None:
    from aapd_tools.ingest.topic_map import topic_map_from_dict

    msgs = []
    for r in ("a", "b"):
        for tn in grid_t(60):
            msgs.append((f"/{r}/odom", "nav_msgs/msg/Odometry", tn, odom(0.0, 0.0, 0.0, 0.1, 0.0)))
            msgs.append(
                (
                    f"/{r}/volts",
                    "std_msgs/msg/Float32",
                    tn,
                    STORE.types["std_msgs/msg/Float32"](24.0),
                )
            )
    bag = write_mcap(tmp_path / "v.mcap", msgs)
    tmap = topic_map_from_dict(
        {
            "robots": {"a": {"odom": "/a/odom", "battery": "/a/volts"}},
            "fields": {"v": "twist.twist.nope.x", "current": "amps"},
        }
    )
    text = "\n".join(ingest([bag], topic_map=tmap).report.warnings)
    assert "fields.v = 'twist.twist.nope.x' is not a field of /a/odom" in text
    assert "the default field was used" in text  # Odometry has a default v
    assert (
        "fields.current = 'amps' is not a field of /a/volts (std_msgs/msg/Float32); "
        "no value for current" in text
    )
    assert "BatteryState" not in text


def test_multiarray_element_and_float64_as_channel_fields(tmp_path: Path) -> None:
    from aapd_tools.channels import channels_from_dict

    t = STORE.types
    msgs = []
    for r in ("a", "b"):
        for k, tn in enumerate(grid_t(60)):
            msgs.append((f"/{r}/odom", "nav_msgs/msg/Odometry", tn, odom(0.0, 0.0, 0.0, 0.1, 0.0)))
            dim = t["std_msgs/msg/MultiArrayDimension"]("temps", 3, 3)
            lay = t["std_msgs/msg/MultiArrayLayout"]([dim], 0)
            arr = t["std_msgs/msg/Float64MultiArray"](lay, np.array([1.0, 2.0 + k, 3.0]))
            msgs.append((f"/{r}/temps", "std_msgs/msg/Float64MultiArray", tn, arr))
            msgs.append((f"/{r}/amps", "std_msgs/msg/Float64", tn, t["std_msgs/msg/Float64"](-0.5)))
    specs = channels_from_dict({"channels": {
        "heat": {"topic": "/{robot}/temps", "fields": ["data[1]", "layout.dim[0].size"]},
        "amps": {"topic": "/{robot}/amps", "fields": ["abs(data)"]},
    }})  # fmt: skip
    table = ingest([write_mcap(tmp_path / "m.mcap", msgs)], channels=specs).telemetry
    a = table[table["robot"] == "a"]
    np.testing.assert_allclose(a["ch.heat.data[1]"].to_numpy()[:5], [2.0, 3.0, 4.0, 5.0, 6.0])
    assert (a["ch.heat.layout.dim[0].size"] == 3.0).all()
    assert (a["ch.amps.abs(data)"] == 0.5).all()

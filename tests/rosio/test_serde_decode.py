"""Fixed-layout decoding equals rosbags' deserialiser (CDR and ROS 1)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import STORE, battery, odom
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from aapd_tools.rosio.serde import LayoutError, gather, matches, walk

ROS1 = get_typestore(Stores.ROS1_NOETIC)
finite = st.floats(-1e6, 1e6, allow_nan=False)


def rows(datas: list[bytes]) -> np.ndarray:
    return np.frombuffer(b"".join(datas), np.uint8).reshape(len(datas), -1)


@settings(max_examples=40, deadline=None)
@given(x=finite, y=finite, v=finite, w=finite, frame=st.text("abc_/", max_size=12))
def test_odometry_cdr_fields_equal_rosbags(x, y, v, w, frame):
    msg = odom(x, y, 0.3, v, w, frame=frame)
    raw = bytes(STORE.serialize_cdr(msg, "nav_msgs/msg/Odometry"))
    lay = walk(STORE.fielddefs, "nav_msgs/msg/Odometry", raw, "cdr")
    r = rows([raw])
    assert matches(lay, r).all()
    assert gather(lay.leaves["pose.pose.position.x"], r)[0] == x
    assert gather(lay.leaves["pose.pose.position.y"], r)[0] == y
    assert gather(lay.leaves["twist.twist.linear.x"], r)[0] == v
    assert gather(lay.leaves["twist.twist.angular.z"], r)[0] == w
    assert gather(lay.leaves["header.frame_id"], r)[0] == frame
    assert lay.leaves["pose.covariance"].count == 36


def test_battery_ros1_and_cdr_with_sequences():
    msg = battery(11.1, -0.25, 0.5)
    for enc, raw in (
        ("cdr", bytes(STORE.serialize_cdr(msg, "sensor_msgs/msg/BatteryState"))),
        (
            "ros1",
            bytes(
                STORE.cdr_to_ros1(
                    STORE.serialize_cdr(msg, "sensor_msgs/msg/BatteryState"),
                    "sensor_msgs/msg/BatteryState",
                )
            ),
        ),
    ):
        defs = STORE.fielddefs if enc == "cdr" else ROS1.fielddefs
        lay = walk(defs, "sensor_msgs/msg/BatteryState", raw, enc)
        r = rows([raw])
        assert gather(lay.leaves["current"], r)[0] == np.float32(-0.25)
        assert gather(lay.leaves["percentage"], r)[0] == np.float32(0.5)
        assert gather(lay.leaves["serial_number"], r)[0] == "sn"
        assert lay.leaves["cell_voltage"].count == 3


def test_other_string_length_does_not_match():
    a = bytes(STORE.serialize_cdr(odom(1, 2, 0, 0, 0, frame="ab"), "nav_msgs/msg/Odometry"))
    b = bytes(STORE.serialize_cdr(odom(1, 2, 0, 0, 0, frame="abcd"), "nav_msgs/msg/Odometry"))
    lay = walk(STORE.fielddefs, "nav_msgs/msg/Odometry", a, "cdr")
    assert not matches(lay, rows([b]))[0]


def test_short_message_is_a_layout_error():
    raw = bytes(STORE.serialize_cdr(odom(1, 2, 0, 0, 0), "nav_msgs/msg/Odometry"))
    with pytest.raises(LayoutError):
        walk(STORE.fielddefs, "nav_msgs/msg/Odometry", raw[:100], "cdr")

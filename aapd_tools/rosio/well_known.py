"""Fixed names of the bags we write, shared by the writers, the ingester and annotate.

Topics per robot namespace ``/<robot>/`` (docs/design.md §4), their ROS 2 types, and the
``.msg`` definitions of the custom ``aapd_msgs`` types (embedded in every bag we write
as ``ros2msg`` schemas, so third-party readers decode them without this package).

Power convention (BatteryState): the pack is ``BATTERY_VOLTAGE_V`` volts and
``BATTERY_DESIGN_CAPACITY_AH`` amp-hours, so P_max = V·Ah·3600 J. A power draw ΔP
(fraction of P_max per second) is published as ``current = -ΔP · P_max / V`` (A,
negative while discharging, as sensor_msgs/BatteryState specifies) and read back as
ΔP = V · (−current) / P_max. ``percentage`` is P (inf for P = ∞ runs).
"""

from __future__ import annotations

from aapd_tools.units import NS_PER_S

__all__ = [
    "AAPD_MSG_DEFS",
    "BAG_EPOCH_NS",
    "BATTERY_DESIGN_CAPACITY_AH",
    "BATTERY_VOLTAGE_V",
    "DETECTION_SUFFIX",
    "EVENTS_TOPIC",
    "METADATA_RECORD",
    "METADATA_TOPIC",
    "ROBOT_TOPICS",
    "SECONDS_PER_HOUR",
    "TYPE_BATTERY",
    "TYPE_CONTROLLER_STATE",
    "TYPE_DEGRADATION",
    "TYPE_DETECTION",
    "TYPE_HANDSHAKE",
    "TYPE_ODOMETRY",
    "TYPE_SWARM_EVENT",
    "TYPE_TWIST",
    "TYPE_TWIST_STAMPED",
    "robot_topic",
]

BATTERY_VOLTAGE_V = 11.1  # TurtleBot3 LiPo 3S nominal
BATTERY_DESIGN_CAPACITY_AH = 1.8  # TurtleBot3 LiPo 1800 mAh
#: Seconds per hour: amp-hours -> coulombs (A·s) in P_max = V·Ah·3600.
SECONDS_PER_HOUR = 3600.0

TYPE_ODOMETRY = "nav_msgs/msg/Odometry"
TYPE_BATTERY = "sensor_msgs/msg/BatteryState"
TYPE_TWIST = "geometry_msgs/msg/Twist"
TYPE_TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
TYPE_HANDSHAKE = "aapd_msgs/msg/Handshake"
TYPE_DEGRADATION = "aapd_msgs/msg/Degradation"
TYPE_CONTROLLER_STATE = "aapd_msgs/msg/ControllerState"
TYPE_SWARM_EVENT = "aapd_msgs/msg/SwarmEvent"
TYPE_DETECTION = "aapd_msgs/msg/Detection"

#: Per-robot topic suffix -> message type. Full topic: ``/<robot>/<suffix>``.
ROBOT_TOPICS: dict[str, str] = {
    "odom": TYPE_ODOMETRY,
    "battery_state": TYPE_BATTERY,
    "cmd_vel": TYPE_TWIST_STAMPED,
    "handshake": TYPE_HANDSHAKE,
    "ground_truth": TYPE_DEGRADATION,
    "controller_state": TYPE_CONTROLLER_STATE,
}

#: Swarm-wide events (one topic for the whole swarm).
EVENTS_TOPIC = "/swarm/events"

#: Detections written by ``aapd detect --annotate`` (per robot: ``/<robot>/aapd/detection``).
DETECTION_SUFFIX = "aapd/detection"

#: ``.msg`` text of each custom type (ROS 2 IDL-free message definitions).
AAPD_MSG_DEFS: dict[str, str] = {
    TYPE_HANDSHAKE: (
        "# Handshake metric gamma (m): the smallest distance at which a neighbour senses\n"
        "# this robot while this robot does not sense it; r_max when there is none.\n"
        "std_msgs/Header header\n"
        "float64 gamma\n"
    ),
    TYPE_DEGRADATION: (
        "# Ground-truth degradation coefficients in [0, 1] (1 = perfect condition).\n"
        "std_msgs/Header header\n"
        "float64 d_l\n"
        "float64 d_r\n"
        "float64 d_s\n"
    ),
    TYPE_CONTROLLER_STATE: (
        "# Foraging controller state (explore, approach, collect, return, wait, lost, ...).\n"
        "std_msgs/Header header\n"
        "string state\n"
        "bool moving\n"
    ),
    TYPE_SWARM_EVENT: (
        "# A swarm event: collected, deposited, lost, recalled, repaired, recharged, fault.\n"
        "std_msgs/Header header\n"
        "string robot\n"
        "string kind\n"
        "string detail\n"
    ),
    TYPE_DETECTION: (
        "# AAPD detection state of one robot on one channel (motor or sensor).\n"
        "std_msgs/Header header\n"
        "string channel\n"
        "bool detected\n"
        "bool onset\n"
        "float64 x\n"
        "float64 d_est\n"
        "string diagnosis\n"
    ),
}


def robot_topic(robot: str, suffix: str) -> str:
    """Full topic name of a per-robot topic: ``/<robot>/<suffix>``."""
    return f"/{robot}/{suffix}"


#: Base epoch of every bag we write (ns since the Unix epoch, 2023-11-14T22:13:20Z).
#: A bag's log_time = publish_time = header.stamp = the table's ``t_ns`` + BAG_EPOCH_NS,
#: so stamps look like real wall-clock times to ROS tools while staying deterministic;
#: the ingester subtracts the bag's start (or this constant) to get ``t_ns`` back.
BAG_EPOCH_NS = 1_700_000_000 * NS_PER_S

#: Name of the MCAP Metadata record (MCAP files and rosbag2-mcap storage) holding the
#: table metadata as ``aapd.*`` string keys (``aapd.scenario`` JSON, ``aapd.seed``, ...).
METADATA_RECORD = "aapd"
#: ROS 1 bags have no metadata records: the same ``aapd.*`` mapping is one JSON object in
#: a single latched std_msgs/String message on this topic, stamped at the bag's start.
METADATA_TOPIC = "/aapd/metadata"

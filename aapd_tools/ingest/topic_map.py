"""The topic map: which topics and fields feed which telemetry columns (TOML).

Without a map, topics are found by message type and the robot id comes from the
namespace (`robot_of`). A map overrides that for bags following other conventions::

    # every key is optional
    [robots.tb3_0]                    # robot id as it will appear in the table
    odom = "/odom"                    # nav_msgs/Odometry: x, y, theta, v, omega
    pose = "/location"                # PoseStamped / PoseWithCovarianceStamped / Pose /
                                      #   Odometry: x, y, theta (overrides odom's pose)
    twist = "/velocity"               # TwistStamped / Twist / TwistWithCovariance(Stamped)
                                      #   / Odometry: v, omega (overrides odom's twist)
    cmd_vel = "/cmd_vel"              # Twist / TwistStamped: moving = any component != 0
    battery = "/battery"              # sensor_msgs/BatteryState: battery, power
    handshake = "/tb3_0/handshake"    # aapd_msgs/Handshake: gamma
    ground_truth = "/tb3_0/gt"        # aapd_msgs/Degradation: d_l, d_r, d_s
    controller_state = "/tb3_0/state" # aapd_msgs/ControllerState: state, moving

    [robot_ids]                       # rename auto-detected robots
    husky_velocity_controller = "husky"

    [fields]                          # field expression in the column's source message
    v = "twist.twist.linear.x"        # keys: x y theta v omega battery voltage current
    theta = "pose.pose.orientation"   #   design_capacity gamma d_l d_r d_s state moving
    voltage = "data"                  # (theta: a quaternion message or a float in rad)
    v = "abs(velocity[name=left])"    # the grammar of `aapd_tools.fieldexpr`: a.b.c,
                                      #   a[i] (or a.i), a[name=N], abs(e), e*e
    [resample]
    gap_s = 0.5                       # hold limit of pose/twist/cmd_vel (s)
    slow_gap_s = 2.0                  # hold limit of battery/handshake (s)

    [options]
    auto = true                       # also auto-detect topics the map does not name
    events = "/swarm/events"          # aapd_msgs/SwarmEvent topic (default: by type)

Topics named in ``[robots]`` are taken out of auto-detection; the others are still
found by type unless ``auto = false``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aapd_tools.errors import ConfigError
from aapd_tools.fieldexpr import parse
from aapd_tools.tomlfile import load_toml

__all__ = ["FIELD_KEYS", "MAX_GAP_S", "ROLES", "TopicMap", "load_topic_map", "robot_of"]

#: Longest hold limit a topic map may set (s): a value is never held for longer (and the
#: rows a sample can make stay bounded: `aapd_tools.ingest.resample.fresh_grid`).
MAX_GAP_S = 3600.0

#: Roles a topic can play for one robot.
ROLES = (
    "odom",
    "pose",
    "twist",
    "cmd_vel",
    "battery",
    "handshake",
    "ground_truth",
    "controller_state",
)

#: Column (or battery quantity) names a ``[fields]`` entry may override.
FIELD_KEYS = (
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "battery",
    "voltage",
    "current",
    "design_capacity",
    "gamma",
    "d_l",
    "d_r",
    "d_s",
    "state",
    "moving",
)


@dataclass(frozen=True)
class TopicMap:
    """A validated topic map (see the module docstring for the TOML schema).

    Attributes:
        robots: robot id -> {role: topic}.
        robot_ids: auto-detected robot id -> new id.
        fields: column -> dotted field path in its source message.
        gap_s: hold-last limit for pose, twist and cmd_vel (s).
        slow_gap_s: hold-last limit for battery and handshake (s).
        auto: auto-detect topics the map does not name.
        events: SwarmEvent topic, or None to find it by type.
    """

    robots: dict[str, dict[str, str]] = field(default_factory=dict)
    robot_ids: dict[str, str] = field(default_factory=dict)
    fields: dict[str, str] = field(default_factory=dict)
    gap_s: float = 0.5
    slow_gap_s: float = 2.0
    auto: bool = True
    events: str | None = None

    def __post_init__(self) -> None:
        for robot, roles in self.robots.items():
            if not robot or "/" in robot:
                msg = f"topic map: robots.{robot}: bad robot id"
                raise ConfigError(msg)
            for role, topic in roles.items():
                if role not in ROLES:
                    roles_text = ", ".join(ROLES)
                    msg = f"topic map: robots.{robot}.{role}: unknown role (one of {roles_text})"
                    raise ConfigError(msg)
                if not isinstance(topic, str) or not topic:
                    msg = f"topic map: robots.{robot}.{role}: must be a topic name"
                    raise ConfigError(msg)
        for key, path in self.fields.items():
            if key not in FIELD_KEYS:
                msg = f"topic map: fields.{key}: unknown column (one of {', '.join(FIELD_KEYS)})"
                raise ConfigError(msg)
            if not isinstance(path, str) or not path:
                msg = f"topic map: fields.{key}: must be a field expression (a string)"
                raise ConfigError(msg)
            parse(path, f"topic map: fields.{key}")
        for key, new in self.robot_ids.items():
            if not isinstance(new, str) or not new or "/" in new:
                msg = f"topic map: robot_ids.{key}: must be a robot id"
                raise ConfigError(msg)
        for key in ("gap_s", "slow_gap_s"):
            value = getattr(self, key)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not 0 < value <= MAX_GAP_S
            ):
                msg = (
                    f"topic map: resample.{key}: must be a number of seconds in (0, {MAX_GAP_S:g}]"
                )
                raise ConfigError(msg)
        if not isinstance(self.auto, bool):
            msg = "topic map: options.auto: must be true or false"
            raise ConfigError(msg)

    def claimed(self) -> set[str]:
        """Topics named in ``[robots]``."""
        return {t for roles in self.robots.values() for t in roles.values()}


_SECTIONS = {"robots", "robot_ids", "fields", "resample", "options"}


def _table(doc: dict[str, Any], key: str) -> dict[str, Any]:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        msg = f"topic map: {key}: must be a table"
        raise ConfigError(msg)
    return value


def topic_map_from_dict(doc: dict[str, Any]) -> TopicMap:
    """Build a `TopicMap` from a parsed TOML document; errors name the bad key."""
    for key in doc:
        if key not in _SECTIONS:
            msg = f"topic map: {key}: unknown section (one of {', '.join(sorted(_SECTIONS))})"
            raise ConfigError(msg)
    robots = _table(doc, "robots")
    for robot, roles in robots.items():
        if not isinstance(roles, dict):
            msg = f"topic map: robots.{robot}: must be a table of role = topic"
            raise ConfigError(msg)
    resample = _table(doc, "resample")
    for key in resample:
        if key not in ("gap_s", "slow_gap_s"):
            msg = f"topic map: resample.{key}: unknown key (gap_s, slow_gap_s)"
            raise ConfigError(msg)
    options = _table(doc, "options")
    for key in options:
        if key not in ("auto", "events"):
            msg = f"topic map: options.{key}: unknown key (auto, events)"
            raise ConfigError(msg)
    events = options.get("events")
    if events is not None and (not isinstance(events, str) or not events):
        msg = "topic map: options.events: must be a topic name"
        raise ConfigError(msg)
    return TopicMap(
        robots={str(r): dict(v) for r, v in robots.items()},
        robot_ids=dict(_table(doc, "robot_ids")),
        fields=dict(_table(doc, "fields")),
        gap_s=resample.get("gap_s", 0.5),
        slow_gap_s=resample.get("slow_gap_s", 2.0),
        auto=options.get("auto", True),
        events=events,
    )


def load_topic_map(path: Path | str) -> TopicMap:
    """Read a topic map TOML file.

    Raises:
        ConfigError: unreadable file, bad TOML, or a bad key (named in the message).
    """
    return load_toml(path, "topic map", topic_map_from_dict)


def robot_of(topic: str, bare: str) -> str:
    """Robot id of a topic by the namespace rule.

    The first component of the topic is the robot (``/tb3_3/odom`` -> ``tb3_3``,
    ``/husky_velocity_controller/odom`` -> ``husky_velocity_controller``); a topic with a
    single component (``/odom``) belongs to ``bare`` (the input's file stem, or
    ``robot_0``).
    """
    parts = [p for p in topic.split("/") if p]
    return parts[0] if len(parts) > 1 else bare


__all__ += ["topic_map_from_dict"]

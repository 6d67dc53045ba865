"""Which topic plays which role for which robot: auto-detection by type, and the map.

Roles (`aapd_tools.ingest.topic_map.ROLES`) and the quantities each needs
(`ROLE_QUANTITIES`, with candidate field paths in `DEFAULT_QUANTITIES`: the first path
that exists in a message wins, so one list serves Odometry, PoseStamped, Pose,
TwistStamped, Twist...). Without a map a topic's role comes from its type (`AUTO_ROLES`)
and its robot from the namespace; a robot with two candidates for a role takes the one
with the well-known suffix (``/<robot>/odom``...), else the one with more messages
(reported).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from aapd_tools.channels import ChannelSpec, topic_robot
from aapd_tools.fieldexpr import parse, plain_path
from aapd_tools.ingest.collect import ChannelData, Quantity
from aapd_tools.ingest.topic_map import TopicMap, robot_of
from aapd_tools.rosio.read import Connection
from aapd_tools.rosio.well_known import (
    METADATA_TOPIC,
    TYPE_BATTERY,
    TYPE_CONTROLLER_STATE,
    TYPE_DEGRADATION,
    TYPE_HANDSHAKE,
    TYPE_ODOMETRY,
    TYPE_SWARM_EVENT,
    TYPE_TWIST,
    TYPE_TWIST_STAMPED,
)

#: The role of a pose topic found by type (a PoseStamped robot without odometry: its
#: v and ω are derived from the pose, `aapd_tools.ingest.derive`).
POSE_AUTO = "pose_auto"
TYPE_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
TYPE_POSE_COV_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
TYPE_TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"

__all__ = [
    "AUTO_ROLES",
    "CH_ROLE",
    "DEFAULT_QUANTITIES",
    "GT_ROLE",
    "POSE_AUTO",
    "ROLE_QUANTITIES",
    "Key",
    "Plan",
    "assign",
]

Key = tuple[str, str]  # (topic, type)

#: Message type -> the role its topics play when found by type.
AUTO_ROLES: dict[str, str] = {
    TYPE_ODOMETRY: "odom",
    TYPE_TWIST: "cmd_vel",
    TYPE_TWIST_STAMPED: "cmd_vel",
    TYPE_BATTERY: "battery",
    TYPE_HANDSHAKE: "handshake",
    TYPE_DEGRADATION: "ground_truth",
    TYPE_CONTROLLER_STATE: "controller_state",
    TYPE_SWARM_EVENT: "events",
    TYPE_POSE_STAMPED: POSE_AUTO,
    TYPE_POSE_COV_STAMPED: POSE_AUTO,
    TYPE_TRANSFORM_STAMPED: POSE_AUTO,
}

#: Well-known topic suffix of each role (preferred when a robot has two candidates).
_SUFFIX = {
    "odom": "odom",
    "cmd_vel": "cmd_vel",
    "battery": "battery_state",
    "handshake": "handshake",
    "ground_truth": "ground_truth",
    "controller_state": "controller_state",
}

_POS = ("pose.pose.position", "pose.position", "position", "transform.translation")
_ORI = ("pose.pose.orientation", "pose.orientation", "orientation", "transform.rotation")
_TW = ("twist.twist", "twist", "")


def _p(prefixes: tuple[str, ...], leaf: str) -> tuple[str, ...]:
    return tuple(f"{p}.{leaf}" if p else leaf for p in prefixes)


#: Quantity name -> default candidate field paths (first that exists wins) and kind.
DEFAULT_QUANTITIES: dict[str, Quantity] = {
    "x": Quantity("x", _p(_POS, "x")),
    "y": Quantity("y", _p(_POS, "y")),
    "z": Quantity("z", _p(_POS, "z")),
    "theta": Quantity("theta", _ORI, "quat"),
    "v": Quantity("v", _p(_TW, "linear.x")),
    "omega": Quantity("omega", _p(_TW, "angular.z")),
    "cmd": Quantity(
        "cmd",
        tuple(f"{p}{a}.{c}" for p in ("twist.", "") for a in ("linear", "angular") for c in "xyz"),
        "any",
    ),
    "battery": Quantity("battery", ("percentage",)),
    "voltage": Quantity("voltage", ("voltage",)),
    "current": Quantity("current", ("current",)),
    "design_capacity": Quantity("design_capacity", ("design_capacity",)),
    "capacity": Quantity("capacity", ("capacity",)),
    "gamma": Quantity("gamma", ("gamma",)),
    "d_l": Quantity("d_l", ("d_l",)),
    "d_r": Quantity("d_r", ("d_r",)),
    "d_s": Quantity("d_s", ("d_s",)),
    "state": Quantity("state", ("state",), "str"),
    "moving": Quantity("moving", ("moving",)),
    "ev_robot": Quantity("ev_robot", ("robot",), "str"),
    "ev_kind": Quantity("ev_kind", ("kind",), "str"),
    "ev_detail": Quantity("ev_detail", ("detail",), "str"),
    "meta_json": Quantity("meta_json", ("data",), "str"),
}

ROLE_QUANTITIES: dict[str, tuple[str, ...]] = {
    "odom": ("x", "y", "theta", "v", "omega"),
    "pose": ("x", "y", "theta"),
    POSE_AUTO: ("x", "y", "z", "theta"),
    "twist": ("v", "omega"),
    "cmd_vel": ("cmd",),
    "battery": ("battery", "voltage", "current", "design_capacity", "capacity"),
    "handshake": ("gamma",),
    "ground_truth": ("d_l", "d_r", "d_s"),
    "controller_state": ("state", "moving"),
    "events": ("ev_robot", "ev_kind", "ev_detail"),
    "meta": ("meta_json",),
}


#: Role prefixes of a channel file's topics: its fields (``ch:<name>``) and its ground
#: truth (``gt:<name>``).
CH_ROLE, GT_ROLE = "ch:", "gt:"


class Plan:
    """Which channels are wanted and for which roles (from the map, by type, and the
    channel file's topics: `aapd_tools.channels`)."""

    def __init__(self, tmap: TopicMap, bare: str, channels: Sequence[ChannelSpec] = ()) -> None:
        self.tmap = tmap
        self.bare = bare
        self.channels = tuple(channels)
        self.claimed = tmap.claimed()
        self.mapped_roles: dict[str, set[str]] = {}
        for roles in tmap.robots.values():
            for role, topic in roles.items():
                self.mapped_roles.setdefault(topic, set()).add(role)
        if tmap.events:
            self.mapped_roles.setdefault(tmap.events, set()).add("events")

    def auto_role(self, channel: Connection) -> str | None:
        if not self.tmap.auto or channel.topic in self.claimed:
            return None
        role = AUTO_ROLES.get(channel.msgtype)
        if role == "events" and self.tmap.events and channel.topic != self.tmap.events:
            return None
        return role

    def roles(self, channel: Connection) -> set[str]:
        roles = set(self.mapped_roles.get(channel.topic, set()))
        if channel.topic == METADATA_TOPIC and channel.msgtype == "std_msgs/msg/String":
            roles.add("meta")
        auto = self.auto_role(channel)
        if auto:
            roles.add(auto)
        roles.update(role for role, _rid in self.channel_roles(channel.topic))
        return roles

    def channel_roles(self, topic: str) -> list[tuple[str, str]]:
        """(role, robot id) of every channel-file field set / truth this topic carries."""
        out = []
        for spec in self.channels:
            for role, pattern in ((CH_ROLE, spec.topic), (GT_ROLE, spec.truth_topic or spec.topic)):
                if role == GT_ROLE and spec.truth is None:
                    continue
                rid = topic_robot(pattern, topic)
                if rid is not None:
                    name = rid or robot_of(topic, self.bare)
                    out.append((role + spec.name, self.tmap.robot_ids.get(name, name)))
        return out

    def _channel_quantities(self, role: str) -> list[Quantity]:
        spec = next(s for s in self.channels if s.name == role[len(CH_ROLE) :])
        if role.startswith(GT_ROLE):
            return [Quantity(spec.truth_column, (), "float", parse(spec.truth))]
        return [Quantity(c, (), "float", parse(f)) for c, f in zip(spec.columns, spec.fields,
                                                                   strict=True)]  # fmt: skip

    def quantities(self, channel: Connection) -> tuple[Quantity, ...]:
        names: list[str] = []
        extra: list[Quantity] = []
        for role in sorted(self.roles(channel)):
            if role.startswith((CH_ROLE, GT_ROLE)):
                extra.extend(q for q in self._channel_quantities(role) if q not in extra)
                continue
            names.extend(n for n in ROLE_QUANTITIES[role] if n not in names)
        out = []
        for n in names:
            q = DEFAULT_QUANTITIES[n]
            override = self.tmap.fields.get(n)
            if override:
                expr = parse(override, f"topic map: fields.{n}")
                if plain_path(expr) is not None:  # a dotted path: first candidate
                    q = Quantity(q.name, (override, *q.paths), q.kind)
                else:  # an expression, tried before the type's own fields
                    q = Quantity(q.name, q.paths, q.kind, expr)
            out.append(q)
        return (*out, *extra)


def _choose(
    robot: str,
    role: str,
    keys: list[Key],
    data: dict[Key, ChannelData],
    warn: Callable[[str], None],
) -> Key:
    if len(keys) == 1:
        return keys[0]
    suffix = _SUFFIX.get(role)
    pref = [k for k in keys if suffix and k[0].rstrip("/").endswith("/" + suffix)]
    pick = pref[0] if len(pref) == 1 else max(keys, key=lambda k: data[k].count)
    others = ", ".join(k[0] for k in keys if k != pick)
    warn(f"robot {robot}: several {role} topics, using {pick[0]} (ignored {others})")
    return pick


def _root_poses(data: dict[Key, ChannelData], plan: Plan, warn: Callable[[str], None]) -> set[Key]:
    """Root-level odometry/pose topics (``/gazebo_odom``) in a recording whose other
    odometry/pose topics have a namespace: never a robot of their own (a simulator's
    or a second source of the robot), named in a warning and left out."""
    poses = [k for k, cd in data.items() if plan.auto_role(cd.channel) in ("odom", POSE_AUTO)]
    root = [k for k in poses if len([p for p in k[0].split("/") if p]) <= 1]
    if len(root) == len(poses):
        return set()
    for k in root:
        warn(f"{k[0]}: a root-level {k[1]} topic beside namespaced robots is not a robot "
             "of its own (a simulator's or a second odometry source); left out")  # fmt: skip
    return set(root)


def assign(
    data: dict[Key, ChannelData], plan: Plan, warn: Callable[[str], None]
) -> dict[str, dict[str, Key]]:
    cands: dict[str, dict[str, list[Key]]] = {}
    by_topic: dict[str, list[Key]] = {}
    for key in data:
        by_topic.setdefault(key[0], []).append(key)
    for robot, roles in plan.tmap.robots.items():
        for role, topic in roles.items():
            keys = by_topic.get(topic)
            if not keys:
                warn(f"topic map: robots.{robot}.{role}: topic {topic} is not in the input")
                continue
            cands.setdefault(robot, {}).setdefault(role, []).extend(keys)
    roots = _root_poses(data, plan, warn)
    for key, cd in data.items():
        auto = plan.auto_role(cd.channel)
        if auto is None or auto == "events" or key in roots:
            continue
        name = robot_of(key[0], plan.bare)
        rid = plan.tmap.robot_ids.get(name, name)
        cands.setdefault(rid, {}).setdefault(auto, []).append(key)
    for key in data:
        for role, rid in plan.channel_roles(key[0]):
            cands.setdefault(rid, {}).setdefault(role, []).append(key)
    out: dict[str, dict[str, Key]] = {}
    for rid, found in cands.items():
        out[rid] = {r: _choose(rid, r, keys, data, warn) for r, keys in found.items()}
    return out

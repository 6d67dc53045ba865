"""Bag writers: telemetry + events tables as MCAP, rosbag2 (MCAP storage) or ROS 1 bags.

`write_bag` is the entry point. Messages are encoded in bulk from numpy columns with
fixed-layout templates (`cdr`: ROS 2 CDR or ROS 1 serialisation), then written by bulk
container writers: MCAP (`McapRos2Writer`, also the rosbag2 storage file) and ROS 1
(`write_rosbag1`). ``BAG_WRITERS`` (``OutputFormat`` -> adapter taking a
``SimResult``) is built on first access, because ``aapd_tools.sim.output`` belongs to the
simulator and imports this package lazily.
"""

from aapd_tools.sim.bags.cdr import (
    FieldSlot,
    MessageLayout,
    compile_layout,
    msgdef,
    ros1_typestore,
    ros2_typestore,
)
from aapd_tools.sim.bags.mcap_writer import McapRos2Writer, McapSummary
from aapd_tools.sim.bags.messages import (
    CMD_VEL_LINEAR_MPS,
    MessageBlock,
    Topic,
    encode_tables,
    plan_topics,
)
from aapd_tools.sim.bags.rosbag1_writer import write_rosbag1
from aapd_tools.sim.bags.write import (
    BAG_FORMATS,
    bag_meta,
    build_bag_writers,
    write_bag,
    write_mcap,
)

__all__ = [
    "BAG_FORMATS",
    "BAG_WRITERS",
    "CMD_VEL_LINEAR_MPS",
    "FieldSlot",
    "McapRos2Writer",
    "McapSummary",
    "MessageBlock",
    "MessageLayout",
    "Topic",
    "bag_meta",
    "build_bag_writers",
    "compile_layout",
    "encode_tables",
    "msgdef",
    "plan_topics",
    "ros1_typestore",
    "ros2_typestore",
    "write_bag",
    "write_mcap",
    "write_rosbag1",
]


def __getattr__(name: str):
    """Build ``BAG_WRITERS`` on first access (it needs ``aapd_tools.sim.output``)."""
    if name == "BAG_WRITERS":
        writers = build_bag_writers()
        globals()["BAG_WRITERS"] = writers
        return writers
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)

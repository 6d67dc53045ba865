"""Bag writers: MCAP, rosbag2 (MCAP storage) and ROS 1, from blocks of encoded messages.

`write_bag` writes a telemetry table and its events as a bag (`bag`), in the topic
layout of `telemetry` (`encode_tables`, `plan_topics`; `encode_slices` and `plan_bag`
for writing one time slice at a time). The container writers take any
`MessageBlock` s: `McapRos2Writer` (also the rosbag2 storage file; directory metadata in
`rosbag2_writer`) and `write_rosbag1` / `write_rosbag1_slices`; `copy_mcap` copies MCAP
files record by record and appends new channels. `mcap_layout` holds the MCAP record
layout the writer and the copier share.
"""

from aapd_tools.rosio.write.bag import BAG_FORMATS, bag_meta, write_bag, write_mcap
from aapd_tools.rosio.write.mcap_copy import Additions, CopySummary, NewChannel, copy_mcap
from aapd_tools.rosio.write.mcap_writer import McapRos2Writer, McapSummary
from aapd_tools.rosio.write.records import MessageBlock, Topic
from aapd_tools.rosio.write.rosbag1_writer import (
    write_rosbag1,
    write_rosbag1_file,
    write_rosbag1_slices,
)
from aapd_tools.rosio.write.rosbag2_writer import qos_yaml
from aapd_tools.rosio.write.telemetry import (
    CMD_VEL_LINEAR_MPS,
    DEFAULT_SLICE_NS,
    BagPlan,
    encode_slices,
    encode_tables,
    plan_bag,
    plan_topics,
)

__all__ = [
    "BAG_FORMATS",
    "CMD_VEL_LINEAR_MPS",
    "DEFAULT_SLICE_NS",
    "Additions",
    "BagPlan",
    "CopySummary",
    "McapRos2Writer",
    "McapSummary",
    "MessageBlock",
    "NewChannel",
    "Topic",
    "bag_meta",
    "copy_mcap",
    "encode_slices",
    "encode_tables",
    "plan_bag",
    "plan_topics",
    "qos_yaml",
    "write_bag",
    "write_mcap",
    "write_rosbag1",
    "write_rosbag1_file",
    "write_rosbag1_slices",
]

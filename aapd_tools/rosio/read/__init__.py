"""Bag readers: every storage file of an input as batches of raw, undecoded messages.

`open_input` says what an input path is (an MCAP file, a rosbag2 folder, a bare
``.db3``, a ROS 1 ``.bag``) and returns its storage files as `Source` s; each yields
`Batch` es of raw messages with their `Connection` s. `types_for` finds the message
definitions of a channel (embedded schema, our ``aapd_msgs``, or rosbags' standard
types), for `aapd_tools.rosio.serde.decode`.
"""

from aapd_tools.rosio.read.db3 import Db3Source
from aapd_tools.rosio.read.mcap_scan import McapScan
from aapd_tools.rosio.read.raw import Batch, Connection, Source, normalize_type
from aapd_tools.rosio.read.rosbag1 import Bag1Source
from aapd_tools.rosio.read.schemas import Types, types_for
from aapd_tools.rosio.read.storage import open_input

__all__ = [
    "Bag1Source",
    "Batch",
    "Connection",
    "Db3Source",
    "McapScan",
    "Source",
    "Types",
    "normalize_type",
    "open_input",
    "types_for",
]

"""Raw records every storage reader yields: connections and batches of undecoded messages.

A reader (a `Source`: `aapd_tools.rosio.read.mcap_scan`, `aapd_tools.rosio.read.db3`,
`aapd_tools.rosio.read.rosbag1`) streams a file as `Batch` es: the raw bytes of up to
one chunk's worth of messages in one ``uint8`` buffer, with each message's channel, log
time and byte span. Nothing is decoded here; the buffer is dropped after the batch, so
memory stays bounded by one chunk.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np

__all__ = ["BATCH", "Batch", "Connection", "Source", "normalize_type", "pack"]

#: Messages per batch of the readers that get one message at a time (db3 rows, ROS 1).
BATCH = 4096


@dataclass(frozen=True)
class Connection:
    """One topic connection of one storage file (rosbags' name; MCAP calls it a channel,
    a word this package keeps for the model's motor and sensor channels,
    `aapd_tools.vocab.Channel`).

    Attributes:
        topic: the topic name, e.g. ``/tb3_0/odom``.
        msgtype: the ROS 2 style type name, e.g. ``nav_msgs/msg/Odometry``.
        encoding: message encoding, ``"cdr"`` or ``"ros1"`` (anything else is counted
            but never decoded).
        schema_encoding: ``"ros2msg"``, ``"ros2idl"``, ``"ros1msg"`` or ``""`` (none).
        schema: the message definition text (``""`` when the file has none).
    """

    topic: str
    msgtype: str
    encoding: str
    schema_encoding: str = ""
    schema: str = ""


class Batch(NamedTuple):
    """Raw messages of one chunk (or one block of rows), in file order.

    Attributes:
        channel: ``[n]`` int64 channel ids (keys of the reader's ``channels``).
        log_time: ``[n]`` int64 log (receive) times, ns since the Unix epoch.
        buf: the buffer holding the messages, as ``uint8``.
        start: ``[n]`` int64 byte offset of each message in ``buf``.
        length: ``[n]`` int64 byte length of each message.
    """

    channel: np.ndarray
    log_time: np.ndarray
    buf: np.ndarray
    start: np.ndarray
    length: np.ndarray


class Source(Protocol):
    """One storage file: its channels, warnings and expected count fill while reading."""

    path: Path
    channels: dict[int, Connection]
    warnings: list[str]
    expected: int | None
    metadata: dict[str, dict[str, str]]

    def batches(self) -> Iterator[Batch]:
        """Yield raw message batches in file order."""
        ...


def normalize_type(name: str) -> str:
    """ROS 2 style type name: ``nav_msgs/Odometry`` -> ``nav_msgs/msg/Odometry``."""
    parts = name.strip().strip("/").split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return "/".join(parts)


def pack(chunks: list[bytes]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate message bytes into one buffer: (``uint8`` buffer, starts, lengths)."""
    lengths = np.fromiter((len(c) for c in chunks), dtype=np.int64, count=len(chunks))
    starts = np.zeros(len(chunks), dtype=np.int64)
    if len(chunks) > 1:
        np.cumsum(lengths[:-1], out=starts[1:])
    buf = np.frombuffer(b"".join(chunks), dtype=np.uint8)
    return buf, starts, lengths

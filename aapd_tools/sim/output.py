"""Output step: write one replicate to a file (or folder) in a chosen format.

`WRITERS` maps each `OutputFormat` to ``writer(result, path) -> path``; ``path`` must not
exist yet (a file, or for rosbag2 a directory the writer creates). Parquet is built in;
the bag formats come from `aapd_tools.sim.bags` (its ``BAG_WRITERS`` dict), imported
lazily so the simulator works without it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path

from aapd_tools.errors import SimError
from aapd_tools.sim.result import SimResult
from aapd_tools.telemetry import write_events, write_table

__all__ = [
    "EXTENSIONS",
    "WRITERS",
    "OutputFormat",
    "Writer",
    "events_path",
    "get_writer",
    "write_replicate",
]

#: Writes one replicate to a path that does not exist yet and returns it.
Writer = Callable[[SimResult, Path], Path]


class OutputFormat(StrEnum):
    """Formats ``aapd simulate --format`` writes."""

    parquet = "parquet"
    mcap = "mcap"
    rosbag2 = "rosbag2"
    rosbag1 = "rosbag1"


#: File extension per format ("" for rosbag2: a directory).
EXTENSIONS: dict[OutputFormat, str] = {
    OutputFormat.parquet: ".parquet",
    OutputFormat.mcap: ".mcap",
    OutputFormat.rosbag2: "",
    OutputFormat.rosbag1: ".bag",
}


def events_path(path: Path) -> Path:
    """The events file beside a telemetry Parquet file: ``<stem>.events.parquet``."""
    path = Path(path)
    return path.with_name(f"{path.name.removesuffix('.parquet')}.events.parquet")


def write_replicate(result: SimResult, path: Path) -> Path:
    """Write the telemetry to ``path`` (``.parquet``) and the events beside it.

    Both files carry the replicate's ``aapd.*`` metadata (scenario, seed, source).

    Returns:
        ``path``.
    """
    path = Path(path)
    meta = result.parquet_meta()
    write_table(result.telemetry, path, meta=meta)
    write_events(result.events, events_path(path), meta=meta)
    return path


WRITERS: dict[OutputFormat, Writer] = {OutputFormat.parquet: write_replicate}


def get_writer(fmt: OutputFormat | str) -> Writer:
    """The writer of a format; bag formats are looked up in `aapd_tools.sim.bags`.

    Raises:
        SimError: unknown format, or a bag format whose writer is not available.
    """
    try:
        fmt = OutputFormat(fmt)
    except ValueError:
        known = ", ".join(f.value for f in OutputFormat)
        msg = f"unknown output format {fmt!r} (known: {known})"
        raise SimError(msg) from None
    if fmt in WRITERS:
        return WRITERS[fmt]
    try:
        bags = importlib.import_module("aapd_tools.sim.bags")
    except ModuleNotFoundError as err:
        if err.name not in ("aapd_tools.sim.bags",):
            raise
        msg = f"format {fmt.value} is not available (aapd_tools.sim.bags is missing)"
        raise SimError(msg) from None
    writer = getattr(bags, "BAG_WRITERS", {}).get(fmt)
    if writer is None:
        msg = f"format {fmt.value} is not available"
        raise SimError(msg)
    return writer

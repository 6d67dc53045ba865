"""Output step: write one replicate to a file (or folder) in a chosen format.

`WRITERS` maps each `OutputFormat` to ``writer(result, path) -> path``; ``path`` must not
exist yet (a file, or for rosbag2 a directory the writer creates). Parquet is written
here; the bag formats are the SimResult -> bag adapters (`BAG_WRITERS`) over
`aapd_tools.rosio.write.write_bag`, which knows nothing of the simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from aapd_tools.errors import SimError
from aapd_tools.rosio.write import write_bag
from aapd_tools.sim.result import SimResult
from aapd_tools.telemetry import write_events, write_table
from aapd_tools.vocab import OutputFormat

__all__ = [
    "BAG_WRITERS",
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


def _bag_writer(fmt: OutputFormat) -> Writer:
    """The adapter ``(SimResult, path) -> path`` writing ``fmt`` with `write_bag`.

    The bag carries the replicate's Parquet metadata (``parquet_meta()``: ``aapd.scenario``
    JSON of name + params, ``aapd.seed``, ``aapd.source``, ...), so a bag and a Parquet file
    of the same replicate hold the same ``aapd.*`` keys.
    """

    def write(result: SimResult, path: Path) -> Path:
        meta = result.parquet_meta()
        return write_bag(result.telemetry, result.events, path, fmt=fmt.value, meta=meta)

    write.__name__ = f"write_{fmt.value}"
    write.__doc__ = f"Write a SimResult as a {fmt.value} bag at ``path`` (`write_bag`)."
    return write


#: The bag formats' writers.
BAG_WRITERS: dict[OutputFormat, Writer] = {
    fmt: _bag_writer(fmt) for fmt in (OutputFormat.mcap, OutputFormat.rosbag2, OutputFormat.rosbag1)
}

WRITERS: dict[OutputFormat, Writer] = {OutputFormat.parquet: write_replicate, **BAG_WRITERS}


def get_writer(fmt: OutputFormat | str) -> Writer:
    """The writer of a format.

    Raises:
        SimError: unknown format, or a format without a writer.
    """
    try:
        fmt = OutputFormat(fmt)
    except ValueError:
        known = ", ".join(f.value for f in OutputFormat)
        msg = f"unknown output format {fmt!r} (known: {known})"
        raise SimError(msg) from None
    writer = WRITERS.get(fmt)
    if writer is None:
        msg = f"format {fmt.value} is not available"
        raise SimError(msg)
    return writer

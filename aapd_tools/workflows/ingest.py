"""``aapd ingest``'s job: the parts of one recording -> a telemetry Parquet file.

`ingest_files` checks the output before any work (`aapd_tools.atomic.check_outputs`),
reads the bags with the command's topic map and writes the table one robot at a time
(`aapd_tools.ingest.core.IngestRun` with its decoded columns spilled to a temporary
folder, `aapd_tools.ingest.write.telemetry_writer`), so memory holds one robot's
channels, not the recording (docs/decisions.md, "Streaming bags"); the file, its
metadata and its warnings are those of the in-memory `aapd_tools.ingest.ingest` (the
reader `aapd_tools.ingest.load.load_input` uses for ``train-repertoire`` and the rest).
Every warning goes to the command's `aapd_tools.warnlog.WarningLog` and into the
table's metadata, so a later ``aapd detect`` on the table still reports them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import pandas as pd

from aapd_tools.atomic import check_outputs
from aapd_tools.channels import load_channels
from aapd_tools.ingest import IngestReport, load_topic_map
from aapd_tools.ingest.core import IngestRun, moving_meta, table_of
from aapd_tools.ingest.write import telemetry_writer
from aapd_tools.warnlog import WarningLog

__all__ = ["Ingested", "ingest_files"]


class Ingested(NamedTuple):
    """What `ingest_files` wrote: rows, the events table, the recording's metadata (as
    read from the bags), the report."""

    rows: int
    events: pd.DataFrame
    meta: dict[str, str]
    report: IngestReport


def ingest_files(
    bags: Sequence[Path],
    out: Path,
    *,
    topic_map: Path | None = None,
    force: bool = False,
    log: WarningLog | None = None,
    flush_bytes: int | None = None,
    channels: Path | None = None,
) -> tuple[Ingested, dict[str, str]]:
    """Read ``bags`` (parts of one recording) and write the telemetry table to ``out``.

    ``flush_bytes``: raw bytes decoded per block (tests force many block boundaries).
    ``channels``: a channel file (`aapd_tools.channels`): its fields become
    ``ch.<channel>.<field>`` columns, and each robot's report says which topic and
    field they resolved to (``robots[r]["channels"]``, ``aapd ingest --explain``).

    Returns:
        What was written and the metadata written (with the warnings).

    Raises:
        AapdError: the output is refused, the topic map or a bag cannot be read, the
            bags' clocks do not overlap.
    """
    check_outputs({"--out": out}, inputs=[*bags, topic_map, channels], force=force)
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    specs = load_channels(channels) if channels is not None else ()
    log = log if log is not None else WarningLog()
    with IngestRun(bags, tmap, spill=True, flush_bytes=flush_bytes, channels=specs) as run:
        meta = dict(run.read())
        meta.setdefault("aapd.source", ", ".join(str(b) for b in bags))
        got: list[IngestReport] = []

        def late() -> dict[str, str]:
            log.extend(got[0].warnings)
            return _late(got[0], log)

        rows = 0
        with telemetry_writer(out, meta=meta, force=force, late_meta=late,
                              extra=run.extra) as put:  # fmt: skip
            for frame in run.frames():
                put(table_of([frame], run.extra))
                rows += len(frame)
            events, report = run.finish()
            got.append(report)
    return Ingested(rows, events, run.meta, report), meta | _late(report, log)


def _late(report: IngestReport, log: WarningLog) -> dict[str, str]:
    """The metadata known once the last robot is written: moving sources, warnings."""
    return moving_meta(report) | log.meta()

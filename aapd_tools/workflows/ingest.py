"""``aapd ingest``'s job: the parts of one recording -> a telemetry Parquet file.

`ingest_files` checks the output before any work (`aapd_tools.atomic.check_outputs`),
reads the bags with the command's topic map (`aapd_tools.ingest.ingest`, the reader
`aapd_tools.ingest.load.load_input` uses for ``detect`` and ``train-repertoire``), hands
every warning to the command's `aapd_tools.warnlog.WarningLog` and stores them in the
table's metadata, so a later ``aapd detect`` on the table still reports them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from aapd_tools.atomic import check_outputs
from aapd_tools.ingest import IngestResult, ingest, load_topic_map
from aapd_tools.ingest.core import moving_meta
from aapd_tools.telemetry import write_table
from aapd_tools.warnlog import WarningLog

__all__ = ["ingest_files"]


def ingest_files(
    bags: Sequence[Path],
    out: Path,
    *,
    topic_map: Path | None = None,
    force: bool = False,
    log: WarningLog | None = None,
) -> tuple[IngestResult, dict[str, str]]:
    """Read ``bags`` (parts of one recording) and write the telemetry table to ``out``.

    Returns:
        The ingest result and the metadata written (with the warnings).

    Raises:
        AapdError: the output is refused, the topic map or a bag cannot be read, the
            bags' clocks do not overlap.
    """
    check_outputs({"--out": out}, inputs=[*bags, topic_map], force=force)
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    result = ingest(bags, topic_map=tmap)
    log = log if log is not None else WarningLog()
    log.extend(result.report.warnings)
    meta = dict(result.meta)
    meta.setdefault("aapd.source", ", ".join(str(b) for b in bags))
    meta |= moving_meta(result.report) | log.meta()
    write_table(result.telemetry, out, meta=meta, force=force)
    return result, meta

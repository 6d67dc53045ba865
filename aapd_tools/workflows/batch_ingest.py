"""Many bags, one telemetry table each, in parallel: ``aapd ingest DIR_OR_GLOB... --out DIR``.

The many-input form of ``aapd ingest`` (with ``--out FILE.parquet`` several bags are
parts of one recording, merged). Each bag named by the arguments
(`aapd_tools.workflows.recordings`, bags only) is ingested by a worker into
``DIR/<run>.parquet`` (atomically), ready for ``aapd detect DIR --out DET_DIR``, as
`aapd_tools.workflows.ingest.ingest_files` writes one: the command's topic map, the
moving-robots facts and the bag's warnings in the table's metadata
(`aapd_tools.warnlog`), so a later ``aapd detect`` still reports them. The output
folder is checked before any work (`aapd_tools.workflows.batch.check_batch_outputs`)
and marked as a batch's until the summary is written (`prepare_out_dir`: an interrupted
batch's folder is one ``--force`` replaces).
A bag that cannot be read is reported and skipped (its error naming it), the others
stand; ``DIR/_summary.json`` lists every input with its rows, robots, message count,
warnings or error. With ``force`` an existing folder a batch wrote is reused:
same-named tables are replaced, nothing else is touched.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from aapd_tools.atomic import atomic_file
from aapd_tools.errors import AapdError
from aapd_tools.execute import Executor, map_in_order
from aapd_tools.ingest import TopicMap, ingest, load_topic_map
from aapd_tools.ingest.core import moving_meta
from aapd_tools.telemetry import write_table
from aapd_tools.warnlog import WarningLog
from aapd_tools.workflows.batch import (
    SUMMARY,
    check_batch_outputs,
    done_out_dir,
    prepare_out_dir,
)
from aapd_tools.workflows.inputs import Progress
from aapd_tools.workflows.recordings import BAG_SUFFIXES, expand_recordings

__all__ = ["FORMAT", "IngestBatch", "IngestJob", "ingest_many", "ingest_one"]

#: The ``format`` of a telemetry folder's ``_summary.json``.
FORMAT = "aapd-telemetry-folder/1"


@dataclass(frozen=True)
class IngestJob:
    """One bag for `ingest_one` (picklable)."""

    path: str
    run: str
    out: str
    topic_map: TopicMap | None


class IngestBatch(NamedTuple):
    """What `ingest_many` wrote: the folder and one entry per input (in input order)."""

    out: Path
    runs: list[dict[str, Any]]

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The inputs that failed."""
        return [r for r in self.runs if r["status"] != "ok"]


def ingest_one(job: IngestJob) -> dict[str, Any]:
    """One bag, in a worker: its table written; never raises for a bad bag."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {"run": job.run, "input": job.path, "status": "ok"}
    try:
        res = ingest([Path(job.path)], topic_map=job.topic_map)
        log = WarningLog()
        log.extend(res.report.warnings)
        meta = dict(res.meta)
        meta.setdefault("aapd.source", job.path)
        meta |= moving_meta(res.report) | log.meta()
        write_table(res.telemetry, Path(job.out), meta=meta, force=True)
        out.update(out_file=job.out, rows=len(res.telemetry), events=len(res.events),
                   messages=int(res.report.messages), robots=sorted(res.report.robots),
                   warnings=log.lines)  # fmt: skip
    except AapdError as err:
        out.update(status="failed", error=" ".join(str(err).split()))
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def ingest_many(
    inputs: Sequence[Path | str],
    out: Path,
    *,
    topic_map: Path | None = None,
    force: bool = False,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> IngestBatch:
    """Ingest every bag into its own telemetry table (module docstring).

    Args:
        inputs: files, folders, glob patterns (bags only).
        out: the folder of telemetry tables.
        topic_map: the topic map (TOML) for bags with other topic names.
        force: reuse a folder a batch wrote (same-named tables replaced).
        executor: where the jobs run (not closed here); default one from ``workers``.
        workers: processes of the default executor (default: one per core).
        progress: wraps the stream of finished jobs.

    Raises:
        AapdError: nothing to read, the output folder refused, a bad topic map.
    """
    recs = expand_recordings(inputs, suffixes=BAG_SUFFIXES)
    check_batch_outputs(out, {}, inputs=[*(r.path for r in recs), topic_map], force=force,
                        formats=(FORMAT,))  # fmt: skip
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    root = prepare_out_dir(out, force=force, formats=(FORMAT,))
    jobs = [IngestJob(str(r.path), r.run, str(root / f"{r.run}.parquet"), tmap)
            for r in recs]  # fmt: skip
    runs: list[dict[str, Any]] = map_in_order(
        ingest_one, jobs, executor=executor, workers=workers, warm=(), progress=progress
    )
    doc = {"format": FORMAT, "inputs": len(runs),
           "failed": sum(r["status"] != "ok" for r in runs), "runs": runs}  # fmt: skip
    with atomic_file(root / SUMMARY, force=True) as tmp:
        tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    done_out_dir(root)
    return IngestBatch(root, runs)

"""Many recordings, one run each, in parallel: ``aapd detect DIR_OR_GLOB... --out DET_DIR``.

`detect_many` expands the arguments into recordings
(`aapd_tools.workflows.recordings`), checks everything the user gave before any work
(the output folder, the repertoire, the config), then hands one `DetectJob` per
recording to an `aapd_tools.execute.Executor`. The worker (`detect_one`) reads its
recording, runs the model, writes the run's partition of the detections dataset
(`aapd_tools.model.dataset.write_run`, atomic) and returns only small things: the
per-robot summary rows, the metrics rows and onsets, the golden record. So a worker's
memory is one recording's, whatever the number of inputs, and the driver's grows only
by a few rows per run.

A recording that cannot be read (or makes the model fail) is reported and skipped: its
job returns the error instead of raising, the other runs' partitions stand, and
`BatchResult.failed` lists it (the command exits 1). A failure that is not one of ours
(`aapd_tools.errors.AapdError`) is a bug: it is reported the same way, with its
traceback kept in the summary, so one bad bag never costs the others' results.

When every job is back the driver writes ``DET_DIR/_summary.json`` (inputs, status and
rows per run, the model settings, per-robot rows, pooled metrics, warnings) and
``DET_DIR/_robots.csv`` (the per-robot table), atomically. With ``force`` an existing
folder is reused and ends holding exactly this batch's runs: partitions of runs not in
this batch (or failed now) are removed; nothing else in it is touched
(docs/decisions.md, "Many recordings: a dataset folder").
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from aapd_tools.atomic import atomic_file, check_writable
from aapd_tools.errors import AapdError, OutputError
from aapd_tools.execute import Executor, make_executor
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.dataset import partition_dir, write_run
from aapd_tools.model.detect import run_detection
from aapd_tools.model.metrics import ONSET_COLUMNS, ROW_COLUMNS, compute_metrics, summarise
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.vocab import ChannelSelection
from aapd_tools.workflows.detect import (
    detections_meta,
    open_repertoire,
    shape_metrics,
    summary_rows,
    usable_channels,
)
from aapd_tools.workflows.golden import run_record
from aapd_tools.workflows.inputs import Progress, load_config, model_warnings, read_input
from aapd_tools.workflows.recordings import expand_recordings

__all__ = ["SUMMARY", "BatchResult", "DetectJob", "detect_many", "detect_one", "prepare_out_dir"]

#: The summary file of a dataset folder (its leading ``_`` keeps Hive readers off it).
SUMMARY = "_summary.json"
#: The per-robot table beside it.
ROBOTS = "_robots.csv"
FORMAT = "aapd-detections-dataset/1"


@dataclass(frozen=True)
class DetectJob:
    """One recording for `detect_one` (picklable; paths as strings)."""

    path: str
    run: str
    out: str
    repertoire: Repertoire | None
    order: int
    channel: str
    config: str | None


class BatchResult(NamedTuple):
    """What `detect_many` wrote and found.

    Attributes:
        out: the dataset folder.
        runs: one entry per input, in input order: ``run``, ``input``, ``status``
            (``ok``/``failed``), ``rows`` or ``error``, ``elapsed_s``, ``worker``
            (pid) and ``peak_rss_mb`` (the worker's peak so far).
        robots: per-robot rows of every run (`summary_rows`).
        metrics: pooled metrics over the runs (`shape_metrics`; None without truth).
        golden: the golden record per run that succeeded.
        settings: order, matching and config hash of the model.
        warnings: the model's and ingest's warnings, once each.
    """

    out: Path
    runs: list[dict[str, Any]]
    robots: list[dict[str, Any]]
    metrics: dict[str, Any] | None
    golden: dict[str, dict[str, Any]]
    settings: dict[str, Any]
    warnings: list[str]

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The runs that failed."""
        return [r for r in self.runs if r["status"] != "ok"]


def _peak_rss_mb() -> float:
    """This process's peak resident memory in MB (ru_maxrss: KB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def _ingest_warnings(meta: dict[str, str], run: str) -> list[str]:
    raw = meta.get("aapd.ingest_warnings")
    if not raw:
        return []
    try:
        return [f"{run}: {w}" for w in json.loads(raw)]
    except ValueError:
        return [f"{run}: {raw}"]


def _detect(job: DetectJob, said: list[str]) -> dict[str, Any]:
    """Read, detect, write the partition; the small results (see `detect_one`)."""
    with model_warnings(None, said):
        table, meta = read_input(Path(job.path))
        config = load_config(Path(job.config) if job.config else None, meta)
        chans = usable_channels(job.repertoire, ChannelSelection(job.channel))
        tl = run_detection(table, config, job.repertoire, chans, job.run).timeline
        del table
    said += _ingest_warnings(meta, job.run)
    pmeta = detections_meta([meta], config, job.order, job.repertoire, [Path(job.path)])
    write_run(tl, Path(job.out), job.run, meta=pmeta)
    m = compute_metrics(tl)
    return {
        "rows": len(tl),
        "metric_rows": m.rows,
        "onsets": m.onsets,
        "truth": bool(m.ground_truth),
        "robots": summary_rows(tl),
        "golden": run_record(tl, m),
        "settings": {
            "order": job.order,
            "matching": config.matching,
            "config_hash": config.config_hash(),
        },
    }


def detect_one(job: DetectJob) -> dict[str, Any]:
    """One recording, in a worker: its partition written, its small results returned.

    Never raises for a bad recording: the result's ``status`` is ``failed`` and
    ``error`` says why (``traceback`` too when the failure is a bug, not an input).
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {"run": job.run, "input": job.path, "status": "ok"}
    said: list[str] = []
    try:
        out.update(_detect(job, said))
    except AapdError as err:
        out.update(status="failed", error=" ".join(str(err).split()))
    except Exception as err:  # a bug: reported with its traceback, the others go on
        out.update(status="failed", error=f"unexpected {type(err).__name__}: {err}",
                   traceback=traceback.format_exc())  # fmt: skip
    out.update(warnings=said, elapsed_s=time.perf_counter() - t0, worker=os.getpid(),
               peak_rss_mb=_peak_rss_mb())  # fmt: skip
    return out


def prepare_out_dir(out: Path, *, force: bool) -> Path:
    """The dataset folder, created; an existing non-empty one only with ``force``.

    Raises:
        OutputError: a file is there, or a non-empty folder without ``force``.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        msg = f"{out} is a file; a detections dataset is a folder (--out X.parquet writes one file)"
        raise OutputError(msg)
    if out.is_dir():
        if any(out.iterdir()) and not force:
            msg = f"{out} exists already and is not empty, not overwriting (use --force)"
            raise OutputError(msg)
        if not os.access(out, os.W_OK | os.X_OK):
            msg = f"{out} is not writable"
            raise OutputError(msg)
        return out
    check_writable(out)
    out.mkdir()
    return out


def _frame(parts: list[pd.DataFrame], columns: Sequence[str]) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame({c: [] for c in columns})
    return pd.concat(parts, ignore_index=True)


def _pooled(ok: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Pooled metrics over the runs, from their rows and onsets (as one timeline gives)."""
    if not any(r["truth"] for r in ok):
        return None
    ok = sorted(ok, key=lambda r: r["run"])  # the order a joined timeline has
    rows = _frame([r["metric_rows"] for r in ok], ROW_COLUMNS)
    onsets = _frame([r["onsets"] for r in ok], ONSET_COLUMNS)
    return shape_metrics(summarise(rows, onsets))


def _unique(lines: Sequence[str]) -> list[str]:
    return list(dict.fromkeys(lines))


def detect_many(
    inputs: Sequence[Path | str],
    out: Path,
    *,
    repertoire: Path | None = None,
    order: int | None = None,
    channel: ChannelSelection = ChannelSelection.both,
    config: Path | None = None,
    force: bool = False,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
) -> BatchResult:
    """Detect on every recording as its own run, in parallel (module docstring).

    Args:
        inputs: files, folders, glob patterns (`expand_recordings`).
        out: the dataset folder.
        repertoire: a learned Y_n (order n; none: order 0).
        order: the order asked for (checked against the repertoire).
        channel: which channels to run.
        config: model parameters (TOML).
        force: reuse an existing non-empty folder (its stale runs are removed).
        executor: where the jobs run (not closed here); default one from ``workers``.
        workers: processes of the default executor (default: one per core).
        progress: wraps the stream of finished jobs.

    Raises:
        AapdError: nothing to read, an output that exists, a bad repertoire or config.
    """
    recs = expand_recordings(inputs)
    rep, want = open_repertoire(repertoire, order)
    if config is not None:
        ModelConfig.from_toml(config)  # a bad config is a usage error, found now
    root = prepare_out_dir(out, force=force)
    jobs = [DetectJob(str(r.path), r.run, str(root), rep, want, channel.value,
                      str(config) if config else None) for r in recs]  # fmt: skip
    results: list[dict[str, Any]] = [{} for _ in jobs]
    own = executor is None
    ex = executor or make_executor(workers, warm=("model",))
    try:
        done: Any = ex.map_unordered(detect_one, jobs)
        if progress is not None:
            done = progress(done, len(jobs))
        for i, res in done:
            results[i] = res
    finally:
        if own:
            ex.close()
    return _finish(root, results, force=force)


def _finish(root: Path, results: list[dict[str, Any]], *, force: bool) -> BatchResult:
    """Remove stale partitions, write the summary and the robots table, the result."""
    ok = [r for r in results if r["status"] == "ok"]
    if force:
        keep = {partition_dir(root, r["run"]).name for r in ok}
        for p in root.iterdir():
            if p.is_dir() and p.name.startswith("run=") and p.name not in keep:
                shutil.rmtree(p)
    robots = [row for r in sorted(ok, key=lambda r: r["run"]) for row in r["robots"]]
    metrics = _pooled(ok)
    settings = ok[0]["settings"] if ok else {}
    said = _unique([w for r in results for w in r.get("warnings", [])])
    runs: list[dict[str, Any]] = [
        {k: r.get(k) for k in ("run", "input", "status", "rows", "error", "traceback",
                               "elapsed_s", "worker", "peak_rss_mb") if k in r}
        for r in results
    ]  # fmt: skip
    doc = {"format": FORMAT, "inputs": len(results), "ok": len(ok),
           "failed": len(results) - len(ok), "settings": settings, "runs": runs,
           "metrics": metrics, "warnings": said}  # fmt: skip
    columns = ["run", "robot", "channel", "detections", "first_onset_s", "time_detected_s",
               "diagnosis"]  # fmt: skip
    with atomic_file(root / ROBOTS, force=True) as tmp:
        pd.DataFrame(robots, columns=columns).to_csv(tmp, index=False)
    with atomic_file(root / SUMMARY, force=True) as tmp:
        tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    golden = {r["run"]: r["golden"] for r in ok}
    return BatchResult(root, runs, robots, metrics, golden, settings, said)

"""Many recordings, one run each, in parallel: ``aapd detect DIR_OR_GLOB... --out DET_DIR``.

`detect_many` expands the arguments into recordings
(`aapd_tools.workflows.recordings`), checks every output before any work
(`check_batch_outputs`: the folder, and the command's other outputs with
`aapd_tools.atomic.check_outputs`), reads what the user gave (the topic map, the
repertoire, the config, the detector: ``--detector``/``--train``/``--model``/``--set``,
fitted here once, `aapd_tools.workflows.detect.pick_detector`), then hands one
`DetectJob` per recording to an `aapd_tools.execute.Executor`, each carrying the fitted
detector. The worker (`detect_one`) reads its recording (with the topic map), runs the
detector as the one-file form does
(`aapd_tools.workflows.detect.detect_input`), writes the run's partition of the
detections dataset (`aapd_tools.model.dataset.write_run`, atomic, with the run's
warnings in its metadata, `aapd_tools.warnlog`) and returns only small things: the
per-robot summary rows (computations and verdict: "not judged" below
``MIN_COMPUTATIONS``), the metrics rows, onsets and earliness profile, the golden
record, the warnings. So a worker's memory is one recording's, whatever the number of
inputs, and the driver's grows only by a few rows per run.

A recording that cannot be read (or makes the model fail) is reported and skipped: its
job returns the error (naming the input) instead of raising, the other runs'
partitions stand, and `BatchResult.failed` lists it (the command exits 1). A failure
that is not one of ours (`aapd_tools.errors.AapdError`) is a bug: it is reported the
same way, with its traceback kept in the summary, so one bad bag never costs the
others' results.

Before any job the folder is marked as a batch's (``DET_DIR/_incomplete.json``, removed
once the summary is written), so a batch that was interrupted (or died) leaves a folder
``--force`` replaces (docs/decisions.md, "Interrupts"). When every job is back the
driver writes ``DET_DIR/_summary.json`` (inputs, status and
rows per run, the model settings, pooled metrics, warnings) and ``DET_DIR/_robots.csv``
(the per-robot table), atomically. With ``force`` an existing dataset folder is reused
and ends holding exactly this batch's runs: partitions of runs not in this batch (or
failed now) are removed; nothing else in it is touched; a folder a batch did not write
is refused even with ``force`` (docs/decisions.md, "Many recordings: a dataset folder").
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import pandas as pd

from aapd_tools.atomic import atomic_file, check_outputs, check_writable, sweep_leftovers
from aapd_tools.errors import AapdError, OutputError
from aapd_tools.execute import Executor, map_in_order
from aapd_tools.ingest import load_topic_map
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.dataset import is_dataset, partition_dir, write_run
from aapd_tools.model.detectors import AapdDetector
from aapd_tools.model.earliness import PROFILE_COLUMNS
from aapd_tools.model.metrics import ONSET_COLUMNS, ROW_COLUMNS, compute_metrics, summarise
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.severity import spearman_at_onsets
from aapd_tools.vocab import ChannelSelection
from aapd_tools.warnlog import WarningLog
from aapd_tools.workflows.detect import (
    detect_input,
    detections_meta,
    judgement,
    open_repertoire,
    pick_detector,
    shape_metrics,
    span_s,
    summary_rows,
)
from aapd_tools.workflows.detectors import detector_meta
from aapd_tools.workflows.golden import detector_settings, run_record
from aapd_tools.workflows.inputs import Progress, read_run
from aapd_tools.workflows.recordings import expand_recordings

if TYPE_CHECKING:
    from aapd_tools.ingest import TopicMap

__all__ = [
    "FORMAT",
    "INCOMPLETE",
    "ROBOTS",
    "SUMMARY",
    "BatchResult",
    "DetectJob",
    "check_batch_outputs",
    "check_out_dir",
    "detect_many",
    "detect_one",
    "done_out_dir",
    "prepare_out_dir",
]

#: The summary file of a dataset folder (its leading ``_`` keeps Hive readers off it).
SUMMARY = "_summary.json"
#: The per-robot table beside it.
ROBOTS = "_robots.csv"
#: The mark of a batch under way (or interrupted): written first, removed last.
INCOMPLETE = "_incomplete.json"
#: The ``format`` of a detections dataset's ``_summary.json``.
FORMAT = "aapd-detections-dataset/1"
#: The onset columns a run returns for the pooled severity figure (`spearman_at_onsets`;
#: docs/decisions.md, "Variants through the front door").
SEVERITY_COLUMNS = ("onset", "channel", "d_true", "d_est")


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
    topic_map: TopicMap | None = None
    detector: Any = None  # a fitted peer or AAPD (`pick_detector`); None: plain AAPD
    detector_meta: tuple[tuple[str, str], ...] = ()  # its ``aapd.detector*`` metadata


class BatchResult(NamedTuple):
    """What `detect_many` wrote and found.

    Attributes:
        out: the dataset folder.
        runs: one entry per input, in input order: ``run``, ``input``, ``status``
            (``ok``/``failed``), ``rows`` or ``error``, ``judged`` (every robot ×
            channel had enough computations), ``elapsed_s``, ``worker`` (pid) and
            ``peak_rss_mb`` (the worker's peak so far).
        robots: per-robot rows of every run (`summary_rows`: computations, verdict).
        metrics: pooled metrics over the runs (`shape_metrics`; None without truth).
        golden: the golden record per run that succeeded.
        settings: order, matching and config hash of the model, the detector's name
            and training fingerprint.
        warnings: the training's warnings, then every run's (reading, model,
            judgement), each line naming its run, once each.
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


def _one_thread(detector: Any) -> Any:
    """One BLAS/OpenMP thread for a peer in a worker: its scikit-learn runtime may have
    been loaded by the driver's fit before the fork, after which the worker's
    ``OMP_NUM_THREADS`` is not read again (`aapd_tools.execute.worker`)."""
    if detector is None or isinstance(detector, AapdDetector):
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1)


def _detect(job: DetectJob, log: WarningLog) -> dict[str, Any]:
    """Read, detect, write the partition; the small results (see `detect_one`)."""
    config = Path(job.config) if job.config else None
    item = read_run(Path(job.path), job.run, config, job.topic_map)
    with _one_thread(job.detector):
        tl = detect_input(item, job.repertoire, ChannelSelection(job.channel), log,
                          prefix=job.run, detector=job.detector)  # fmt: skip
    spans = {job.run: span_s(item.table)}
    meta, cfg = item.meta, item.config
    del item
    robots = summary_rows(tl)
    log.extend(judgement(robots, cfg, spans))
    pmeta = detections_meta([meta], cfg, job.order, job.repertoire, [Path(job.path)])
    pmeta |= dict(job.detector_meta)
    write_run(tl, Path(job.out), job.run, meta=pmeta | log.meta())
    m = compute_metrics(tl)
    return {
        "rows": len(tl),
        "judged": all(r["judged"] for r in robots) and bool(robots),
        "metric_rows": m.rows,
        "onsets": m.onsets,
        "limit": m.limit,
        "truth": bool(m.ground_truth),
        "robots": robots,
        "golden": run_record(tl, m),
        "severity": tl.loc[tl["onset"].to_numpy(dtype=bool), list(SEVERITY_COLUMNS)],
        "settings": {
            "order": job.order,
            "matching": cfg.matching,
            "config_hash": cfg.config_hash(),
            **detector_settings(dict(job.detector_meta)),
        },
    }


def detect_one(job: DetectJob) -> dict[str, Any]:
    """One recording, in a worker: its partition written, its small results returned.

    Never raises for a bad recording: the result's ``status`` is ``failed`` and
    ``error`` says why (``traceback`` too when the failure is a bug, not an input).
    The warnings of a run that failed are dropped (the error is what the user reads).
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {"run": job.run, "input": job.path, "status": "ok"}
    log = WarningLog()
    try:
        out.update(_detect(job, log))
    except AapdError as err:
        out.update(status="failed", error=" ".join(str(err).split()))
    except Exception as err:  # a bug: reported with its traceback, the others go on
        out.update(status="failed", error=f"unexpected {type(err).__name__}: {err}",
                   traceback=traceback.format_exc())  # fmt: skip
    out.update(warnings=log.lines if out["status"] == "ok" else [],
               elapsed_s=time.perf_counter() - t0, worker=os.getpid(),
               peak_rss_mb=_peak_rss_mb())  # fmt: skip
    return out


def _ours(out: Path, formats: Sequence[str]) -> bool:
    """Whether a folder is one a batch wrote (run=<name> partitions, our summary, or the
    mark of one that did not finish)."""
    if is_dataset(out):
        return True
    for name in (SUMMARY, INCOMPLETE):
        try:
            doc = json.loads((out / name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(doc, dict) and doc.get("format") in formats:
            return True
    return False


def check_out_dir(out: Path, *, force: bool, formats: Sequence[str] = (FORMAT,)) -> Path:
    """Check a batch's output folder before any work (nothing is made yet).

    A new folder needs a parent that takes files; an existing empty one is used; a
    non-empty one only with ``force`` and only when a batch wrote it (``formats``:
    its summary's format, or run=<name> partitions): ``--force`` never writes into a
    folder of other things.

    Raises:
        OutputError: a file is there, a non-empty folder without ``force`` or not ours,
            a folder that is not writable, a parent that is missing or not writable.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        msg = f"{out} is a file; a detections dataset is a folder (--out X.parquet writes one file)"
        raise OutputError(msg)
    if not out.is_dir():
        return check_writable(out, folder=True)
    if any(out.iterdir()):
        if not force:
            msg = f"{out} exists already and is not empty, not overwriting (use --force)"
            raise OutputError(msg)
        if not _ours(out, formats):
            msg = (
                f"{out} is a folder of other things (no {SUMMARY}, no run=<name> "
                "partitions); not writing into it, even with --force: give a new folder"
            )
            raise OutputError(msg)
    if not os.access(out, os.W_OK | os.X_OK):
        msg = f"{out} is not writable"
        raise OutputError(msg)
    return out


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def check_batch_outputs(
    out: Path, others: dict[str, Path | None], *, inputs: Iterable[Path | str | None],
    force: bool, formats: Sequence[str] = (FORMAT,),
) -> None:  # fmt: skip
    """Every output of a many-input command, together, before any work: the other
    outputs (`aapd_tools.atomic.check_outputs`: the same path twice, an output that is
    an input), then the folder (`check_out_dir`), which may be neither an input nor
    another output."""
    given = [Path(p) for p in inputs if p is not None]
    check_outputs(others, inputs=given, force=force)
    for opt, path in others.items():
        if path is not None and _same(Path(path), Path(out)):
            msg = f"--out and {opt} name the same path {out}; give each its own"
            raise OutputError(msg)
    for src in given:
        if _same(src, Path(out)):
            msg = f"--out {out} is an input of this command; give a new folder"
            raise OutputError(msg)
    check_out_dir(out, force=force, formats=formats)


def prepare_out_dir(out: Path, *, force: bool, formats: Sequence[str] = (FORMAT,)) -> Path:
    """The output folder, checked (`check_out_dir`), created, swept of what killed
    workers' atomic writes left (`aapd_tools.atomic.sweep_leftovers`) and marked as a
    batch's under way (`INCOMPLETE`, with the first of ``formats``) before anything else
    in it."""
    out = check_out_dir(out, force=force, formats=formats)
    try:
        out.mkdir(exist_ok=True)
    except OSError as err:
        msg = f"{out} not made: {err.strerror or err}"
        raise OutputError(msg) from None
    sweep_leftovers(out)  # the half-written files of workers killed by an interrupt
    doc = {"format": formats[0], "note": "a batch that has not finished (or was interrupted) "
           "wrote this folder; rerun it with --force to replace it"}  # fmt: skip
    with atomic_file(out / INCOMPLETE, force=True) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return out


def done_out_dir(out: Path) -> None:
    """The batch's summary is written: its folder is no longer marked under way."""
    (Path(out) / INCOMPLETE).unlink(missing_ok=True)


def _frame(parts: list[pd.DataFrame], columns: Sequence[str]) -> pd.DataFrame:
    parts = [p for p in parts if len(p)]
    if not parts:
        return pd.DataFrame({c: [] for c in columns})
    return pd.concat(parts, ignore_index=True)


def _pooled(ok: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Pooled metrics over the runs, from their rows, onsets and earliness profiles (as
    one joined timeline gives)."""
    if not any(r["truth"] for r in ok):
        return None
    ok = sorted(ok, key=lambda r: r["run"])  # the order a joined timeline has
    rows = _frame([r["metric_rows"] for r in ok], ROW_COLUMNS)
    onsets = _frame([r["onsets"] for r in ok], ONSET_COLUMNS)
    limit = _frame([r["limit"] for r in ok], PROFILE_COLUMNS)
    sev = _frame([r["severity"] for r in ok], SEVERITY_COLUMNS)
    return shape_metrics(summarise(rows, onsets, None, limit), spearman_at_onsets(sev))


def detect_many(
    inputs: Sequence[Path | str],
    out: Path,
    *,
    repertoire: Path | None = None,
    order: int | None = None,
    channel: ChannelSelection = ChannelSelection.both,
    config: Path | None = None,
    topic_map: Path | None = None,
    force: bool = False,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    detector: str = "aapd",
    train: Sequence[Path] = (),
    model: Path | None = None,
    params: dict[str, Any] | None = None,
) -> BatchResult:
    """Detect on every recording as its own run, in parallel (module docstring).

    Args:
        inputs: files, folders, glob patterns (`expand_recordings`).
        out: the dataset folder.
        repertoire: a learned Y_n (order n; none: order 0).
        order: the order asked for (checked against the repertoire).
        channel: which channels to run.
        config: model parameters (TOML).
        topic_map: the topic map (TOML) for bags with other topic names.
        force: reuse an existing dataset folder (its stale runs are removed).
        executor: where the jobs run (not closed here); default one from ``workers``.
        workers: processes of the default executor (default: one per core).
        progress: wraps the stream of finished jobs.
        detector, train, model, params: the detector (as for
            `aapd_tools.workflows.detect.detect_files`), fitted once, here, before any
            job; every run is detected with it.

    Raises:
        AapdError: nothing to read, an output refused, a bad repertoire, config, topic
            map or detector option, a training input that cannot be read.
    """
    recs = expand_recordings(inputs)
    given = [*(r.path for r in recs), repertoire, config, topic_map, model, *train]
    check_batch_outputs(out, {}, inputs=given, force=force)
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    rep, want = open_repertoire(repertoire, order if model is None and not train else None)
    if config is not None:
        ModelConfig.from_toml(config)  # a bad config is a usage error, found now
    pre = WarningLog()  # the training's warnings
    det, rep, want = pick_detector(detector, train=train, model=model, rep=rep, want=want,
                                   order=order, config=config, params=params,
                                   topic_map=tmap, log=pre)  # fmt: skip
    dmeta = tuple(detector_meta(det if det is not None else AapdDetector(repertoire=rep)).items())
    root = prepare_out_dir(out, force=force)
    jobs = [DetectJob(str(r.path), r.run, str(root), rep, want, channel.value,
                      str(config) if config else None, tmap, det, dmeta)
            for r in recs]  # fmt: skip
    results: list[dict[str, Any]] = map_in_order(
        detect_one, jobs, executor=executor, workers=workers, warm=("model",), progress=progress
    )
    desc = json.loads(dict(dmeta)["aapd.detector_params"])
    return _finish(root, results, force=force, pre=pre.lines, detector=desc)


#: The columns of ``_robots.csv`` (`summary_rows`; d_est: the lowest severity estimate).
ROBOT_COLUMNS = ("run", "robot", "channel", "computations", "judged", "verdict", "detections",
                 "first_onset_s", "time_detected_s", "diagnosis", "d_est")  # fmt: skip


def _finish(
    root: Path, results: list[dict[str, Any]], *, force: bool, pre: Sequence[str] = (),
    detector: dict[str, Any] | None = None,
) -> BatchResult:  # fmt: skip
    """Remove stale partitions, write the summary and the robots table, the result
    (``pre``: the driver's warnings, before the runs'; ``detector``: its description)."""
    ok = [r for r in results if r["status"] == "ok"]
    if force:
        keep = {partition_dir(root, r["run"]).name for r in ok}
        for p in root.iterdir():
            if p.is_dir() and p.name.startswith("run=") and p.name not in keep:
                shutil.rmtree(p)
    robots = [row for r in sorted(ok, key=lambda r: r["run"]) for row in r["robots"]]
    metrics = _pooled(ok)
    settings = ok[0]["settings"] if ok else {}
    log = WarningLog()
    log.extend(pre)
    for r in results:
        log.extend(r.get("warnings", []))
    runs: list[dict[str, Any]] = [
        {k: r.get(k) for k in ("run", "input", "status", "rows", "judged", "error",
                               "traceback", "elapsed_s", "worker", "peak_rss_mb") if k in r}
        for r in results
    ]  # fmt: skip
    doc = {"format": FORMAT, "inputs": len(results), "ok": len(ok),
           "failed": len(results) - len(ok), "settings": settings, "runs": runs,
           "metrics": metrics, "detector": detector, "warnings": log.lines}  # fmt: skip
    with atomic_file(root / ROBOTS, force=True) as tmp:
        pd.DataFrame(robots, columns=list(ROBOT_COLUMNS)).to_csv(tmp, index=False)
    with atomic_file(root / SUMMARY, force=True) as tmp:
        tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    done_out_dir(root)
    golden = {r["run"]: r["golden"] for r in ok}
    return BatchResult(root, runs, robots, metrics, golden, settings, log.lines)

"""``aapd detect``'s job: recordings -> a detections timeline file, summaries for the user.

`detect_files` checks every output before any work (`aapd_tools.atomic.check_outputs`),
loads the repertoire (its order is the model's) or the detector the options ask for
(``--detector``/``--train``/``--model``/``--set``: `pick_detector`, fitted once, on
training recordings read with the same topic map), runs it over every input
(`aapd_tools.workflows.inputs`, with the command's topic map), writes, when asked, an
annotated MCAP copy of the input, then the joined timeline with the merged metadata and
every warning of the run (`aapd_tools.warnlog`) and the detector's name, parameters and
training fingerprint (`aapd_tools.workflows.detectors.detector_meta`). `summary_rows`
(with each robot × channel's computations and verdict, `aapd_tools.model.judged`) and
`metrics_summary` shape what the command prints. `detect_input` (one input through the model, its
warnings logged, an error naming it), `span_s` and `judgement` are shared with the
many-input form, which runs each input as its own job (`aapd_tools.workflows.batch`).

With the paper's model (no fitted or peer detector) and without ``--annotate`` every
input streams (`aapd_tools.workflows.stream_detect`): each is read in time chunks (a bag
ingested one robot at a time), detected chunk by chunk and written in pieces of whole
robots, the summaries gathered per piece; the file is identical to the in-memory pass,
and memory does not grow with the duration (docs/decisions.md, "Streaming long
recordings", "Streaming bags"). ``stream=False`` reads every input whole.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools import __version__
from aapd_tools.atomic import check_outputs
from aapd_tools.channels import load_channels
from aapd_tools.errors import ModelError, OutputError
from aapd_tools.ingest import load_topic_map
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import concat_timelines, run_detection
from aapd_tools.model.detectors.aapd import AapdDetector
from aapd_tools.model.judged import judgement_lines, verdict
from aapd_tools.model.metrics import (
    MIN_COMPUTATIONS,
    compute_metrics,
    has_ground_truth,
    jsonable,
)
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.severity import spearman_at_onsets
from aapd_tools.model.timeline import write_timeline
from aapd_tools.provenance import command
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S, samples_to_s
from aapd_tools.vocab import ChannelChoice, ChannelSelection, DetectorName
from aapd_tools.warnlog import LEGACY_KEYS, META_KEY, WarningLog
from aapd_tools.workflows.detectors import detector_meta, resolve_detector
from aapd_tools.workflows.inputs import InputRun, Progress, iter_runs
from aapd_tools.workflows.recordings import split_folders
from aapd_tools.workflows.stream_detect import Hooks, stream_files
from aapd_tools.workflows.swarm import check_swarm_inputs, join_runs

if TYPE_CHECKING:
    from aapd_tools.annotate import AnnotateResult
    from aapd_tools.ingest import TopicMap

__all__ = [
    "DetectResult",
    "comparison_metrics",
    "detect_files",
    "detect_input",
    "detections_meta",
    "judgement",
    "metrics_summary",
    "open_repertoire",
    "pick_detector",
    "shape_metrics",
    "span_s",
    "summary_rows",
]

#: Input metadata that describes the file, not the recording (not carried over).
_FILE_KEYS = {"aapd.schema_version", "aapd.sample_rate_hz", META_KEY, *LEGACY_KEYS}


class DetectResult(NamedTuple):
    """What `detect_files` wrote and found.

    Attributes:
        out: the detections file.
        order: the model order (the repertoire's, 0 without one).
        matching: the reading of Eq. (1) the model used.
        timeline: the detections table written (None when streamed: read the file).
        meta: its ``aapd.*`` metadata.
        robots: `summary_rows` of the timeline.
        metrics: `metrics_summary` of the timeline (None without ground truth).
        warnings: every warning of the run (reading, model, judgement, annotate), once each.
        judged: every robot × channel had enough computations to judge.
        annotated: what ``--annotate`` wrote (None without it).
        rows: the rows written.
        detector: the detector's name (aapd or a peer, `aapd_tools.model.detectors`).
    """

    out: Path
    order: int
    matching: str
    timeline: pd.DataFrame | None
    meta: dict[str, str]
    robots: list[dict[str, Any]]
    metrics: dict[str, Any] | None
    warnings: list[str]
    judged: bool
    annotated: AnnotateResult | None
    rows: int
    detector: str = DetectorName.aapd.value


def open_repertoire(path: Path | None, order: int | None) -> tuple[Repertoire | None, int]:
    """The repertoire at ``path`` (or none) and the model order it gives.

    Raises:
        ModelError: ``order`` does not match the repertoire's (or needs one).
    """
    rep = Repertoire.load(path) if path is not None else None
    want = rep.order if rep is not None else 0
    if order is not None and order != want:
        msg = (
            f"--order {order} does not match the repertoire (a Y_{want} feeds order {want})"
            if rep is not None
            else f"--order {order} needs --repertoire (a learned Y_{order})"
        )
        raise ModelError(msg)
    return rep, want


def _channels(
    rep: Repertoire | None, selection: ChannelChoice, extra: Sequence[str] = ()
) -> tuple[str, ...]:
    """The selected channels the repertoire can serve (a warning names those it cannot);
    ``extra``: a channel file's channels, run beside motor and sensor when no name is
    chosen (``--channel both``, the default)."""
    channels = tuple(str(c) for c in selection.channels)
    if selection is ChannelSelection.both:
        channels = tuple(dict.fromkeys([*channels, *extra]))
    if rep is None:
        return channels
    chans = tuple(c for c in channels if c in rep.channels)
    if not chans:
        have = ", ".join(rep.channels)
        msg = f"repertoire holds {have} paratopes only; it cannot be used for {selection.value}"
        raise ModelError(msg)
    if len(chans) < len(channels):
        missing = sorted(set(channels) - set(chans))
        warnings.warn(
            f"repertoire has no {', '.join(missing)} channel: running {', '.join(chans)}",
            ModelWarning,
            stacklevel=1,
        )
    for c in chans:
        if rep.size(c) == 0:
            warnings.warn(
                f"the Y_{rep.order} repertoire holds no {c} paratopes: order {rep.order} on "
                f"{c} adds nothing to order 0 (train it on runs in which {c} degrades)",
                ModelWarning,
                stacklevel=1,
            )
    return chans


def detect_input(
    item: InputRun, rep: Repertoire | None, channel: ChannelChoice, log: WarningLog, *,
    prefix: str = "", detector: Any = None,
) -> pd.DataFrame:  # fmt: skip
    """One input through the model (or ``detector``, `pick_detector`'s): its detections
    timeline.

    The input's stored warnings and the model's go into ``log`` (each line starting
    with ``prefix`` when given); a `ModelError` names the input (e.g. a one-robot bag
    among several), and a block that raises adds no model warning. AAPD runs with the
    input's own config (LPF from its scenario) and, fitted, the detector's Y and engine.
    """
    log.extend(item.warnings, prefix=prefix)
    with log.capture(prefix=prefix):
        chans = _channels(rep, channel, [c.name for c in item.config.channels])
        try:
            if detector is None:
                tl = run_detection(item.table, item.config, rep, chans, item.run,
                                   candidates=False).timeline  # fmt: skip
            elif isinstance(detector, AapdDetector):
                eng = detector.params.engine
                tl = run_detection(item.table, item.config, rep, chans, item.run, engine=eng,
                                   candidates=False).timeline  # fmt: skip
            else:
                tl = detector.detect(item.table, run=item.run, channels=chans)
        except ModelError as err:
            raise ModelError(f"{item.run}: {err}") from None
    return tl


def span_s(table: pd.DataFrame) -> float:
    """The seconds a telemetry table spans (the last sample's period included)."""
    t = table["t_ns"].to_numpy()
    return float(t.max() - t.min()) / NS_PER_S + SAMPLE_PERIOD_S if len(t) else 0.0


def judgement(
    rows: Sequence[dict[str, Any]], config: ModelConfig, spans: dict[str, float]
) -> list[str]:
    """The "too little to judge" warnings of `summary_rows` (`aapd_tools.model.judged`)."""
    return judgement_lines(rows, min_computations=MIN_COMPUTATIONS, span_s=spans,
                           window_s=config.window_len * SAMPLE_PERIOD_S)  # fmt: skip


def detections_meta(
    metas: Sequence[dict[str, str]],
    config: ModelConfig,
    order: int,
    rep: Repertoire | None,
    inputs: Sequence[Path],
) -> dict[str, str]:
    """The detections file's metadata: what every input agrees on, plus the model's and
    the provenance a report shows (the package version that detected and the ``aapd``
    command line, `aapd_tools.provenance`)."""
    first = metas[0]  # keep the input metadata every input agrees on (scenario, seed, ...)
    meta = {
        k: v for k, v in first.items() if k not in _FILE_KEYS and all(m.get(k) == v for m in metas)
    }
    meta |= {
        "aapd.config": config.to_json(),
        "aapd.config_hash": config.config_hash(),
        "aapd.matching": config.matching,
        "aapd.order": str(order),
        "aapd.repertoire": json.dumps(rep.provenance(), sort_keys=True) if rep else "",
        "aapd.inputs": json.dumps([str(p) for p in inputs]),
        "aapd.detect_version": __version__,
        "aapd.command": command(),
    }
    return meta


def detect_files(
    inputs: Sequence[Path],
    out: Path,
    *,
    repertoire: Path | None = None,
    order: int | None = None,
    channel: ChannelChoice = ChannelSelection.both,
    config: Path | None = None,
    topic_map: Path | None = None,
    channels: Path | None = None,
    annotate: Path | None = None,
    force: bool = False,
    log: WarningLog | None = None,
    progress: Progress | None = None,
    detector: str = DetectorName.aapd.value,
    train: Sequence[Path] = (),
    model: Path | None = None,
    params: dict[str, Any] | None = None,
    stream: bool = True,
    as_swarm: bool = False,
) -> DetectResult:
    """Run the model over recordings and write the detections timeline (module docstring).

    Args:
        inputs: bags or telemetry Parquet files; each file's stem names its run.
        out: the detections Parquet file.
        repertoire: a learned Y_n (the model runs at order n; none: order 0).
        order: the order asked for (checked against the repertoire).
        channel: which channels to run.
        config: model parameters (TOML).
        topic_map: the topic map (TOML) for bags with other topic names.
        channels: a channel file (`aapd_tools.channels`): its channels run beside (or
            instead of) motor and sensor; the inputs are then read whole (not streamed).
        annotate: also write this MCAP (the input's messages plus detection topics).
        force: replace existing outputs.
        log: collects every warning (reading, model, judgement, annotate); a new one
            when None.
        progress: wraps the iteration over the inputs.
        detector: which detector (`aapd_tools.workflows.detectors.resolve_detector`).
        train: recordings to fit it on first (read with ``topic_map``).
        model: a fitted model file instead.
        params: the detector's parameters (``--set``; not with ``model``).
        stream: stream the inputs through the paper's model (module docstring; False:
            read each whole; the same file either way).
        as_swarm: the inputs are runs of one robot, judged as one swarm aligned by time
            since each start (`aapd_tools.workflows.swarm`).

    Raises:
        AapdError: an output is refused, an input, the repertoire or the detector
            options cannot be used.
    """
    given = [*inputs, repertoire, config, topic_map, channels, model, *train]
    check_outputs({"--out": out, "--annotate": annotate}, inputs=given, force=force)
    inputs = split_folders(inputs)  # a folder of separate recordings: one run each
    if annotate is not None and len(inputs) != 1:
        msg = f"--annotate takes exactly one input recording, got {len(inputs)}"
        raise OutputError(msg)
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    specs = load_channels(channels) if channels is not None else ()
    if as_swarm:
        check_swarm_inputs(inputs)
    stream = stream and not specs and not as_swarm
    rep, want = open_repertoire(repertoire, order if model is None and not train else None)
    log = log if log is not None else WarningLog()
    det, rep, want = pick_detector(detector, train=train, model=model, rep=rep, want=want,
                                   order=order, config=config, params=params,
                                   topic_map=tmap, log=log)  # fmt: skip
    # the paper's model streams through every input; a fitted or peer detector takes a
    # whole table, and --annotate copies the input's messages beside the detections of
    # the whole timeline, so those read each input in memory
    if stream and det is None and annotate is None:
        hooks = Hooks(lambda metas, cfg: detections_meta(metas, cfg, want, rep, inputs)
                      | detector_meta(AapdDetector(config=cfg, repertoire=rep)),
                      lambda: _channels(rep, channel), summary_rows, judgement)  # fmt: skip
        got = stream_files(inputs, out, config, rep, log, hooks, force=force, progress=progress,
                           topic_map=tmap)  # fmt: skip
        return DetectResult(
            out, want, got.config.matching, None, got.meta, got.robots,
            shape_metrics(got.summary) if got.summary is not None else None, log.lines,
            all(r["judged"] for r in got.robots) and bool(got.robots), None, got.n_rows,
        )  # fmt: skip
    timelines: list[pd.DataFrame] = []
    configs: list[ModelConfig] = []
    metas: list[dict[str, str]] = []
    spans: dict[str, float] = {}
    runs: Iterable[InputRun] = iter_runs(inputs, config, topic_map=tmap, progress=progress,
                                         channels=specs)  # fmt: skip
    if as_swarm:
        runs = [join_runs(list(runs))]
    many = len(inputs) > 1 and not as_swarm
    for item in runs:
        pre = item.run if many else ""
        timelines.append(detect_input(item, rep, channel, log, prefix=pre, detector=det))
        configs.append(item.config)
        metas.append(item.meta)
        spans[item.run] = span_s(item.table)
    timeline = concat_timelines(timelines)
    cfg = configs[0]
    rows = summary_rows(timeline)
    log.extend(judgement(rows, cfg, spans))
    meta = detections_meta(metas, cfg, want, rep, inputs)
    meta |= detector_meta(det if det is not None else AapdDetector(config=cfg, repertoire=rep))
    annotated = None
    if annotate is not None:
        from aapd_tools.annotate import annotate_detections

        annotated = annotate_detections(inputs, timeline, annotate, meta=meta,
                                        topic_map=tmap, force=force)  # fmt: skip
        log.extend(annotated.warnings)
    write_timeline(timeline, out, meta=meta | log.meta(), force=force)
    return DetectResult(
        out, want, cfg.matching, timeline, meta, rows, metrics_summary(timeline), log.lines,
        all(r["judged"] for r in rows) and bool(rows), annotated, len(timeline),
        det.name if det is not None else DetectorName.aapd.value,
    )  # fmt: skip


def pick_detector(
    detector: str, *, train: Sequence[Path], model: Path | None, rep: Repertoire | None,
    want: int, order: int | None, config: Path | None, params: dict[str, Any] | None,
    topic_map: TopicMap | None = None, log: WarningLog | None = None,
) -> tuple[Any, Repertoire | None, int]:  # fmt: skip
    """(the detector, None for plain AAPD; AAPD's Y; the model order) from the options:
    `aapd_tools.workflows.detectors.resolve_detector`, fitted here once when ``train``
    is given (its recordings read with ``topic_map``, their warnings into ``log``).

    Raises:
        ModelError, ConfigError: conflicting options, ``--order`` not the fitted model's.
    """
    if detector == DetectorName.aapd and model is None and not train and not params:
        return None, rep, want
    det, _ = resolve_detector(detector, train=train, model=model, repertoire=rep,
                              config=config, params=params, topic_map=topic_map,
                              log=log)  # fmt: skip
    if det.name != DetectorName.aapd:
        return det, None, 0
    if order is not None and order != det.order:
        msg = f"--order {order} does not match the fitted AAPD model (order {det.order})"
        raise ModelError(msg)
    return det, det.repertoire_, det.order


def summary_rows(
    timeline: pd.DataFrame, min_computations: int = MIN_COMPUTATIONS
) -> list[dict[str, Any]]:
    """Per run, robot and channel: computations, verdict, onsets, first onset, time
    detected, diagnosis (`aapd_tools.model.judged`)."""
    rows: list[dict[str, Any]] = []
    if len(timeline) == 0:
        return rows
    keys = ["run", "robot", "channel"]
    sums = timeline.groupby(keys, observed=True)[["detected", "computed"]].sum()  # one pass
    onsets = timeline[timeline["onset"]]
    by_key = dict(iter(onsets.groupby(keys, observed=True)))
    low = _lowest(timeline, keys)
    for (run, robot, ch), n_detected, n_computed in zip(
        sums.index, sums["detected"].to_numpy(), sums["computed"].to_numpy(), strict=True
    ):
        on = by_key.get((run, robot, ch))  # None: no onset (most robots; no pandas work)
        n_on = 0 if on is None else len(on)
        diag = None if on is None else on["diagnosis"].astype(object).dropna()
        n = int(n_computed)
        rows.append(
            {
                "run": str(run),
                "robot": str(robot),
                "channel": str(ch),
                "computations": n,
                "judged": n >= min_computations,
                "verdict": verdict(n, n_on, min_computations).value,
                "detections": n_on,
                "first_onset_s": None if on is None else float(on["t_ns"].iloc[0]) / NS_PER_S,
                "time_detected_s": samples_to_s(n_detected),
                "diagnosis": str(diag.mode().iloc[0]) if diag is not None and len(diag) else None,
                "d_est": low.get((run, robot, ch)),
            }
        )
    return rows


def _lowest(timeline: pd.DataFrame, keys: list[str]) -> dict[tuple, float | None]:
    """The lowest severity estimate d_est over each group's detected rows (None if none)."""
    if "d_est" not in timeline:
        return {}
    det = timeline[timeline["detected"].to_numpy(dtype=bool)]
    low = det.groupby(keys, observed=True)["d_est"].min()  # NaN when none is finite
    return {k: (float(v) if np.isfinite(v) else None) for k, v in low.items()}


def metrics_summary(timeline: pd.DataFrame) -> dict[str, Any] | None:
    """Pooled Ψ_T, Ψ_F, median δ and the earliness limit per channel (JSON-able), when
    there is ground truth."""
    if not has_ground_truth(timeline):
        return None
    return shape_metrics(compute_metrics(timeline).summary, spearman_at_onsets(timeline))


def shape_metrics(summary: dict[str, Any], rho: dict[str, float] | None = None) -> dict[str, Any]:
    """`metrics_summary`'s shape of an `aapd_tools.model.metrics.summarise` result;
    ``rho``: the severity figure ρ(d_est, d_true) over TP onsets per channel
    (`aapd_tools.model.severity.spearman_at_onsets`)."""
    rho = rho or {}
    out = {}
    for ch, s in summary.items():
        pooled = s.get("pooled", {})
        out[ch] = {
            "psi_t": pooled.get("psi_t"),
            "psi_f": pooled.get("psi_f"),
            "psi_t_median": s.get("psi_t"),
            "psi_f_median": s.get("psi_f"),
            "delta_tp": s.get("delta_tp"),
            "delta_all": s.get("delta_all"),
            "tp_onsets": s.get("tp_onsets"),
            "fp_onsets": s.get("fp_onsets"),
            "psi_t_limit": s.get("psi_t_limit"),
            "psi_t_limit_curve": s.get("psi_t_limit_curve"),
            "d_est_rho": rho.get(str(ch)),
            **comparison_metrics(s),
        }
    return jsonable(out)


def comparison_metrics(summary: dict[str, Any]) -> dict[str, Any]:
    """Latency (median s, missed rows) and FP onsets per healthy robot-hour of a channel
    (`aapd_tools.model.latency`)."""
    return {
        "latency_s": summary.get("latency_s"),
        "latency_missed": summary.get("latency_missed"),
        "fp_per_robot_hour": summary.get("fp_per_robot_hour"),
    }

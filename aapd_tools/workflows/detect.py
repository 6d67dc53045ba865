"""``aapd detect``'s job: recordings -> a detections timeline file, summaries for the user.

`detect_files` refuses an existing output before any work, loads the repertoire (its
order is the model's), runs the model over every input (`aapd_tools.workflows.inputs`),
writes the joined timeline with the merged metadata and, when asked, an annotated MCAP
copy of the input. `summary_rows` and `metrics_summary` shape what the command prints.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.atomic import check_writable
from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import concat_timelines, run_detection
from aapd_tools.model.metrics import compute_metrics, has_ground_truth, jsonable
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.severity import spearman_at_onsets
from aapd_tools.model.timeline import write_timeline
from aapd_tools.units import NS_PER_S, samples_to_s
from aapd_tools.vocab import ChannelSelection
from aapd_tools.workflows.inputs import Progress, iter_runs, model_warnings

__all__ = [
    "DetectResult",
    "detect_files",
    "detections_meta",
    "metrics_summary",
    "open_repertoire",
    "summary_rows",
]

#: Input metadata that describes the file, not the recording (not carried over).
_FILE_KEYS = {"aapd.schema_version", "aapd.sample_rate_hz"}


class DetectResult(NamedTuple):
    """What `detect_files` wrote and found.

    Attributes:
        out: the detections file.
        order: the model order (the repertoire's, 0 without one).
        matching: the reading of Eq. (1) the model used.
        timeline: the detections table written.
        meta: its ``aapd.*`` metadata.
        robots: `summary_rows` of the timeline.
        metrics: `metrics_summary` of the timeline (None without ground truth).
        warnings: the model's warnings, once each.
    """

    out: Path
    order: int
    matching: str
    timeline: pd.DataFrame
    meta: dict[str, str]
    robots: list[dict[str, Any]]
    metrics: dict[str, Any] | None
    warnings: list[str]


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


def _channels(rep: Repertoire | None, selection: ChannelSelection) -> tuple[str, ...]:
    """The selected channels the repertoire can serve (a warning names those it cannot)."""
    channels = tuple(c.value for c in selection.channels)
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
    return chans


def detections_meta(
    metas: Sequence[dict[str, str]],
    config: ModelConfig,
    order: int,
    rep: Repertoire | None,
    inputs: Sequence[Path],
) -> dict[str, str]:
    """The detections file's metadata: what every input agrees on, plus the model's."""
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
    }
    return meta


def detect_files(
    inputs: Sequence[Path],
    out: Path,
    *,
    repertoire: Path | None = None,
    order: int | None = None,
    channel: ChannelSelection = ChannelSelection.both,
    config: Path | None = None,
    annotate: Path | None = None,
    force: bool = False,
    on_warning: Callable[[str], None] | None = None,
    progress: Progress | None = None,
) -> DetectResult:
    """Run the model over recordings and write the detections timeline (module docstring).

    Args:
        inputs: bags or telemetry Parquet files; each file's stem names its run.
        out: the detections Parquet file.
        repertoire: a learned Y_n (the model runs at order n; none: order 0).
        order: the order asked for (checked against the repertoire).
        channel: which channels to run.
        config: model parameters (TOML).
        annotate: also write this MCAP (the input's messages plus detection topics).
        force: replace existing outputs.
        on_warning: called with each model warning once the inputs have run.
        progress: wraps the iteration over the inputs.

    Raises:
        AapdError: an output exists, an input or the repertoire cannot be used.
    """
    check_writable(out, force=force)
    rep, want = open_repertoire(repertoire, order)
    said: list[str] = []
    timelines: list[pd.DataFrame] = []
    configs: list[ModelConfig] = []
    metas: list[dict[str, str]] = []
    with model_warnings(on_warning, said):
        for item in iter_runs(inputs, config, progress=progress):
            configs.append(item.config)
            chans = _channels(rep, channel)
            timelines.append(run_detection(item.table, item.config, rep, chans, item.run).timeline)
            metas.append(item.meta)
    timeline = concat_timelines(timelines)
    cfg = configs[0]
    meta = detections_meta(metas, cfg, want, rep, inputs)
    write_timeline(timeline, out, meta=meta, force=force)
    if annotate is not None:
        from aapd_tools.annotate import annotate_detections

        annotate_detections(inputs, timeline, annotate, meta=meta, force=force)
    rows, metrics = summary_rows(timeline), metrics_summary(timeline)
    return DetectResult(out, want, cfg.matching, timeline, meta, rows, metrics, said)


def summary_rows(timeline: pd.DataFrame) -> list[dict[str, Any]]:
    """Per run, robot and channel: onsets, first onset, time detected, diagnosis."""
    rows: list[dict[str, Any]] = []
    if len(timeline) == 0:
        return rows
    for (run, robot, ch), g in timeline.groupby(["run", "robot", "channel"], observed=True):
        on = g[g["onset"]]
        diag = on["diagnosis"].astype(object).dropna()
        rows.append(
            {
                "run": str(run),
                "robot": str(robot),
                "channel": str(ch),
                "detections": len(on),
                "first_onset_s": float(on["t_ns"].iloc[0]) / NS_PER_S if len(on) else None,
                "time_detected_s": samples_to_s(g["detected"].sum()),
                "diagnosis": str(diag.mode().iloc[0]) if len(diag) else None,
                "d_est": _lowest(g),
            }
        )
    return rows


def _lowest(g: pd.DataFrame) -> float | None:
    """The lowest severity estimate d_est over a group's detected rows (None if none)."""
    if "d_est" not in g:
        return None
    est = g.loc[g["detected"].to_numpy(dtype=bool), "d_est"].to_numpy(dtype=np.float64)
    est = est[np.isfinite(est)]
    return float(est.min()) if est.size else None


def metrics_summary(timeline: pd.DataFrame) -> dict[str, Any] | None:
    """Pooled Ψ_T, Ψ_F and median δ per channel (JSON-able), when there is ground truth."""
    if not has_ground_truth(timeline):
        return None
    out = {}
    rho = spearman_at_onsets(timeline)  # severity: ρ(d_est, d_true) over TP onsets
    for ch, s in compute_metrics(timeline).summary.items():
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
            "d_est_rho": rho.get(str(ch)),
        }
    return jsonable(out)

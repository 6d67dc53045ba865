"""Metrics of every detections file, grouped by (scenario label, model order, channel).

The report's numbers come from here: `collect` runs `aapd_tools.model.metrics` on each
file, tags the rows and onsets with the file, scenario label and order, summarises each
group and all inputs together, and counts robots and degrading robots per run (the
grouping variable of the paper's Figs. 7-8). `metrics_document` is the ``metrics.json``
of docs/design.md §9. The warnings every input carries (`aapd_tools.warnlog.META_KEY`:
reading the bag, the model, what was not judged) are gathered with the report's own
(robot × channel pairs too short to judge, `aapd_tools.model.judged`), so report.md and
metrics.json show them.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.model.earliness import empty_profile
from aapd_tools.model.judged import judgement_lines
from aapd_tools.model.metrics import (
    MetricsConfig,
    compute_metrics,
    jsonable,
    rows_json,
    summarise,
)
from aapd_tools.report.inputs import DetectionsInput, order_name
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S
from aapd_tools.warnlog import WarningLog, from_meta

__all__ = ["Group", "ReportData", "collect", "metrics_document"]


@dataclass(frozen=True)
class Group:
    """One cell of the paper's tables: a scenario label, a model order and a channel."""

    label: str
    order: int | None
    channel: str
    summary: dict[str, Any]

    def key(self) -> tuple[str, int, str]:
        """Sort key: label, order (unknown last), channel in `CHANNELS` order."""
        return (self.label, 99 if self.order is None else self.order, self.channel)


@dataclass(frozen=True)
class ReportData:
    """Everything a report prints or draws.

    Attributes:
        inputs: the files read.
        config: metrics parameters.
        rows: `aapd_tools.model.metrics.ROW_COLUMNS` plus ``file``, ``scenario``,
            ``order`` (one row per file, run, robot, channel).
        onsets: `aapd_tools.model.metrics.ONSET_COLUMNS` plus the same three tags.
        groups: one `Group` per (label, order, channel), sorted.
        summary: per channel, over all inputs together.
        ground_truth: any input had ground truth.
        runs: one row per (file, run): ``file``, ``run``, ``scenario``, ``order``,
            ``robots`` (swarm size N) and ``degrading`` (robots whose d_true falls
            over the run on either channel, from the data: a choice, since scenario
            parameter names vary).
        warnings: every input's warnings and the report's own (too little to judge).
        limit: the earliness-limit profile (`aapd_tools.model.earliness`) with the same
            three tags as ``rows``.
    """

    inputs: list[DetectionsInput]
    config: MetricsConfig
    rows: pd.DataFrame
    onsets: pd.DataFrame
    groups: list[Group]
    summary: dict[str, dict[str, Any]]
    ground_truth: bool
    runs: pd.DataFrame
    warnings: list[str] = field(default_factory=list)
    limit: pd.DataFrame = field(default_factory=empty_profile)


def _run_info(inp: DetectionsInput) -> pd.DataFrame:
    tl = inp.timeline
    if len(tl) == 0:
        return pd.DataFrame({"file": [], "run": [], "robots": [], "degrading": []})
    sev = tl["d_true"].to_numpy(dtype=float, na_value=np.nan)
    keys = pd.DataFrame(
        {
            "run": tl["run"].astype(object).to_numpy(),
            "robot": tl["robot"].astype(object).to_numpy(),
            "channel": tl["channel"].astype(object).to_numpy(),
            "sev": sev,
        }
    )
    per = keys.groupby(["run", "robot", "channel"], sort=False)["sev"].agg(["first", "last"])
    falling = (per["last"] < per["first"] - 1e-9).groupby(level=["run", "robot"]).any()
    out = pd.DataFrame(
        {
            "robots": falling.groupby(level="run").size(),
            "degrading": falling.groupby(level="run").sum().astype(int),
        }
    ).reset_index()
    out.insert(0, "file", inp.name)
    return out


def _tag(df: pd.DataFrame, inp: DetectionsInput) -> pd.DataFrame:
    df = df.copy()
    df.insert(0, "order", inp.order if inp.order is not None else -1)
    df.insert(0, "scenario", inp.label)
    df.insert(0, "file", inp.name)
    return df


def _window_s(meta: dict[str, str]) -> float:
    """The model's |W| in seconds from the detections' ``aapd.config`` (50 s if absent)."""
    try:
        n = json.loads(meta.get("aapd.config", "") or "{}").get("window_len", 300)
        return float(n) * SAMPLE_PERIOD_S
    except (ValueError, TypeError, AttributeError):
        return 300 * SAMPLE_PERIOD_S


def _warnings(inp: DetectionsInput, rows: pd.DataFrame, cfg: MetricsConfig, log: WarningLog,
              prefix: str) -> None:  # fmt: skip
    """The input's stored warnings, then its runs that were too short to judge."""
    log.extend(from_meta(inp.meta), prefix=prefix)
    if len(inp.timeline) == 0:
        return
    t = inp.timeline.groupby(inp.timeline["run"].astype(object))["t_ns"].agg(["min", "max"])
    span = {str(k): (v["max"] - v["min"]) / NS_PER_S + SAMPLE_PERIOD_S for k, v in t.iterrows()}
    lines = judgement_lines(rows.to_dict(orient="records"), span_s=span,
                            min_computations=cfg.min_computations,
                            window_s=_window_s(inp.meta))  # fmt: skip
    log.extend(lines, prefix=prefix)


def collect(inputs: Sequence[DetectionsInput], config: MetricsConfig) -> ReportData:
    """Compute metrics for each file and summarise every (label, order, channel) group."""
    rows, onsets, runs, limits = [], [], [], []
    gt = False
    log = WarningLog()
    for inp in inputs:
        m = compute_metrics(
            inp.timeline, d0=config.d0, beta=config.beta, count_from=config.count_from,
            min_computations=config.min_computations,
        )  # fmt: skip
        _warnings(inp, m.rows, config, log, inp.name if len(inputs) > 1 else "")
        gt = gt or m.ground_truth
        rows.append(_tag(m.rows, inp))
        onsets.append(_tag(m.onsets, inp))
        limits.append(_tag(m.limit, inp))
        info = _run_info(inp)
        info.insert(1, "scenario", inp.label)
        info.insert(2, "order", inp.order if inp.order is not None else -1)
        runs.append(info)
    all_rows = pd.concat(rows, ignore_index=True)
    all_onsets = pd.concat(onsets, ignore_index=True)
    all_limit = pd.concat(limits, ignore_index=True)
    groups: list[Group] = []
    labels = [(i.label, i.order) for i in inputs]
    for label, order in dict.fromkeys(labels):
        o = -1 if order is None else order
        r = all_rows[(all_rows["scenario"] == label) & (all_rows["order"] == o)]
        on = all_onsets[(all_onsets["scenario"] == label) & (all_onsets["order"] == o)]
        lim = all_limit[(all_limit["scenario"] == label) & (all_limit["order"] == o)]
        for ch, s in summarise(r, on, config, lim).items():
            groups.append(Group(label, order, ch, s))
    groups.sort(key=Group.key)
    return ReportData(
        inputs=list(inputs),
        config=config,
        rows=all_rows,
        onsets=all_onsets,
        groups=groups,
        summary=summarise(all_rows, all_onsets, config, all_limit),
        ground_truth=gt,
        runs=pd.concat(runs, ignore_index=True),
        warnings=log.lines,
        limit=all_limit,
    )


def _json_meta(raw: str | None) -> Any:
    """A JSON-valued ``aapd.*`` metadata entry (None when absent, empty or unreadable)."""
    if not raw:
        return None
    try:
        return json.loads(raw)
    except ValueError:
        return None


def metrics_document(data: ReportData) -> dict[str, Any]:
    """The ``metrics.json`` document (docs/design.md §9).

    ``summary.<channel>`` (``psi_t``, ``psi_f``, ``delta_tp``, ``delta_all`` medians,
    ``tp_onsets``, ``fp_onsets``, IQRs, pooled values, F_β, diagnosis accuracy, the
    earliness limit ``psi_t_limit`` and ``psi_t_limit_curve``) is over
    every input together; ``groups`` repeats it per (scenario, order, channel), which is
    what to read when the inputs mix model orders or scenarios; ``robots`` lists the
    per-file, per-run, per-robot, per-channel rows (with ``computations`` and
    ``judged``); ``inputs`` names what was read; ``warnings`` lists every warning.
    """
    cfg = data.config
    return jsonable(
        {
            "d0": cfg.d0,
            "beta": cfg.beta,
            "count_from": cfg.count_from,
            "min_computations": cfg.min_computations,
            "ground_truth": data.ground_truth,
            "warnings": data.warnings,
            "inputs": [
                {
                    "file": str(i.path),
                    "name": i.name,
                    "runs": len(i.runs),
                    "order": i.order,
                    "scenario": i.scenario,
                    "label": i.label,
                    "params": i.params,
                    "seed": i.meta.get("aapd.seed"),
                    "source": i.meta.get("aapd.source"),
                    "detector": i.meta.get("aapd.detector", "aapd"),
                    "detector_params": _json_meta(i.meta.get("aapd.detector_params")),
                    "training": _json_meta(i.meta.get("aapd.training")),
                }
                for i in data.inputs
            ],
            "summary": data.summary,
            "groups": [
                {
                    "scenario": g.label,
                    "order": g.order,
                    "order_name": order_name(g.order),
                    "channel": g.channel,
                    "summary": g.summary,
                }
                for g in data.groups
            ],
            "robots": [
                {**r, "order": None if r["order"] == -1 else r["order"]}
                for r in rows_json(data.rows)
            ],
        }
    )

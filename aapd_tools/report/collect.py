"""Metrics of every detections file, grouped by (scenario label, model order, channel).

The report's numbers come from here: `collect` runs `aapd_tools.model.metrics` on each
file, tags the rows and onsets with the file, scenario label and order, summarises each
group and all inputs together, and counts robots and degrading robots per run (the
grouping variable of the paper's Figs. 7-8). `metrics_document` is the ``metrics.json``
of docs/design.md §9.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.model.metrics import (
    MetricsConfig,
    compute_metrics,
    jsonable,
    rows_json,
    summarise,
)
from aapd_tools.report.inputs import DetectionsInput, order_name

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
    """

    inputs: list[DetectionsInput]
    config: MetricsConfig
    rows: pd.DataFrame
    onsets: pd.DataFrame
    groups: list[Group]
    summary: dict[str, dict[str, Any]]
    ground_truth: bool
    runs: pd.DataFrame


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


def collect(inputs: Sequence[DetectionsInput], config: MetricsConfig) -> ReportData:
    """Compute metrics for each file and summarise every (label, order, channel) group."""
    rows, onsets, runs = [], [], []
    gt = False
    for inp in inputs:
        m = compute_metrics(
            inp.timeline, d0=config.d0, beta=config.beta, count_from=config.count_from
        )
        gt = gt or m.ground_truth
        rows.append(_tag(m.rows, inp))
        onsets.append(_tag(m.onsets, inp))
        info = _run_info(inp)
        info.insert(1, "scenario", inp.label)
        info.insert(2, "order", inp.order if inp.order is not None else -1)
        runs.append(info)
    all_rows = pd.concat(rows, ignore_index=True)
    all_onsets = pd.concat(onsets, ignore_index=True)
    groups: list[Group] = []
    labels = [(i.label, i.order) for i in inputs]
    for label, order in dict.fromkeys(labels):
        o = -1 if order is None else order
        r = all_rows[(all_rows["scenario"] == label) & (all_rows["order"] == o)]
        on = all_onsets[(all_onsets["scenario"] == label) & (all_onsets["order"] == o)]
        for ch, s in summarise(r, on, config).items():
            groups.append(Group(label, order, ch, s))
    groups.sort(key=Group.key)
    return ReportData(
        inputs=list(inputs),
        config=config,
        rows=all_rows,
        onsets=all_onsets,
        groups=groups,
        summary=summarise(all_rows, all_onsets, config),
        ground_truth=gt,
        runs=pd.concat(runs, ignore_index=True),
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
    ``tp_onsets``, ``fp_onsets``, IQRs, pooled values, F_β, diagnosis accuracy) is over
    every input together; ``groups`` repeats it per (scenario, order, channel), which is
    what to read when the inputs mix model orders or scenarios; ``robots`` lists the
    per-file, per-run, per-robot, per-channel rows; ``inputs`` names what was read.
    """
    cfg = data.config
    return jsonable(
        {
            "d0": cfg.d0,
            "beta": cfg.beta,
            "count_from": cfg.count_from,
            "ground_truth": data.ground_truth,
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

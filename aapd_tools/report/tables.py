"""The report's tables as Markdown: Table 2 layout, groups, diagnosis, robots, onsets.

Numbers are printed with two decimals (the paper's precision) by
`aapd_tools.report.format.num`, `MISSING` where undefined (a denominator of 0, or no
ground truth). Long tables are cut at `MAX_ROWS` with a note; the full lists are in
``metrics.json``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.model.judged import verdict
from aapd_tools.model.timeline import CHANNELS
from aapd_tools.report.collect import Group, ReportData
from aapd_tools.report.format import MISSING, num
from aapd_tools.report.inputs import order_name
from aapd_tools.vocab import Channel

__all__ = [
    "MAX_ROWS",
    "diagnosis_table",
    "fmt",
    "groups_table",
    "inputs_table",
    "md_table",
    "onsets_table",
    "robots_table",
    "table2",
]

MAX_ROWS = 200
CHANNEL_HEAD = {Channel.motor.value: "X_M", Channel.sensor.value: "X_S"}


def fmt(v: Any, digits: int = 2) -> str:
    """A Markdown table cell: numbers through `num` (`MISSING` for None/NaN), booleans as
    yes/no, text with ``|`` escaped."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if v is None or isinstance(v, int | float | np.integer):
        return num(v, digits)
    return str(v).replace("|", "\\|")


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub Markdown table (cells through `fmt`)."""
    lines = [
        "| " + " | ".join(fmt(h) for h in header) + " |",
        "|" + "|".join("---" for _ in header) + "|",
    ]
    lines += ["| " + " | ".join(fmt(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _iqr(s: dict[str, Any], name: str) -> str:
    q = s["iqr"][name]
    if q[0] is None:
        return fmt(s[name])
    return f"{fmt(s[name])} [{fmt(q[0])}, {fmt(q[1])}]"


def _not_judged(s: dict[str, Any]) -> str:
    """ "k of n" robot rows with too few computations to judge (their Ψ still enter the
    medians: docs/decisions.md, "Too little to judge"), so a median over rows that were
    never judged does not read as a clean result."""
    return f"{s.get('not_judged', 0)} of {s['robots']}"


def table2(data: ReportData) -> str:
    """Medians in the layout of the paper's Table 2: one table per channel, columns by
    scenario then model order, rows Ψ_T, Ψ_F, δ (TP onsets) and δ (all onsets), plus
    the counts behind them. Ψ_T's median is over the rows where it is defined (the
    degrading robots), Ψ_F's over every row where it is defined."""
    params = {i.label: i.params for i in data.inputs}
    out = []
    custom = sorted({str(g.channel) for g in data.groups} - set(CHANNELS))  # a channel file's
    for ch in (*CHANNELS, *custom):
        ran = [g for g in data.groups if g.channel == ch]
        cells = [
            g
            for g in ran
            if str(params.get(g.label, {}).get("channel", ch)) not in set(CHANNELS) - {ch}
        ]
        if not ran and data.groups and ch in CHANNEL_HEAD:  # the model never ran it here
            out.append(f"**{CHANNEL_HEAD[ch]} ({ch})**: never ran on these inputs (the "
                       "Warnings say why): not watched, not found healthy.")  # fmt: skip
        if not cells:
            continue
        titles = {i.label: i.title or i.label for i in data.inputs}
        header = ["", *(f"{titles.get(g.label) or g.label} · {order_name(g.order)}"
                        for g in cells)]  # fmt: skip
        rows = [
            ["Ψ_T", *(g.summary["psi_t"] for g in cells)],
            ["Ψ_F", *(g.summary["psi_f"] for g in cells)],
            ["FP onsets per healthy robot-hour",
             *(num(g.summary.get("fp_per_robot_hour"), 2) for g in cells)],
            ["δ (TP onsets)", *(g.summary["delta_tp"] for g in cells)],
            ["δ (all onsets)", *(g.summary["delta_all"] for g in cells)],
            ["rows in Ψ_T median", *(g.summary["n"]["psi_t"] for g in cells)],
            ["robot rows not judged", *(_not_judged(g.summary) for g in cells)],
            [
                "TP / FP onsets",
                *(f"{g.summary['tp_onsets']} / {g.summary['fp_onsets']}" for g in cells),
            ],
        ]
        head = f"{CHANNEL_HEAD[ch]} ({ch})" if ch in CHANNEL_HEAD else ch
        out.append(f"**{head}**\n\n" + md_table(header, rows))
    return "\n\n".join(out) if out else "_No groups._"


def groups_table(groups: Sequence[Group]) -> str:
    """Every (scenario, order, channel) group: medians [IQR], pooled values, F_β."""
    header = [
        "scenario", "order", "channel", "robot rows", "not judged", "runs", "Ψ_T median [IQR]",
        "Ψ_F median [IQR]", "δ TP median [IQR]", "δ all median [IQR]", "TP onsets",
        "FP onsets", "FP/robot-h", "pooled Ψ_T", "pooled Ψ_F", "F_β (pooled)",
    ]  # fmt: skip
    rows = [
        [
            g.label,
            order_name(g.order),
            g.channel,
            g.summary["robots"],
            g.summary.get("not_judged", 0),
            g.summary["runs"],
            _iqr(g.summary, "psi_t"),
            _iqr(g.summary, "psi_f"),
            _iqr(g.summary, "delta_tp"),
            _iqr(g.summary, "delta_all"),
            g.summary["tp_onsets"],
            g.summary["fp_onsets"],
            num(g.summary.get("fp_per_robot_hour"), 2),
            g.summary["pooled"]["psi_t"],
            g.summary["pooled"]["psi_f"],
            g.summary["fbeta"],
        ]
        for g in groups
    ]
    return md_table(header, rows)


def diagnosis_table(groups: Sequence[Group]) -> str | None:
    """Motor sub-class diagnosis per group (None when no detection was diagnosed)."""
    motor = Channel.motor
    cells = [g for g in groups if g.channel == motor and g.summary["diagnosis"]["diagnosed"]]
    if not cells:
        return None
    header = [
        "scenario", "order", "motor onsets", "both", "left", "right", "false-positive",
        "diagnosed", "correct", "accuracy", "accuracy without FP",
    ]  # fmt: skip
    rows = []
    for g in cells:
        d = g.summary["diagnosis"]
        c = d["categories"]
        rows.append([
            g.label, order_name(g.order), g.summary["onsets"], c["both"], c["left"],
            c["right"], c["false-positive"], d["diagnosed"], d["correct"], d["accuracy"],
            d["accuracy_without_fp"],
        ])  # fmt: skip
    return md_table(header, rows)


def _cut(df: pd.DataFrame, keep: pd.Series, what: str) -> tuple[pd.DataFrame, str]:
    if len(df) <= MAX_ROWS:
        return df, ""
    df = df[keep.to_numpy()]
    note = f"\n\n_{what}: only rows with detections, faulty time or too few computations shown"
    if len(df) > MAX_ROWS:
        df = df.head(MAX_ROWS)
        note += f", first {MAX_ROWS}"
    return df, note + "; every row is in metrics.json._"


def robots_table(data: ReportData) -> str:
    """Per file, run, robot and channel: computations and verdict, Ψ_T, Ψ_F, F_β,
    onsets, first onset, δ."""
    r = data.rows
    keep = (r["onsets"] > 0) | (r["time_faulty_s"] > 0) | ~r["judged"].astype(bool)
    r, note = _cut(r, keep, "Per-robot table")
    header = [
        "file", "run", "robot", "channel", "computations", "verdict", "faulty s", "Ψ_T",
        "Ψ_F", "F_β", "onsets", "TP", "FP", "first onset s", "δ first", "min d_true",
    ]  # fmt: skip
    n_min = data.config.min_computations
    rows = []
    for x in r.itertuples(index=False):
        # without ground truth nothing is faulty or healthy: TP, FP and faulty time are
        # not 0 but unknown
        known = x.min_d_true is not None and bool(np.isfinite(x.min_d_true))
        rows.append([
            x.file, x.run, x.robot, x.channel, int(x.computations),
            verdict(int(x.computations), int(x.onsets), n_min).value,
            x.time_faulty_s if known else MISSING, x.psi_t, x.psi_f, x.fbeta, int(x.onsets),
            int(x.tp_onsets) if known else MISSING, int(x.fp_onsets) if known else MISSING,
            x.first_onset_s, x.delta_first, x.min_d_true,
        ])  # fmt: skip
    ran = set(data.rows["channel"].astype(str)) if len(data.rows) else set()
    never = [str(ch) for ch in CHANNELS if str(ch) not in ran]
    if ran and never:
        note += "".join(f"\n\n_{ch}: never ran on these inputs (the Warnings say why): no "
                        "row, since no robot was watched on it._" for ch in never)  # fmt: skip
    return md_table(header, rows) + note


def onsets_table(data: ReportData) -> str:
    """Every detection onset: where, when, population, diagnosis and ground truth."""
    o = data.onsets
    if len(o) == 0:
        return "_No detections._"
    note = ""
    if len(o) > MAX_ROWS:
        o = o.head(MAX_ROWS)
        note = f"\n\n_First {MAX_ROWS} of {len(data.onsets)} onsets shown._"
    header = ["file", "run", "robot", "channel", "time s", "x", "diagnosis", "δ", "TP/FP",
              "true category"]  # fmt: skip
    rows = []
    for x in o.itertuples(index=False):
        kind = "TP" if x.tp else "FP" if x.fp else MISSING
        rows.append([x.file, x.run, x.robot, x.channel, x.t_s, x.x, x.diagnosis, x.delta,
                     kind, x.true_category])  # fmt: skip
    return md_table(header, rows) + note


def _detector(meta: Mapping[str, str]) -> str:
    """``name`` or ``name (trained: fingerprint, n runs)`` from a file's metadata."""
    name = meta.get("aapd.detector") or "aapd"
    try:
        tr = json.loads(meta.get("aapd.training") or "null")
    except ValueError:
        tr = None
    if isinstance(tr, dict) and tr.get("fingerprint"):
        return f"{name} (trained: {tr['fingerprint']}, {len(tr.get('runs') or [])} runs)"
    return name


def inputs_table(data: ReportData) -> str:
    """What was read: files, runs, robots, detector, order, scenario, source, seed.

    The detector column names the peer (``aapd.detector``) and its training
    fingerprint when it was fitted (``aapd.training``); files from before peers: aapd.
    """
    header = ["file", "runs", "robots", "detector", "order", "scenario", "source", "seed"]
    rows = []
    for i in data.inputs:
        runs = data.runs[data.runs["file"] == i.name]
        robots = sorted(set(runs["robots"].astype(int)))
        rows.append([
            i.shown or str(i.path), len(i.runs), ", ".join(map(str, robots)) or "0",
            _detector(i.meta), order_name(i.order), i.label, i.meta.get("aapd.source", MISSING),
            i.meta.get("aapd.seed", MISSING),
        ])  # fmt: skip
    return md_table(header, rows)

"""The report's figures, drawn like the paper's (matplotlib, Agg, deterministic bytes).

- `draw_orders`: Ψ_T/Ψ_F and δ boxplots per model order, one column per channel and
  scenario (the paper's Fig. 6);
- `draw_groups`: δ at onsets and TP/FP onset counts against swarm size or the number of
  degrading robots, one row per order (Figs. 7-8);
- `draw_diagnosis`: true categories of motor detections and correct/incorrect
  diagnoses (Fig. 9), when diagnoses exist;
- `draw_timeline`: one run, robots as rows: d_l/d_r/d_s over time with the motor and
  sensor detection intervals as bars and onsets marked (the picture a user wants first).

No pyplot (no global state): each function builds a `matplotlib.figure.Figure` on an
Agg canvas and saves a PNG at a fixed size and dpi with no "Software" metadata, so the
same data give the same bytes.
"""

from __future__ import annotations

import re
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from aapd_tools.model.timeline import CHANNELS
from aapd_tools.report.collect import ReportData
from aapd_tools.report.inputs import DetectionsInput, order_name
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S
from aapd_tools.vocab import Channel

if TYPE_CHECKING:  # matplotlib loads on the first figure (`aapd detect` never draws)
    from matplotlib.figure import Figure

__all__ = [
    "CHANNEL_NAMES",
    "draw_diagnosis",
    "draw_groups",
    "draw_orders",
    "draw_timeline",
    "interesting_robots",
    "natural_key",
]

DPI = 100
CHANNEL_NAMES = {Channel.motor.value: "X_M (motor)", Channel.sensor.value: "X_S (sensor)"}
RED, BLUE, GREY = "#c0392b", "#2e6fba", "#7f8c8d"
CURVES = {"d_l": ("#1f77b4", "d_l"), "d_r": ("#ff7f0e", "d_r"), "d_s": ("#2ca02c", "d_s")}
MAX_COLUMNS = 12


def _new(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, format="png", metadata={"Software": None})
    return path


#: Fewer values than this are drawn as points (a box of 1-4 values is a flat line).
MIN_BOX = 5


def _as_points(values: np.ndarray) -> bool:
    """Too few values for a box, or all equal (a box would be a flat line)."""
    return 0 < len(values) and (len(values) < MIN_BOX or float(np.ptp(values)) == 0.0)


def _points(ax, values: np.ndarray, x: float, color: str, width: float) -> None:
    """Each value a dot, spread across the box's width (deterministic), the median a
    short black tick."""
    n = len(values)
    xs = x + (np.linspace(-0.35, 0.35, n) * width if n > 1 else np.zeros(1))
    ax.scatter(xs, values, s=16, color=color, alpha=0.85, zorder=3, edgecolors="none")
    ax.hlines(np.median(values), x - width / 6, x + width / 6, color="black", lw=1.5, zorder=4)


def _box(ax, data: list[np.ndarray], positions: list[float], color: str, width: float):
    """Boxplot of the arrays with ≥ `MIN_BOX` values that differ; the others are drawn
    as points (what one run can show); empty ones are left blank."""
    for d, p in zip(data, positions, strict=True):
        if _as_points(d):
            _points(ax, d, p, color, width)
    keep = [(d, p) for d, p in zip(data, positions, strict=True) if len(d) and not _as_points(d)]
    if keep:
        ax.boxplot(
            [d for d, _ in keep],
            positions=[p for _, p in keep],
            widths=width,
            patch_artist=True,
            manage_ticks=False,
            boxprops={"facecolor": color, "alpha": 0.45, "edgecolor": color},
            medianprops={"color": "black"},
            whiskerprops={"color": color},
            capprops={"color": color},
            flierprops={"marker": ".", "markersize": 3, "markeredgecolor": color},
        )
    for d, p in zip(data, positions, strict=True):
        if not len(d):
            ax.text(p, 0.02, "n=0", ha="center", va="bottom", fontsize=6, color=color)


def _finite(s: pd.Series) -> np.ndarray:
    v = s.to_numpy(dtype=float)
    return v[np.isfinite(v)]


def _columns(data: ReportData) -> list[tuple[str, str]]:
    """(channel, label) columns: channels in order, skipping a channel the scenario did
    not degrade when its parameters name one (``channel=sensor`` has no motor column)."""
    params = {i.label: i.params for i in data.inputs}
    cols = []
    for ch in CHANNELS:
        for label in dict.fromkeys(g.label for g in data.groups if g.channel == ch):
            named = str(params.get(label, {}).get("channel", ch))
            if named in CHANNELS and named != ch:
                continue
            cols.append((ch, label))
    return cols[:MAX_COLUMNS]


def _orders(data: ReportData) -> list[int]:
    return sorted(set(data.rows["order"].astype(int)))


def orders_left_out(data: ReportData) -> str:
    """Why `draw_orders` draws nothing for ``data`` ("" when it draws)."""
    if not data.ground_truth:
        return "no ground truth"
    if len(_orders(data)) < 2 and len(data.runs) < 2:
        return (
            "one run at one model order: there are no orders or runs to compare (its "
            "per-robot Ψ_T, Ψ_F and δ are in the Per robot table, and its timeline figure "
            "shows when each robot was detected)"
        )
    return ""


__all__ += ["orders_left_out"]


def draw_orders(data: ReportData, path: Path) -> Path | None:
    """Fig. 6 style: row i Ψ_T (red) and Ψ_F (blue), row ii δ of TP (red) and all
    (grey) onsets, boxes per model order; one column per (channel, scenario)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    cols = _columns(data)
    if not cols or orders_left_out(data):
        return None
    titles = {i.label: i.title for i in data.inputs}
    orders = _orders(data)
    width = max(6.0, 1.2 + 2.4 * len(cols) * max(1.0, len(orders) / 3))  # title + legend fit
    wide = width >= 8.0
    fig = _new(width, 6.2 if wide else 6.6)
    axes = fig.subplots(2, len(cols), squeeze=False, sharey="row")
    pos = np.arange(len(orders), dtype=float)
    for j, (ch, label) in enumerate(cols):
        r = data.rows[(data.rows["channel"] == ch) & (data.rows["scenario"] == label)]
        o = data.onsets[(data.onsets["channel"] == ch) & (data.onsets["scenario"] == label)]
        by_r = [r[r["order"] == k] for k in orders]
        by_o = [o[o["order"] == k] for k in orders]
        ax = axes[0, j]
        _box(ax, [_finite(x["psi_t"]) for x in by_r], list(pos - 0.2), RED, 0.35)
        _box(ax, [_finite(x["psi_f"]) for x in by_r], list(pos + 0.2), BLUE, 0.35)
        ax.set_ylim(-0.05, 1.05)
        title = textwrap.fill(titles.get(label, label), 34)
        ax.set_title(f"{'AB'[CHANNELS.index(ch)]}: {CHANNEL_NAMES[ch]}\n{title}", fontsize=8)
        ax = axes[1, j]
        tp = [_finite(x.loc[x["tp"].astype(bool), "delta"]) for x in by_o]
        _box(ax, tp, list(pos - 0.2), RED, 0.35)
        _box(ax, [_finite(x["delta"]) for x in by_o], list(pos + 0.2), GREY, 0.35)
        ax.axhline(data.config.d0, color="black", lw=0.8, ls="--")
        ax.set_ylim(0.0, 1.02)
        for a in axes[:, j]:
            a.set_xticks(pos, [order_name(k) for k in orders], fontsize=8)
            a.set_xlim(-0.6, len(orders) - 0.4)
            a.grid(axis="y", alpha=0.3)
            a.tick_params(labelsize=7)
    axes[0, 0].set_ylabel("i: Ψ_T, Ψ_F", fontsize=8)
    axes[1, 0].set_ylabel("ii: δ at onsets", fontsize=8)
    fig.legend(
        handles=[
            Patch(color=RED, alpha=0.6, label="Ψ_T (row i) / δ of TP onsets (row ii)"),
            Patch(color=BLUE, alpha=0.6, label="Ψ_F"),
            Patch(color=GREY, alpha=0.6, label="δ of all onsets"),
            Line2D([], [], color="black", ls="--", lw=0.8, label=f"d0 = {data.config.d0:g}"),
        ],
        loc="upper center",
        bbox_to_anchor=(0.5, 0.955),
        ncols=4 if wide else 2,
        fontsize=7,
        frameon=False,
    )
    fig.suptitle("Detection rates and δ per model order (boxes over robots and runs)", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93 if wide else 0.89))
    return _save(fig, path)


def grouping_variable(data: ReportData) -> tuple[str, pd.Series]:
    """The x of Figs. 7-8 per (file, run): degrading robots if that varies, else N."""
    runs = data.runs.set_index(["file", "run"])
    if runs["degrading"].nunique() > 1:
        return "degrading robots", runs["degrading"]
    return "swarm size N", runs["robots"]


__all__ += ["grouping_variable"]


def groups_left_out(data: ReportData) -> str:
    """Why `draw_groups` draws nothing for ``data`` ("" when it draws)."""
    if not data.ground_truth:
        return "no ground truth"
    if len(data.onsets) == 0:
        return "no detections"
    name, xval = grouping_variable(data)
    if len(set(xval.astype(int))) < 2:
        return (
            f"every run has the same {name} ({int(xval.iloc[0])}), so there is nothing to "
            "plot it against (Figs. 7-8 compare runs that differ in swarm size or in the "
            "number of degrading robots)"
        )
    return ""


__all__ += ["groups_left_out"]


def draw_groups(data: ReportData, path: Path) -> Path | None:
    """Figs. 7-8 style: per order (rows) and channel, δ at onsets (boxes) and the TP
    (red) / FP (blue) onset counts summed over runs, against the grouping variable."""
    from matplotlib.ticker import MaxNLocator

    if groups_left_out(data):
        return None
    name, xval = grouping_variable(data)
    o = data.onsets.join(xval.rename("xval"), on=["file", "run"])
    chans = [c for c in CHANNELS if (data.rows["channel"] == c).any()]
    orders = _orders(data)
    xs = sorted(set(xval.astype(int)))
    pos = np.arange(len(xs), dtype=float)
    fig = _new(1.0 + 3.6 * len(chans) * max(1.0, len(xs) / 6), 1.0 + 2.3 * len(orders))
    axes = fig.subplots(len(orders), 2 * len(chans), squeeze=False)
    for i, k in enumerate(orders):
        for j, ch in enumerate(chans):
            sel = o[(o["order"] == k) & (o["channel"] == ch)]
            ax_d, ax_n = axes[i, 2 * j], axes[i, 2 * j + 1]
            _box(
                ax_d,
                [_finite(sel.loc[sel["xval"] == x, "delta"]) for x in xs],
                list(pos),
                GREY,
                0.6,
            )
            ax_d.axhline(data.config.d0, color="black", lw=0.8, ls="--")
            ax_d.set_ylim(0.0, 1.02)
            tp = [int(sel.loc[sel["xval"] == x, "tp"].sum()) for x in xs]
            fp = [int(sel.loc[sel["xval"] == x, "fp"].sum()) for x in xs]
            ax_n.bar(pos - 0.2, tp, 0.4, color=RED, label="TP")
            ax_n.bar(pos + 0.2, fp, 0.4, color=BLUE, label="FP")
            ax_n.set_ylim(0, max([*tp, *fp, 1]) * 1.15)
            ax_n.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts: whole numbers
            for ax in (ax_d, ax_n):
                ax.set_xticks(pos, [str(x) for x in xs], fontsize=7)
                ax.set_xlim(-0.6, len(xs) - 0.4)
                ax.tick_params(labelsize=7)
                ax.grid(axis="y", alpha=0.3)
            if i == 0:
                letter = "AB"[CHANNELS.index(ch)]
                ax_d.set_title(f"{letter}: {CHANNEL_NAMES[ch]}: δ at onsets", fontsize=8)
                ax_n.set_title(f"{letter}: onsets (TP red, FP blue)", fontsize=8)
            if i == len(orders) - 1:
                ax_d.set_xlabel(name, fontsize=8)
                ax_n.set_xlabel(name, fontsize=8)
            if j == 0:
                ax_d.set_ylabel(f"{order_name(k)}: δ", fontsize=8)
    fig.suptitle(f"δ and detection counts against {name} (all runs)", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def draw_diagnosis(data: ReportData, path: Path, *, max_rows: int = 4) -> Path | None:
    """Fig. 9 style: A the true categories of motor detections, B correct / incorrect
    diagnoses of true-positive detections and diagnosed FP detections; one row per
    (scenario, order) with diagnoses."""
    motor = Channel.motor
    cells = [g for g in data.groups if g.channel == motor and g.summary["diagnosis"]["diagnosed"]]
    if not cells:
        return None
    cells = cells[:max_rows]
    titles = {i.label: i.title for i in data.inputs}
    fig = _new(8.0, 0.6 + 3.2 * len(cells))
    axes = fig.subplots(len(cells), 2, squeeze=False)
    cat_colors = {"both": "#8e44ad", "left": "#1f77b4", "right": "#ff7f0e", "false-positive": GREY}
    for i, g in enumerate(cells):
        d = g.summary["diagnosis"]
        cats = {k: v for k, v in d["categories"].items() if v}
        ax = axes[i, 0]
        ax.pie(
            list(cats.values()),
            labels=[f"{k} ({v})" for k, v in cats.items()],
            colors=[cat_colors[k] for k in cats],
            autopct="%1.0f%%",
            textprops={"fontsize": 7},
            startangle=90,
            counterclock=False,
        )
        ax.set_title(
            f"A: true category of detections\n{titles.get(g.label, g.label)} · "
            f"{order_name(g.order)}",
            fontsize=8,
        )
        fp_diag = d["diagnosed"] - d["diagnosed_without_fp"]
        parts = {
            "correct": d["correct_without_fp"],
            "incorrect": d["diagnosed_without_fp"] - d["correct_without_fp"],
            "FP detection": fp_diag,
        }
        parts = {k: v for k, v in parts.items() if v}
        ax = axes[i, 1]
        ax.pie(
            list(parts.values()),
            labels=[f"{k} ({v})" for k, v in parts.items()],
            colors=[
                {"correct": "#27ae60", "incorrect": RED, "FP detection": GREY}[k] for k in parts
            ],
            autopct="%1.0f%%",
            textprops={"fontsize": 7},
            startangle=90,
            counterclock=False,
        )
        ax.set_title(
            f"B: diagnoses ({d['diagnosed']} of {sum(d['categories'].values())}"
            " detections diagnosed)",
            fontsize=8,
        )
    fig.tight_layout()
    return _save(fig, path)


def natural_key(name: str) -> tuple:
    """Sort key that puts ``tb3_2`` before ``tb3_10``."""
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))


def interesting_robots(rows: pd.DataFrame, limit: int) -> list[str]:
    """Robots of one run, most interesting first: those with onsets or faulty time,
    then by lowest d_true, then by name; at most ``limit``."""
    per = rows.groupby("robot", sort=True).agg(
        onsets=("onsets", "sum"),
        faulty=("time_faulty_s", "sum"),
        low=("min_d_true", "min"),
    )
    per["active"] = (per["onsets"] > 0) | (per["faulty"] > 0)
    per["low"] = per["low"].fillna(2.0)
    per = per.reset_index()
    per["natural"] = [natural_key(str(r)) for r in per["robot"]]
    per = per.sort_values(["natural"], kind="stable").sort_values(
        ["active", "low"], ascending=[False, True], kind="stable"
    )
    return [str(r) for r in per["robot"].head(limit)]


def _intervals(t_s: np.ndarray, det: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """(start, width) of the runs of ``det`` in seconds."""
    if not det.any():
        return []
    d = np.r_[False, det, False].astype(np.int8)
    starts = np.flatnonzero(np.diff(d) == 1)
    ends = np.flatnonzero(np.diff(d) == -1) - 1
    return [(float(t_s[a]), float(t_s[b] - t_s[a] + dt)) for a, b in zip(starts, ends, strict=True)]


def draw_timeline(
    inp: DetectionsInput,
    run: str,
    rows: pd.DataFrame,
    path: Path,
    *,
    d0: float,
    max_robots: int = 10,
) -> tuple[Path, int, int]:
    """One run: robots as rows, ground truth curves and detection intervals.

    Args:
        inp: the detections file.
        run: the run to draw.
        rows: `ReportData.rows` of this file and run (for choosing robots).
        path: the PNG to write.
        d0: the threshold line.
        max_robots: draw at most this many robots (`interesting_robots` order).

    Returns:
        (path, robots drawn, robots in the run).
    """
    tl = inp.timeline
    codes = {c: tl[c].cat.codes.to_numpy() for c in ("run", "robot", "channel")}
    names = {c: [str(x) for x in tl[c].cat.categories] for c in ("run", "robot", "channel")}
    in_run = codes["run"] == names["run"].index(run)  # [n]
    used = np.unique(codes["robot"][in_run])
    all_robots = sorted((names["robot"][i] for i in used if i >= 0), key=natural_key)
    robots = interesting_robots(rows, max_robots) if len(rows) else all_robots[:max_robots]
    t_all = tl["t_ns"].to_numpy()
    cols = {c: tl[c].to_numpy(dtype=float, na_value=np.nan) for c in ("d_l", "d_r", "d_s")}
    flags = {c: tl[c].to_numpy(dtype=bool) for c in ("detected", "onset", "computed")}
    sev = tl["d_true"].to_numpy(dtype=float, na_value=np.nan)
    gt = bool(np.isfinite(sev[in_run]).any())
    fig = _new(10.0, 0.9 + (1.3 if gt else 0.6) * len(robots))
    axes = fig.subplots(len(robots), 1, squeeze=False, sharex=True)[:, 0]
    dt = SAMPLE_PERIOD_S
    t_max = float(t_all[in_run].max()) / NS_PER_S if in_run.any() else 1.0
    bands = {"motor": (-0.20, 0.12, RED), "sensor": (-0.40, 0.12, BLUE)}
    for ax, robot in zip(axes, robots, strict=True):
        in_robot = in_run & (codes["robot"] == names["robot"].index(robot))
        for ch in CHANNELS:
            if ch not in names["channel"]:
                continue
            sel = np.flatnonzero(in_robot & (codes["channel"] == names["channel"].index(ch)))
            if len(sel) == 0:
                continue
            t = t_all[sel] / NS_PER_S
            if gt:
                for name in ("d_l", "d_r") if ch == Channel.motor else ("d_s",):
                    color, lab = CURVES[name]
                    ax.plot(t, cols[name][sel], color=color, lw=1.1, label=lab)
            y0, h, color = bands[ch]
            spans = _intervals(t, flags["detected"][sel], dt)
            ax.broken_barh(spans, (y0, h), facecolors=color, alpha=0.8)
            on = flags["onset"][sel]
            ax.plot(t[on], np.full(on.sum(), y0 + h + 0.035), "v", color=color, ms=4)
            first = flags["computed"][sel]
            if first.any():
                ax.axvline(t[first.argmax()], color=GREY, lw=0.7, ls=":")
        if gt:
            ax.axhline(d0, color="black", lw=0.6, ls="--")
        if gt:
            ax.set_ylim(-0.44, 1.08)
            ax.set_yticks([-0.34, -0.14, 0.5, 1.0], ["sensor", "motor", "0.5", "1"])
        else:
            ax.set_ylim(-0.44, 0.0)
            ax.set_yticks([-0.34, -0.14], ["sensor", "motor"])
        ax.tick_params(labelsize=6)
        ax.set_ylabel(robot, fontsize=8, rotation=0, ha="right", va="center")
        ax.grid(axis="x", alpha=0.3)
        ax.set_xlim(0, t_max)
    axes[-1].set_xlabel("time (s since recording start)", fontsize=8)
    _timeline_titles(fig, axes, inp, run, d0, gt, len(robots), len(all_robots))
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path), len(robots), len(all_robots)


def _timeline_titles(
    fig: Any, axes: Any, inp: DetectionsInput, run: str, d0: float, gt: bool, shown: int,
    total: int,
) -> None:  # fmt: skip
    """`draw_timeline`'s title, its note on what is drawn, and the legend."""
    title = f"{inp.name} · run {run} · {order_name(inp.order)}"
    if inp.title:
        title += f" · {inp.title}"
    note = (
        f"bars: detected (motor red, sensor blue), ▼ onsets, dotted: first computation; "
        f"dashed: d0 = {d0:g}"
        if gt
        else "no ground truth in this file: detection intervals only (bars, ▼ onsets)"
    )
    if total > shown:
        note += f"; showing {shown} of {total} robots (detected/faulty first)"
    fig.suptitle(f"{title}\n{note}", fontsize=8)
    if gt:
        handles: dict[str, Any] = {}
        for ax in axes:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                handles.setdefault(lab, h)
        if handles:
            fig.legend(
                list(handles.values()),
                list(handles.keys()),
                loc="upper right",
                fontsize=7,
                ncols=3,
                frameon=False,
            )

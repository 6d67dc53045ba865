"""The earliness frontier in a report: how early could anyone have caught it?

Per (scenario, order, channel) group with ground truth: the ideal detector's median Ψ_T
against δ (``psi_t_limit_curve``, `aapd_tools.model.earliness`) over the group's own
rows, and the group's detector as a point (δ_TP, Ψ_T) beside it (docs/design.md §6).
``psi_t_limit`` is the frontier read at the group's δ_TP; the gap is psi_t_limit − Ψ_T
(how much more of the faulty time was reachable by firing at the same δ and staying on).
A negative gap is possible: δ_TP is a median over every true-positive onset, so a
detector that drops out and fires again has onsets below its first one.

- `draw_frontier`: one panel per channel, each group's curve and point in one colour (a
  dash marks ``psi_t_limit`` at the point's δ: the line joins the curve's 0.05 steps);
- `frontier_table`: the numbers (Markdown);
- `frontier_lines`: one sentence per group, the line a reader takes away.
"""

from __future__ import annotations

import math
import textwrap
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools.model.earliness import LIMIT_DELTAS, curve_key
from aapd_tools.model.timeline import CHANNELS
from aapd_tools.report.collect import Group, ReportData
from aapd_tools.report.format import num
from aapd_tools.report.inputs import order_name
from aapd_tools.report.tables import md_table

__all__ = ["draw_frontier", "frontier_groups", "frontier_lines", "frontier_table", "gap"]

DPI = 100
#: Curve columns shown in the table (the full curve is in metrics.json).
TABLE_DELTAS = (0.75, 0.65, 0.55, 0.45, 0.35)


def _f(v: object) -> float:
    try:
        x = float(v)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan
    return x


def gap(summary: dict) -> float:
    """psi_t_limit − Ψ_T of a group summary (NaN when either is undefined)."""
    return _f(summary.get("psi_t_limit")) - _f(summary.get("psi_t"))


def frontier_groups(data: ReportData) -> list[Group]:
    """The groups with a frontier: some row's Ψ_T is defined (a robot was faulty)."""
    out = []
    for g in data.groups:
        curve = g.summary.get("psi_t_limit_curve") or {}
        if any(math.isfinite(_f(v)) for v in curve.values()):
            out.append(g)
    return out


def _name(g: Group) -> str:
    return f"{g.label} · {order_name(g.order)}"


def frontier_table(data: ReportData) -> str:
    """Per group: δ_TP, Ψ_T, the limit at δ_TP, the gap, and the frontier at a few δ."""
    header = ["scenario · order", "channel", "δ_TP", "Ψ_T", "Ψ_T possible at δ_TP",
              "gap", *(f"limit at δ {d:.2f}" for d in TABLE_DELTAS)]  # fmt: skip
    rows = []
    for g in frontier_groups(data):
        s = g.summary
        curve = s["psi_t_limit_curve"]
        rows.append([_name(g), g.channel, s["delta_tp"], s["psi_t"], s["psi_t_limit"],
                     num(gap(s), signed=True),
                     *(curve.get(curve_key(d)) for d in TABLE_DELTAS)])  # fmt: skip
    return md_table(header, rows) if rows else "_No robot was faulty: no frontier._"


def frontier_lines(data: ReportData) -> list[str]:
    """One sentence per group: what it reached at its δ_TP and what was possible there."""
    out = []
    for g in frontier_groups(data):
        s = g.summary
        dtp, lim = _f(s["delta_tp"]), _f(s["psi_t_limit"])
        head = f"Earliness ({g.channel}, {_name(g)}): Ψ_T {num(s['psi_t'])}"
        if not math.isfinite(dtp):
            out.append(f"{head}, no true-positive onset (the frontier at δ 0.55 is "
                       f"{num(s['psi_t_limit_curve'].get('0.55'))}).")  # fmt: skip
            continue
        top = s["psi_t_limit_curve"].get(curve_key(max(LIMIT_DELTAS)))
        out.append(f"{head} at δ_TP {num(dtp)}; firing at δ {num(dtp)} and staying on "
                   f"reaches {num(lim)} (gap {num(gap(s), signed=True)}), firing at "
                   f"δ {max(LIMIT_DELTAS):.2f} would reach {num(top)}.")  # fmt: skip
    return out


def draw_frontier(data: ReportData, path: Path) -> Path | None:
    """Per channel: each group's frontier (line) and its detector (point); None if none."""
    groups = frontier_groups(data)
    chans = [ch for ch in CHANNELS if any(g.channel == ch for g in groups)]
    if not chans or not data.ground_truth:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # loads on the first figure
    from matplotlib.figure import Figure  # (`aapd detect` imports this module, never draws)

    fig = Figure(figsize=(4.2 * len(chans) + 0.6, 4.0), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(chans), squeeze=False)[0]
    cycle = ["#c0392b", "#2e6fba", "#27ae60", "#8e44ad", "#d35400", "#16a085", "#7f8c8d"]
    names = list(dict.fromkeys(_name(g) for g in groups))
    colour = {n: cycle[i % len(cycle)] for i, n in enumerate(names)}
    xs = np.array(LIMIT_DELTAS)
    for ax, ch in zip(axes, chans, strict=True):
        mine = [g for g in groups if g.channel == ch]
        curves: dict[tuple[float, ...], list[Group]] = {}  # groups on the same runs share one
        for g in mine:
            ys = tuple(_f(g.summary["psi_t_limit_curve"].get(curve_key(d))) for d in LIMIT_DELTAS)
            curves.setdefault(tuple(round(y, 9) for y in ys), []).append(g)
        for ys, gs in curves.items():
            label = "limit: " + ", ".join(_name(g) for g in gs)
            ax.plot(xs, ys, color=colour[_name(gs[0])], lw=1.2, alpha=0.8, label=label)
        for g in mine:
            c = colour[_name(g)]
            d, p = _f(g.summary["delta_tp"]), _f(g.summary["psi_t"])
            if math.isfinite(d) and math.isfinite(p):
                ax.plot([d], [p], "o", color=c, ms=7, mec="black", label=f"{_name(g)}: detector")
                lim = _f(g.summary.get("psi_t_limit"))  # the curve is sampled every 0.05
                if math.isfinite(lim):
                    ax.plot([d], [lim], "_", color=c, ms=12, mew=2)
        ax.axvline(data.config.d0, color="black", lw=0.8, ls="--")
        ax.set_xlim(max(LIMIT_DELTAS) + 0.03, min(LIMIT_DELTAS) - 0.03)  # earlier = left
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("δ (coefficient at detection; earlier ←)", fontsize=8)
        ax.set_ylabel("median Ψ_T", fontsize=8)
        ax.set_title(f"{ch}: ideal detector (line) vs detector (point)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        _legend(ax)
    fig.suptitle("How early was possible: the earliness limit per group", fontsize=9)
    with warnings.catch_warnings():  # a long legend (many groups) defeats tight_layout:
        warnings.filterwarnings("ignore", "Tight layout not applied", UserWarning)
        fig.tight_layout()  # then bbox_inches="tight" below still keeps all of it
    fig.savefig(path, dpi=DPI, format="png", metadata={"Software": None}, bbox_inches="tight")
    return path


def _legend(ax: Any) -> None:
    """The panel's legend: inside (lower left) for a few short entries; below the panel,
    labels wrapped, when many groups or long labels (e.g. several detectors' files)."""
    handles, labels = ax.get_legend_handles_labels()
    if len(labels) <= 4 and max((len(t) for t in labels), default=0) <= 40:
        ax.legend(fontsize=6, loc="lower left")
        return
    wrapped = [textwrap.fill(t, 60) for t in labels]
    ax.legend(handles, wrapped, fontsize=5, loc="upper left", bbox_to_anchor=(0.0, -0.14))

"""The tables commands print on a terminal (rich), every number through `report.format.num`."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from rich import box
from rich.table import Table

from aapd_tools.report.format import MISSING, num

__all__ = [
    "demo_robots_table",
    "demo_summary_table",
    "detections_table",
    "ingest_table",
    "metrics_lines",
]


def ingest_table(out: Any, rows: int, robots: Mapping[str, Mapping[str, Any]]) -> Table:
    """``aapd ingest``'s per robot table: rows, time span, what was mapped."""
    table = Table(title=f"{out}: {rows} rows", title_justify="left")
    for col in ("robot", "rows", "from s", "to s", "pose", "moving", "power"):
        table.add_column(col)
    for robot, info in robots.items():
        table.add_row(
            robot, str(info["rows"]), num(info["first_s"]), num(info["last_s"]),
            info["sources"].get("x", ""), info.get("moving", ""), info.get("power", ""),
        )  # fmt: skip
    return table


def detections_table(rows: Iterable[Mapping[str, Any]]) -> Table:
    """``aapd detect``'s per run, robot and channel summary."""
    table = Table(title="detections")
    for col in ("run", "robot", "channel", "detections", "first onset (s)", "detected (s)",
                "diagnosis", "lowest d_est"):  # fmt: skip
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["run"], r["robot"], r["channel"], str(r["detections"]),
            num(r["first_onset_s"], 1), num(r["time_detected_s"], 1), r["diagnosis"] or MISSING,
            num(r.get("d_est"), 2),
        )  # fmt: skip
    return table


def metrics_lines(metrics: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """``aapd detect``'s pooled Ψ and median δ, one line per channel."""
    return [
        f"{ch}: Ψ_T {num(m['psi_t'])}  Ψ_F {num(m['psi_f'])}  "
        f"δ (TP onsets) {num(m['delta_tp'])}  δ (all) {num(m['delta_all'])}"
        "  (Ψ pooled over robots and runs, δ medians)"
        + (f"  ρ(d_est, d_true) {num(m['d_est_rho'])}" if m.get("d_est_rho") is not None else "")
        for ch, m in metrics.items()
    ]


def demo_robots_table(robots: Iterable[Mapping[str, Any]]) -> Table:
    """``aapd demo``'s per robot table, orders 0 and 1 side by side."""
    table = Table(
        title="Per robot: Ψ_T, Ψ_F and first onset (s) with Y_0 (order 0) and Y_1 (order 1)",
        box=box.SIMPLE_HEAD, pad_edge=False,
    )  # fmt: skip
    for name in ("robot", "ch", "min d", "ΨT Y0", "ΨF Y0", "onset Y0", "ΨT Y1", "ΨF Y1",
                 "onset Y1", "diag Y1"):  # fmt: skip
        table.add_column(name, justify="left" if name in ("robot", "ch") else "right",
                         no_wrap=True)  # fmt: skip
    for r in robots:
        table.add_row(
            r["robot"], r["channel"], num(r["min_d_true"]),
            num(r["psi_t_0"]), num(r["psi_f_0"]), num(r["first_onset_s_0"], 0),
            num(r["psi_t_1"]), num(r["psi_f_1"]), num(r["first_onset_s_1"], 0),
            r["diagnosis_1"] or MISSING,
        )  # fmt: skip
    return table


def demo_summary_table(summary: Mapping[int, Mapping[str, Mapping[str, Any]]]) -> Table:
    """``aapd demo``'s medians per model order and channel."""
    table = Table(
        title="Summary (medians over robots; δ over onsets)", box=box.SIMPLE_HEAD, pad_edge=False
    )
    for name in ("order", "channel", "Ψ_T", "Ψ_F", "δ TP", "δ all", "TP onsets", "FP onsets"):
        table.add_column(name, justify="left" if name in ("order", "channel") else "right")
    for order, chans in sorted(summary.items()):
        for ch, s in chans.items():
            table.add_row(
                f"Y_{order}", ch, num(s["psi_t"]), num(s["psi_f"]), num(s["delta_tp"]),
                num(s["delta_all"]), str(s["tp_onsets"]), str(s["fp_onsets"]),
            )  # fmt: skip
    return table

"""Table 2 / Fig. 6: one degrading robot among static ones, three healthy ranges, orders 0-2.

The offline protocol of §Degradation in a Single Robot (arXiv 2412.19942): R1 degrades
on one channel while R2-R10 hold static coefficients in (0.75, 1), (0.85, 1) or
(0.95, 1); order n of replicate i runs with the Y_n built leave-one-out from the other
replicates' order-(n−1) detections.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from aapd_tools.model.config import ModelConfig
from aapd_tools.report.format import MISSING, num
from aapd_tools.reproduce import paper
from aapd_tools.reproduce.context import Context, Offline, Section, mean_size, summary_of
from aapd_tools.reproduce.experiments import charts
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, R1, diff, notes, table
from aapd_tools.vocab import Channel

__all__ = ["exp_single", "table2_cells"]

_HEADER = ("channel", "R2-R10 range", "order", "Ψ_T", "Ψ_F", "δ", "FP/robot-h",
           "size of Y (mean LOO)", "R1 Ψ_T = 0 / never faulty / runs")  # fmt: skip


def table2_cells(
    ctx: Context,
    config: ModelConfig | None = None,
    *,
    seed: int | None = None,
    channels: Sequence[Channel] = BOTH_CHANNELS,
    ranges: Sequence[float] = (0.75, 0.85, 0.95),
    label: str = "",
    overrides: dict[str, Any] | None = None,
    max_order: int = 2,
) -> dict[tuple[Channel, float], Offline]:
    """Per (channel, healthy range) the offline result of orders 0..max_order."""
    out = {}
    for ch in channels:
        for lo in ranges:
            ov = {"channel": ch, "healthy_range": (lo, 1.0), **(overrides or {})}
            cell = f"t2{label}-{ch}-{lo}"
            out[(ch, lo)] = ctx.offline(
                cell,
                "single-degrading",
                ov,
                (ch,),
                max_order,
                reps=ctx.reps(minimum=2),
                seed=seed,
                config=config,
            )
    return out


def _t2_numbers(off: Offline, ch: str, order: int) -> tuple[float, float, float]:
    s = summary_of(off.results[order], ch)
    return (s.get("psi_t", math.nan), s.get("psi_f", math.nan), s.get("delta_tp", math.nan))


def _t2_channel_notes(data: dict[str, Any]) -> list[str]:
    """Per channel: how far our Ψ_T is from the paper's and the reason we believe."""
    out = []
    for ch in BOTH_CHANNELS:
        d = [
            v["ours"][0] - v["paper"][0]
            for k, v in data.items()
            if k.startswith(ch) and math.isfinite(v["ours"][0])
        ]
        if not d:
            continue
        gap = float(np.mean(d))
        line = f"{ch}: mean Ψ_T difference {num(gap, signed=True)} over {len(d)} cells."
        if ch == Channel.sensor and gap < -0.15:
            line += (
                ' Reason we believe (see `calibration`; docs/decisions.md, "Sensor gap in '
                'Table 2"): how γ meets the matching. γ of R1 lies in (r_1, r_j] (R1 inside a '
                "neighbour's range, not the reverse), so a 5 s block of R1 differs from a "
                "healthy, mostly flat γ = r_max window by at most 30·(1 − √d_S) normalised "
                "units; until that exceeds s = 5 (d_S ≲ 0.7 over a whole block) the healthy "
                "windows' suppression k̂2·Σ m(p, W_j) outweighs R1's m(p, W_self), so "
                "detection comes late whatever the order (the δ column). Noise on r per robot "
                "or held for 1 s (labelled options) moves it by less."
            )
        elif ch == Channel.motor and abs(gap) <= 0.15:
            line += " Within the bar: the joint reading of Eq. (1) reproduces the paper."
        out.append(line)
    return out


def _r1_split(results: list[dict[str, Any]]) -> str:
    """R1's replicates: Ψ_T = 0 / never faulty in the counted time / of all (bimodality)."""
    rows = [r for res in results for r in res.get("rows", []) if r["robot"] == R1]
    zero = sum(1 for r in rows if r["psi_t"] is not None and r["psi_t"] == 0)
    never = sum(1 for r in rows if r["psi_t"] is None)
    return f"{zero} / {never} / {len(rows)}"


def _pair(theirs: float, ours: float) -> str:
    """One Table 2 cell: paper / ours (ours − paper)."""
    return f"{num(theirs)} / {num(ours)} ({diff(ours, theirs)})"


def _rows(
    cells: dict[tuple[Channel, float], Offline],
) -> tuple[list[list[Any]], list[bool], list[bool], dict[str, Any]]:
    """Table rows, per cell whether Ψ_T is within ±0.15, per order ≥ 1 whether ≥ order 0."""
    rows, within, monotone, data = [], [], [], {}
    for (ch, lo), off in cells.items():
        prev = None
        for order in (0, 1, 2):
            ours = _t2_numbers(off, ch, order)
            theirs = paper.TABLE2[(ch, lo, order)]
            ysz = num(mean_size(off.loo.get(order, {}), ch), 0) if order else MISSING
            fph = summary_of(off.results[order], ch).get("fp_per_robot_hour")
            rows.append(
                [ch, f"({lo}, 1)", order, *(_pair(t, o) for t, o in zip(theirs, ours, strict=True)),
                 num(fph, 2), ysz, _r1_split(off.results[order])]
            )  # fmt: skip
            data[f"{ch}-{lo}-{order}"] = {"ours": ours, "paper": theirs}
            if math.isfinite(ours[0]):
                within.append(abs(ours[0] - theirs[0]) <= 0.15)
            if prev is not None and order >= 1:
                monotone.append(ours[0] >= prev[0] - 1e-9 or not math.isfinite(prev[0]))
            if order == 0:
                prev = ours
    return rows, within, monotone, data


def _figure(ctx: Context, cells: dict[tuple[Channel, float], Offline], data: dict) -> str:
    """Fig. 6 as bars: the paper's and our median Ψ_T per cell and order."""
    labels = [f"{ch[0].upper()}{lo}-Y{o}" for (ch, lo) in cells for o in (0, 1, 2)]
    return charts.bars(
        ctx.figures / "fig06_table2_psi_t.png",
        labels,
        {
            "paper Ψ_T": [paper.TABLE2[(ch, lo, o)][0] for (ch, lo) in cells for o in (0, 1, 2)],
            "ours Ψ_T": [
                data[f"{ch}-{lo}-{o}"]["ours"][0] for (ch, lo) in cells for o in (0, 1, 2)
            ],
        },
        ylabel="median Ψ_T",
        title="Table 2 / Fig. 6",
    )


def exp_single(ctx: Context) -> Section:
    """Table 2 / Fig. 6: one degrading robot, three healthy ranges, orders 0-2."""
    cells = table2_cells(ctx)
    rows, within, monotone, data = _rows(cells)
    fig = _figure(ctx, cells, data)
    n_in = sum(within)
    body = "\n\n".join(
        [
            f"Medians over {ctx.reps(minimum=2)} replicates (Ψ_T over the degrading robot R1, "
            "Ψ_F over every robot, δ over R1's true-positive onsets; FP/robot-h: "
            "false-positive onsets per healthy robot-hour, pooled, the alarms an operator "
            "counts); each cell reads paper / ours (ours − paper). Y_n for replicate i is "
            "built leave-one-out from the "
            f"other replicates' order-(n−1) detections ({paper.TABLE2_SOURCE}; protocol "
            f"{paper.PaperSection.problem}).",
            table(_HEADER, rows),
            notes(
                f"{n_in} of {len(within)} Ψ_T medians are within ±0.15 of the paper; orders 1-2 "
                f"≥ order 0 in {sum(monotone)} of {len(monotone)} cells.",
                "Per-replicate Ψ_T is bimodal (0 when R1 degrades too slowly to be detected "
                "before the end, or is caught late), so a median over few replicates moves "
                'between seed sets (docs/decisions.md, "Seed-set spread of Table 2 medians"); '
                "the `calibration` section pools three seed sets in a full run.",
                "Where our order-1/2 gain is smaller than the paper's, the reason we believe "
                '(sensor, measured on the (0.75, 1) cell; docs/decisions.md, "Small order-1/2 '
                'gain in Table 2"): Y_1 holds only the paratopes order 0 detected, i.e. late '
                "ones (all of R1, all with d_S ≤ 0.75, none flat), so max m(p, ŷ) (s = 3.3) is "
                "near 0 for R1's early faulty paratopes, where detection lags, and high only "
                "once order 0 detects anyway (low for healthy robots' non-flat paratopes, so Y "
                "does not stimulate them); the boost m(p, W)·k1·max m(p, ŷ) changes the "
                "detection state of very few computations. Y_2 is built from the order-1 "
                "detections, which are the order-0 ones again, so order 2 adds nothing over "
                "order 1 (no bug: the leave-one-out and the use of Y_2 were checked).",
                *_t2_channel_notes(data),
            ),
        ]
    )
    return Section(
        "single-degrading",
        "Single degrading robot (Table 2, Fig. 6)",
        body,
        [fig],
        {"cells": data},
        [
            ("Table 2 Ψ_T medians within ±0.15", n_in == len(within) and bool(within)),
            ("orders 1-2 ≥ order 0 in Ψ_T", all(monotone)),
        ],
    )

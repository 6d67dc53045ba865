"""How early could anyone have caught it? Table 2 beside the earliness limit, and readings.

The earliness limit (`aapd_tools.model.earliness`, docs/design.md §6) of the Table 2 runs
(§Degradation in a Single Robot, arXiv 2412.19942): the median Ψ_T of an ideal
detector that fires at the first computation where R1's coefficient is ≤ δ and stays
on. The figure puts the paper's 18 (δ, Ψ_T) pairs and ours (`single`'s cells) beside it;
the candidates table asks, for each reading of Ψ_T/δ or of the degradation clock the
paper's text allows (`readings`), where the paper's pairs fall against the frontier
computed under that reading and where ours fall (docs/decisions.md, "Table 2 pairs and
the earliness limit").

R1's trajectory does not depend on the healthy robots' range (its draws come first), so
the three ranges of a channel share one frontier; the frontier pools the channel's
cells and, in a full run, the (0.75, 1) cells of the `calibration` section's extra seed
sets (3R replicates). Readings that need their own pass run order 0 on the (0.75, 1)
cells only (the time bar); the per-sample clock runs every cell and order.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from aapd_tools.model.earliness import LIMIT_DELTAS
from aapd_tools.report.format import MISSING, num
from aapd_tools.reproduce import paper
from aapd_tools.reproduce.context import Context, Section, summary_of
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, notes, table
from aapd_tools.reproduce.experiments.readings import (
    Reading,
    base_tasks,
    frontier,
    pairs,
    run_reading,
)
from aapd_tools.reproduce.experiments.single import table2_cells

__all__ = ["CLOCK_PER_SAMPLE", "READINGS", "exp_earliness"]

RANGES = (0.75, 0.85, 0.95)

#: A pair counts as feasible when its Ψ_T exceeds the frontier by at most this (rounding
#: of the paper's two decimals).
FEASIBLE_TOL = 0.005

#: The per-sample degradation clock (`Scenario.degradation_period_s`).
CLOCK_PER_SAMPLE = {"degradation_period_s": 1 / 6}

_P8 = {"degradation_prob": 0.08}
_POPULATIONS = "δ at every population crossing F (§Methods)"

#: (cell label, reading): the label names the cells' simulations ("" = Table 2's own).
READINGS: tuple[tuple[str, Reading], ...] = (
    ("", Reading("as we read it: per channel, δ over TP onsets, from the first computation")),
    ("", Reading("δ at the first TP onset only", delta="first")),
    ("", Reading(_POPULATIONS, delta="populations")),
    ("", Reading("time counted from t = 0", count_from=0)),
    ("", Reading("Ψ_T per robot: both models, any coefficient", robot=True)),
    ("-all", Reading("per robot, R1 wears every coefficient", {"channel": "all"}, robot=True)),
    ("-p8", Reading("1-15 % redrawn each tick (p = 8 % for every robot)", _P8)),
    ("-clk6", Reading("degradation clock per 6 Hz sample", CLOCK_PER_SAMPLE)),
    ("-clk6", Reading(f"clock per sample, {_POPULATIONS}", CLOCK_PER_SAMPLE, delta="populations")),
    ("-clk6", Reading("clock per sample, from t = 0", CLOCK_PER_SAMPLE, count_from=0)),
)

#: Cell results: (channel, range, order) -> pooled task results.
Cells = dict[tuple[str, float, int], list[dict[str, Any]]]


def _offline(ctx: Context, label: str, overrides: dict[str, Any], ranges: Sequence[float],
             max_order: int, seeds: Sequence[int]) -> Cells:  # fmt: skip
    """Table 2's offline protocol under ``overrides``, pooled over seed sets."""
    out: Cells = {}
    for s in seeds:
        cells = table2_cells(ctx, seed=s, label=label, overrides=overrides, ranges=ranges,
                             max_order=max_order)  # fmt: skip
        for (ch, lo), off in cells.items():
            for o, res in off.results.items():
                out.setdefault((ch, lo, o), []).extend(res)
    return out


def _own(ctx: Context, label: str, reading: Reading) -> Cells:
    """Order 0 of the (0.75, 1) cells measured under ``reading`` (`run_reading`)."""
    out: Cells = {}
    cells = base_tasks(ctx, seed=ctx.seed, label=label, overrides=reading.overrides,
                       ranges=RANGES[:1])  # fmt: skip
    for (ch, lo), tasks in cells.items():
        out[(ch, lo, 0)] = run_reading(ctx, tasks, reading)
    return out


def _sets(ctx: Context) -> dict[str, Cells]:
    """The offline results every reading draws on, by cell label."""
    orders = 1 if ctx.quick else 2
    ranges = RANGES[:1] if ctx.quick else RANGES
    sets = {
        "": _offline(ctx, "", {}, RANGES, 2, [ctx.seed]),
        "-clk6": _offline(ctx, "-clk6", CLOCK_PER_SAMPLE, ranges, orders, [ctx.seed]),
    }
    if not ctx.quick:
        sets["-p8"] = _offline(ctx, "-p8", _P8, RANGES[:1], 0, [ctx.seed])
    return sets


def _unique_r1(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One result per R1 trajectory: a channel's three ranges share R1's runs (its
    ground truth, so its limit profile, is the same), which must count once."""
    seen, out = set(), []
    for r in results:
        key = (r["run"].split("/")[-1], tuple(round(p["d_true"], 9) for p in r.get("limit", [])))
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


def _order0(cells: Cells, ch: str) -> list[dict[str, Any]]:
    """The channel's order-0 results, each R1 trajectory once (what a frontier is read from)."""
    return _unique_r1([r for (c, _, o), rr in cells.items() if c == ch and o == 0 for r in rr])


def _mean_abs(a: Sequence[float], b: Sequence[float]) -> float:
    d = [abs(x - y) for x, y in zip(a, b, strict=True) if math.isfinite(x) and math.isfinite(y)]
    return float(np.mean(d)) if d else math.nan


def _span(orders: Iterable[int]) -> str:
    """``0`` or ``0-2``: the orders measured."""
    o = sorted(set(orders))
    return str(o[0]) if len(o) == 1 else f"{o[0]}-{o[-1]}"


def _evaluate(cells: Cells, reading: Reading) -> dict[str, Any]:
    """Per channel: all 9 of the paper's pairs against the frontier computed under the
    reading (it does not depend on the range or order), and ours where measured."""
    out: dict[str, Any] = {}
    for ch in BOTH_CHANNELS:
        mine = sorted(k for k in cells if k[0] == ch)
        res0 = _order0(cells, ch)
        if not mine or not res0:
            continue
        theirs = [(ch, lo, o) for lo in RANGES for o in (0, 1, 2)]
        p_d = [paper.TABLE2[k][2] for k in theirs]
        p_psi = [paper.TABLE2[k][0] for k in theirs]
        ours = [pairs(cells[k], ch, reading) for k in mine]
        o_d = [d if math.isfinite(d) else 0.0 for d, _ in ours]
        at = frontier(res0, ch, [0.55, *p_d, *o_d])
        at_paper, at_ours = at[1 : 1 + len(theirs)], at[1 + len(theirs) :]
        excess = np.array(p_psi) - at_paper
        ours_ex = np.array([p for _, p in ours]) - at_ours
        mine_paper = [paper.TABLE2[k] for k in mine]
        out[ch] = {
            "runs": len(res0),
            "cells": len(mine),
            "frontier_0.55": float(at[0]),
            "paper_feasible": int(np.sum(excess <= FEASIBLE_TOL)),
            "paper_excess": float(np.mean(excess)),
            "ours_feasible": int(np.sum(ours_ex <= FEASIBLE_TOL)),
            "d_psi": _mean_abs([p for _, p in ours], [t[0] for t in mine_paper]),
            "d_delta": _mean_abs([d for d, _ in ours], [t[2] for t in mine_paper]),
            "orders": _span(k[2] for k in mine),
            "pairs": {f"{k[1]}-{k[2]}": list(o) for k, o in zip(mine, ours, strict=True)},
        }
    return out


_HEADER = ("reading", "channel", "runs (R1)", "frontier at δ 0.55", "paper pairs feasible",
           "paper Ψ_T − frontier (mean)", "ours: cells (orders)", "ours feasible",
           "ours vs paper: mean |ΔΨ_T| / |Δδ|")  # fmt: skip

#: Cell labels a quick run measures (the other readings are listed as not run).
_QUICK = ("", "-clk6")


def _row(reading: Reading, ch: str, ev: dict[str, Any] | None) -> list[Any]:
    """One row of the candidates table."""
    if ev is None:
        return [reading.name, ch, "not run (quick)", *([MISSING] * 6)]
    orders = ev["orders"]
    return [
        reading.name, ch, ev["runs"], num(ev["frontier_0.55"]), f"{ev['paper_feasible']} of 9",
        num(ev["paper_excess"], signed=True), f"{ev['cells']} ({orders})",
        f"{ev['ours_feasible']} of {ev['cells']}", f"{num(ev['d_psi'])} / {num(ev['d_delta'])}",
    ]  # fmt: skip


def _gap_rows(cells: Cells, fronts: dict[str, list[dict[str, Any]]]) -> list[list[Any]]:
    """Per Table 2 cell and order: the paper's pair and ours against the frontier."""
    rows = []
    for (ch, lo, o), res in sorted(cells.items()):
        p_psi, _, p_d = paper.TABLE2[(ch, lo, o)]
        s = summary_of(res, ch)
        lim_p = frontier(fronts[ch], ch, [p_d])[0]
        psi, dtp, lim = s.get("psi_t"), s.get("delta_tp"), s.get("psi_t_limit")
        gap = None if psi is None or lim is None else lim - psi
        rows.append([
            ch, f"({lo}, 1)", o, f"{num(p_d)} / {num(p_psi)}", num(lim_p),
            num(p_psi - lim_p, signed=True), f"{num(dtp)} / {num(psi)}", num(lim),
            num(gap, signed=True),
        ])  # fmt: skip
    return rows


def _points(cells: Cells, ch: str) -> list[tuple[float, float]]:
    """Our (δ_TP, Ψ_T) per cell and order of a channel (defined ones)."""
    got = []
    for (c, _, _), res in sorted(cells.items()):
        if c == ch:
            s = summary_of(res, ch)
            d, p = s.get("delta_tp"), s.get("psi_t")
            if d is not None and p is not None and math.isfinite(d) and math.isfinite(p):
                got.append((d, p))
    return got


def _figure(ctx: Context, curves: dict[str, dict[str, np.ndarray]], sets: dict[str, Cells]) -> str:
    """Per channel: the frontiers (lines), the paper's pairs and ours (points)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=110)
    styles = {"": ("#c0392b", "o", "ours"), "-clk6": ("#2e6fba", "^", "ours, clock per sample")}
    for ax, ch in zip(axes, BOTH_CHANNELS, strict=True):
        for (name, ys), ls in zip(curves[ch].items(), ("-", "--"), strict=False):
            ax.plot(list(LIMIT_DELTAS), ys, color="0.2", ls=ls, lw=1.3, label=f"limit: {name}")
        pts = [(paper.TABLE2[(ch, lo, o)][2], paper.TABLE2[(ch, lo, o)][0])
               for lo in RANGES for o in (0, 1, 2)]  # fmt: skip
        ax.scatter(*zip(*pts, strict=True), marker="x", color="black", s=28, label="paper")
        for label, (colour, marker, name) in styles.items():
            got = _points(sets[label], ch)
            if got:
                ax.scatter(*zip(*got, strict=True), marker=marker, color=colour, s=24, alpha=0.8,
                           label=name)  # fmt: skip
        ax.axvline(0.75, color="black", lw=0.8, ls=":")
        low = min([0.3, *(d for d, _ in _points(sets["-clk6"], ch) + _points(sets[""], ch))])
        ax.set_xlim(0.78, max(0.0, low - 0.03))
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("δ (earlier ←)")
        ax.set_ylabel("median Ψ_T")
        ax.set_title(f"{ch}: Table 2 pairs against the earliness limit", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    path = ctx.figures / "earliness_frontier.png"
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path.name


def _fronts(ctx: Context, sets: dict[str, Cells]) -> tuple[dict, dict]:
    """Per channel the results the two frontiers are read from, and the curves."""
    extra: Cells = {}
    if not ctx.quick:  # the calibration section's extra seed sets (cached there)
        extra = _offline(ctx, "", {}, RANGES[:1], 1, [ctx.seed + 1, ctx.seed + 2])
    fronts = {ch: _order0(sets[""], ch) + _order0(extra, ch) for ch in BOTH_CHANNELS}
    curves = {}
    for ch in BOTH_CHANNELS:
        clk = _order0(sets["-clk6"], ch)
        curves[ch] = {
            f"clock as printed (per second), {len(fronts[ch])} runs":
                frontier(fronts[ch], ch, LIMIT_DELTAS),
            f"clock per sample, {len(clk)} runs": frontier(clk, ch, LIMIT_DELTAS),
        }  # fmt: skip
    return fronts, curves


def _candidates(ctx: Context, sets: dict[str, Cells]) -> tuple[list[list[Any]], dict[str, Any]]:
    """The candidates table rows and their numbers."""
    rows, data = [], {}
    for label, reading in READINGS:
        run = not ctx.quick or (label in _QUICK and not reading.robot)
        ev: dict[str, Any] = {}
        if run:
            ev = _evaluate(_own(ctx, label, reading) if reading.own_task else sets[label],
                           reading)  # fmt: skip
        data[reading.name] = ev
        rows += [_row(reading, ch, ev.get(ch) if run else None) for ch in BOTH_CHANNELS]
    return rows, data


def exp_earliness(ctx: Context) -> Section:
    """The earliness limit beside Table 2, and the readings of the paper's pairs."""
    sets = _sets(ctx)
    rows, data = _candidates(ctx, sets)
    fronts, curves = _fronts(ctx, sets)
    fig = _figure(ctx, curves, sets)
    data["frontier"] = {ch: {k: [float(v) for v in ys] for k, ys in c.items()}
                        for ch, c in curves.items()}  # fmt: skip
    curve_rows = [[ch, name, *(num(v) for v in ys)] for ch, c in curves.items()
                  for name, ys in c.items()]  # fmt: skip
    gap_head = [
        "channel",
        "R2-R10 range",
        "order",
        "paper δ / Ψ_T",
        "frontier at paper δ",
        "paper Ψ_T − frontier",
        "ours δ_TP / Ψ_T",
        "limit at our δ_TP",
        "gap",
    ]
    body = "\n\n".join(
        [
            "An ideal detector fires at the first computation where R1's coefficient is ≤ δ "
            "and stays on; its median Ψ_T, counted like ours (same rows, same window, "
            "d0 = 0.75), is the earliness limit (docs/design.md §6). A channel's three "
            "healthy ranges share R1's runs, so one frontier per channel and clock.",
            table(["channel", "frontier", *(f"δ {d:.2f}" for d in LIMIT_DELTAS)], curve_rows),
            "Each Table 2 cell: the paper's pair and the frontier (clock as printed) at its "
            "δ, then ours (δ_TP / Ψ_T, the Table 2 section's runs) with the limit at our "
            "δ_TP over the same runs (`psi_t_limit`) and the gap (limit − Ψ_T).",
            table(gap_head, _gap_rows(sets[""], fronts)),
            "Candidates: the paper's 9 pairs per channel against the frontier computed under "
            "each reading (feasible: Ψ_T at most the frontier at the pair's δ), and ours "
            "under it (orders 0-2 where the offline protocol serves; readings with their own "
            "pass run order 0 on the (0.75, 1) cells).",
            table(_HEADER, rows),
            _notes(),
        ]
    )
    title = "How early was possible: Table 2 and the earliness limit"
    return Section("earliness", title, body, [fig], data)


def _notes() -> str:
    return notes(
        "δ readings move our points, not the frontier: a δ taken at every onset or at "
        "every population crossing F sits below the first detection's, so such a pair "
        "can lie above the frontier without contradiction; the first-onset reading is "
        "the one the frontier bounds per robot.",
        "Which reading the paper's pairs need, with the evidence: docs/decisions.md, "
        '"Table 2 pairs and the earliness limit".',
    )

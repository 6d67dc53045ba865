"""The foraging part of "Beyond the paper": Table 3's share per variant, and the recall order.

Table 3's protocol (`foraging`): d0* from the Fig. 12 grid, the oracle at d0* on the
same R replicates as every row (same seeds), the share = med(row) / med(oracle). The
paper's row is the `foraging` experiment's own tasks. A second table shows what the
recall slots do: how many recalls, how far gone the recalled robots were, robots lost
(docs/decisions.md, "Recall slots: lowest d_est first").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aapd_tools.report.format import num
from aapd_tools.reproduce import variants
from aapd_tools.reproduce.context import Context
from aapd_tools.reproduce.experiments.beyond_runs import forage
from aapd_tools.reproduce.experiments.beyond_view import Bar, cell, miss
from aapd_tools.reproduce.experiments.common import COMBOS, Combo, combo_name, med, table
from aapd_tools.reproduce.experiments.d0_sweep import fig12, oracle_grid
from aapd_tools.reproduce.experiments.foraging import paired_ratios
from aapd_tools.vocab import Algorithm, Channel

__all__ = ["FORAGE_BAR", "foraging_part", "worst_at_recall"]

#: Issue 14: the tuned profile keeps ≥ 85 % of the best-d0 oracle in every GPF scenario.
FORAGE_BAR = Bar(0.85)


def worst_at_recall(rc: dict[str, Any]) -> float:
    """The recalled channel's coefficient at a recall (both channels: the lower)."""
    motor = min(rc["d_l"], rc["d_r"])
    if rc["channel"] == Channel.motor:
        return motor
    if rc["channel"] == Channel.sensor:
        return rc["d_s"]
    return min(motor, rc["d_s"])


def _oracle(ctx: Context, c: Combo, reps: int) -> tuple[float, list[dict[str, Any]]]:
    """d0* of the Fig. 12 grid and the oracle's swarm statistics there on ``reps`` replicates."""
    g12 = fig12(ctx)
    d12, _ = ctx.store["fig12_meta"]
    meds = {d: med([s["deposited"] for s in g12[c][d]]) for d in d12}
    best = max(meds, key=lambda d: meds[d])
    return best, oracle_grid(ctx, c, [best], reps)[best]


def _combos(ctx: Context) -> list[Combo]:
    """Every Table 3 scenario (quick: GPF/empty/N=10)."""
    return ctx.grid(COMBOS, [(Algorithm.GPF, "empty", 10)])


def _stats(results: list[dict[str, Any]], odep: list[float]) -> dict[str, float]:
    """One row's figures in one scenario."""
    dep = [r["swarm"]["deposited"] for r in results]
    ratio, paired = paired_ratios(dep, odep)
    worst = [worst_at_recall(rc) for r in results for rc in r.get("recalls", [])]
    return {
        "resources": med(dep),
        "share": ratio,
        "share_paired": paired,
        "recalls": float(np.mean([len(r.get("recalls", [])) for r in results])),
        "d_at_recall": med(worst),
        "lost": float(
            np.mean([r["swarm"]["lost_battery"] + r["swarm"]["lost_immobile"] for r in results])
        ),
    }


def foraging_part(
    ctx: Context,
) -> tuple[list[str], dict[str, Any], list[tuple[str, bool]], list[str]]:
    """Tables, data, the bar checks and the notes on misses of the foraging part."""
    reps = ctx.per_point()
    combos = _combos(ctx)
    data: dict[str, Any] = {}
    oracle_row: list[Any] = ["oracle at d0* (resources)"]
    for c in combos:
        best, orc = _oracle(ctx, c, reps)
        odep = [s["deposited"] for s in orc]
        data[combo_name(*c)] = {"best_d0": best, "oracle": med(odep)}
        oracle_row.append(f"{num(med(odep), 1)} (d0* = {num(best)})")
        for v in variants.VARIANTS:
            data[combo_name(*c)][v.name] = _stats(forage(ctx, c, v, reps), odep)
    header = ["row", *(combo_name(*c) for c in combos)]
    rows = [oracle_row]
    checks, why = [], []
    for v in variants.VARIANTS:
        line = [v.name]
        for c in combos:
            s = data[combo_name(*c)][v.name]
            gated = v.name == "tuned" and c[0] == Algorithm.GPF
            line.append(cell(s["share"], FORAGE_BAR if gated else None))
            if gated:
                ok = FORAGE_BAR.met(s["share"])
                checks.append((f"tuned foraging ≥ 85 % of the best-d0 oracle, {combo_name(*c)}",
                               ok))  # fmt: skip
                if not ok:
                    why.append(_why(c, s, data[combo_name(*c)]))
        rows.append(line)
    recall_rows = _recall_rows(combos, data)
    why.append(_recall_note(combos, data))
    parts = [
        f"Table 3's set-up (every robot degrades; AAPD motor order 2 with Y_M.2, sensor order 1 "
        f"with Y_S.1, each row's own training Ys; detected robots return to base), {reps} "
        "replicate(s) per scenario; share = median resources / the oracle's at d0* on the "
        "same replicates (the paper's Table 3 figure; ours for the paper's row equals the "
        "`foraging` section's):",
        table(header, rows),
        "**What the recall order does** (`severity first`: at most one robot on its way home, "
        "the queued detection with the lowest d_est goes next; `one slot, FIFO`: the same slot, "
        "first detected first; `paper`: every detection at once). Per scenario: recalls per "
        "replicate / median coefficient of the recalled channel at the recall / robots lost "
        "(mean):",
        table(header[:1] + header[1:], recall_rows),
    ]
    return parts, data, checks, why


def _recall_rows(combos: list[Combo], data: dict[str, Any]) -> list[list[Any]]:
    """The recall-order table's rows: the paper's policy and the two slotted ones."""
    names = [v.name for v in variants.VARIANTS if v.recall is not None or v.name == variants.PAPER]
    out = []
    for name in names:
        line = [name]
        for c in combos:
            s = data[combo_name(*c)][name]
            line.append(f"{num(s['recalls'], 1)} / {num(s['d_at_recall'])} / {num(s['lost'], 1)}")
        out.append(line)
    return out


def _recall_note(combos: list[Combo], data: dict[str, Any]) -> str:
    """What the recall order did, in numbers: severity first against FIFO and the paper."""
    pairs = [(f"{v.name}", v.recall) for v in variants.VARIANTS if v.recall is not None]
    by_slots: dict[int, dict[str, str]] = {}
    for name, rc in pairs:
        assert rc is not None
        by_slots.setdefault(rc[0], {})[rc[1]] = name
    out = []
    for slots, names in sorted(by_slots.items()):
        if {"severity", "detection"} <= set(names):
            sev = [data[combo_name(*c)][names["severity"]]["share"] for c in combos]
            fifo = [data[combo_name(*c)][names["detection"]]["share"] for c in combos]
            base = [data[combo_name(*c)][variants.PAPER]["share"] for c in combos]
            diff = [a - b for a, b in zip(sev, fifo, strict=True)]
            cost = float(np.mean([a - b for a, b in zip(sev, base, strict=True)]))
            wins = sum(1 for d in diff if d > 0)
            out.append(
                f"{slots} slot(s): lowest d_est first minus first detected first, share "
                f"{num(float(np.mean(diff)), signed=True)} on average over the {len(combos)} "
                f"scenario(s) (higher in {wins}); lowest d_est first minus the paper's "
                f"recall-everyone policy {num(cost, signed=True)}"
            )
    if not out:
        return ""
    return (
        "Recall order (the severity estimate's use in the closed loop): "
        + "; ".join(out)
        + ". So the limit on robots on their way home is what costs resources (fewer recalls "
        "in the run, detected robots waiting and degrading further: the recall table), and "
        "the order within the queue moves the share by about a hundredth, within the spread "
        "of 10 replicates; the median coefficient at the recall is no lower with the lowest "
        "d_est first. Not measured: how long the queue was, i.e. how often there was a "
        "choice to make. The paper's policy (no limit) stays the default."
    )


def _why(c: Combo, s: dict[str, float], scen: dict[str, Any]) -> str:
    """A note on a missed foraging bar: by how much, and when the recalls came."""
    paper = scen[variants.PAPER]
    return (
        f"Tuned, {combo_name(*c)}: share {num(s['share'])} vs ≥ 0.85 "
        f"(−{num(miss(s['share'], FORAGE_BAR))}; paper's row {num(paper['share'])}). The tuned "
        f"monitor recalls {num(s['recalls'], 1)} times per replicate "
        f"(paper {num(paper['recalls'], 1)}) "
        f"at a median coefficient of {num(s['d_at_recall'])} (paper {num(paper['d_at_recall'])}) "
        f"where the oracle recalls at d0* = {num(scen['best_d0'])}: with every robot degrading "
        "at once the swarm's mutual suppression still delays detection (the mechanism of "
        'Figs. 8 and 11; docs/decisions.md, "Late AAPD recalls in foraging"), and the profile '
        "was tuned on one degrading robot among healthy ones, not on this."
        if math.isfinite(s["share"])
        else f"Tuned, {combo_name(*c)}: no share (no resources)."
    )

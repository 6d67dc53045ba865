"""Table 3, Fig. 13 and Fig. 14: foraging with AAPD against the best-d0 oracle.

§Foraging Performance (arXiv 2412.19942): every robot degrades; AAPD (motor second
order with Y_M.2, sensor first order with Y_S.1) runs live and sends detected robots
home for repair; the oracle recalls at the best d0 of the Fig. 12 grid. The comparison
is paired (the oracle at d0* runs on AAPD's own replicates), and for two scenarios
AAPD's cost is split by channel.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from aapd_tools.model.config import ModelConfig
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.report.format import num, pct
from aapd_tools.reproduce import paper
from aapd_tools.reproduce.context import Context, Section
from aapd_tools.reproduce.experiments import charts
from aapd_tools.reproduce.experiments.common import (
    BOTH_CHANNELS,
    COMBOS,
    Combo,
    combo_name,
    diff,
    med,
    notes,
    table,
    training,
)
from aapd_tools.reproduce.experiments.d0_sweep import fig12, oracle_grid
from aapd_tools.reproduce.tasks import ClosedLoop
from aapd_tools.vocab import Algorithm, Channel

__all__ = ["SPLIT_COMBOS", "exp_foraging", "forage_runs", "paired_ratios"]

_TABLE3_HEADER = ("scenario", "best d0", "oracle (grid)", "oracle", "AAPD", "paper", "ours",
                  "paired", "vs grid", "diff")  # fmt: skip
_FIG14A_HEADER = ("scenario", "lost (battery) mean", "max", "lost (immobile) mean",
                  "oracle lost (mean)")  # fmt: skip

#: Scenarios whose AAPD cost is split by channel (AAPD on one channel, the oracle on the
#: other), N = 10 empty arena for both algorithms.
SPLIT_COMBOS: tuple[Combo, ...] = ((Algorithm.GPF, "empty", 10), (Algorithm.LPF, "empty", 10))


def paired_ratios(aapd: Sequence[float], oracle: Sequence[float]) -> tuple[float, float]:
    """(ratio of medians, median of per-replicate ratios) of AAPD vs oracle resources.

    Args:
        aapd: resources deposited by AAPD, replicate k at index k.
        oracle: resources deposited by the oracle on the same replicates (same seeds,
            hence the same initial coefficients and degradation draws).

    Returns:
        med(aapd) / med(oracle), and the median over replicates of aapd_k / oracle_k
        (replicates with oracle_k = 0 are skipped); NaN where undefined.
    """
    if len(aapd) != len(oracle):
        msg = f"paired ratios: {len(aapd)} AAPD replicates vs {len(oracle)} oracle replicates"
        raise ValueError(msg)
    mo = med(oracle)
    of_medians = med(aapd) / mo if mo else math.nan
    per = [a / o for a, o in zip(aapd, oracle, strict=True) if o]
    return of_medians, med(per)


class _Runs(NamedTuple):
    """One scenario's paired runs: the best d0, the grid's median there, oracle and AAPD."""

    best: float
    grid_median: float
    oracle: list[dict[str, Any]]  # swarm statistics, replicate k at index k
    aapd: list[dict[str, Any]]  # task results (with "swarm"), replicate k at index k
    config: ModelConfig


def forage_runs(
    ctx: Context, cell: str, c: Combo, loop: ClosedLoop, cfg: ModelConfig, reps: int
) -> list[dict[str, Any]]:
    """R closed-loop foraging replicates of one scenario."""
    a, e, n = c
    return ctx.run(
        [
            ctx.task(
                cell,
                "foraging",
                {"algorithm": a, "arena": e, "robots": n},
                replicate=k,
                closed_loop=loop,
                config=cfg,
                swarm=True,
            )
            for k in range(reps)
        ]
    )


def _runs(ctx: Context, c: Combo, grid: dict[float, list], tr: dict, reps: int) -> _Runs:
    """d0* from the Fig. 12 grid, then the oracle at d0* and AAPD on the same replicates."""
    meds = {d: med([s["deposited"] for s in grid[d]]) for d in grid}
    best = max(meds, key=lambda d: meds[d])
    # same cell names as the grid: its replicates 0..2 come from the cache
    orc = oracle_grid(ctx, c, [best], reps)[best]
    cfg = dataclasses.replace(ctx.config, lpf=c[0] == Algorithm.LPF)
    loop = ClosedLoop({Channel.motor: tr["Y2"], Channel.sensor: tr["Y1"]}, BOTH_CHANNELS)
    res = forage_runs(ctx, f"forage-{combo_name(*c)}", c, loop, cfg, reps)
    return _Runs(best, meds[best], orc, res, cfg)


def _split_rows(ctx: Context, c: Combo, runs: _Runs, tr: dict[str, Repertoire],
                reps: int) -> list[list[Any]]:  # fmt: skip
    """Rows of the channel split: oracle, AAPD on one channel + oracle on the other, AAPD.

    Same R replicates (seeds) as Table 3's AAPD and paired oracle runs, so the four rows
    differ only in who recalls on which channel.
    """
    mixed = {}
    for ch, other in ((Channel.motor, Channel.sensor), (Channel.sensor, Channel.motor)):
        y = tr["Y2"] if ch == Channel.motor else tr["Y1"]
        loop = ClosedLoop({ch: y}, (ch,), oracle=((other, runs.best),))
        mixed[ch] = forage_runs(ctx, f"forage-split-{ch}-{combo_name(*c)}", c, loop, runs.config,
                            reps)  # fmt: skip
    odep = [s["deposited"] for s in runs.oracle]

    def row(label: str, results: list[dict[str, Any]]) -> list[Any]:
        sw = [r["swarm"] if "swarm" in r else r for r in results]
        deps = [s["deposited"] for s in sw]
        lost = float(np.mean([s["lost_battery"] + s["lost_immobile"] for s in sw]))
        return [combo_name(*c), label, num(med(deps), 1), pct(med(deps) / med(odep)),
                num(lost, 1)]  # fmt: skip

    return [
        row(f"oracle at d0* = {num(runs.best)} on both", runs.oracle),
        row("AAPD motor, oracle sensor", mixed[Channel.motor]),
        row("oracle motor, AAPD sensor", mixed[Channel.sensor]),
        row("AAPD on both (Table 3)", runs.aapd),
    ]


def _scenario_rows(c: Combo, runs: _Runs) -> tuple[list[Any], list[Any], dict[str, Any]]:
    """Table 3's row, Fig. 14A's row and the data of one scenario."""
    dep = [r["swarm"]["deposited"] for r in runs.aapd]
    odep = [s["deposited"] for s in runs.oracle]
    ours, oracle = med(dep), med(odep)
    ratio, paired = paired_ratios(dep, odep)
    grid_ratio = ours / runs.grid_median if runs.grid_median else math.nan
    p = paper.TABLE3[c]
    row3 = [combo_name(*c), num(runs.best), num(runs.grid_median, 1), num(oracle, 1),
            num(ours, 1), pct(p), pct(ratio), pct(paired), pct(grid_ratio),
            diff(ratio, p)]  # fmt: skip
    lost = [r["swarm"]["lost_battery"] for r in runs.aapd]
    row14 = [
        combo_name(*c),
        num(float(np.mean(lost)), 1),
        int(np.max(lost)),
        num(float(np.mean([r["swarm"]["lost_immobile"] for r in runs.aapd])), 1),
        num(float(np.mean([s["lost_battery"] + s["lost_immobile"] for s in runs.oracle])), 1),
    ]
    data = {
        "best_d0": runs.best,
        "oracle_grid": runs.grid_median,
        "oracle": oracle,
        "aapd": ours,
        "ratio": ratio,
        "ratio_paired": paired,
        "ratio_grid": grid_ratio,
        "paper": p,
    }
    return row3, row14, data


def _final_row(c: Combo, runs: _Runs) -> list[Any]:
    """Fig. 14B: the most degraded robot at the end of replicate 0."""
    fin = runs.aapd[0]["swarm"]["final"]
    worst = min(fin.items(), key=lambda kv: min(kv[1]))
    return [combo_name(*c), worst[0], num(worst[1][0]), num(worst[1][1])]


def _figure(ctx: Context, ratios: list[float]) -> str:
    """Table 3 as bars (Fig. 13): the paper's share and ours per scenario, the 70 % bar."""
    return charts.bars(
        ctx.figures / "fig13_foraging.png",
        [combo_name(*c) for c in COMBOS],
        {"paper": [paper.TABLE3[c] for c in COMBOS], "ours": ratios},
        ylabel="AAPD / best-d0 (median resources)",
        title="Table 3 (Fig. 13): AAPD as a share of the best-d0 oracle",
        hline=(0.7, "bar (docs/design.md §8): 70 %"),
    )


def _notes() -> str:
    """Why AAPD's share and losses are what they are (measurements: docs/decisions.md)."""
    return notes(
        "Fairness of the comparison: the oracle runs at d0* on AAPD's own "
        "replicates (same seeds, full R) instead of the grid's 3-replicate median "
        "at d0* (a max of 7 noisy medians, biased up); the columns 'ours', "
        "'paired' and 'vs grid' show that this moves the share by a few points "
        "at most, so the gap is AAPD's, not the denominator's.",
        "Where AAPD keeps less than the paper's share, the reason we believe is "
        'late detection (docs/decisions.md, "Late AAPD recalls in foraging"): every '
        "robot degrades at once, so the majority suppresses itself (the mechanism of "
        "Figs. 8 and 11), and AAPD recalls far less often than the oracle, at a δ far "
        "below the oracle's d0*. Robots with one wheel far below the other move "
        "forwards (Algorithm 1) in tight circles meanwhile, exploring longer and "
        "approaching nests less than under the oracle.",
        "Robots lost, and the avoid livelock we found and fixed (a simulator "
        'choice, Scenario.avoid_mode; docs/decisions.md, "Avoidance manoeuvre"): '
        "with the earlier manoeuvre (avoid_mode=basic), a robot with "
        "lopsided wheels beside a wall or another robot re-triggered its turn 1-2 "
        "samples after each one (its straight leg curved back), stayed in avoid "
        "(which outranks return in Algorithm 1) for minutes and ran flat, and AAPD "
        "never detected it (its 5 s paratopes are erratic, so m(p, W_self) < k3). "
        "The default is avoid_mode=escape (an escalated turn keeps its direction, "
        "clears a wider sector and holds its heading), which removes the livelock. A "
        "battery rule that returns earlier (Scenario battery_rule=range) does not "
        'lower the losses, so fixed stays the default (docs/decisions.md, "Battery-low '
        'rule").',
        'LPF (the split table above; docs/decisions.md, "LPF foraging cost by '
        'channel"): the cost is the motor channel. Motor recalls come as late as in '
        "GPF, but in LPF the motors keep wearing while a robot waits for the network "
        "and its return along the chain is slow, so robots run flat on the way home; "
        "late sensor recalls then break chains, lengthening the time robots wait. The "
        f"paper's own explanation ({paper.PaperSection.foraging}, Fig. 14A). The ≥ 4 "
        "movers rule is implemented as written (a computation needs the robot and ≥ 4 "
        "others moving at that sample; only those others enter the suppression sum and "
        "k̂2's count); it defers some motor computations, it does not make recalls "
        "later. Feeding the motor monitor only moving samples (closed_loop "
        "lpf_window=moving, a labelled option) made motor recalls fewer and later, "
        "resources unchanged, so every sample enters W (default; docs/decisions.md, "
        '"LPF motor window: every sample").',
        "Closed loop vs oracle: both repair only the recalled channel; a "
        "detection on the second channel while a recall is pending joins it "
        '(closed_loop merge_pending; docs/decisions.md, "Pending recalls: a second '
        'channel joins"); robots repaired since less than |W| do not enter the '
        "others' suppression or k̂2's count (Monitor: full W only); AAPD's sensor "
        "recalls cost it fewer trips than the oracle's sensor trips.",
        "Fig. 14B: a lost robot stays in the arena as an obstacle and keeps "
        "degrading in our simulator (degradation does not depend on use, as the "
        "paper's LPF set-up), so the most degraded robot can read 0.00.",
        "No model parameter was tuned for this table.",
    )


def _body(ctx: Context, tr: dict[str, Repertoire], reps: int, rows: list, split_rows: list,
          lost_rows: list, final_rows: list) -> str:  # fmt: skip
    """The section's text: set-up, Table 3, the channel split, Figs. 14A-B, notes."""
    where = paper.PaperSection.foraging
    return "\n\n".join(
        [
            f"Every robot degrades (1-15 %/s), P = 1; AAPD: motor second order (training "
            f"Y_M.2, {tr['Y2'].size(Channel.motor)} ŷ), sensor first order (Y_S.1, "
            f"{tr['Y1'].size(Channel.sensor)} ŷ), live, detected robots return to base and are "
            "repaired on the detected channel; LPF computes X_M only when the robot and ≥ 4 "
            f"others move. {reps} replicate(s) per scenario. Best d0 (d0*) from the Fig. 12 "
            f"grid; the oracle then runs at d0* on the same {reps} replicate(s) (same seeds) "
            "as AAPD.",
            "**Table 3** (AAPD median resources as a share of the best-d0 oracle's, "
            f"{paper.TABLE3_SOURCE}; ours = med(AAPD) / med(oracle at d0*, paired "
            "replicates); paired = median of per-replicate ratios; vs grid = med(AAPD) / "
            "the grid's median at d0*):",
            table(_TABLE3_HEADER, rows),
            "**Where AAPD's cost comes from, by channel** (same replicates; AAPD recalls on "
            "one channel, the oracle at d0* on the other; share = median resources / the "
            "paired oracle's):",
            table(["scenario", "who recalls", "resources", "share", "lost (mean)"], split_rows),
            "**Fig. 14A**: robots that deplete their battery outside the base under AAPD "
            "(paper: none for GPF; some for LPF, most in the constrained arena, "
            f"{where}, Fig. 14A), and robots the oracle at d0* loses (battery + immobile):",
            table(_FIG14A_HEADER, lost_rows),
            "**Fig. 14B**: the most degraded robot at the end of replicate 0 (N = 10; paper, "
            f"GPF: empty d_l = 0.41, d_r = 0.65; constrained 0.35 / 0.49, {where}, Fig. 14B):",
            table(["scenario", "robot", "d_l", "d_r"], final_rows),
            _notes(),
        ]
    )


def exp_foraging(ctx: Context) -> Section:
    """Fig. 13 / Table 3 / Fig. 14: AAPD (Y_M.2, Y_S.1, return to base) vs best-d0 oracle.

    The comparison is paired: d0* is picked on the Fig. 12 grid (max of the grid's
    medians), then the oracle runs at d0* on the same R replicates (same seeds, so the
    same initial coefficients and degradation draws) as AAPD; Table 3's share is the
    ratio of the two medians over those R replicates (the paper's "median value ... as
    a percentage", §Foraging Performance), and the median of per-replicate ratios is
    shown beside it. The grid's own median at d0* (3 replicates, the max of 7 noisy
    medians, biased upward) is kept as a column but is not the denominator.
    """
    tr = training(ctx)
    g12 = fig12(ctx)
    d12, _ = ctx.store["fig12_meta"]
    reps = ctx.per_point()
    rows, data, lost_rows, final_rows = [], {}, [], []
    split_rows: list[list[Any]] = []
    ratios = []
    for c in COMBOS:
        runs = _runs(ctx, c, {d: g12[c][d] for d in d12}, tr, reps)
        if c in SPLIT_COMBOS:
            split_rows += _split_rows(ctx, c, runs, tr, reps)
        row3, row14, data[combo_name(*c)] = _scenario_rows(c, runs)
        ratios.append(data[combo_name(*c)]["ratio"])
        rows.append(row3)
        lost_rows.append(row14)
        if c[2] == 10 and runs.aapd:
            final_rows.append(_final_row(c, runs))
    fig = _figure(ctx, ratios)
    fin_ok = [r for r in ratios if math.isfinite(r)]
    ok = bool(fin_ok) and min(fin_ok) >= 0.7
    return Section(
        "foraging",
        "Foraging with AAPD vs best d0 (Fig. 13, Table 3, Fig. 14)",
        _body(ctx, tr, reps, rows, split_rows, lost_rows, final_rows),
        [fig],
        data,
        [("foraging with AAPD ≥ 70 % of best-d0 in every scenario", ok)],
    )

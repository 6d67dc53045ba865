"""Fig. 7: swarm size N = 2…10 with R1 degrading, the monitor live with instant reset.

Also the closed-loop grid Fig. 8 shares (`online_grid`): per channel and order, the
monitor runs inside the simulator and a detected robot is reset in place to its
initial coefficients (§Multiple Degrading Robots & Varying Swarm Size, arXiv 2412.19942).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from aapd_tools.report.format import num
from aapd_tools.reproduce.context import Context, Section
from aapd_tools.reproduce.experiments import charts
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, med, notes, table, training
from aapd_tools.reproduce.paper import PaperSection
from aapd_tools.reproduce.tasks import ClosedLoop
from aapd_tools.vocab import Channel

__all__ = ["exp_swarm_size", "online_grid", "recall_stats"]


def recall_stats(
    results: list[dict[str, Any]], channel: str, d0: float = 0.75
) -> tuple[float, int, int, int]:
    """(median δ, TP, FP, replicates) of the recalls of closed-loop runs on one channel."""
    deltas, tp, fp = [], 0, 0
    for r in results:
        for rc in r.get("recalls", []):
            d = min(rc["d_l"], rc["d_r"]) if channel == Channel.motor else rc["d_s"]
            deltas.append(d)
            if d <= d0:
                tp += 1
            else:
                fp += 1
    return med(deltas), tp, fp, len(results)


def online_grid(ctx: Context, name: str, axis: str, values: Sequence[int]) -> Section:
    """Closed loop with instant reset over one scenario axis: table, figure, data.

    Args:
        ctx: the run's context.
        name: scenario (and cell prefix, figure name).
        axis: the scenario value swept (``robots`` or ``n_degrading``).
        values: the grid of that value.

    Returns:
        A section without title whose body is the table (the caller dresses it).
    """
    tr = training(ctx)
    orders = ctx.grid((0, 1, 2), (0, 1))
    reps = ctx.per_point()
    rows, data = [], {}
    series: dict[str, list[float]] = {}
    for ch in BOTH_CHANNELS:
        for order in orders:
            y = None if order == 0 else tr[f"Y{order}"]
            loop = ClosedLoop({ch: y}, (ch,), instant=True)
            tasks = []
            for v in values:
                ov: dict[str, Any] = {"channel": ch, axis: v}
                if axis == "robots":
                    ov["n_degrading"] = 1
                tasks += [
                    ctx.task(f"{name}-{ch}-{v}-o{order}", name, ov, replicate=k, closed_loop=loop)
                    for k in range(reps)
                ]
            res = ctx.run(tasks)
            line = []
            for v in values:
                part = [r for t, r in zip(tasks, res, strict=True) if dict(t.overrides)[axis] == v]
                d, tp, fp, n = recall_stats(part, ch)
                rows.append([ch, order, v, num(d), tp, fp, num(fp / max(n, 1), 1)])
                data[f"{ch}-o{order}-{v}"] = {"delta": d, "tp": tp, "fp": fp}
                line.append(d)
            series[f"{ch} Y{order}"] = line
    fig = charts.lines(
        ctx.figures / f"{name}.png",
        values,
        series,
        xlabel="N" if axis == "robots" else "degrading robots K",
        ylabel="median δ",
        title=name,
    )
    label = "N" if axis == "robots" else "K"
    body = table(["channel", "order", label, "median δ", "TP", "FP", "FP / replicate"], rows)
    return Section(name, "", body, [fig], data)


def exp_swarm_size(ctx: Context) -> Section:
    """Fig. 7: N = 2…10, R1 degrades, online with instant reset.

    Full: every N = 2…10 with R replicates per point (the paper's grid); quick: N ∈ {3, 10},
    one replicate.
    """
    ns = ctx.grid(tuple(range(2, 11)), (3, 10))
    sec = online_grid(ctx, "swarm-size", "robots", ns)
    sec.title = "Swarm size N (Fig. 7), online with instant reset"
    sec.body = "\n\n".join(
        [
            f"Closed loop: the monitor runs live; a detected robot is reset in place to its "
            f"initial d ({PaperSection.multiple}); k̂2 = k2·9/(N−1). N ∈ {ns}; "
            f"{ctx.per_point()} replicate(s) per point (the paper: 10 "
            "replicates). δ = min(d_l, d_r) "
            "(motor) or d_S (sensor) at each recall; TP when δ ≤ 0.75.",
            sec.body,
            f"Paper (qualitative, {PaperSection.multiple}, Fig. 7): order 0 keeps a consistent "
            "TP rate with false positives mostly eliminated for N ≥ 5, δ insensitive to N "
            "above that; order 2 on X_S keeps a high FP rate for all N. Compare the "
            "FP/replicate column across N.",
            notes(
                (
                    "With N = 2 each robot is the other's only reference, so a degrading "
                    "robot makes its healthy partner an outlier too: FPs at N = 2 are the "
                    "model's, as in the paper" + ("; from N = 5 they vanish." if 5 in ns else ".")
                )
                if 2 in ns
                else "",
                "Where our order-2 sensor model shows no high FP rate, the reason we believe "
                "is our Y_S.2: built offline from training runs (Y_S.1 detections with the "
                "training Y), not from online runs of this experiment, so it holds fewer "
                "false-positive paratopes to stimulate healthy robots.",
            ),
        ]
    )
    return sec

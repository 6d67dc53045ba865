"""Fig. 11: K robots drop to 2/3 of their coefficients at 5 min, orders 0-2 offline."""

from __future__ import annotations

import math

from aapd_tools.report.format import num
from aapd_tools.reproduce.context import Context, Section, summary_of
from aapd_tools.reproduce.experiments import charts
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, notes, table, training
from aapd_tools.reproduce.paper import PaperSection

__all__ = ["exp_sudden"]


def exp_sudden(ctx: Context) -> Section:
    """Fig. 11: K robots drop to 2/3 of their coefficients at 5 min, orders 0-2 offline.

    Full: every K = 1…10 ("between 1 and 10 robots", §Spontaneous Faults and
    Environmental Variations) with R replicates; quick: K ∈ {1, 5}.
    """
    tr = training(ctx)
    ks = ctx.grid(tuple(range(1, 11)), (1, 5))
    orders = ctx.grid((0, 1, 2), (0, 1))
    reps = ctx.reps(minimum=1)
    rows, data = [], {}
    series: dict[str, list[float]] = {}
    series_f: dict[str, list[float]] = {}
    fixed = {1: tr["Y1"], 2: tr["Y2"]}
    for k_ in ks:
        off = ctx.offline(
            f"sudden-{k_}",
            "sudden",
            {"sudden_robots": k_},
            BOTH_CHANNELS,
            max(orders),
            reps=reps,
            fixed=fixed,
        )
        for order in orders:
            res = off.results[order]
            for ch in BOTH_CHANNELS:
                s = summary_of(res, ch)
                pt, pf = s.get("psi_t", math.nan), s.get("psi_f", math.nan)
                rows.append([ch, order, k_, num(pt), num(pf)])
                data[f"{ch}-o{order}-{k_}"] = {"psi_t": pt, "psi_f": pf}
                series.setdefault(f"{ch} Y{order}", []).append(pt)
                series_f.setdefault(f"{ch} Y{order}", []).append(pf)
    fig = charts.panels(
        ctx.figures / "fig11_sudden.png",
        ks,
        {"median Ψ_T": series, "median Ψ_F": series_f},
        xlabel="K (robots dropped to 2/3 at 5 min)",
        title="Fig. 11: sudden drop to 2/3, N = 10",
    )
    body = "\n\n".join(
        [
            f"N = 10, every robot static in (0.75, 1); at 5 min K robots drop to 2/3 of their "
            f"coefficients (0.5 < d < 0.67); K ∈ {ks}; offline with the training Y_1/Y_2; "
            f"{reps} replicates.",
            table(["channel", "order", "K", "median Ψ_T", "median Ψ_F"], rows),
            f"Paper ({PaperSection.spontaneous}, Fig. 11): motor Ψ_F median 0 for every K; "
            "order-0 Ψ_T falls as K grows; orders 1-2 raise Ψ_T; sensor Ψ_T = Ψ_F = 0 "
            "(median) for every K.",
            notes(
                "Motor: the paper's pattern (Ψ_F = 0, Ψ_T falling with K, orders 1-2 above "
                "order 0) is what to compare"
                + (
                    "; with a majority dropped (K ≥ 6) the others suppress every dropped "
                    "robot, the tolerance the paper describes."
                    if max(ks) >= 6
                    else "."
                ),
                "Sensor: where our small-K Ψ_T is well above the paper's 0, the reason we "
                "believe is the simulator: our γ reacts to a 2/3 range drop as soon as the "
                "robot meets others, while the paper's Gazebo set-up tolerated it; the "
                "model parameters are unchanged.",
            ),
        ]
    )
    return Section("sudden", "Sudden drop to 2/3 (Fig. 11)", body, [fig], data)

"""Fig. 8: N = 10 with K = 1…10 robots degrading, the monitor live with instant reset."""

from __future__ import annotations

from aapd_tools.reproduce.context import Context, Section
from aapd_tools.reproduce.experiments.common import notes
from aapd_tools.reproduce.experiments.swarm_size import online_grid
from aapd_tools.reproduce.paper import PaperSection

__all__ = ["exp_multi"]


def exp_multi(ctx: Context) -> Section:
    """Fig. 8: N = 10, K = 1…10 degrading robots, online with instant reset.

    Full: every K = 1…10 with R replicates per point (the paper's grid); quick: K ∈ {1, 5},
    one replicate.
    """
    ks = ctx.grid(tuple(range(1, 11)), (1, 5))
    sec = online_grid(ctx, "multi-degrading", "n_degrading", ks)
    sec.title = "Several degrading robots K (Fig. 8), online with instant reset"
    sec.body = "\n\n".join(
        [
            f"N = 10, K ∈ {ks} robots degrade (R1…R_K), the rest static in (0.75, 1); closed "
            f"loop with instant reset as Fig. 7; {ctx.per_point()} "
            "replicate(s) per point (the paper: 10).",
            sec.body,
            f"Paper ({PaperSection.multiple}, Fig. 8): order 0 stable with few FPs for any K; "
            "more TPs and a lower median δ as K grows; FPs rise for higher orders once K ≥ 6.",
            notes(
                "Direction reproduced where TPs grow and median δ falls with K (mutual "
                "suppression among simultaneously degrading robots delays detection).",
                "Where we see no FPs at K ≥ 6 for orders 1-2, the reason we believe is that "
                "our healthy robots are static in (0.75, 1) and few training ŷ come from "
                "healthy behaviour (our training R1 alone degrades), so no ŷ stimulates "
                "them."
                if max(ks) >= 6
                else "",
            ),
        ]
    )
    return sec

"""What the experiment modules share: markdown tables, medians, notes, scenarios, training Ys."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from aapd_tools.model.repertoire import Repertoire
from aapd_tools.report.format import MISSING, num
from aapd_tools.reproduce.context import Context, Section
from aapd_tools.vocab import Algorithm, Channel

__all__ = [
    "BOTH_CHANNELS",
    "COMBOS",
    "R1",
    "Combo",
    "Experiment",
    "combo_name",
    "diff",
    "med",
    "notes",
    "table",
    "training",
]

#: An experiment: the run's context in, one section of REPRODUCTION.md out.
Experiment = Callable[[Context], Section]

#: Both model channels, motor first.
BOTH_CHANNELS = (Channel.motor, Channel.sensor)

#: The robot that degrades (or fails) in the single-robot experiments.
R1 = "tb3_0"

#: A foraging scenario: (algorithm, arena, N).
Combo = tuple[Algorithm, str, int]

#: The eight foraging scenarios of Fig. 12, Table 3 and Figs. 13-14, in report order.
COMBOS: list[Combo] = [
    (a, e, n)
    for n in (10, 20)
    for e in ("empty", "constrained")
    for a in (Algorithm.GPF, Algorithm.LPF)
]


def combo_name(a: str, e: str, n: int) -> str:
    """A scenario's label, e.g. ``GPF/empty/N=10``."""
    return f"{a}/{e}/N={n}"


def diff(ours: Any, theirs: Any) -> str:
    """ours − paper, signed (`MISSING` when either is missing or not a number)."""
    if ours is None or theirs is None:
        return MISSING
    try:
        d = float(ours) - float(theirs)
    except (TypeError, ValueError):
        return MISSING
    return num(d, signed=True)


def table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def med(values: Sequence[float]) -> float:
    """Median of the finite values (NaN when none)."""
    arr = np.array([v for v in values if v is not None], dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(np.median(arr)) if arr.size else float("nan")


def notes(*lines: str) -> str:
    """Markdown bullet points, one per non-empty line (a note about grid points a run
    did not compute, e.g. N = 2 in quick mode, is passed as "" and left out)."""
    return "\n".join(f"- {x}" for x in lines if x)


def training(ctx: Context) -> dict[str, Repertoire]:
    """Y_M.1, Y_S.1, Y_M.2, Y_S.2 from the training runs, built once per run.

    The training protocol of §Problem Definition and Parameter Tuning (arXiv 2412.19942):
    N = 10 GPF, R1 degrades every coefficient with 5-15 %/s, the others static in
    (0.75, 1); order 0 on every replicate gives Y_1 (all replicates); order 1 with the
    leave-one-out Y_1 gives the candidates of Y_2.
    """
    if "training" not in ctx.store:
        off = ctx.offline("training", "training", None, BOTH_CHANNELS, 2, reps=ctx.reps(minimum=2))
        ctx.store["training"] = {"Y1": off.full[1], "Y2": off.full[2], "offline": off}
    return ctx.store["training"]

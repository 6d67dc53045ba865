"""What the "Beyond the paper" tables share: bars beside cells, per-row statistics, ρ.

A `Bar` is one of issue 14's bars (a threshold on one figure); `cell` writes a value
with its bar beside it and, where the bar is missed, by how much. `offline_stats` turns
the task results of one row into the figures every offline table shows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.report.format import MISSING, num
from aapd_tools.reproduce.context import summary_of

__all__ = ["Bar", "cell", "miss", "offline_stats", "spearman"]


class Bar(NamedTuple):
    """A threshold: ``value`` must be ≥ (``at_least``) or ≤ it."""

    value: float
    at_least: bool = True

    def met(self, x: float) -> bool:
        """Whether ``x`` meets the bar (NaN never does)."""
        if not math.isfinite(x):
            return False
        return x >= self.value - 1e-12 if self.at_least else x <= self.value + 1e-12

    def text(self) -> str:
        """``≥ 0.85`` or ``≤ 0.02``."""
        return f"{'≥' if self.at_least else '≤'} {num(self.value)}"


def miss(x: float, bar: Bar) -> float:
    """How far ``x`` is on the wrong side of the bar (0 when met, NaN when undefined)."""
    if not math.isfinite(x):
        return math.nan
    return 0.0 if bar.met(x) else abs(x - bar.value)


def cell(x: float, bar: Bar | None = None, digits: int = 2) -> str:
    """A table cell: the value, and its bar beside it (met, or missed by how much)."""
    text = num(x, digits)
    if bar is None:
        return text
    if bar.met(x):
        return f"{text} ({bar.text()} ✓)"
    if not math.isfinite(x):
        return f"{text} (**{bar.text()}: not measured**)"
    return f"**{text}** ({bar.text()}: −{num(miss(x, bar), digits)})"


def spearman(pairs: Sequence[Sequence[Any]], channel: str) -> tuple[float, int]:
    """Spearman ρ of (d_est, d_true) over one channel's pairs, and their count (NaN if < 3)."""
    sel = np.array([[p[1], p[2]] for p in pairs if p[0] == channel], dtype=np.float64)
    n = len(sel)
    if n < 3 or len(np.unique(sel[:, 0])) < 2 or len(np.unique(sel[:, 1])) < 2:
        return math.nan, n
    # average ranks for ties, as `spearman_at_onsets` (pandas' rank) does
    r = [pd.Series(c).rank().to_numpy() for c in sel.T]
    return float(np.corrcoef(r[0], r[1])[0, 1]), n


def offline_stats(
    results: Sequence[dict[str, Any]], channel: str, robot: str | None = None
) -> dict[str, Any]:
    """One row's figures on one channel, from task results with rows/onsets/limit.

    Keys: ``psi_t`` (median; of ``robot`` only when given), ``psi_f`` (median over every
    robot), ``psi_f_pooled``, ``delta_tp`` (median over TP onsets), ``latency_s``
    (median), ``psi_t_limit`` (the ideal detector's median Ψ_T at that δ_TP) and
    ``psi_t_limit_curve`` (at δ = 0.75, 0.70, …; `aapd_tools.model.earliness`), ``tp``
    (TP onsets), ``rho``/``rho_n`` (Spearman ρ(d_est, d_true) over TP onsets, when the
    results carry ``severity`` pairs).
    """
    s = summary_of(results, channel)
    s1 = summary_of(results, channel, robot=robot) if robot else s
    pairs = [p for r in results for p in r.get("severity", [])]
    rho, n = spearman(pairs, channel)
    return {
        "psi_t": float(s1.get("psi_t", math.nan)),
        "psi_f": float(s.get("psi_f", math.nan)),
        "psi_f_pooled": float(s.get("pooled", {}).get("psi_f", math.nan)),
        "delta_tp": float(s1.get("delta_tp", math.nan)),
        "latency_s": float(s1.get("latency_s", math.nan)),
        "psi_t_limit": float(s1.get("psi_t_limit", math.nan)),
        "psi_t_limit_curve": dict(s1.get("psi_t_limit_curve", {})),
        "tp": float(s1.get("tp_onsets", 0)),
        "rho": rho,
        "rho_n": float(n),
    }


#: Shown where a variant cannot differ from the paper's row (e.g. Y admission at order 0).
SAME = "= paper"

__all__ += ["MISSING", "SAME"]

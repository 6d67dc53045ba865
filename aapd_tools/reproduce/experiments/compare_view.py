"""What the `compare` section shows: the figure, the verdict per cell, the README table.

Everything here is computed from the run's numbers: `verdict` names the detector with
the highest pooled F_β in a cell and gives the reason from its Ψ_T, pooled Ψ_F and
latency against the runner-up's (no sentence is written in advance).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from aapd_tools.report.format import num

__all__ = ["compare_figure", "readme_table", "verdict"]


def _f(s: Mapping[str, Any], key: str) -> float:
    v = s.get(key) if s else None
    return float(v) if isinstance(v, int | float) and math.isfinite(v) else math.nan


def verdict(cell: str, stats: Mapping[str, Mapping[str, Any]]) -> str:
    """One sentence: who wins the cell (pooled F_β) and why, from the numbers."""
    ranked = sorted(
        ((n, _f(s, "fbeta")) for n, s in stats.items() if s),
        key=lambda x: -x[1] if math.isfinite(x[1]) else math.inf,
    )
    if not ranked or not math.isfinite(ranked[0][1]):
        return f"{cell}: no detector scored (nothing faulty and nothing detected)."
    best, fb = ranked[0]
    if len(ranked) < 2 or not math.isfinite(ranked[1][1]):
        return f"{cell}: {best} (F_β {num(fb)}), the only one that scored."
    second, fb2 = ranked[1]
    b, r = stats[best], stats[second]
    why = []
    pt, pt2 = _f(b, "psi_t"), _f(r, "psi_t")
    pf, pf2 = _f(b, "psi_f_pooled"), _f(r, "psi_f_pooled")
    la, la2 = _f(b, "latency_s"), _f(r, "latency_s")
    if math.isfinite(pt) and math.isfinite(pt2) and pt > pt2 + 0.02:
        why.append(f"it is on for more of the faulty time (median Ψ_T {num(pt)} vs {num(pt2)})")
    if math.isfinite(pf) and math.isfinite(pf2) and pf < pf2 - 0.002:
        why.append(f"it raises fewer false alarms (pooled Ψ_F {num(pf, 3)} vs {num(pf2, 3)})")
    if math.isfinite(la) and math.isfinite(la2) and la < la2 - 25:
        why.append(f"it fires earlier (median latency {num(la, 0)} s vs {num(la2, 0)} s)")
    if not why:
        why.append(
            "the two are close on Ψ_T, Ψ_F and latency; the difference is within noise"
            if abs(fb - fb2) < 0.05
            else "it holds its detections with fewer gaps"
        )
    tie = " (a near tie)" if abs(fb - fb2) < 0.02 else ""
    return (f"{cell}: {best} wins{tie} (F_β {num(fb)} vs {second} {num(fb2)}) because "
            f"{' and '.join(why)}.")  # fmt: skip


def compare_figure(
    path: Path, cells: Mapping[str, Mapping[str, Mapping[str, Any]]], detectors: Sequence[str]
) -> str:
    """Heat maps detectors × scenarios of pooled F_β and median Ψ_T, values written in."""
    labels = list(cells)
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 0.55 * len(labels) + 3), 4.2))
    for ax, key, title in zip(axes, ("fbeta", "psi_t"), ("pooled F_β", "median Ψ_T"),
                              strict=True):  # fmt: skip
        m = np.array([[_f(cells[c].get(d, {}), key) for c in labels] for d in detectors])
        ax.imshow(np.nan_to_num(m, nan=-0.1), vmin=-0.1, vmax=1, cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(m):
            ax.text(
                j,
                i,
                "–" if not math.isfinite(v) else f"{v:.2f}",
                ha="center",
                va="center",
                fontsize=6,
                color="white" if not math.isfinite(v) or v < 0.6 else "black",
            )
        ax.set_yticks(range(len(detectors)), detectors, fontsize=8)
        ax.set_xticks(range(len(labels)), labels, rotation=70, fontsize=6)
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path.name


def readme_table(
    cells: Mapping[str, Mapping[str, Mapping[str, Any]]],
    spec: Mapping[str, tuple[Any, ...]],
    detectors: Sequence[str],
    needs: Mapping[str, str] | None = None,
) -> str:
    """Markdown: median over the cells of each group of each detector's pooled F_β, after
    a first row of what each detector needs to be fitted (``needs``)."""
    groups: dict[str, list[str]] = {}
    for key in cells:
        label, ch = key.split("/")
        groups.setdefault(f"{spec[label][3]} ({ch})", []).append(key)
    head = "| scenario group | " + " | ".join(detectors) + " |"
    out = [head, "|" + "---|" * (len(detectors) + 1)]
    if needs is not None:
        out.append("| needs to be fitted | " + " | ".join(needs[d] for d in detectors) + " |")
    for g, keys in groups.items():
        vals = []
        for d in detectors:
            v = [_f(cells[k].get(d, {}), "fbeta") for k in keys]
            v = [x for x in v if math.isfinite(x)]
            vals.append(num(float(np.median(v))) if v else num(None))
        out.append(f"| {g} | " + " | ".join(vals) + " |")
    return "\n".join(out)

"""The report's severity section: the model's `d_est` per robot and its rank correlation.

`d_est` (`aapd_tools.model.severity`) is the estimated coefficient of a detected
channel; the section lists, per file, run, robot and channel with a detection, the
lowest `d_est` (the robot to recall first) beside the true `d_true` at that moment,
and Spearman's ρ between `d_est` and `d_true` over true-positive onsets per channel.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aapd_tools.model.detect import concat_timelines
from aapd_tools.model.severity import spearman_at_onsets
from aapd_tools.report.format import num
from aapd_tools.report.inputs import DetectionsInput
from aapd_tools.report.tables import md_table

__all__ = ["severity_lines"]

MAX_ROWS = 40


def severity_lines(inputs: Sequence[DetectionsInput], d0: float = 0.75) -> list[str]:
    """Markdown lines of the section (empty when nothing was detected)."""
    rows = []
    for inp in inputs:
        tl = inp.timeline
        det = tl[tl["detected"].to_numpy(dtype=bool) & np.isfinite(tl["d_est"].to_numpy())]
        for (run, robot, ch), g in det.groupby(["run", "robot", "channel"], observed=True):
            i = int(np.argmin(g["d_est"].to_numpy()))
            rows.append([inp.name, str(run), str(robot), str(ch), num(g["d_est"].iloc[i]),
                         num(g["d_true"].iloc[i]), num(g["t_ns"].iloc[i] / 1e9, 1)])  # fmt: skip
    if not rows:
        return []
    rows.sort(key=lambda r: r[4])
    out = ["## Severity (d_est)", "",
           "The model's estimate of the detected channel's coefficient (1 = healthy), "
           "lowest per robot first: the recall order. Beside it d_true at that moment.", "",
           md_table(["file", "run", "robot", "channel", "lowest d_est", "d_true then", "at s"],
                    rows[:MAX_ROWS]), ""]  # fmt: skip
    if len(rows) > MAX_ROWS:
        out += [f"_First {MAX_ROWS} of {len(rows)} shown._", ""]
    tl = concat_timelines([i.timeline for i in inputs])
    if tl["d_true"].notna().any():
        rho = spearman_at_onsets(tl, d0)
        parts = [f"{ch} ρ {num(rho[ch])} over {int(rho[f'n_{ch}'])} onsets"
                 for ch in ("motor", "sensor") if rho[f"n_{ch}"] > 0]  # fmt: skip
        if parts:
            out += ["Spearman ρ(d_est, d_true) over true-positive onsets: "
                    + "; ".join(parts) + ".", ""]  # fmt: skip
    return out

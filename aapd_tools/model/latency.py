"""Detection latency and false-positive onsets per robot-hour (docs/design.md §6, for peers).

Two numbers for comparing detectors beside the paper's Ψ_T, Ψ_F and δ, per (run, robot,
channel) row of `aapd_tools.model.metrics`, over the same counted samples:

- latency: seconds from the first counted faulty sample (d_true ≤ d0) to the first
  counted sample detected while faulty (the first true-positive sample; a detection
  that began before the fault and holds across it counts from the fault's first sample,
  latency 0). Undefined for a row never faulty; a row faulty but never detected while
  faulty has no latency and counts as *missed*. With the default counting window the
  "first faulty sample" of a robot faulty from t = 0 is the first computation (the model
  sees nothing earlier), so every detector's latency is measured from there.
- false-positive onsets per robot-hour: FP onsets over the counted *healthy* time in
  hours (the only time a false positive can start in), per row and pooled.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.units import NS_PER_S

__all__ = [
    "SECONDS_PER_HOUR",
    "comparison_summary",
    "floats",
    "fp_per_robot_hour",
    "latency_per_row",
    "latency_summary",
]

SECONDS_PER_HOUR = 3600.0


def latency_per_row(
    t_ns: np.ndarray, starts: np.ndarray, faulty: np.ndarray, detected_faulty: np.ndarray
) -> np.ndarray:
    """[g] latency (s) of each contiguous block (NaN when never detected while faulty).

    Args:
        t_ns: [n] sample times, blocks contiguous and time-ordered.
        starts: [g] first row of each block.
        faulty: [n] counted ∧ faulty.
        detected_faulty: [n] counted ∧ detected ∧ faulty.
    """
    g = np.cumsum(np.isin(np.arange(len(t_ns)), starts)) - 1  # [n] block of each row
    out = np.full(len(starts), np.nan)
    first_f = _first(g, faulty, len(starts))
    first_tp = _first(g, detected_faulty, len(starts))
    ok = (first_f >= 0) & (first_tp >= 0)
    out[ok] = (t_ns[first_tp[ok]] - t_ns[first_f[ok]]) / NS_PER_S
    return out


def _first(g: np.ndarray, mask: np.ndarray, n_blocks: int) -> np.ndarray:
    """[g] first row of each block where ``mask`` holds (-1 if none)."""
    out = np.full(n_blocks, -1, dtype=np.int64)
    idx = np.flatnonzero(mask)
    if len(idx):
        blocks, first = np.unique(g[idx], return_index=True)
        out[blocks] = idx[first]
    return out


def fp_per_robot_hour(fp_onsets: np.ndarray, healthy_s: np.ndarray) -> np.ndarray:
    """FP onsets per healthy robot-hour, elementwise (NaN without healthy time)."""
    fp = np.asarray(fp_onsets, dtype=float)
    h = np.asarray(healthy_s, dtype=float) / SECONDS_PER_HOUR
    out = np.full(fp.shape, np.nan)
    np.divide(fp, h, out=out, where=h > 0)
    return out


def latency_summary(latency: np.ndarray, time_faulty_s: np.ndarray) -> dict[str, float | int]:
    """Pooled counts of a set of rows: rows faulty at some time, of them missed."""
    faulty_rows = np.asarray(time_faulty_s, dtype=float) > 0
    lat = np.asarray(latency, dtype=float)
    missed = int((faulty_rows & ~np.isfinite(lat)).sum())
    n = int(faulty_rows.sum())
    return {
        "latency_faulty_rows": n,
        "latency_missed": missed,
        "latency_missed_share": missed / n if n else math.nan,
    }


def floats(rows: pd.DataFrame, col: str) -> np.ndarray:
    """A rows column as floats (NaN where missing, or everywhere when absent: older rows)."""
    if col not in rows.columns:
        return np.full(len(rows), np.nan)
    return pd.to_numeric(rows[col], errors="coerce").to_numpy(dtype=float)


def comparison_summary(rows: pd.DataFrame, onsets: pd.DataFrame) -> dict[str, Any]:
    """Latency counts and pooled FP onsets per healthy robot-hour of metrics rows/onsets."""
    healthy = float(rows["time_healthy_s"].sum())
    fp = float(onsets["fp"].sum())
    faulty_s = rows["time_faulty_s"].to_numpy(dtype=float)
    return {
        **latency_summary(floats(rows, "latency_s"), faulty_s),
        "fp_per_robot_hour": float(fp_per_robot_hour(np.array(fp), np.array(healthy))),
    }

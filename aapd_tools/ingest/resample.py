"""Put one topic's samples in time order and hold them onto the 6 Hz grid.

Rule (hold-last with a gap limit): the value at grid time g is the latest sample with
log time ≤ g, if that sample is at most ``gap_ns`` old; otherwise there is no value
(null in a nullable column; the row is absent when the pose or twist has none). Before
a topic's first sample there is no value. Samples with equal log times keep the last one
in file order; out-of-order samples are sorted (stable) first. Both are counted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aapd_tools.telemetry import grid_index, grid_ns

__all__ = [
    "Series",
    "absent_runs",
    "fresh_grid",
    "grid_span",
    "hold",
    "order_samples",
    "span_index",
]


@dataclass(frozen=True)
class Series:
    """One topic's samples in strictly increasing time.

    Attributes:
        t_ns: ``[n]`` int64 sample times, ns since the recording start.
        values: quantity -> ``[n]`` values.
        inversions: samples whose log time was earlier than the previous one in file order.
        duplicates: samples dropped because a later one (in file order) had the same time.
    """

    t_ns: np.ndarray
    values: dict[str, np.ndarray]
    inversions: int
    duplicates: int


def order_samples(t_ns: np.ndarray, values: dict[str, np.ndarray]) -> Series:
    """Sort samples by time (stable) and keep the last of each run of equal times."""
    inversions = int(np.count_nonzero(t_ns[1:] < t_ns[:-1])) if t_ns.size > 1 else 0
    order = np.argsort(t_ns, kind="stable")
    t = t_ns[order]
    keep = np.ones(t.size, dtype=bool)
    if t.size > 1:
        keep[:-1] = t[1:] != t[:-1]  # the last of equal times survives
    duplicates = int(t.size - np.count_nonzero(keep))
    sel = order[keep]
    return Series(t_ns[sel], {k: v[sel] for k, v in values.items()}, inversions, duplicates)


def grid_span(t_first: int, t_last: int) -> np.ndarray:
    """Grid times (int64 ns) within [t_first, t_last] (both ends included)."""
    k0, k1 = span_index(t_first, t_last)
    if k1 < k0:
        return np.zeros(0, dtype=np.int64)
    return grid_ns(np.arange(k0, k1 + 1, dtype=np.int64))


def span_index(t_first: int, t_last: int) -> tuple[int, int]:
    """Grid indices ``(k0, k1)`` of the first and last grid times in [t_first, t_last]
    (``k1 < k0`` when no grid time falls inside)."""
    k0 = int(grid_index(t_first))
    if int(grid_ns(k0)) < t_first:
        k0 += 1
    k1 = int(grid_index(t_last))
    if int(grid_ns(k1)) > t_last:
        k1 -= 1
    return k0, k1


def fresh_grid(t_src: np.ndarray, gap_ns: int, k0: int, k1: int) -> np.ndarray:
    """Grid indices in [k0, k1] that hold a fresh sample of ``t_src`` (sorted times).

    Exactly the grid points where `hold` (gap ``gap_ns``) is valid, found per sample
    (grid times within [t_i, t_i + gap]) instead of over the whole span: the result has at
    most ``len(t_src) · (gap·6 + 1)`` entries however far apart the samples lie, so a
    recording whose clock jumps by years costs no memory for the years
    (docs/decisions.md, "Clocks").
    """
    if t_src.size == 0 or k1 < k0:
        return np.zeros(0, dtype=np.int64)
    lo = grid_index(t_src)
    lo = lo + (grid_ns(lo) < t_src)  # first grid time ≥ t_i
    end = t_src + np.int64(gap_ns)
    hi = grid_index(end)
    hi = hi - (grid_ns(hi) > end)  # last grid time ≤ t_i + gap
    lo, hi = np.maximum(lo, k0), np.minimum(hi, k1)
    prev = np.maximum.accumulate(np.concatenate([[k0 - 1], hi[:-1]]))
    start = np.maximum(lo, prev + 1)  # the part not covered by earlier samples
    n = np.maximum(hi - start + 1, 0)  # [n_src]
    total = int(n.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.repeat(np.cumsum(n) - n, n)
    return np.repeat(start, n) + (np.arange(total, dtype=np.int64) - offsets)


def absent_runs(kept: np.ndarray, k0: int, k1: int) -> list[tuple[int, int]]:
    """Half-open grid-index ranges of [k0, k1] missing from the sorted ``kept``."""
    if k1 < k0:
        return []
    ext = np.concatenate([[k0 - 1], kept.astype(np.int64), [k1 + 1]])
    jump = np.flatnonzero(np.diff(ext) > 1)
    return [(int(ext[i]) + 1, int(ext[i + 1])) for i in jump]


def hold(t_src: np.ndarray, grid: np.ndarray, gap_ns: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Hold-last indices of ``grid`` times into sorted ``t_src``.

    Returns:
        (index ``[m]`` into ``t_src``, clipped to ≥ 0; valid ``[m]`` bool: a sample at or
        before the grid time exists and, when ``gap_ns`` is set, is at most that old).
    """
    idx = np.searchsorted(t_src, grid, side="right") - 1  # [m]
    valid = idx >= 0
    idx = np.maximum(idx, 0)
    if gap_ns is not None and t_src.size:
        valid &= (grid - t_src[idx]) <= gap_ns
    if t_src.size == 0:
        valid[:] = False
    return idx, valid


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open [start, stop) index ranges where ``mask`` is True."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


__all__ += ["runs"]

"""The earliness limit: how early could anyone have caught a wearing robot?

Ψ_T and δ are two views of one thing: how soon after the channel's coefficient crosses
d0 the detector fires. For a gradually wearing robot the degradation itself bounds that
relation, whatever the detector (docs/design.md §6). The *ideal detector at δ* fires at
the first computation (a ``computed`` row of the detections table) where the channel's
true coefficient ``d_true`` ≤ δ and stays on to the end of the run; its Ψ_T is counted
exactly as `aapd_tools.model.metrics` counts Ψ_T (same rows, same counting window, same
d0). A detector whose first onset on a robot comes at δ (and that was off before) cannot
beat it on that robot; medians over robots make it a frontier rather than a strict
bound, and δ medians over *every* onset (or every population crossing F) sit below the
first onset's δ, so a point can lie above the frontier when its detector flickers.

Why a profile suffices: the ideal detector's detected rows are a suffix of the
(run, robot, channel) block, so if it fires at computation c its Ψ_T is
ψ_c = (counted faulty samples at or after c) / (counted faulty samples), non-increasing
in c. Its Ψ_T at δ is therefore max{ψ_c : d_true(c) ≤ δ} (the earliest such c), and 0
when no computation has d_true ≤ δ. `limit_profile` keeps (d_true(c), ψ_c) for every
computation of every block where Ψ_T is defined, so the limit can be read at any δ on
any subset of rows (a report group, a reproduction cell) without the detections table.
A computation whose d_true is null never fires (no ground truth there).

Summary keys (`limit_summary`, merged into `aapd_tools.model.metrics.summarise`; for any
detector's detections table `aapd_tools.model.metrics.earliness_limit`):
``psi_t_limit`` is the median, over the rows where Ψ_T is defined (the rows of the
``psi_t`` median), of the ideal detector's Ψ_T at δ = the group's observed median δ_TP
(undefined when the group has no true-positive onset); ``psi_t_limit_curve`` maps
δ = 0.75, 0.70, …, 0.30 (`LIMIT_DELTAS`, keys ``"0.75"`` …) to the median ideal Ψ_T.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

__all__ = [
    "KEY_COLUMNS",
    "LIMIT_DELTAS",
    "LIMIT_KEYS",
    "PROFILE_COLUMNS",
    "add_limit",
    "curve_key",
    "empty_profile",
    "ideal_psi_t",
    "limit_profile",
    "limit_summary",
]

#: δ of ``psi_t_limit_curve``: 0.75, 0.70, …, 0.30.
LIMIT_DELTAS: tuple[float, ...] = tuple(round(0.75 - 0.05 * i, 2) for i in range(10))

#: Columns of the limit profile: one row per computation of a block whose Ψ_T is defined.
PROFILE_COLUMNS = ("run", "robot", "channel", "d_true", "psi_t")

#: Columns that identify a row (block) when a profile is matched to metrics rows; the
#: report and the reproduction add ``file``/``scenario``/``order`` tags to both tables.
KEY_COLUMNS = ("file", "scenario", "order", "cell", "run", "robot", "channel")

#: The summary keys this module adds (besides the ``iqr``/``n`` entries of the first).
LIMIT_KEYS = ("psi_t_limit", "psi_t_limit_curve")


def curve_key(delta: float) -> str:
    """The ``psi_t_limit_curve`` key of δ (two decimals, e.g. ``"0.55"``)."""
    return f"{delta:.2f}"


def empty_profile() -> pd.DataFrame:
    """A limit profile with no rows."""
    return pd.DataFrame(
        {
            "run": pd.Series([], dtype=object),
            "robot": pd.Series([], dtype=object),
            "channel": pd.Series([], dtype=object),
            "d_true": pd.Series([], dtype=float),
            "psi_t": pd.Series([], dtype=float),
        }
    )


def limit_profile(
    names: tuple[np.ndarray, np.ndarray, np.ndarray],
    block: np.ndarray,
    starts: np.ndarray,
    computed: np.ndarray,
    counted: np.ndarray,
    faulty: np.ndarray,
    d_true: np.ndarray,
) -> pd.DataFrame:
    """(d_true, ψ) at every computation of every block with counted faulty time.

    All row arrays are in block order (contiguous, time-ordered (run, robot, channel)
    blocks, as `aapd_tools.model.metrics` cuts the table).

    Args:
        names: (run, robot, channel) name of each block, [g] each.
        block: [n] block index of each row.
        starts: [g] first row of each block.
        computed: [n] bool, a computation happened at the row.
        counted: [n] bool, the row is in the counting window.
        faulty: [n] bool, d_true ≤ d0 (False where d_true is null).
        d_true: [n] float, NaN where there is no ground truth.

    Returns:
        `PROFILE_COLUMNS`, in block then time order: ``psi_t`` is the ideal detector's Ψ_T
        if it fires at that computation.
    """
    if len(block) == 0:
        return empty_profile()
    hit = (counted & faulty).astype(np.int64)  # [n]
    c = np.cumsum(hit)  # [n] counted faulty samples up to and including the row
    ends = np.r_[starts[1:], len(block)] - 1  # [g] last row of each block
    before = c[starts] - hit[starts]  # [g] counted faulty samples before each block
    n_faulty = c[ends] - before  # [g]
    idx = np.flatnonzero(computed & np.isfinite(d_true) & (n_faulty[block] > 0))  # [k]
    g = block[idx]
    after = c[ends[g]] - c[idx] + hit[idx]  # [k] counted faulty samples at or after
    run, robot, channel = names
    return pd.DataFrame(
        {
            "run": np.asarray(run, dtype=object)[g],
            "robot": np.asarray(robot, dtype=object)[g],
            "channel": np.asarray(channel, dtype=object)[g],
            "d_true": d_true[idx].astype(float),
            "psi_t": after / n_faulty[g],
        }
    )


def _keys(df: pd.DataFrame, cols: Sequence[str]) -> np.ndarray:
    """One string per row joining the key columns (categorical, object and int tags alike)."""
    out = np.full(len(df), "", dtype=object)
    for c in cols:
        out = out + "\x1f" + df[c].to_numpy(dtype=object).astype(str).astype(object)
    return out


def _match(
    rows: pd.DataFrame, defined: np.ndarray, profile: pd.DataFrame
) -> tuple[np.ndarray, np.ndarray]:
    """(row index into ``rows``, profile row) pairs of the same block, rows where defined."""
    cols = [c for c in KEY_COLUMNS if c in rows.columns and c in profile.columns]
    left = _keys(rows, cols)[defined]
    at = np.flatnonzero(defined)
    right = _keys(profile, cols)
    index = pd.Index(left)
    if index.is_unique:
        pos = np.asarray(index.get_indexer(right), dtype=np.int64)
        ok = pos >= 0
        return at[pos[ok]], np.flatnonzero(ok)
    # repeated keys (inputs concatenated without a distinguishing tag): every row with
    # the key gets the block's profile
    m = pd.DataFrame({"k": right, "p": np.arange(len(right))}).merge(
        pd.DataFrame({"k": left, "r": at}), on="k"
    )
    return m["r"].to_numpy(dtype=np.int64), m["p"].to_numpy(dtype=np.int64)


def ideal_psi_t(rows: pd.DataFrame, profile: pd.DataFrame, deltas: Sequence[float]) -> np.ndarray:
    """[row, δ] the ideal detector's Ψ_T of each metrics row (NaN where Ψ_T is undefined).

    Args:
        rows: metrics rows (`aapd_tools.model.metrics.ROW_COLUMNS`, possibly tagged and
            subset); a row's Ψ_T is defined when its ``psi_t`` is finite.
        profile: the matching limit profile (`PROFILE_COLUMNS`, same tags).
        deltas: the δ values.

    Returns:
        float array of shape (len(rows), len(deltas)), aligned with ``rows``.
    """
    deltas = [float(d) for d in deltas]
    out = np.full((len(deltas), len(rows)), np.nan)
    defined = np.isfinite(rows["psi_t"].to_numpy(dtype=float, na_value=np.nan))
    out[:, defined] = 0.0
    if len(profile) == 0 or not defined.any() or not deltas:
        return out.T
    i, p = _match(rows, defined, profile)
    d = profile["d_true"].to_numpy(dtype=float)[p]
    psi = profile["psi_t"].to_numpy(dtype=float)[p]
    for j, delta in enumerate(deltas):
        sel = d <= delta
        np.maximum.at(out[j], i[sel], psi[sel])
    return out.T


def _median(values: np.ndarray) -> tuple[float, list[float | None], int]:
    v = values[np.isfinite(values)]
    if len(v) == 0:
        return math.nan, [None, None], 0
    q25, q50, q75 = np.quantile(v, [0.25, 0.5, 0.75])
    return float(q50), [float(q25), float(q75)], len(v)


def limit_summary(
    rows: pd.DataFrame, profile: pd.DataFrame | None, delta_tp: float
) -> dict[str, Any]:
    """``psi_t_limit`` (with its IQR and n) and ``psi_t_limit_curve`` of one group.

    Args:
        rows: the group's metrics rows (one channel).
        profile: its limit profile; None when unknown (every value undefined).
        delta_tp: the group's observed median δ_TP (NaN: no true-positive onset).

    Returns:
        ``{"psi_t_limit", "psi_t_limit_iqr", "psi_t_limit_n", "psi_t_limit_curve"}``.
    """
    curve = {curve_key(d): math.nan for d in LIMIT_DELTAS}
    out: dict[str, Any] = {"psi_t_limit": math.nan, "psi_t_limit_iqr": [None, None],
                           "psi_t_limit_n": 0, "psi_t_limit_curve": curve}  # fmt: skip
    if profile is None:
        return out
    observed = math.isfinite(delta_tp)
    ideal = ideal_psi_t(rows, profile, [*LIMIT_DELTAS, *([delta_tp] if observed else [])])
    for j, d in enumerate(LIMIT_DELTAS):
        v = ideal[:, j][np.isfinite(ideal[:, j])]
        curve[curve_key(d)] = float(np.median(v)) if len(v) else math.nan
    if observed:
        med, iqr, n = _median(ideal[:, -1])
        out.update({"psi_t_limit": med, "psi_t_limit_iqr": iqr, "psi_t_limit_n": n})
    return out


def add_limit(summary: dict[str, Any], rows: pd.DataFrame, profile: pd.DataFrame | None) -> None:
    """Put `limit_summary` of ``rows`` into a channel summary (IQR and n in its dicts)."""
    lim = limit_summary(rows, profile, summary["delta_tp"])
    summary["iqr"]["psi_t_limit"] = lim.pop("psi_t_limit_iqr")
    summary["n"]["psi_t_limit"] = lim.pop("psi_t_limit_n")
    summary.update(lim)

"""Small number helpers of `aapd_tools.model.metrics`: JSON-able values, ratios, F_β,
medians with IQRs and the diagnosis counts (split from metrics to keep each module short).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.vocab import Diagnosis

__all__ = [
    "DIAGNOSIS_CATEGORIES",
    "accuracy",
    "diagnosis_summary",
    "fbeta",
    "jsonable",
    "ratio",
    "rows_json",
    "stats",
]

#: Sub-class categories of a motor detection (§Diagnosis), as plain words.
DIAGNOSIS_CATEGORIES: tuple[str, ...] = tuple(
    d.value for d in (Diagnosis.both, Diagnosis.left, Diagnosis.right, Diagnosis.false_positive)
)


def rows_json(rows: pd.DataFrame) -> list[dict[str, Any]]:
    """`Metrics.rows`-like table as a list of JSON-able dicts (NaN -> None)."""
    cols = {c: rows[c].to_numpy() for c in rows.columns}
    return [jsonable({c: cols[c][i] for c in cols}) for i in range(len(rows))]


def jsonable(obj: Any) -> Any:
    """Turn numpy scalars/arrays and NaN/inf into plain JSON values (NaN, ±inf -> None)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is pd.NA or obj is pd.NaT:
        return None
    return obj


def ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    out = np.full(num.shape, np.nan)
    ok = den > 0
    out[ok] = num[ok] / den[ok]
    return out


def fbeta(tp: np.ndarray, fp: np.ndarray, fn: np.ndarray, beta: float) -> np.ndarray:
    """F_β from TP/FP/FN times: (1 + β²)TP / ((1 + β²)TP + β²FN + FP); NaN when all are 0."""
    b2 = beta * beta
    return ratio((1.0 + b2) * tp, (1.0 + b2) * tp + b2 * fn + fp)


def stats(values: np.ndarray) -> tuple[float, list[float | None], int]:
    """(median, [q25, q75], n) over the finite values; NaN/None when there are none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, [None, None], 0
    q25, q50, q75 = np.quantile(v, [0.25, 0.5, 0.75])
    return float(q50), [float(q25), float(q75)], len(v)


def accuracy(correct: int, diagnosed: int) -> float:
    return correct / diagnosed if diagnosed else math.nan


def diagnosis_summary(o: pd.DataFrame) -> dict[str, Any]:
    diagnosed = o["diagnosed"].to_numpy(dtype=bool)
    correct = o["correct"].to_numpy(dtype=bool)
    truth = o["true_category"].astype(object).to_numpy()
    tp_diag = diagnosed & (truth != Diagnosis.false_positive.value)
    n_diag, n_corr = int(diagnosed.sum()), int(correct.sum())
    n_diag_tp, n_corr_tp = int(tp_diag.sum()), int((correct & tp_diag).sum())
    return {
        "diagnosed": n_diag,
        "correct": n_corr,
        "accuracy": accuracy(n_corr, n_diag),
        "diagnosed_without_fp": n_diag_tp,
        "correct_without_fp": n_corr_tp,
        "accuracy_without_fp": accuracy(n_corr_tp, n_diag_tp),
        "undiagnosed": int(len(o) - n_diag),
        "categories": {c: int((truth == c).sum()) for c in DIAGNOSIS_CATEGORIES},
    }

"""Build detections timelines from plain arrays (for tests, examples and benchmarks).

The real timeline comes from `aapd_tools.model.detect`; this helper makes one with the
same contract (`aapd_tools.model.timeline.DETECTION_COLUMNS`) from ground-truth and
detection arrays, so metrics and reports can be exercised without the model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from aapd_tools.model.timeline import DETECTION_COLUMNS, validate_timeline
from aapd_tools.telemetry import grid_ns

__all__ = ["synthetic_timeline"]


def _cat(values: np.ndarray, categories: Sequence[str]) -> pd.Categorical:
    return pd.Categorical(values, categories=pd.Index(list(categories), dtype=object))


def synthetic_timeline(
    detected: Mapping[str, np.ndarray],
    *,
    d_l: np.ndarray | None = None,
    d_r: np.ndarray | None = None,
    d_s: np.ndarray | None = None,
    first_computation: int = 300,
    period: int = 300,
    hold: bool = True,
    diagnosis: Mapping[str, np.ndarray] | None = None,
    runs: Sequence[str] | None = None,
    robots: Sequence[str] | None = None,
) -> pd.DataFrame:
    """A detections timeline from arrays shaped ``[run, robot, sample]``.

    Args:
        detected: per channel ("motor"/"sensor"), the detector's decision per sample,
            bool ``[run, robot, T]``. With ``hold`` it is read only at computation
            samples and held until the next one (False before the first); without,
            it is used verbatim.
        d_l: ground truth ``[run, robot, T]`` in [0, 1]; ``None`` for no ground truth
            (a real bag). Same for ``d_r`` and ``d_s``.
        first_computation: sample index of the first computation (300 = 50 s at 6 Hz).
        period: samples between computations (|W| = 300).
        hold: hold ``detected`` between computations (the model's behaviour).
        diagnosis: per channel, labels ``[run, robot, T]`` (object, ``None`` allowed)
            read at onsets; default "undiagnosed" (motor) and "sensor" (sensor).
        runs: run names (default ``r0``, ``r1``...); robots: robot names (``tb3_0``...).

    Returns:
        A table passing `aapd_tools.model.timeline.validate_timeline`, sorted by
        (run, robot, channel, t_ns); ``x`` is 1.5 while detected (null otherwise).
    """
    channels = [c for c in ("motor", "sensor") if c in detected]
    first = np.asarray(detected[channels[0]])
    n_run, n_rob, n_t = first.shape
    runs = list(runs) if runs is not None else [f"r{i}" for i in range(n_run)]
    robots = list(robots) if robots is not None else [f"tb3_{i}" for i in range(n_rob)]
    k = np.arange(n_t)
    computed_1 = (k >= first_computation) & ((k - first_computation) % period == 0)  # [T]
    nan = np.full((n_run, n_rob, n_t), np.nan)
    dl = nan if d_l is None else np.asarray(d_l, dtype=float)
    dr = nan if d_r is None else np.asarray(d_r, dtype=float)
    ds = nan if d_s is None else np.asarray(d_s, dtype=float)
    parts: dict[str, list[np.ndarray]] = {c.name: [] for c in DETECTION_COLUMNS}
    labels = sorted({"undiagnosed", "sensor", "left", "right", "both", "false-positive"})
    for ri in range(n_run):
        for bi in range(n_rob):
            for ch in channels:
                raw = np.asarray(detected[ch][ri, bi], dtype=bool)  # [T]
                if hold:
                    last = np.maximum.accumulate(np.where(computed_1, k, -1))  # [T]
                    det = np.where(last >= 0, raw[np.maximum(last, 0)], False)
                else:
                    det = raw
                on = det & ~np.r_[False, det[:-1]]
                sev = np.fmin(dl[ri, bi], dr[ri, bi]) if ch == "motor" else ds[ri, bi]
                if diagnosis is not None and ch in diagnosis:
                    lab = np.asarray(diagnosis[ch][ri, bi], dtype=object)
                else:
                    lab = np.full(n_t, "undiagnosed" if ch == "motor" else "sensor", object)
                lab = np.where(on, lab, np.array(None, dtype=object))
                parts["run"].append(np.full(n_t, runs[ri], dtype=object))
                parts["robot"].append(np.full(n_t, robots[bi], dtype=object))
                parts["channel"].append(np.full(n_t, ch, dtype=object))
                parts["t_ns"].append(grid_ns(k))
                parts["computed"].append(computed_1.copy())
                parts["detected"].append(det)
                parts["onset"].append(on)
                parts["n_populations"].append(np.where(k >= first_computation, 3, 0))
                parts["population_id"].append(np.where(det, 7, -1))
                parts["x"].append(np.where(det, 1.5, np.nan))
                parts["d_est"].append(np.where(det, sev, np.nan))  # a perfect severity estimate
                parts["diagnosis"].append(lab)
                parts["d_true"].append(sev)
                parts["d_l"].append(dl[ri, bi])
                parts["d_r"].append(dr[ri, bi])
                parts["d_s"].append(ds[ri, bi])
    cats = {"run": runs, "robot": robots, "channel": channels, "diagnosis": labels}
    data = {}
    for c in DETECTION_COLUMNS:
        arr = np.concatenate(parts[c.name])
        if c.kind == "category":
            data[c.name] = _cat(arr, sorted(cats[c.name]))
        else:
            data[c.name] = arr.astype(c.kind)
    df = pd.DataFrame(data)
    df = df.sort_values(["run", "robot", "channel", "t_ns"], ignore_index=True)
    validate_timeline(df)
    return df

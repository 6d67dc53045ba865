"""Severity: `d_est`, an estimate of a detected channel's coefficient (paper, §Future Work).

Every detected computation carries ``d_est`` in [0, 1] (how much of the motor or sensor
is left, 1 = healthy; the same scale as the ground truth ``d_true``), so the robots at
greatest risk can be recalled first. It is computed from the same |W| samples the
computation used and does not change any detection. The estimators invert the paper's
hardware equations, swarm-relative where the command is unknown
(docs/decisions.md, "Severity estimate"):

- motor: wheel speeds v_{l,r} = v ∓ ω·a/2; for the robot and for each other robot with a
  full W the median |v_{l,r}| over the window (moving samples only: a median, because
  turns and avoidance manoeuvres pull a mean down by amounts that have nothing to do
  with wear); the ratio q of the robot's weaker wheel to the median of the others' mean
  of their two wheels; Eq. (4)'s
  v(d) ∝ 1/(1 + e^{−5(2d − 1)}) inverted at q·v(1): d_est = (1 + logit(q·f(1))/5)/2;
- sensor: γ of a robot lies in (r_i, r_j] (docs/design.md §7) and Eq. (6) gives
  r_i = r_max·√d_S, so d_est = (γ_5 / r_max)² with γ_5 the 5th percentile
  (`SENSOR_PERCENTILE`) of the window's samples with γ < r_max (no asymmetric contact
  in the window: 1). A low percentile, not the minimum: r_i carries 5 % noise per
  sample, and the smallest γ of a window is where that noise dipped furthest, about 0.1
  of coefficient low and in ranks noisier (docs/decisions.md, "Severity estimate").

`spearman_at_onsets` is the figure the estimate is judged by: Spearman's ρ between
``d_est`` and ``d_true`` over true-positive onsets (d_true ≤ d0).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from aapd_tools.model.config import ModelConfig
from aapd_tools.vocab import Channel

__all__ = ["SENSOR_PERCENTILE", "motor_d_est", "sensor_d_est", "severity_of", "spearman_at_onsets"]

_F1 = 1.0 / (1.0 + math.exp(-5.0))  # Eq. (4)'s wheel-speed factor at d = 1
#: The percentile of a window's γ (below r_max) that estimates r_i (module docstring).
SENSOR_PERCENTILE = 5.0


def _inverse_speed(q: float) -> float:
    """d with f(d)/f(1) = q for f(d) = 1/(1 + e^{−5(2d − 1)}), clipped to [0, 1]."""
    y = min(max(q * _F1, 1e-9), 1.0 - 1e-9)
    d = (1.0 + math.log(y / (1.0 - y)) / 5.0) / 2.0
    return min(max(d, 0.0), 1.0)


def _wheels(v: np.ndarray, omega: np.ndarray, moving: np.ndarray, axle: float) -> np.ndarray:
    """Median |wheel speed| [robot, 2] over moving samples of [T, robot] windows (NaN if none)."""
    half = omega * axle / 2.0
    both = np.stack([np.abs(v - half), np.abs(v + half)], axis=-1)  # [T, robot, 2]
    both = np.where(moving[:, :, None], both, np.nan)
    with warnings.catch_warnings():  # a robot that did not move: NaN, no warning
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(both, axis=0)


def motor_d_est(
    v: np.ndarray, omega: np.ndarray, moving: np.ndarray, r: int, others: np.ndarray,
    config: ModelConfig,
) -> float:  # fmt: skip
    """d_est of robot ``r`` from [T, robot] windows of v, ω, moving (module docstring)."""
    w = _wheels(v, omega, moving, config.axle_m)
    own = np.nanmin(w[r]) if np.isfinite(w[r]).any() else math.nan
    theirs = w[others].mean(axis=1) if others.size else np.zeros(0)
    ref = np.nanmedian(theirs) if np.isfinite(theirs).any() else math.nan  # none moved: NaN
    if not (math.isfinite(own) and math.isfinite(ref)) or ref <= 0:
        return math.nan
    return _inverse_speed(own / ref)


def sensor_d_est(gamma: np.ndarray, config: ModelConfig) -> float:
    """d_est from one robot's window of γ [T] (module docstring)."""
    g = gamma[np.isfinite(gamma) & (gamma < config.r_max - 1e-9)]
    if g.size == 0:
        return 1.0
    low = float(np.percentile(g, SENSOR_PERCENTILE))
    return float(min((low / config.r_max) ** 2, 1.0))


def severity_of(
    comps: Sequence, robots: Sequence[str], times: np.ndarray, samples: Mapping[str, np.ndarray],
    present: np.ndarray, config: ModelConfig,
) -> dict[tuple[str, str, int], float]:  # fmt: skip
    """d_est of every detected computation, keyed by (robot, channel, t_ns).

    Args:
        comps: the monitor's `Computation` records; ``robots`` the monitor's robot order.
        times: [T] grid times; ``samples`` raw [T, robot] columns ("v", "omega",
            "gamma", "moving"); ``present`` [T, robot].
        config: the model config (|W|, a, r_max).
    """
    out: dict[tuple[str, str, int], float] = {}
    index = {r: i for i, r in enumerate(robots)}
    big = config.window_len
    for c in comps:
        if not c.detected:
            continue
        t = int(np.searchsorted(times, c.t_ns))
        lo = max(0, t + 1 - big)
        r = index[c.robot]
        if c.channel not in (Channel.motor, Channel.sensor):
            continue  # a channel file's channel: no severity model (d_est null)
        if c.channel == Channel.sensor:
            est = sensor_d_est(samples["gamma"][lo : t + 1, r], config)
        else:
            pres = present[lo : t + 1]
            moving = samples["moving"][lo : t + 1] & pres
            full = np.array(pres.all(axis=0), dtype=bool)
            full[r] = False
            est = motor_d_est(samples["v"][lo : t + 1], samples["omega"][lo : t + 1], moving, r,
                              np.flatnonzero(full), config)  # fmt: skip
        out[(c.robot, c.channel, c.t_ns)] = est
    return out


def spearman_at_onsets(timeline: pd.DataFrame, d0: float = 0.75) -> dict[str, float]:
    """Spearman ρ between ``d_est`` and ``d_true`` over true-positive onsets, per channel.

    NaN when fewer than 3 onsets (or no spread) are left; ``n_<channel>`` counts them.
    """
    out: dict[str, float] = {}
    on = timeline[timeline["onset"].to_numpy(dtype=bool)]
    for ch in (Channel.motor.value, Channel.sensor.value):
        sel = on[(on["channel"].astype(str) == ch) & (on["d_true"] <= d0)]
        sel = sel[np.isfinite(sel["d_est"]) & np.isfinite(sel["d_true"])]
        out[f"n_{ch}"] = float(len(sel))
        if len(sel) < 3 or sel["d_est"].nunique() < 2 or sel["d_true"].nunique() < 2:
            out[ch] = math.nan
        else:
            out[ch] = float(sel["d_est"].rank().corr(sel["d_true"].rank()))
    return out

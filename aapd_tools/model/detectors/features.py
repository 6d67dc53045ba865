"""Window features of a 5 s block, per channel: what `zscore`, `iforest` and `gbm` score.

A block is l = 30 normalised samples (the paratope axis of `aapd_tools.model.paratopes`:
v/v_max, (ω/ω_max + 1)/2, ΔP/ΔP_max, γ/r_max). The features are the obvious summary of a
5 s stretch of behaviour, the ones a data scientist computes first:

- motor (from v, ω and ΔP when present): the mean and standard deviation of each
  dimension, and the mean turning magnitude |ω_n − 0.5| (a robot turning one way or the
  other alike);
- sensor (from γ): mean, standard deviation and minimum of γ_n, and the share of the
  block in asymmetric contact (γ below r_max, γ_n < 0.999).
"""

from __future__ import annotations

import numpy as np

from aapd_tools.model.detectors.windows import BlockFeatures
from aapd_tools.vocab import Channel

__all__ = ["feature_names", "window_features"]

#: γ_n below this is asymmetric contact (γ = r_max, γ_n = 1, when there is none).
CONTACT = 0.999


def feature_names(channel: str, dims: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the features `window_features` returns, in column order."""
    if channel == Channel.sensor:
        return ("gamma_mean", "gamma_std", "gamma_min", "contact_share")
    names = [f"{d}_{s}" for d in dims for s in ("mean", "std")]
    if "omega" in dims:
        names.append("turn_mean")
    return tuple(names)


def window_features(channel: str, dims: tuple[str, ...]) -> BlockFeatures:
    """The block-feature function of a channel (module docstring)."""
    if channel == Channel.sensor:
        return _sensor
    w = dims.index("omega") if "omega" in dims else -1

    def motor(blocks: np.ndarray) -> np.ndarray:  # [n, l, dims] -> [n, F]
        mean = blocks.mean(axis=1)
        std = blocks.std(axis=1)
        cols = np.stack([mean, std], axis=2).reshape(len(blocks), -1)  # mean, std per dim
        if w < 0:
            return cols
        turn = np.abs(blocks[:, :, w] - 0.5).mean(axis=1)
        return np.concatenate([cols, turn[:, None]], axis=1)

    return motor


def _sensor(blocks: np.ndarray) -> np.ndarray:
    g = blocks[:, :, 0]  # [n, l]
    return np.stack([g.mean(1), g.std(1), g.min(1), (g < CONTACT).mean(1)], axis=1)

"""A channel file's channels in the model (`aapd_tools.channels`): columns, scale.

A channel file's channel runs through the monitor exactly as the paper's motor channel
(paratopes of its fields, X, Eq. (2) with the motor channel's Table 1 parameters, the
file's ``tolerance`` as s of m(p, W)). What the paper fixes by hand for its channels,
the map of each column onto the [0, 1] axis (v/v_max, ΔP/ΔP_max...), a robot nobody
tuned for does not have, so it is learnt from the recording's own swarm
(`learn_scales`): per field, each robot's 5th and 95th percentile over its counted
samples, and the median over the robots of each (lo, hi) -> [0, 1]. The median over
robots keeps a minority of faulty robots from moving the axis
(docs/decisions.md, "Channel scale from the swarm").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from aapd_tools.model.config import ModelConfig
from aapd_tools.model.paratopes import CHANNEL_COLUMNS, OPTIONAL_COLUMNS

__all__ = [
    "MARGIN",
    "QUANTILES",
    "channel_columns",
    "known",
    "learn_scales",
    "optional_columns",
    "trailing_mean",
]

#: The per-robot percentiles whose medians over robots are a field's (lo, hi).
QUANTILES = (5.0, 95.0)
#: How much wider than (lo, hi) the [0, 1] axis is (1: lo..hi is 0..1).
MARGIN = 1.0


def known(config: ModelConfig, name: str) -> bool:
    """Whether ``name`` is a channel the model can run (built-in or the config's)."""
    return name in CHANNEL_COLUMNS or config.custom(name) is not None


def channel_columns(config: ModelConfig, name: str) -> tuple[str, ...]:
    """The telemetry columns of channel ``name``'s dimensions, in order."""
    spec = config.custom(name)
    return spec.columns if spec is not None else CHANNEL_COLUMNS[name]


def optional_columns(config: ModelConfig, name: str) -> tuple[str, ...]:
    """Columns the channel runs without (a channel file's: every field but one)."""
    spec = config.custom(name)
    return spec.columns if spec is not None else OPTIONAL_COLUMNS[name]


def trailing_mean(values: np.ndarray, w: int) -> np.ndarray:
    """Per column, the mean of the finite values among the last ``w`` rows (causal);
    NaN where none is finite. ``values`` [T, robot]."""
    x = np.asarray(values, dtype=np.float64)
    if w <= 1 or x.shape[0] == 0:
        return x.copy()
    ok = np.isfinite(x)
    zero = np.zeros((1, x.shape[1]))
    c = np.concatenate([zero, np.cumsum(np.where(ok, x, 0.0), axis=0)])  # [T+1, robot]
    n = np.concatenate([zero, np.cumsum(ok, axis=0, dtype=np.float64)])
    lo = np.maximum(np.arange(1, x.shape[0] + 1) - w, 0)
    num = c[1:] - c[lo]
    den = n[1:] - n[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def learn_scales(
    config: ModelConfig, samples: Mapping[str, np.ndarray], present: np.ndarray
) -> tuple[ModelConfig, list[str]]:
    """The config with every channel without a ``scale`` given one from the swarm's
    samples (module docstring; ``samples[col]`` [T, robot] as the monitor reads them),
    and one line per channel saying what was learnt.

    Per field: each robot's `QUANTILES` over its present samples, their medians over
    the robots (lo, hi), widened by `MARGIN` about their middle. A field with no
    spread gets lo ± 1 (any change is then visible).
    """
    if not any(not c.scale for c in config.channels) or present.size == 0:
        return config, []
    specs, notes = [], []
    for spec in config.channels:
        if spec.scale:
            specs.append(spec)
            continue
        pairs = []
        for col in spec.columns:
            x = samples.get(col)
            if x is None:
                pairs.append((0.0, 1.0))
                continue
            qs = []
            for r in range(x.shape[1]):
                v = x[present[:, r] & np.isfinite(x[:, r]), r]
                if v.size:
                    qs.append(np.percentile(v, QUANTILES))
            if not qs:
                pairs.append((0.0, 1.0))
                continue
            lo, hi = (float(q) for q in np.median(np.array(qs), axis=0))
            mid, half = (lo + hi) / 2, MARGIN * (hi - lo) / 2
            pairs.append((mid - half, mid + half) if half > 0 else (lo - 1.0, lo + 1.0))
        specs.append(dataclasses.replace(spec, scale=tuple(pairs)))
        text = ", ".join(f"{f} {lo:.4g}..{hi:.4g}" for f, (lo, hi) in zip(spec.fields, pairs,
                                                                          strict=True))
        notes.append(f"channel {spec.name}: scale learnt from the swarm ({text})")
    return dataclasses.replace(config, channels=tuple(specs)), notes

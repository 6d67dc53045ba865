"""A channel file's channels in the model (`aapd_tools.channels`): columns, scale.

A channel file's channel runs through the monitor exactly as the paper's motor channel
(paratopes of its fields, X, Eq. (2) with the motor channel's Table 1 parameters, the
file's ``tolerance`` as s of m(p, W)). Two things the paper fixes by hand for its own
channels a robot nobody tuned for does not have, so they are the channel's defaults:

- each field is read through the trailing mean of its counted samples over the
  channel's ``window`` (120 s; `trailing_mean`): a wheel's effort follows every
  acceleration, and Eq. (1) compares a 5 s paratope with every offset of a 50 s W, so
  raw motion-driven signals match nothing, not even the robot's own W; averaged, the
  motion's share evens out across a swarm doing one task and a lasting change stays;
- the map onto the [0, 1] axis (v/v_max, ΔP/ΔP_max... for the paper's) is learnt from
  the recording's own swarm (`learn_scales`): per field, the robust spread of the robots
  about their median at each sample, its median over time, and an axis `SPREAD_K`
  spreads wide centred on the swarm. A robot a few spreads off the swarm on every field
  is then still matched by the others (the residual threshold s = 4 over l = 30 samples
  is 0.13 of the axis per sample = 6.7 spreads); one whose field leaves the swarm by many
  is not (docs/decisions.md, "Channel defaults from the swarm").
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from aapd_tools.model.config import ModelConfig
from aapd_tools.model.paratopes import CHANNEL_COLUMNS, OPTIONAL_COLUMNS

__all__ = [
    "MIN_ROBOTS",
    "SPREAD_K",
    "channel_columns",
    "known",
    "learn_scales",
    "optional_columns",
    "trailing_mean",
]

#: The [0, 1] axis spans this many of the swarm's robust between-robot spreads.
SPREAD_K = 50.0
#: Robots present at a sample for it to count in the spread.
MIN_ROBOTS = 2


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
    NaN until half of them are. ``values`` [T, robot]."""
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
        full = den >= max(w // 2, 1)  # at least half the window counted
    return np.where(full, num / np.where(full, den, 1.0), np.nan)


def learn_scales(
    config: ModelConfig, samples: Mapping[str, np.ndarray], present: np.ndarray
) -> tuple[ModelConfig, list[str]]:
    """The config with every channel without a ``scale`` given one from the swarm's
    samples (module docstring; ``samples[col]`` [T, robot] as the monitor reads them),
    and one line per channel saying what was learnt.

    Per field: at each sample with at least `MIN_ROBOTS` robots present, the median and
    the robust spread (1.4826 × MAD) across them; the axis is centred on the median of
    the medians and `SPREAD_K` spreads (their median over time) wide. A field with no
    spread gets a unit-wide axis (any change is then visible).
    """
    if not any(not c.scale for c in config.channels) or present.size == 0:
        return config, []
    specs, notes = [], []
    for spec in config.channels:
        if spec.scale:
            specs.append(spec)
            continue
        pairs = [_scale_of(samples.get(col), present) for col in spec.columns]
        specs.append(dataclasses.replace(spec, scale=tuple(pairs)))
        text = ", ".join(f"{f} {lo:.4g}..{hi:.4g}" for f, (lo, hi) in zip(spec.fields, pairs,
                                                                          strict=True))
        notes.append(f"channel {spec.name}: scale learnt from the swarm ({text})")
    return dataclasses.replace(config, channels=tuple(specs)), notes


def _scale_of(x: np.ndarray | None, present: np.ndarray) -> tuple[float, float]:
    """(lo, hi) of one field (`learn_scales`)."""
    if x is None:
        return (0.0, 1.0)
    v = np.where(present & np.isfinite(x), x, np.nan)  # [T, robot]
    ok = np.sum(np.isfinite(v), axis=1) >= MIN_ROBOTS
    if not ok.any():
        return (0.0, 1.0)
    v = v[ok]
    med = np.nanmedian(v, axis=1)  # [T']
    spread = 1.4826 * np.nanmedian(np.abs(v - med[:, None]), axis=1)
    centre, unit = float(np.median(med)), float(np.median(spread))
    if not unit > 0:
        return (centre - 0.5, centre + 0.5)
    half = SPREAD_K * unit / 2
    return (centre - half, centre + half)

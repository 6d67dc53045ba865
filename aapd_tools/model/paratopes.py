"""Paratope encoding: telemetry columns -> the fixed [0, 1] axis, per channel (docs/design.md §5).

Normalisation is fixed, not data-dependent: v/v_max; (ω/ω_max + 1)/2 with
ω_max = 2·v_max/a; ΔP/ΔP_max; γ/r_max. Motor paratopes have the dimensions
(v, ω, ΔP), sensor paratopes (γ) (the paper's Fig. 4).

Missing inputs (choices the paper does not make):

- a column that is null everywhere in the recording: the sensor channel cannot run
  without γ, the motor channel cannot run without v or ω; a motor channel without
  power (ΔP null everywhere, e.g. a TurtleBot3 whose BatteryState has no current) runs
  on the two dimensions (v, ω) and says so with a `ModelWarning` (docs/design.md §4:
  "motor needs v, ω and ideally power"). The dimensions used are recorded in the output, and a
  repertoire built on other dimensions is refused.
- scattered nulls inside a robot's series are filled with the robot's previous value
  (then the next one at the start), like a sample-and-hold sensor; a robot whose column
  is null throughout while others have it is left out of that channel.
"""

from __future__ import annotations

import numpy as np

from aapd_tools.model.config import ModelConfig
from aapd_tools.vocab import Channel

__all__ = ["CHANNEL_COLUMNS", "INPUT_WORDS", "OPTIONAL_COLUMNS", "fill_hold", "normalise"]

#: Telemetry columns of each channel's paratope dimensions, in order.
CHANNEL_COLUMNS: dict[str, tuple[str, ...]] = {
    Channel.motor.value: ("v", "omega", "power"),
    Channel.sensor.value: ("gamma",),
}

#: Columns a channel can run without (with a warning).
OPTIONAL_COLUMNS: dict[str, tuple[str, ...]] = {
    Channel.motor.value: ("power",),
    Channel.sensor.value: (),
}


#: What each channel column is, in the words of a user's recording (for warnings).
INPUT_WORDS: dict[str, str] = {
    "v": "speed (odometry twist linear.x)",
    "omega": "turn rate (odometry twist angular.z)",
    "power": "power draw (battery current and voltage)",
    "gamma": "handshake distance γ (an aapd_msgs/msg/Handshake topic)",
}


def normalise(column: str, values: np.ndarray, config: ModelConfig) -> np.ndarray:
    """Map one telemetry column onto the common [0, 1] axis (docs/design.md §5).

    Args:
        column: "v" (m/s), "omega" (rad/s), "power" (fraction of P_max per s) or
            "gamma" (m).
        values: raw values, any shape.
        config: the model config (v_max, axle_m, dp_max, r_max, clip).

    Returns:
        float64 array of the same shape; clipped to [0, 1] only when ``config.clip``.
    """
    x = np.asarray(values, dtype=np.float64)
    if column == "v":
        out = x / config.v_max
    elif column == "omega":
        out = (x / config.omega_max + 1.0) / 2.0
    elif column == "power":
        out = x / config.dp_max
    elif column == "gamma":
        out = x / config.r_max
    elif (scale := _custom_scale(column, config)) is not None:
        lo, hi = scale
        out = (x - lo) / (hi - lo)
    else:
        msg = f"no normalisation for column {column!r}"
        raise ValueError(msg)
    return np.clip(out, 0.0, 1.0) if config.clip else out


def _custom_scale(column: str, config: ModelConfig) -> tuple[float, float] | None:
    """A channel file column's (lo, hi) (`aapd_tools.model.custom.learn_scales`)."""
    for spec in config.channels:
        if column in spec.columns:
            if not spec.scale:
                msg = f"channel {spec.name} has no scale (learn_scales first)"
                raise ValueError(msg)
            return spec.scale[spec.columns.index(column)]
    return None


def fill_hold(values: np.ndarray) -> np.ndarray:
    """Fill NaNs along axis 0 with the previous value, then the next at the start.

    Args:
        values: [T, ...] float array.

    Returns:
        A filled copy; a series that is NaN throughout stays NaN.
    """
    x = np.array(values, dtype=np.float64, copy=True)
    if not np.isnan(x).any():
        return x
    t = x.shape[0]
    idx = np.where(~np.isnan(x), np.arange(t).reshape((t,) + (1,) * (x.ndim - 1)), 0)
    np.maximum.accumulate(idx, axis=0, out=idx)
    x = np.take_along_axis(x, idx, axis=0)
    # leading NaNs: take the first valid value (backward fill)
    rev = x[::-1]
    ridx = np.where(~np.isnan(rev), np.arange(t).reshape((t,) + (1,) * (x.ndim - 1)), 0)
    np.maximum.accumulate(ridx, axis=0, out=ridx)
    return np.take_along_axis(rev, ridx, axis=0)[::-1].copy()

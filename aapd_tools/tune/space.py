"""The search space of `aapd tune`: the paper's parameters at its own granularity, plus knobs.

The paper tuned k1-k3 in steps of 0.01 and s, u, F in steps of 0.1 by hand
(§Problem Definition and Parameter Tuning); the same steps here, over ranges around
Table 1's values. The tuner runs the zeroth order (Y empty, order 0 is what a new swarm
runs first), so k1 (the Y stimulation gain) has no effect there and is not searched;
the u test's s stays the paper's 1.5 (u is searched). Variant knobs: the motor
channel's per-dimension weights of v, ω and ΔP (`ChannelConfig.weights`; docs/decisions.md
"ΔP weighting"; 1 = the paper's) and each channel's computation stride
(`ChannelConfig.stride`, in steps of l = 30 samples; 300 = |W|, the paper's;
docs/decisions.md "Computation stride"). The ranges reach below the paper's values
(k3 and F down to 0, the window's s down to 1): the first tune's narrower ranges put
its winner on their edges (docs/decisions.md, "Tuned profile").
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig

__all__ = ["KNOBS", "Knob", "config_from", "config_toml", "paper_params", "searched", "start_of"]


@dataclass(frozen=True)
class Knob:
    """One searched parameter: a dotted config path, its range and step."""

    name: str
    low: float
    high: float
    step: float


KNOBS: tuple[Knob, ...] = (
    Knob("motor.k2", 0.05, 1.00, 0.01),
    Knob("motor.k3", 0.00, 2.00, 0.01),
    Knob("motor.window.s", 1.0, 6.0, 0.1),
    Knob("sensor.k2", 0.05, 1.00, 0.01),
    Knob("sensor.k3", 0.00, 2.00, 0.01),
    Knob("sensor.window.s", 2.0, 7.0, 0.1),
    Knob("u", 0.8, 1.5, 0.1),
    Knob("F", 0.0, 3.0, 0.1),
    Knob("motor.v_weight", 0.1, 3.0, 0.1),
    Knob("motor.omega_weight", 0.1, 3.0, 0.1),
    Knob("motor.dp_weight", 0.1, 3.0, 0.1),
    Knob("motor.stride", 30, 300, 30),
    Knob("sensor.stride", 30, 300, 30),
)

#: Weight knobs of the motor channel, in its column order (v, ω, ΔP).
WEIGHTS = ("motor.v_weight", "motor.omega_weight", "motor.dp_weight")
#: Stride knobs: the value |W| (300) is the paper's non-overlapping W (no stride set).
STRIDES = ("motor.stride", "sensor.stride")
_W = ModelConfig().window_len


def searched(channels: tuple[str, ...]) -> tuple[Knob, ...]:
    """The knobs a tune of ``channels`` searches: every knob for both channels; for one,
    that channel's own (its k2, k3, s, stride, motor weights), since the shared u and F
    act on the other channel too (the other channel's and the shared knobs are held)."""
    if len(set(channels)) > 1:
        return KNOBS
    return tuple(k for k in KNOBS if k.name.split(".")[0] in channels)


def _value(config: ModelConfig, knob: Knob) -> float:
    """A knob's value in ``config``: unset weights are 1, an unset stride |W|."""
    if knob.name in WEIGHTS:
        w = config.motor.weights
        return w[WEIGHTS.index(knob.name)] if w else 1.0
    if knob.name in STRIDES:
        return float(config.period(knob.name.split(".")[0]))
    obj: Any = config
    for part in knob.name.split("."):
        obj = getattr(obj, part)
    return float(obj)


def paper_params() -> dict[str, float]:
    """The knobs at the paper's values (Table 1; weights 1, stride |W|)."""
    cfg = ModelConfig()
    return {knob.name: _value(cfg, knob) for knob in KNOBS}


def _knob_paths() -> set[tuple[str, ...]]:
    """The config paths the knobs set (the weights and strides as their config keys)."""
    out = {tuple(k.name.split(".")) for k in KNOBS if k.name not in WEIGHTS + STRIDES}
    return out | {("motor", "weights")} | {(n.split(".")[0], "stride") for n in STRIDES}


def _diff(given: dict[str, Any], paper: dict[str, Any], skip: set, at: tuple = ()) -> dict:
    out: dict[str, Any] = {}
    for key, value in given.items():
        here = (*at, key)
        if here in skip:
            continue
        if isinstance(value, dict):
            sub = _diff(value, paper.get(key) or {}, skip, here)
            if sub:
                out[key] = sub
        elif paper.get(key) != value:
            out[key] = value
    return out


def start_of(
    config: ModelConfig, source: str = "the start config", knobs: tuple[Knob, ...] = KNOBS
) -> tuple[dict[str, float], dict[str, Any]]:
    """``aapd tune --from``: (the knob values of ``config``, its settings no knob sets).

    The knob values invert `config_from` (unset weights are 1, an unset stride |W|, as
    in `paper_params`); the rest of ``config`` that differs from the paper's (e.g. k1,
    ``y_f``) is the *fixed* part, a nested config dict every trial keeps, so
    ``config_from(*start_of(c)) == c``. Only ``knobs`` (the ones the tune searches) must
    sit on the grid; the others are held at their values as given.

    Raises:
        ConfigError: a searched knob's value outside its range or off its step, named in
            one line with ``source``.
    """
    params: dict[str, float] = {}
    for knob in KNOBS:
        value = _value(config, knob)
        if knob not in knobs:
            params[knob.name] = value  # held as given
            continue
        steps = (value - knob.low) / knob.step
        if not knob.low - 1e-9 <= value <= knob.high + 1e-9 or abs(steps - round(steps)) > 1e-6:
            msg = (f"{source}: {knob.name} = {value:g} is not on the tune's grid "
                   f"({knob.low:g} to {knob.high:g} in steps of {knob.step:g})")  # fmt: skip
            raise ConfigError(msg)
        params[knob.name] = float(round(knob.low + round(steps) * knob.step, 6))
    fixed = _diff(config.to_dict(), ModelConfig().to_dict(), _knob_paths())
    return params, fixed


def config_dict(params: dict[str, float], fixed: dict[str, Any] | None = None) -> dict[str, Any]:
    """The nested config dict (TOML layout) of a parameter set; unset knobs stay default.

    ``fixed``: settings no knob sets (`start_of`), kept as given. The weights are
    written only when one differs from 1 (unset ones are 1), a stride only when below |W|.
    """
    out: dict[str, Any] = _copy(fixed or {})
    weights = [round(float(params.get(name, 1.0)), 6) for name in WEIGHTS]
    if any(w != 1.0 for w in weights):
        out.setdefault("motor", {})["weights"] = weights
    for name, value in params.items():
        if name in WEIGHTS:
            continue
        if name in STRIDES and round(value) >= _W:
            continue  # |W|: the paper's schedule, no stride key
        *path, leaf = name.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        # a knob's value on its grid (TPE's steps carry float noise: 0.5700000000000001)
        node[leaf] = round(value) if name in STRIDES else round(float(value), 6)
    return out


def _copy(d: dict[str, Any]) -> dict[str, Any]:
    return {k: _copy(v) if isinstance(v, dict) else v for k, v in d.items()}


def config_from(params: dict[str, float], fixed: dict[str, Any] | None = None) -> ModelConfig:
    """A `ModelConfig` from knob values (names of `KNOBS`) and the ``fixed`` settings."""
    return ModelConfig.from_dict(config_dict(params, fixed))


def config_toml(
    params: dict[str, float], header: str = "", fixed: dict[str, Any] | None = None
) -> str:
    """A config TOML (`ModelConfig.from_toml` reads it) holding the given knob values and
    the ``fixed`` settings."""
    data = config_dict(params, fixed)
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []
    for key, value in data.items():
        if not isinstance(value, dict):
            lines.append(f"{key} = {_val(value)}")
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"\n[{key}]")
            for k, v in value.items():
                if isinstance(v, dict):
                    inner = ", ".join(f"{a} = {_val(b)}" for a, b in v.items())
                    lines.append(f"{k} = {{ {inner} }}")
                else:
                    lines.append(f"{k} = {_val(v)}")
    return "\n".join(lines) + "\n"


def _val(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)  # exact: the knobs are rounded in `config_dict`, fixed settings kept
    return repr(v)


__all__ += ["config_dict"]

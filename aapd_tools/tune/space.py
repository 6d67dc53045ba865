"""The search space of `aapd tune`: the paper's parameters at its own granularity, plus knobs.

The paper tuned k1-k3 in steps of 0.01 and s, u, F in steps of 0.1 by hand
(§Problem Definition and Parameter Tuning); the same steps here, over ranges around
Table 1's values. The tuner runs the zeroth order (Y empty, order 0 is what a new swarm
runs first), so k1 (the Y stimulation gain) has no effect there and is not searched;
the u test's s stays the paper's 1.5 (u is searched). Variant knobs: the ΔP weight of
the motor channel (`ChannelConfig.weights`, docs/decisions.md "ΔP weighting").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from aapd_tools.model.config import ModelConfig

__all__ = ["KNOBS", "Knob", "config_from", "config_toml", "paper_params"]


@dataclass(frozen=True)
class Knob:
    """One searched parameter: a dotted config path, its range and step."""

    name: str
    low: float
    high: float
    step: float


KNOBS: tuple[Knob, ...] = (
    Knob("motor.k2", 0.05, 0.60, 0.01),
    Knob("motor.k3", 0.50, 2.00, 0.01),
    Knob("motor.window.s", 2.0, 6.0, 0.1),
    Knob("sensor.k2", 0.05, 0.60, 0.01),
    Knob("sensor.k3", 0.50, 2.00, 0.01),
    Knob("sensor.window.s", 3.0, 7.0, 0.1),
    Knob("u", 0.8, 1.5, 0.1),
    Knob("F", 0.3, 3.0, 0.1),
    Knob("motor.dp_weight", 0.5, 3.0, 0.1),
)


def paper_params() -> dict[str, float]:
    """The knobs at the paper's values (Table 1; ΔP weight 1)."""
    cfg = ModelConfig()
    out = {}
    for knob in KNOBS:
        if knob.name == "motor.dp_weight":
            out[knob.name] = 1.0
            continue
        obj: Any = cfg
        for part in knob.name.split("."):
            obj = getattr(obj, part)
        out[knob.name] = float(obj)
    return out


def config_dict(params: dict[str, float]) -> dict[str, Any]:
    """The nested config dict (TOML layout) of a parameter set; unset knobs stay default."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        if name == "motor.dp_weight":
            if value != 1.0:
                out.setdefault("motor", {})["weights"] = [1.0, 1.0, float(value)]
            continue
        *path, leaf = name.split(".")
        node = out
        for part in path:
            node = node.setdefault(part, {})
        node[leaf] = float(value)
    return out


def config_from(params: dict[str, float]) -> ModelConfig:
    """A `ModelConfig` from knob values (names of `KNOBS`)."""
    return ModelConfig.from_dict(config_dict(params))


def config_toml(params: dict[str, float], header: str = "") -> str:
    """A config TOML (`ModelConfig.from_toml` reads it) holding the given knob values."""
    data = config_dict(params)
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
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(round(v, 6))
    return repr(v)


__all__ += ["config_dict"]

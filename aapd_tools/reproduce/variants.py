"""The rows of "Beyond the paper": the paper's model, each labelled variant alone, tuned.

A `Variant` is a name, what it changes (config keys over the paper's `ModelConfig`, or
a named profile, or a closed-loop recall rule), where it can act and what training it
needs. `VARIANTS` is the registry the `beyond` experiment runs, in row order; adding a
variant is one entry here (e.g. the normal-behaviour repertoire Y_N: its config keys in
``overrides``, and, if it needs a repertoire learned from training runs, a ``prepare``
hook that builds it from the context and returns the config to run).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from aapd_tools.model.config import ModelConfig
from aapd_tools.model.profiles import profile_config

if TYPE_CHECKING:
    from aapd_tools.reproduce.context import Context

__all__ = ["PAPER", "VARIANTS", "Variant", "offline_variants", "variant_config"]


@dataclass(frozen=True)
class Variant:
    """One row of the "Beyond the paper" tables.

    Attributes:
        name: row label (short, also the cell prefix of its tasks).
        what: one line: what it changes and where the idea comes from.
        overrides: nested config keys (the TOML layout) over the paper's config.
        profile: a named profile (`aapd_tools.model.profiles`) instead of ``overrides``.
        order0: whether it can change an order-0 offline detection (False: shown as
            "= paper" there, e.g. a rule of Y admission, which acts at orders 1-2).
        offline: whether it has offline rows at all (False: closed loop only).
        recall: the closed loop's recall slots and order (`AapdPolicy`
            ``recall_slots``, ``recall_order``); None: every detection at once.
        trains: its closed-loop and order ≥ 1 rows use Ys trained with its own config
            (False: the paper's training Ys).
        prepare: ``(ctx, config) -> config`` run once before its rows (e.g. to learn a
            repertoire a variant needs from training runs); None: nothing to prepare.
    """

    name: str
    what: str
    overrides: Mapping[str, Any] = field(default_factory=dict)
    profile: str | None = None
    order0: bool = True
    offline: bool = True
    recall: tuple[int, str] | None = None
    trains: bool = True
    prepare: Callable[[Context, ModelConfig], ModelConfig] | None = None


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on it, tables merged key by key."""
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def variant_config(v: Variant, base: ModelConfig | None = None) -> ModelConfig:
    """The `ModelConfig` of a variant's rows (before its ``prepare`` hook)."""
    if v.profile is not None:
        return profile_config(v.profile)
    cfg = base or ModelConfig()
    if not v.overrides:
        return cfg
    return ModelConfig.from_dict(_merge(cfg.to_dict(), v.overrides))


#: Row order of every table: the paper's model, each variant alone, the tuned profile.
VARIANTS: tuple[Variant, ...] = (
    Variant("paper", "Table 1's parameters, the paper's closed loop (the default)"),
    Variant(
        "ΔP ×2",
        "motor matching weights (v, ω, ΔP) = (1, 1, 2) in Eq. (1) (§Degradation in a Single "
        'Robot: ΔP "may need greater weighting"; docs/decisions.md, "ΔP weighting")',
        {"motor": {"weights": [1.0, 1.0, 2.0]}},
    ),
    Variant(
        "signed Y",
        "Y admission's u test with Eq. (1)'s signed sum (orders 1-2 only; docs/decisions.md, "
        '"Signed Y admission")',
        {"y_residual": "signed"},
        order0=False,
    ),
    Variant(
        "scope range",
        "suppression by the robots within 3 m only (Eq. (2) summed locally; "
        'docs/decisions.md, "Local suppression scope")',
        {"suppression_scope": "range"},
    ),
    Variant(
        "scope nearest",
        'suppression by the 9 nearest robots only (docs/decisions.md, "Local suppression scope")',
        {"suppression_scope": "nearest"},
    ),
    Variant(
        "stride 30",
        "a computation every 30 samples (5 s) on the latest |W| on both channels, each Eq. (2) "
        'step scaled by 30/|W| (docs/decisions.md, "Computation stride")',
        {"motor": {"stride": 30}, "sensor": {"stride": 30}},
    ),
    Variant(
        "severity first",
        "closed loop: one robot on its way home at a time, the lowest d_est first "
        "(§Future Work: robots at greatest risk prioritised; `aapd_tools.reproduce.recall_queue`)",
        offline=False,
        recall=(1, "severity"),
        trains=False,
    ),
    Variant(
        "one slot, FIFO",
        "closed loop control for the row above: one robot at a time, first detected first",
        offline=False,
        recall=(1, "detection"),
        trains=False,
    ),
    Variant(
        "severity first, 3 slots",
        "as severity first with three robots on their way at once",
        offline=False,
        recall=(3, "severity"),
        trains=False,
    ),
    Variant(
        "3 slots, FIFO",
        "the control for the row above: three at once, first detected first",
        offline=False,
        recall=(3, "detection"),
        trains=False,
    ),
    Variant(
        "Y_N",
        "a normal-behaviour repertoire damping Eq. (2)'s stimulation (the committed motor Y_N "
        "of healthy paratopes, k_N 3, s_N 0.75; §Future Work; docs/decisions.md, "
        '"Normal-behaviour repertoire")',
        {
            "normal_repertoire": profile_config("normal").normal_repertoire,
            "motor": {"kn": 3.0, "sn": 0.75},
        },
    ),
    Variant(
        "tuned",
        "the tuned profile (`--profile tuned`, aapd_tools/data/tuned.toml; docs/decisions.md, "
        '"Tuned profile")',
        profile="tuned",
    ),
    Variant(
        "tuned + Y_N",
        "the normal profile (`--profile normal`, aapd_tools/data/normal.toml): the first tune's "
        "profile (2026-12-16), the motor thresholds moved earlier (k3 0.81, F 0.6), the "
        "committed Y_N damping "
        '(docs/decisions.md, "Normal-behaviour repertoire")',
        profile="normal",
    ),
)

#: The row of the paper's model (first in `VARIANTS`).
PAPER = "paper"


def offline_variants() -> tuple[Variant, ...]:
    """The variants with offline rows, in row order (read from `VARIANTS` at call time)."""
    return tuple(v for v in VARIANTS if v.offline)

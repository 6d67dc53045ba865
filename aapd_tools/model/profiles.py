"""Named parameter profiles of ``aapd detect --profile``: ``paper`` (default), ``tuned`` and
``normal``.

``paper`` is Table 1's parameters (`ModelConfig()`); ``tuned`` is the committed config
``aapd_tools/data/tuned.toml``, written by a real ``aapd tune`` run whose command, seeds
and scores are in its header and in docs/design.md §5 ("Profiles"); ``normal`` is
``aapd_tools/data/normal.toml``, the normal-behaviour repertoire variant: it names the
committed Y_N ``aapd_tools/data/normal-yn.parquet`` (`aapd_tools.model.normal`; its
provenance in its header and docs/decisions.md, "Normal-behaviour repertoire").
"""

from __future__ import annotations

from pathlib import Path

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.vocab import Profile, choices

__all__ = ["PROFILES", "profile_config", "profile_path"]

PROFILES = choices(Profile)


def profile_path(name: str) -> Path | None:
    """The TOML of profile ``name`` (None for ``paper``: the defaults)."""
    if name not in PROFILES:
        msg = f"unknown profile {name!r} (choose from {', '.join(PROFILES)})"
        raise ConfigError(msg)
    if name == "paper":
        return None
    return Path(__file__).resolve().parents[1] / "data" / f"{name}.toml"  # package data


def profile_config(name: str) -> ModelConfig:
    """The `ModelConfig` of profile ``name``."""
    path = profile_path(name)
    return ModelConfig() if path is None else ModelConfig.from_toml(path)

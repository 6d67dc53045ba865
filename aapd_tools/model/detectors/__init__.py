"""AAPD and its peers behind one protocol (docs/design.md §5 "Detectors").

`DETECTORS` maps each `DetectorName` to its class; `make_detector` builds one from a
params mapping (validated by its frozen params dataclass); `store` writes and reads
fitted detectors in a format that is safe to load (no unpickling).

- `aapd` (`aapd.AapdDetector`): the model itself, order 0 unfitted, order 1 fitted;
- `zscore`: swarm-relative robust z-scores of window features (no training needed);
- `iforest`: scikit-learn IsolationForest on window features of training runs;
- `crm`: the cross-regulation model of Tarapore et al. (PLOS ONE 2017);
- `gbm`: supervised gradient-boosted trees on window features (the ML-B family).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from aapd_tools.errors import ConfigError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detectors.aapd import AapdDetector, AapdParams
from aapd_tools.model.detectors.base import (
    Detector,
    TrainingRun,
    WindowDetector,
    fingerprint,
    threshold_at_budget,
)
from aapd_tools.model.detectors.crm import CrmDetector, CrmParams
from aapd_tools.model.detectors.gbm import GbmDetector, GbmParams
from aapd_tools.model.detectors.iforest import IForestDetector, IForestParams
from aapd_tools.model.detectors.zscore import ZScoreDetector, ZScoreParams
from aapd_tools.vocab import DetectorName

__all__ = [
    "DETECTORS",
    "AapdDetector",
    "AapdParams",
    "CrmDetector",
    "CrmParams",
    "Detector",
    "GbmDetector",
    "GbmParams",
    "IForestDetector",
    "IForestParams",
    "TrainingRun",
    "WindowDetector",
    "ZScoreDetector",
    "ZScoreParams",
    "fingerprint",
    "make_detector",
    "threshold_at_budget",
]

#: Detector name -> class, in the order the comparison lists them.
DETECTORS: dict[str, Any] = {
    DetectorName.aapd.value: AapdDetector,
    DetectorName.zscore.value: ZScoreDetector,
    DetectorName.iforest.value: IForestDetector,
    DetectorName.crm.value: CrmDetector,
    DetectorName.gbm.value: GbmDetector,
}


def make_detector(
    name: str, params: Mapping[str, Any] | None = None, config: ModelConfig | None = None
) -> Any:
    """A detector by name with its params (unknown keys and bad values refused).

    Raises:
        ConfigError: unknown detector, unknown parameter or a bad value.
    """
    cls = DETECTORS.get(str(name))
    if cls is None:
        msg = f"unknown detector {name!r} (known: {', '.join(DETECTORS)})"
        raise ConfigError(msg)
    p_cls = cls.Params
    known = {f.name for f in dataclasses.fields(p_cls)}
    given = dict(params or {})
    unknown = sorted(set(given) - known)
    if unknown:
        msg = f"{name}: unknown parameter {unknown[0]!r} (known: {', '.join(sorted(known))})"
        raise ConfigError(msg)
    defaults = {f.name: f.default for f in dataclasses.fields(p_cls)}
    for key, value in given.items():
        if isinstance(value, list):
            given[key] = tuple(value)
        elif isinstance(defaults[key], tuple):  # one value of a list (--set quantiles=0.99)
            given[key] = (value,)
    try:
        p = p_cls(**given)
    except (TypeError, ValueError) as err:
        msg = f"{name}: bad parameters: {err}"
        raise ConfigError(msg) from err
    return cls(p, config)

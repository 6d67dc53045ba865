"""`iforest`: scikit-learn's IsolationForest on per-robot window features, fitted on training runs.

What a data scientist tries first: one forest per channel on the `features` of every 5 s
block of the training runs, the blocks known healthy (d_true > d0; every block where
the runs carry no ground truth, unsupervised in earnest); a block's score is the
forest's anomaly score −``score_samples`` (higher = more isolated); the decision's
score aggregates the |W|/l blocks of the robot's latest W (``aggregate``, mean by
default). The threshold is set on the training runs' own scores at Ψ_F ≤ ``budget``
(each tree sees ``max_samples`` = 256 of ~10⁴ blocks, so in-sample scores are barely
optimistic). Per-robot, not swarm-relative: a forest knows only what healthy looked like
in training.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from aapd_tools.errors import ConfigError
from aapd_tools.model.detectors.base import WindowDetector, check_fraction
from aapd_tools.model.detectors.features import window_features
from aapd_tools.model.detectors.windows import BlockFeatures, SwarmWindow
from aapd_tools.model.detectors.zscore import aggregate_blocks, check_aggregate

__all__ = ["IForestDetector", "IForestParams", "check_count"]


def check_count(name: str, value: int, minimum: int = 1) -> None:
    """Refuse a count that is not an integer ≥ minimum."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        msg = f"{name} must be an integer >= {minimum}, got {value!r}"
        raise ConfigError(msg)


@dataclass(frozen=True)
class IForestParams:
    """Parameters of `IForestDetector`.

    Attributes:
        n_estimators: trees per forest.
        max_samples: blocks drawn per tree (scikit-learn's default 256).
        aggregate: how the blocks of W combine: "mean" (default) or "median".
        seed: seed of the forests (``random_state``).
        budget: training Ψ_F the threshold allows (AAPD's 0.01).
        d0: healthy when d_true > d0 (the blocks the forest is fitted on).
    """

    n_estimators: int = 100
    max_samples: int = 256
    aggregate: str = "mean"
    seed: int = 0
    budget: float = 0.01
    d0: float = 0.75

    def __post_init__(self) -> None:
        check_count("n_estimators", self.n_estimators)
        check_count("max_samples", self.max_samples, 2)
        check_aggregate(self.aggregate)
        check_count("seed", self.seed, 0)
        check_fraction("budget", self.budget)
        check_fraction("d0", self.d0)


class IForestDetector(WindowDetector):
    """IsolationForest per channel (module docstring)."""

    name = "iforest"
    needs_training = True
    Params = IForestParams

    def __init__(self, params: Any = None, config: Any = None) -> None:
        super().__init__(params, config)
        self.forests_: dict[str, Any] = {}

    def block_features(self, channel: str, dims: tuple[str, ...]) -> BlockFeatures:
        return window_features(channel, dims)

    def _fit_channel(
        self, channel: str, blocks: np.ndarray, d_true: np.ndarray, runs: np.ndarray
    ) -> None:
        from sklearn.ensemble import IsolationForest

        x = self._healthy_blocks(channel, blocks, d_true)
        forest = IsolationForest(
            n_estimators=self.params.n_estimators,
            max_samples=min(self.params.max_samples, len(x)),
            random_state=self.params.seed,
        )
        self.forests_[channel] = forest.fit(x)

    per_block = True

    def block_scores(self, channel: str, feats: np.ndarray) -> np.ndarray:
        if len(feats) == 0:
            return np.zeros(0)
        forest = self.forests_[channel]
        return -forest.score_samples(feats)

    def window_scores(self, channel: str, window: SwarmWindow) -> np.ndarray:
        out = np.full(window.feats.shape[0], np.nan)
        rows = np.flatnonzero(window.deciding & window.full)
        out[rows] = aggregate_blocks(window.feats[rows, :, 0], self.params.aggregate)
        return out

    def estimators(self) -> dict[str, Any]:
        return dict(self.forests_)

    def load_estimators(self, estimators: Mapping[str, Any]) -> None:
        self.forests_ = dict(estimators)

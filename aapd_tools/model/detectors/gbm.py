"""`gbm`: supervised gradient-boosted trees on the window features (the family of ML-B).

Carminati et al. (AAMAS 2024) train XGBoost on labelled runs (their ML-B); scikit-learn's
HistGradientBoostingClassifier is the same family. One classifier per channel on the
`features` of every 5 s block of the training runs, labelled faulty when d_true ≤ d0 at
the block's last sample (blocks without ground truth are left out); a block's score is
the predicted probability of "faulty", the decision's score aggregates the blocks of the
robot's latest W (``aggregate``, mean by default).

The threshold at Ψ_F ≤ ``budget`` is set on *out-of-fold* scores: the training runs are
split into ``folds`` groups by run, each group scored by a classifier fitted on the
others (in-sample probabilities of boosted trees are far too confident to set a
false-positive rate on); the classifier kept is then fitted on every run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aapd_tools.errors import ModelError
from aapd_tools.model.detectors.base import (
    TrainingRun,
    WindowDetector,
    check_fraction,
    threshold_at_budget,
)
from aapd_tools.model.detectors.features import window_features
from aapd_tools.model.detectors.iforest import check_count
from aapd_tools.model.detectors.windows import BlockFeatures, ChannelData, SwarmWindow
from aapd_tools.model.detectors.zscore import aggregate_blocks, check_aggregate

__all__ = ["GbmDetector", "GbmParams"]


@dataclass(frozen=True)
class GbmParams:
    """Parameters of `GbmDetector` (scikit-learn's names where they are its).

    Attributes:
        max_iter: boosting iterations (early stopping on a 10 % validation split when
            the training set exceeds 10 000 blocks, scikit-learn's "auto").
        learning_rate: shrinkage.
        max_leaf_nodes: leaves per tree.
        l2_regularization: L2 penalty on leaf values.
        aggregate: how the blocks of W combine: "mean" (default) or "median".
        folds: run groups for the out-of-fold threshold (at most the number of runs).
        seed: ``random_state`` of every classifier.
        budget: training Ψ_F the threshold allows (AAPD's 0.01).
        d0: faulty when d_true ≤ d0 (the labels).
    """

    max_iter: int = 200
    learning_rate: float = 0.1
    max_leaf_nodes: int = 31
    l2_regularization: float = 0.0
    aggregate: str = "mean"
    folds: int = 5
    seed: int = 0
    budget: float = 0.01
    d0: float = 0.75

    def __post_init__(self) -> None:
        check_count("max_iter", self.max_iter)
        check_fraction("learning_rate", self.learning_rate, low=1e-6)
        check_count("max_leaf_nodes", self.max_leaf_nodes, 2)
        check_fraction("l2_regularization", self.l2_regularization, high=1e6)
        check_aggregate(self.aggregate)
        check_count("folds", self.folds, 2)
        check_count("seed", self.seed, 0)
        check_fraction("budget", self.budget)
        check_fraction("d0", self.d0)


class GbmDetector(WindowDetector):
    """HistGradientBoostingClassifier per channel (module docstring)."""

    name = "gbm"
    needs_training = True
    supervised = True
    Params = GbmParams

    def __init__(self, params: Any = None, config: Any = None) -> None:
        super().__init__(params, config)
        self.models_: dict[str, Any] = {}
        self._folds: dict[str, list[Any]] = {}
        self._fold_of: np.ndarray = np.zeros(0, dtype=np.int64)

    def block_features(self, channel: str, dims: tuple[str, ...]) -> BlockFeatures:
        return window_features(channel, dims)

    def _classifier(self) -> Any:
        from sklearn.ensemble import HistGradientBoostingClassifier

        p = self.params
        return HistGradientBoostingClassifier(
            max_iter=p.max_iter, learning_rate=p.learning_rate, max_leaf_nodes=p.max_leaf_nodes,
            l2_regularization=p.l2_regularization, random_state=p.seed,
        )  # fmt: skip

    def _fit_channel(
        self, channel: str, blocks: np.ndarray, d_true: np.ndarray, runs: np.ndarray
    ) -> None:
        known = np.isfinite(d_true)
        if not known.any():
            msg = "gbm is supervised: the training runs need ground truth (d_l, d_r, d_s)"
            raise ModelError(msg)
        x, y, g = blocks[known], d_true[known] <= self.params.d0, runs[known]
        n_runs = int(runs.max()) + 1
        if n_runs < 2:
            msg = "gbm needs at least 2 training runs (its threshold is set out of fold)"
            raise ModelError(msg)
        k = min(self.params.folds, n_runs)
        self._fold_of = np.arange(n_runs) % k
        folds = []
        for f in range(k):
            train = self._fold_of[g] != f
            _need_both(y[train], channel)
            folds.append(self._classifier().fit(x[train], y[train]))
        self._folds[channel] = folds
        _need_both(y, channel)
        self.models_[channel] = self._classifier().fit(x, y)

    def tune_threshold(
        self, channel: str, runs: Sequence[TrainingRun], datas: Sequence[dict[str, ChannelData]]
    ) -> float:
        final = self.models_[channel]
        decs = []
        try:
            for i, (r, d) in enumerate(zip(runs, datas, strict=True)):
                self.models_[channel] = self._folds[channel][self._fold_of[i]]
                decs.append(self.decisions(r.table, d[channel]))
        finally:
            self.models_[channel] = final
        self._folds.pop(channel, None)
        return threshold_at_budget(decs, self.params.budget)

    per_block = True

    def block_scores(self, channel: str, feats: np.ndarray) -> np.ndarray:
        if len(feats) == 0:
            return np.zeros(0)
        return self.models_[channel].predict_proba(feats)[:, 1]

    def window_scores(self, channel: str, window: SwarmWindow) -> np.ndarray:
        out = np.full(window.feats.shape[0], np.nan)
        rows = np.flatnonzero(window.deciding & window.full)
        out[rows] = aggregate_blocks(window.feats[rows, :, 0], self.params.aggregate)
        return out

    def estimators(self) -> dict[str, Any]:
        return dict(self.models_)

    def load_estimators(self, estimators: Mapping[str, Any]) -> None:
        self.models_ = dict(estimators)


def _need_both(y: np.ndarray, channel: str) -> None:
    if y.all() or not y.any():
        msg = (
            f"gbm: the training runs need both faulty and healthy {channel} blocks "
            f"(d_true ≤ d0 and > d0); these have {'only faulty' if y.all() else 'no faulty'}"
        )
        raise ModelError(msg)

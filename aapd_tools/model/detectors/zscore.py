"""`zscore`: each robot's window features against the swarm's median and MAD at the same time.

The simplest credible peer of AAPD, and the closest to its "the swarm is its own model":
at each decision, for every block j of the robot's latest W and every feature f
(`features`), the robust z-score z = (x − median) / (1.4826·MAD + floor), median and MAD
over the *other* robots' block j (those with a full W; at least ``min_others`` of them);
each feature's |z| is aggregated over the |W|/l blocks (``aggregate``: median by
default, so one odd 5 s block, a wall or a neighbour, does not trip it). Untrained,
the decision's score is the largest feature |z| and the threshold 3.5 (the usual
cut-off of the modified z-score, Iglewicz & Hoaglin 1993). Fitted on training runs
(it needs none), each feature's |z| is first divided by its own value at the
false-positive budget on those runs (features have tails of very different weight: a
healthy robot's speed spread is narrow, its power spread wide), and the threshold of
that scaled maximum is set at Ψ_F ≤ ``budget``: a robot steadily off in any one
feature is seen, whichever it is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aapd_tools.errors import ConfigError
from aapd_tools.model.detectors.base import (
    TrainingRun,
    WindowDetector,
    check_fraction,
    threshold_at_budget,
)
from aapd_tools.model.detectors.features import window_features
from aapd_tools.model.detectors.windows import BlockFeatures, ChannelData, SwarmWindow

__all__ = ["ZScoreDetector", "ZScoreParams", "aggregate_blocks"]

#: 1.4826·MAD estimates σ for Gaussian data.
MAD_SIGMA = 1.4826


def aggregate_blocks(scores: np.ndarray, how: str) -> np.ndarray:
    """[robot, blocks] -> [robot]: median or mean over the finite blocks (NaN if none)."""
    ok = np.isfinite(scores)
    out = np.full(scores.shape[0], np.nan)
    have = ok.any(axis=1)
    if not have.any():
        return out
    s = np.where(ok, scores, np.nan)[have]
    out[have] = np.nanmedian(s, axis=1) if how == "median" else np.nanmean(s, axis=1)
    return out


def check_aggregate(how: str) -> None:
    """Refuse an aggregate other than "median" or "mean"."""
    if how not in ("median", "mean"):
        msg = f"aggregate must be 'median' or 'mean', got {how!r}"
        raise ConfigError(msg)


@dataclass(frozen=True)
class ZScoreParams:
    """Parameters of `ZScoreDetector`.

    Attributes:
        threshold: robust-z threshold of an untrained detector (3.5).
        aggregate: how the blocks of W combine: "median" (default) or "mean".
        mad_floor: added to 1.4826·MAD (normalised units) so a swarm of identical robots
            does not divide by 0.
        min_others: other robots with a full W needed to score a robot.
        budget: training Ψ_F the fitted threshold allows (AAPD's 0.01).
        d0: faulty when d_true ≤ d0 (for the budget).
    """

    threshold: float = 3.5
    aggregate: str = "median"
    mad_floor: float = 1e-3
    min_others: int = 2
    budget: float = 0.01
    d0: float = 0.75

    def __post_init__(self) -> None:
        check_fraction("threshold", self.threshold, high=1e9)
        check_aggregate(self.aggregate)
        check_fraction("mad_floor", self.mad_floor, high=1.0)
        if isinstance(self.min_others, bool) or not isinstance(self.min_others, int):
            msg = f"min_others must be an integer, got {self.min_others!r}"
            raise ConfigError(msg)
        if self.min_others < 1:
            msg = f"min_others must be >= 1, got {self.min_others}"
            raise ConfigError(msg)
        check_fraction("budget", self.budget)
        check_fraction("d0", self.d0)


class ZScoreDetector(WindowDetector):
    """Swarm-relative robust outlier score (module docstring)."""

    name = "zscore"
    needs_training = False
    Params = ZScoreParams

    def __init__(self, params: Any = None, config: Any = None) -> None:
        super().__init__(params, config)
        self.scales_: dict[str, np.ndarray] = {}
        self._raw = False

    def block_features(self, channel: str, dims: tuple[str, ...]) -> BlockFeatures:
        return window_features(channel, dims)

    def default_threshold(self, channel: str) -> float:
        return float(self.params.threshold)

    def tune_threshold(
        self, channel: str, runs: Sequence[TrainingRun], datas: Sequence[dict[str, ChannelData]]
    ) -> float:
        """Per-feature scales (each feature's |z| at the budget), then the threshold of the
        scaled maximum at the budget (module docstring)."""
        self._raw = True
        try:
            decs = [self.decisions(r.table, d[channel]) for r, d in zip(runs, datas, strict=True)]
        finally:
            self._raw = False
        n_f = next((d.score.shape[1] for d in decs if d.score.ndim == 2), 0)
        scales = np.ones(n_f)
        for f in range(n_f):
            t = threshold_at_budget([d._replace(score=d.score[:, f]) for d in decs if
                                     d.score.ndim == 2], self.params.budget)  # fmt: skip
            scales[f] = t if np.isfinite(t) and t > 0 else np.inf
        self.scales_[channel] = scales
        scaled = [d._replace(score=_scaled_max(d.score, scales)) for d in decs if d.score.ndim == 2]
        return threshold_at_budget(scaled, self.params.budget)

    def window_scores(self, channel: str, window: SwarmWindow) -> np.ndarray:
        x = window.feats  # [robot, blocks, F]
        n, n_f = x.shape[0], x.shape[2]
        zf = np.full((n, n_f), np.nan)
        full = np.flatnonzero(window.full)
        for j in np.flatnonzero(window.deciding & window.full):
            others = full[full != j]
            if len(others) < self.params.min_others:
                continue
            ref = x[others]  # [others, blocks, F]
            med = np.median(ref, axis=0)
            mad = np.median(np.abs(ref - med), axis=0)
            z = np.abs(x[j] - med) / (MAD_SIGMA * mad + self.params.mad_floor)  # [blocks, F]
            zf[j] = aggregate_blocks(z.T, self.params.aggregate)  # per feature over blocks
        if self._raw:
            return zf
        return _scaled_max(zf, self.scales_.get(channel, np.ones(n_f)))

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {f"scales_{c}": v for c, v in self.scales_.items()}

    def load_arrays(self, arrays: Mapping[str, np.ndarray]) -> None:
        self.scales_ = {k.removeprefix("scales_"): np.asarray(v, dtype=np.float64)
                        for k, v in arrays.items() if k.startswith("scales_")}  # fmt: skip


def _scaled_max(zf: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """[n, F] per-feature |z| -> [n] max_f |z_f| / scale_f (NaN where every feature is)."""
    if zf.ndim != 2 or zf.shape[1] == 0:
        return np.full(len(zf), np.nan)
    s = zf / scales[None, :]
    ok = np.isfinite(zf).any(axis=1)
    out = np.full(len(zf), np.nan)
    out[ok] = np.nanmax(np.where(np.isfinite(zf), s, np.nan)[ok], axis=1)
    return out

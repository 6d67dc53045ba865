"""The detector protocol AAPD and its peers share, and the machinery of the window baselines.

A detector (docs/design.md §5 "Detectors") is built from frozen, validated parameters;
``fit(runs)`` learns from training recordings and returns the detector (what it learned
ends in ``_``, scikit-learn's habit); ``detect(table)`` returns the detections table of
`aapd_tools.model.timeline`, so metrics, reports and ``--annotate`` read every detector
alike. A detector that needs no training (`zscore`, AAPD at order 0) detects unfitted.

`WindowDetector` is the shared body of the four baselines: a score per robot at each of
AAPD's computation times from the block features of its latest W (`windows`), detected
while the score exceeds the channel's threshold, the state held until the next decision
(as AAPD's). Motor scores read v, ω, ΔP only and sensor scores γ only, so a detection is
diagnosable to its channel; motor detections carry ``undiagnosed`` (no sub-class) and
sensor ones ``sensor``; ``x`` holds the score of a detected decision.

Thresholds are set on training runs at a false-positive budget (`threshold_at_budget`):
the lowest threshold whose time-pooled Ψ_F over the training runs, counted as
`aapd_tools.model.metrics` counts it (each decision held until the robot's next one,
from the first decision on), is at most ``budget`` (AAPD's Ψ_F ≤ 0.01).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, NamedTuple, Protocol, Self, runtime_checkable

import numpy as np
import pandas as pd

from aapd_tools.errors import ConfigError, ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import plan_channels, timeline_of
from aapd_tools.model.detectors.windows import (
    BlockFeatures,
    ChannelData,
    SwarmWindow,
    block_samples,
    channel_data,
    check_dims,
    swarm_windows,
)
from aapd_tools.model.monitor import Computation
from aapd_tools.telemetry import validate
from aapd_tools.vocab import Channel, Diagnosis

__all__ = [
    "DEFAULT_CHANNELS",
    "Decisions",
    "Detector",
    "TrainingRun",
    "WindowDetector",
    "check_fraction",
    "fingerprint",
    "threshold_at_budget",
    "truth",
]

DEFAULT_CHANNELS: tuple[str, ...] = (Channel.motor.value, Channel.sensor.value)


class TrainingRun(NamedTuple):
    """One training recording: its run name and telemetry table (with ground truth for
    supervised detectors and for thresholds at a false-positive budget)."""

    run: str
    table: pd.DataFrame


@runtime_checkable
class Detector(Protocol):
    """What AAPD and every baseline implement (module docstring)."""

    name: ClassVar[str]
    needs_training: ClassVar[bool]

    def fit(self, runs: Sequence[TrainingRun]) -> Self: ...

    def detect(
        self, table: pd.DataFrame, *, run: str = "run", channels: Sequence[str] = ...
    ) -> pd.DataFrame: ...

    @property
    def fitted(self) -> bool: ...

    def describe(self) -> dict[str, Any]: ...


def check_fraction(name: str, value: float, *, low: float = 0.0, high: float = 1.0) -> None:
    """Refuse a parameter outside [low, high] (or not a number)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f"{name} must be a number, got {value!r}"
        raise ConfigError(msg)
    if not (low <= value <= high):
        msg = f"{name} must lie in [{low}, {high}], got {value!r}"
        raise ConfigError(msg)


def truth(table: pd.DataFrame, channel: str) -> np.ndarray:
    """d_true per row: min(d_l, d_r) (motor) or d_s (sensor); NaN without ground truth."""
    col = lambda c: table[c].to_numpy(dtype=np.float64, na_value=np.nan)  # noqa: E731
    if channel == Channel.motor:
        dl, dr = col("d_l"), col("d_r")
        return np.where(np.isnan(dl) | np.isnan(dr), np.nan, np.fmin(dl, dr))
    return col("d_s")


def fingerprint(runs: Sequence[TrainingRun]) -> str:
    """SHA-256 (first 16 hex digits) of the training tables' contents, in order."""
    h = hashlib.sha256()
    for r in runs:
        h.update(r.run.encode())
        h.update(pd.util.hash_pandas_object(r.table, index=False).to_numpy().tobytes())
    return h.hexdigest()[:16]


class Decisions(NamedTuple):
    """A detector's decisions on one channel of one table, for thresholds and checks.

    Attributes:
        robot: [n] robot index (into ``robots``) of each decision.
        k: [n] grid index of each decision.
        score: [n] score (NaN: could not decide).
        healthy: [n] counted healthy samples while the decision is held.
        faulty: [n] counted faulty samples while it is held.
        robots: robot ids.
    """

    robot: np.ndarray
    k: np.ndarray
    score: np.ndarray
    healthy: np.ndarray
    faulty: np.ndarray
    robots: tuple[str, ...]


def threshold_at_budget(decisions: Sequence[Decisions], budget: float) -> float:
    """The lowest threshold t (detect while score > t) with pooled training Ψ_F ≤ budget.

    Raises:
        ModelError: the training runs have no healthy time to count Ψ_F on.
    """
    score = np.concatenate([d.score for d in decisions]) if decisions else np.zeros(0)
    healthy = np.concatenate([d.healthy for d in decisions]) if decisions else np.zeros(0)
    total = float(healthy.sum())
    if total <= 0:
        msg = "the training runs have no healthy time with ground truth to set a threshold on"
        raise ModelError(msg)
    s = np.where(np.isfinite(score), score, -np.inf)
    order = np.argsort(-s, kind="stable")
    s, h = s[order], healthy[order]
    fp = np.cumsum(h)  # healthy time detected if the threshold sat just below s[i]
    # candidate thresholds: each distinct score; detecting s > s[i] flags the ones before i
    ok = np.r_[0.0, fp[:-1]] / total <= budget + 1e-12
    distinct = np.r_[True, s[1:] != s[:-1]]
    idx = np.flatnonzero(ok & distinct & np.isfinite(s))
    if len(idx) == 0:
        return math.inf
    return float(s[idx[-1]])


def _hold_counts(
    data: ChannelData, robot: np.ndarray, k: np.ndarray, sev: np.ndarray, d0: float
) -> tuple[np.ndarray, np.ndarray]:
    """Counted healthy and faulty samples from each decision to the robot's next one."""
    healthy = np.zeros(len(k))
    faulty = np.zeros(len(k))
    for j in np.unique(robot):
        idx = np.flatnonzero(robot == j)
        idx = idx[np.argsort(k[idx])]
        ks = data.sample_k[j]
        d = sev[data.rows[ks, j]]  # [n_samples] d_true of the robot's samples
        pos = np.searchsorted(ks, k[idx])  # sample position of each decision
        ends = np.r_[pos[1:], len(ks)]
        h = np.r_[0, np.cumsum(d > d0)]
        f = np.r_[0, np.cumsum(d <= d0)]
        healthy[idx] = h[ends] - h[pos]
        faulty[idx] = f[ends] - f[pos]
    return healthy, faulty


class WindowDetector:
    """Shared body of the window baselines (module docstring); subclasses add the scores.

    Subclasses set ``name``, ``needs_training``, ``Params`` and implement
    `block_features`, `window_scores` and (when they learn) `_fit_channel`.
    """

    name: ClassVar[str] = ""
    needs_training: ClassVar[bool] = True
    supervised: ClassVar[bool] = False
    Params: ClassVar[type]

    def __init__(self, params: Any = None, config: ModelConfig | None = None) -> None:
        self.params = params if params is not None else self.Params()
        if not isinstance(self.params, self.Params):
            msg = f"{self.name}: params must be {self.Params.__name__}"
            raise ConfigError(msg)
        self.config = config or ModelConfig()
        self.thresholds_: dict[str, float] = {}
        self.dims_: dict[str, tuple[str, ...]] = {}
        self.training_: dict[str, Any] = {}

    # -- hooks ------------------------------------------------------------------
    def block_features(self, channel: str, dims: tuple[str, ...]) -> BlockFeatures:
        """Features of a block of normalised samples [n, l, dims] -> [n, F]."""
        raise NotImplementedError

    def window_scores(self, channel: str, window: SwarmWindow) -> np.ndarray:
        """[robot] score of each robot of the window (NaN where it cannot decide)."""
        raise NotImplementedError

    #: Whether the score of a robot reads only its own blocks (`block_scores`, computed
    #: once for every block; `window_scores` then aggregates them) or the swarm's.
    per_block: ClassVar[bool] = False

    def block_scores(self, channel: str, feats: np.ndarray) -> np.ndarray:
        """[n, F] block features -> [n] block scores (per-block detectors)."""
        raise NotImplementedError

    def _fit_channel(
        self, channel: str, blocks: np.ndarray, d_true: np.ndarray, runs: np.ndarray
    ) -> None:
        """Learn the channel's state from training blocks (features, d_true at the block's
        last sample, training run index of each block)."""

    def _healthy_blocks(self, channel: str, blocks: np.ndarray, d_true: np.ndarray) -> np.ndarray:
        """The training blocks above d0 (every block when no ground truth is known).

        Raises:
            ModelError: fewer than 2 such blocks.
        """
        known = np.isfinite(d_true)
        x = blocks[d_true > self.params.d0] if known.any() else blocks
        if len(x) < 2:
            msg = f"{self.name}: the training runs have {len(x)} healthy {channel} blocks"
            raise ModelError(msg)
        return x

    def default_threshold(self, channel: str) -> float:
        """The threshold of an untrained detector."""
        return math.inf

    # -- protocol ---------------------------------------------------------------
    @property
    def fitted(self) -> bool:
        """Whether `fit` has run (or a fitted state was loaded)."""
        return bool(self.training_)

    def describe(self) -> dict[str, Any]:
        """Name, parameters and training provenance (JSON-able), for output metadata."""
        return {
            "detector": self.name,
            "params": dataclasses.asdict(self.params),
            "thresholds": {c: _num(t) for c, t in sorted(self.thresholds_.items())},
            "training": self.training_,
        }

    def fit(self, runs: Sequence[TrainingRun]) -> Self:
        """Learn each channel's state, then its threshold at the false-positive budget.

        Raises:
            ModelError: no training runs, or none that the channels can run on.
        """
        runs = [TrainingRun(*r) for r in runs]  # (run, table) pairs too
        if not runs:
            msg = f"{self.name}: fit needs at least one training run"
            raise ModelError(msg)
        datas = [self._channel_data(r.table, DEFAULT_CHANNELS) for r in runs]
        channels = [c for c in DEFAULT_CHANNELS if all(c in d for d in datas)]
        if not channels:
            msg = f"{self.name}: no channel runs on every training run"
            raise ModelError(msg)
        self.thresholds_, self.dims_ = {}, {}
        for ch in channels:
            dims = datas[0][ch].dims
            for d in datas:
                check_dims(d[ch].dims, dims, ch)
            self.dims_[ch] = dims
            feats = self.block_features(ch, dims)
            xs, sev, who = [], [], []
            for i, (r, d) in enumerate(zip(runs, datas, strict=True)):
                x, _, last = block_samples(d[ch], feats, self.config)
                xs.append(x)
                sev.append(truth(r.table, ch)[last])
                who.append(np.full(len(x), i, dtype=np.int64))
            self._fit_channel(ch, np.concatenate(xs), np.concatenate(sev), np.concatenate(who))
            self.thresholds_[ch] = self.tune_threshold(ch, runs, datas)
        self.training_ = {
            "runs": [r.run for r in runs],
            "fingerprint": fingerprint(runs),
            "channels": list(channels),
        }
        return self

    def tune_threshold(
        self, channel: str, runs: Sequence[TrainingRun], datas: Sequence[dict[str, ChannelData]]
    ) -> float:
        """The channel's threshold at the budget over the training runs (module docstring)."""
        decs = [self.decisions(r.table, d[channel]) for r, d in zip(runs, datas, strict=True)]
        return threshold_at_budget(decs, self.params.budget)

    def decisions(self, table: pd.DataFrame, data: ChannelData) -> Decisions:
        """Scores of every decision on one channel, with the time each is held."""
        ch = data.channel
        feats = self.block_features(ch, data.dims)
        if self.per_block:  # score every block once; windows then hold the block scores
            raw = feats
            feats = lambda b: self.block_scores(ch, raw(b))[:, None]  # noqa: E731
        robot, ks, score = [], [], []
        for win in swarm_windows(data, feats, self.config):
            s = self.window_scores(ch, win)
            for j in np.flatnonzero(win.deciding):
                robot.append(j)
                ks.append(win.k)
                score.append(s[j])
        r = np.array(robot, dtype=np.int64)
        k = np.array(ks, dtype=np.int64)
        h, f = _hold_counts(data, r, k, truth(table, ch), self.params.d0)
        return Decisions(r, k, np.array(score, dtype=np.float64), h, f, data.robots)

    def detect(
        self,
        table: pd.DataFrame,
        *,
        run: str = "run",
        channels: Sequence[str] = DEFAULT_CHANNELS,
    ) -> pd.DataFrame:
        """The detections timeline of a telemetry table (module docstring).

        Raises:
            ModelError: the detector needs training and has none, or the input lacks
                what it was fitted on.
            TelemetryError: the table breaks the telemetry contract.
        """
        if self.needs_training and not self.fitted:
            msg = f"the {self.name} detector needs training: give --train or --model"
            raise ModelError(msg)
        if not self.fitted and not self._calibrated():
            warnings.warn(
                f"the {self.name} detector is not trained: its threshold "
                f"{self.default_threshold(channels[0] if channels else 'motor'):g} is not "
                "calibrated to a false-positive budget (fit it on healthy runs)",
                ModelWarning,
                stacklevel=2,
            )
        datas = self._channel_data(table, channels, warn=True)
        comps: list[Computation] = []
        for ch, data in datas.items():
            if self.fitted:
                if ch not in self.dims_:
                    msg = f"the {self.name} model was not fitted on the {ch} channel"
                    raise ModelError(msg)
                check_dims(data.dims, self.dims_[ch], ch)
            thr = self.thresholds_.get(ch, self.default_threshold(ch))
            dec = self.decisions(table, data)
            comps.extend(_computations(data, dec, thr))
        return timeline_of(table, comps, tuple(datas), run)

    # -- helpers ----------------------------------------------------------------
    #: Set where the threshold was given explicitly (``--set threshold=X``).
    threshold_given = False

    def _calibrated(self) -> bool:
        """Whether an untrained detector's threshold was chosen by its user: given
        explicitly, or a value other than its parameters' default."""
        if self.threshold_given or not hasattr(self.params, "threshold"):
            return True
        return bool(self.params.threshold != type(self.params)().threshold)

    def _channel_data(
        self, table: pd.DataFrame, channels: Sequence[str], *, warn: bool = False
    ) -> dict[str, ChannelData]:
        validate(table)
        if len(table) == 0:
            msg = "telemetry table is empty"
            raise ModelError(msg)
        plan = plan_channels(table, channels)
        if warn:
            for note in plan.notes:
                warnings.warn(note, ModelWarning, stacklevel=3)
        return {ch: channel_data(table, plan, ch, self.config) for ch in plan.channels}

    def state_arrays(self) -> dict[str, np.ndarray]:
        """Learned arrays to store (`aapd_tools.model.detectors.store`); none by default."""
        return {}

    def load_arrays(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Restore what `state_arrays` gave."""

    def estimators(self) -> dict[str, Any]:
        """scikit-learn estimators to store with skops, by name; none by default."""
        return {}

    def load_estimators(self, estimators: Mapping[str, Any]) -> None:
        """Restore what `estimators` gave."""


def _num(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _computations(data: ChannelData, dec: Decisions, threshold: float) -> list[Computation]:
    """One `Computation` per decision: detected while score > threshold."""
    label = Diagnosis.sensor.value if data.channel == Channel.sensor else Diagnosis.undiagnosed
    out: list[Computation] = []
    prev: dict[int, bool] = {}
    for i in np.argsort(dec.k, kind="stable"):
        j = int(dec.robot[i])
        s = float(dec.score[i])
        det = bool(np.isfinite(s) and s > threshold)
        onset = det and not prev.get(j, False)
        prev[j] = det
        out.append(
            Computation(
                int(data.times[dec.k[i]]),
                data.robots[j],
                data.channel,
                det,
                onset,
                0,
                -1,
                s if det else math.nan,
                str(label) if det else None,
                (),
            )
        )
    return out


def params_json(params: Any) -> str:
    """Canonical JSON of a params dataclass."""
    return json.dumps(dataclasses.asdict(params), sort_keys=True)


__all__ += ["params_json"]

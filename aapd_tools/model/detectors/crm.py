"""`crm`: the cross-regulation model of Tarapore, Christensen & Timmis (PLOS ONE 2017).

Reimplemented from the paper ("Generic, scalable and decentralized fault detection for
robot swarms", doi 10.1371/journal.pone.0182058; the readings, checked against the
authors' code, are in docs/decisions.md, "CRM readings"): every robot observes the
others' binary behavioural feature vectors (FVs), runs the CRM's T-cell dynamics
(`crm_kernel`, the paper's parameters) on the FV distribution it senses, and votes
attack or tolerate on each robot it observes; a robot is faulty when more observers
attack it than tolerate it (the paper's decision). Rare FVs are attacked, FVs most of
the swarm shares are tolerated.

Our FVs (6 bits, as the paper's: two quantities at several time scales, each bit "the
quantity is beyond a threshold over the last τ seconds"), from the channel's telemetry
only, over the last 1 s and 5 s (motor) or 1, 2.5 and 5 s (sensor) of each 5 s block:

- motor: mean v_n low (2 bits), mean ΔP_n high (2), mean turning |ω_n − 0.5| high (2);
- sensor: share of samples in asymmetric contact (γ < r_max) high (3), mean γ_n low (3).

"Low" and "high" are the (1 − q) and q quantiles of healthy training blocks (d_true
> d0), with q the least extreme of ``quantiles`` whose training Ψ_F ≤ ``budget`` (the
paper's thresholds were set for its e-pucks; ours are set on training runs, as every
baseline's are). A decision at AAPD's computation time presents the 10 blocks of W:
each other robot contributes 1/10 robot to the FV of each of its blocks; an observer
votes attack on a robot when more than half of that robot's blocks carry attacked FVs
(the paper's decision filter with threshold 0.5). T-cell populations persist from
decision to decision of a run, per observer. The score is the share of observers
voting attack; detected when it exceeds one half.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.errors import ConfigError
from aapd_tools.model.detectors.base import (
    Decisions,
    TrainingRun,
    WindowDetector,
    check_fraction,
    threshold_at_budget,
)
from aapd_tools.model.detectors.crm_kernel import crm_decide, neighbours
from aapd_tools.model.detectors.windows import BlockFeatures, ChannelData, SwarmWindow
from aapd_tools.vocab import Channel

__all__ = ["CrmDetector", "CrmParams", "crm_statistics"]

#: Sub-windows of a 5 s block (samples at its end) per channel.
_SPANS = {Channel.motor.value: (6, 30), Channel.sensor.value: (6, 15, 30)}
#: Per statistic: +1 when "beyond" is above the healthy q quantile, −1 below 1 − q.
_SIDES = {
    Channel.motor.value: (-1, -1, +1, +1, +1, +1),  # v low ×2, ΔP high ×2, turn high ×2
    Channel.sensor.value: (+1, +1, +1, -1, -1, -1),  # contact high ×3, γ low ×3
}
_CONTACT = 0.999


def crm_statistics(channel: str, dims: tuple[str, ...]) -> BlockFeatures:
    """The six statistics behind a block's FV bits (module docstring), [n, l, dims] -> [n, 6]."""
    spans = _SPANS[channel]
    if channel == Channel.sensor:

        def sensor(b: np.ndarray) -> np.ndarray:
            g = b[:, :, 0]
            c = [(g[:, -s:] < _CONTACT).mean(1) for s in spans]
            m = [g[:, -s:].mean(1) for s in spans]
            return np.stack(c + m, axis=1)

        return sensor
    iv, iw = dims.index("v"), dims.index("omega")
    ip = dims.index("power") if "power" in dims else -1

    def motor(b: np.ndarray) -> np.ndarray:
        v = [b[:, -s:, iv].mean(1) for s in spans]
        p = [b[:, -s:, ip].mean(1) if ip >= 0 else np.zeros(len(b)) for s in spans]
        w = [np.abs(b[:, -s:, iw] - 0.5).mean(1) for s in spans]
        return np.stack(v + p + w, axis=1)

    return motor


@dataclass(frozen=True)
class CrmParams:
    """The CRM's parameters (the paper's values) and the FV thresholds' search.

    Attributes:
        seed_cells: E and R cells added to a presented FV's clonotype per decision (10).
        apc_scale: APC density per robot sensing an FV (2·10⁻³, linear).
        sites: binding sites per APC (3).
        k_pe, k_de, k_pr, k_dr: proliferation and death rates of effector and
            regulatory cells (10⁻³, 10⁻⁶, 0.7·10⁻³, 10⁻⁶).
        t_int: integration time per decision (5·10⁷).
        err, h_max, h_min, conv: integrator tolerance (10⁻²), step bounds (5·10⁵,
            10⁻⁶) and convergence (10⁻⁷ per cent per step).
        quantiles: candidate q of the FV thresholds (module docstring).
        budget: training Ψ_F the chosen q allows (AAPD's 0.01).
        d0: healthy when d_true > d0.
    """

    seed_cells: float = 10.0
    apc_scale: float = 2e-3
    sites: float = 3.0
    k_pe: float = 1e-3
    k_de: float = 1e-6
    k_pr: float = 0.7e-3
    k_dr: float = 1e-6
    t_int: float = 5e7
    err: float = 1e-2
    h_max: float = 5e5
    h_min: float = 1e-6
    conv: float = 1e-7
    quantiles: tuple[float, ...] = field(default=(0.9, 0.95, 0.98, 0.99, 0.995, 0.999))
    budget: float = 0.01
    d0: float = 0.75

    def __post_init__(self) -> None:
        for name in ("seed_cells", "apc_scale", "sites", "k_pe", "k_de", "k_pr", "k_dr",
                     "t_int", "err", "h_max", "h_min", "conv"):  # fmt: skip
            check_fraction(name, getattr(self, name), low=1e-300, high=1e300)
        qs = tuple(float(q) for q in self.quantiles)
        if not qs or any(not (0.5 < q < 1.0) for q in qs):
            msg = f"quantiles must be numbers in (0.5, 1), got {self.quantiles!r}"
            raise ConfigError(msg)
        object.__setattr__(self, "quantiles", tuple(sorted(qs)))
        check_fraction("budget", self.budget)
        check_fraction("d0", self.d0)

    def kernel(self) -> np.ndarray:
        """The kernel's parameter vector (`crm_kernel.crm_decide`)."""
        return np.array([self.sites, self.k_pe, self.k_de, self.k_pr, self.k_dr, self.t_int,
                         self.err, self.h_max, self.h_min, self.conv, 1e-3])  # fmt: skip


class CrmDetector(WindowDetector):
    """The cross-regulation model (module docstring)."""

    name = "crm"
    needs_training = True
    Params = CrmParams

    def __init__(self, params: Any = None, config: Any = None) -> None:
        super().__init__(params, config)
        self.cuts_: dict[str, np.ndarray] = {}  # [6] threshold of each bit
        self.quantile_: dict[str, float] = {}
        self._healthy: dict[str, np.ndarray] = {}
        self._state: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._nbr = neighbours(6)

    def block_features(self, channel: str, dims: tuple[str, ...]) -> BlockFeatures:
        return crm_statistics(channel, dims)

    def _fit_channel(
        self, channel: str, blocks: np.ndarray, d_true: np.ndarray, runs: np.ndarray
    ) -> None:
        x = self._healthy_blocks(channel, blocks, d_true)
        self._healthy[channel] = x

    def _cuts(self, channel: str, q: float) -> np.ndarray:
        sides = np.array(_SIDES[channel])
        x = self._healthy[channel]
        hi, lo = np.quantile(x, q, axis=0), np.quantile(x, 1.0 - q, axis=0)
        return np.where(sides > 0, hi, lo)

    def tune_threshold(
        self, channel: str, runs: Sequence[TrainingRun], datas: Sequence[dict[str, ChannelData]]
    ) -> float:
        """The least extreme q whose training Ψ_F ≤ budget (the most extreme if none)."""
        best = self.params.quantiles[-1]
        for q in self.params.quantiles:
            self.cuts_[channel] = self._cuts(channel, q)
            decs = [self.decisions(r.table, d[channel]) for r, d in zip(runs, datas, strict=True)]
            if threshold_at_budget(decs, self.params.budget) <= 0.5:
                best = q
                break
        self.quantile_[channel] = best
        self.cuts_[channel] = self._cuts(channel, best)
        self._healthy.pop(channel, None)
        return 0.5

    def decisions(self, table: pd.DataFrame, data: ChannelData) -> Decisions:
        n = len(data.robots)
        k = 1 << 6
        self._state[data.channel] = (np.zeros((n, k)), np.zeros((n, k)))  # a fresh run
        return super().decisions(table, data)

    def window_scores(self, channel: str, window: SwarmWindow) -> np.ndarray:
        cuts = self.cuts_[channel]
        sides = np.array(_SIDES[channel])
        x = window.feats  # [robot, blocks, 6]
        n, nb = x.shape[0], x.shape[1]
        out = np.full(n, np.nan)
        full = window.full
        if full.sum() < 2:
            return out
        bits = np.where(sides > 0, x > cuts, x < cuts)  # [robot, blocks, 6]
        fv = (bits * (1 << np.arange(6))).sum(axis=2).astype(np.int64)  # [robot, blocks]
        counts = np.zeros((n, 1 << 6))  # FV distribution each robot would present
        for j in np.flatnonzero(full):
            np.add.at(counts[j], fv[j], 1.0 / nb)
        total = counts.sum(axis=0)
        apc = (total[None, :] - counts) * self.params.apc_scale  # others' FVs per observer
        apc[~full] = 0.0
        e, r = self._state[channel]
        attack = crm_decide(e, r, apc, self._nbr, self.params.seed_cells, self.params.kernel())
        obs = np.flatnonzero(full)
        for j in np.flatnonzero(window.deciding & full):
            voters = obs[obs != j]
            att = attack[voters][:, fv[j]].mean(axis=1) > 0.5  # [voters]
            out[j] = att.mean()
        return out

    def state_arrays(self) -> dict[str, np.ndarray]:
        out = {f"cuts_{c}": v for c, v in self.cuts_.items()}
        out |= {f"quantile_{c}": np.array([q]) for c, q in self.quantile_.items()}
        return out

    def load_arrays(self, arrays: Mapping[str, np.ndarray]) -> None:
        for key, v in arrays.items():
            if key.startswith("cuts_"):
                self.cuts_[key.removeprefix("cuts_")] = np.asarray(v, dtype=np.float64)
            elif key.startswith("quantile_"):
                self.quantile_[key.removeprefix("quantile_")] = float(np.asarray(v)[0])

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        out["quantile"] = dict(sorted(self.quantile_.items()))
        return out

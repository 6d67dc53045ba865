"""`crm`: the cross-regulation model of Tarapore, Christensen & Timmis (PLOS ONE 2017).

Reimplemented from the paper ("Generic, scalable and decentralized fault detection for
robot swarms", doi 10.1371/journal.pone.0182058) as its authors' code computes it (the
readings, each with the authors' repository, commit and function, are in
docs/decisions.md, "CRM readings"): every robot observes the others' binary behavioural
feature vectors (FVs), runs the CRM's T-cell dynamics (`crm_kernel`: the authors'
parameters, an affinity exp(−HD/0.9) between every clonotype and every FV) on the FV
distribution it senses, and decides attack, tolerate or don't know (counted as tolerate,
as the authors' controller does) on each FV; a robot is faulty when more observers
attack it than tolerate it (the paper's decision). Rare FVs are attacked, FVs most of
the swarm shares (or near neighbours of them) are tolerated.

Our FVs (6 bits, as the paper's: two quantities at several time scales, each bit "the
quantity is beyond a threshold over the last τ seconds"), from the channel's telemetry
only, over the last 1 s and 5 s (motor) or 1, 2.5 and 5 s (sensor) of each 5 s block:

- motor: mean v_n low (2 bits), mean ΔP_n high (2), mean turning |ω_n − 0.5| high (2);
- sensor: share of samples in asymmetric contact (γ < r_max) high (3), mean γ_n low (3).

"Low" and "high" are the (1 − q) and q quantiles of healthy training blocks (d_true
> d0), with q the least extreme of ``quantiles`` whose training Ψ_F ≤ ``budget`` (the
paper's thresholds were set for its e-pucks; ours are set on training runs, as every
baseline's are). A decision at AAPD's computation time reads the 10 blocks of W: by
default (our adaptation, ``filter_before_vote = false``) one run presents the ten blocks
at once, each other robot as 1/10 robot per block, and the vote is attack when more than
half of the robot's blocks carry attacked FVs; with ``filter_before_vote = true`` (the
authors' controller's filter over successive CRM runs, carried to our clock, a labelled
option) the CRM runs once per block, each other robot a whole robot showing that block's
FV, and an observer votes attack on a robot when more than half of the ten runs attacked
its FV (docs/decisions.md, "CRM decision filter": held-out Ψ_F over the budget in 7 of
19 cells with it). T-cell
populations persist from run to run of a recording, per observer. The score is the
share of observers voting attack; detected when it exceeds one half.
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
from aapd_tools.model.detectors.crm_kernel import ATTACK, DONT_KNOW, TOLERATE, affinity, crm_decide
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
    """The CRM's parameters (the authors' values) and the FV thresholds' search.

    Attributes:
        seed_cells: E and R cells added to a presented FV's clonotype per CRM run (10).
        apc_scale: APC density per robot sensing an FV (2·10⁻³, linear).
        sites: binding sites per APC (3).
        k_pe, k_de, k_pr, k_dr: proliferation and death rates of effector and
            regulatory cells (10⁻³, 10⁻⁶, 0.7·10⁻³, 10⁻⁶).
        cross_affinity: k of the affinity exp(−(1/k)·HD/6), for every Hamming
            distance (0.15).
        t_int: integration time per CRM run (5·10⁷).
        err, h_max, h_min: integrator tolerance (10⁻²) and step bounds (5·10⁵, 10⁻⁶).
        stop: the run stops when the population with the largest absolute increment
            of a step moves by ≤ ``stop`` per cent (10⁻³, i.e. 0.001 %).
        dead: a clonotype with E + R ≤ ``dead`` dies (10⁻³).
        dont_know: an FV is neither attacked nor tolerated ("don't know", counted as
            tolerated) when E_w + R_w or |E_w − R_w| ≤ ``dont_know`` (10⁻³).
        filter_before_vote: False (default; our adaptation): one run presents the
            ten blocks, each other robot as 1/10 robot per block; True (a labelled
            option: the authors' controller's filter, on in their code): ten
            successive CRM runs per decision, one per 5 s block of W, each other robot
            a whole robot showing that block's FV. Either way an observer votes
            attack when more than half of the robot's blocks (runs) attacked its FV.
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
    cross_affinity: float = 0.15
    t_int: float = 5e7
    err: float = 1e-2
    h_max: float = 5e5
    h_min: float = 1e-6
    stop: float = 1e-3
    dead: float = 1e-3
    dont_know: float = 1e-3
    filter_before_vote: bool = False
    quantiles: tuple[float, ...] = field(default=(0.9, 0.95, 0.98, 0.99, 0.995, 0.999))
    budget: float = 0.01
    d0: float = 0.75

    def __post_init__(self) -> None:
        for name in ("seed_cells", "apc_scale", "sites", "k_pe", "k_de", "k_pr", "k_dr",
                     "cross_affinity", "t_int", "err", "h_max", "h_min", "stop", "dead",
                     "dont_know"):  # fmt: skip
            check_fraction(name, getattr(self, name), low=1e-300, high=1e300)
        if not isinstance(self.filter_before_vote, bool):
            msg = f"filter_before_vote must be true or false, got {self.filter_before_vote!r}"
            raise ConfigError(msg)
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
                         self.err, self.h_max, self.h_min, self.stop, self.dead,
                         self.dont_know])  # fmt: skip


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
        #: FV decisions of the last run scored, per channel: attack, tolerate, don't know.
        self.fv_states_: dict[str, dict[str, int]] = {}
        self._aff = affinity(6, self.params.cross_affinity)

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
        self.start_run(data.channel, len(data.robots))
        return super().decisions(table, data)

    def start_run(self, channel: str, n_robots: int) -> None:
        """A fresh run: no T cells in any observer, no FV decisions counted."""
        k = 1 << 6
        self._state[channel] = (np.zeros((n_robots, k)), np.zeros((n_robots, k)))
        self.fv_states_[channel] = {"attack": 0, "tolerate": 0, "dont_know": 0}

    def _run(self, channel: str, apc: np.ndarray) -> np.ndarray:
        """One CRM run of every observer (rows of apc): [observer, 64] FV states."""
        e, r = self._state[channel]
        p = self.params
        states = crm_decide(e, r, apc, self._aff, p.seed_cells, p.kernel())
        tally = self.fv_states_[channel]
        tally["attack"] += int((states == ATTACK).sum())
        tally["tolerate"] += int((states == TOLERATE).sum())
        tally["dont_know"] += int((states == DONT_KNOW).sum())
        return states == ATTACK  # don't know counts as tolerate (the authors' controller)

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
        obs = np.flatnonzero(full)
        if self.params.filter_before_vote:  # ten runs, block b of every robot in run b
            hits = np.zeros((n, n))  # [observer, observed] runs that attacked its FV
            for b in range(nb):
                counts = np.zeros((n, 1 << 6))
                counts[obs, fv[obs, b]] = 1.0
                apc = (counts.sum(axis=0)[None, :] - counts) * self.params.apc_scale
                apc[~full] = 0.0
                attack = self._run(channel, apc)
                hits += attack[:, fv[:, b]]
            frac = hits / nb
        else:  # one run, each robot as 1/10 robot per block (our adaptation)
            counts = np.zeros((n, 1 << 6))  # FV distribution each robot would present
            for j in obs:
                np.add.at(counts[j], fv[j], 1.0 / nb)
            apc = (counts.sum(axis=0)[None, :] - counts) * self.params.apc_scale
            apc[~full] = 0.0
            attack = self._run(channel, apc)
            frac = attack[:, fv].mean(axis=2)  # [observer, observed]
        for j in np.flatnonzero(window.deciding & full):
            voters = obs[obs != j]
            out[j] = (frac[voters, j] > 0.5).mean()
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

"""One replicate simulated once, detected offline with several configs (the `beyond` rows).

`SharedRun` describes one replicate of one scenario cell and a tuple of `Pass` (a row
label, its `ModelConfig`, the Y of its order); `run_shared` simulates the replicate once
(the same scenario, overrides, seed and replicate index as the paper experiments' own
tasks, so the same telemetry) and runs every pass on it. Per pass its result holds the
metrics rows, onsets and earliness-limit profile (as `run_task`'s) and ``severity``:
(d_est, d_true) at every true-positive onset, for Spearman's ρ pooled over replicates.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import run_detection
from aapd_tools.model.metrics import MetricsConfig, compute_metrics, rows_json
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.reproduce.cache import code_fingerprint, digest
from aapd_tools.reproduce.tasks import ONSET_KEEP, repertoire_digest, simulate_replicate

__all__ = ["Pass", "SharedRun", "run_shared", "severity_pairs"]


@dataclass(frozen=True)
class Pass:
    """One offline detection pass: row label, config, Y (None: order 0)."""

    label: str
    config: ModelConfig
    repertoire: Repertoire | None = None

    def key(self) -> list[Any]:
        """What fixes the pass's output on a given telemetry."""
        return [self.label, self.config.config_hash(), repertoire_digest(self.repertoire)]


@dataclass(frozen=True)
class SharedRun:
    """One replicate of one cell, every pass on it (module docstring).

    Attributes:
        cell: cell label (runs are named ``cell/r<k>``).
        scenario: simulator scenario; ``overrides`` its ``--set`` values.
        seed: run seed; ``replicate`` the replicate index.
        channels: channels detected.
        passes: the passes.
    """

    cell: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    replicate: int
    channels: tuple[str, ...]
    passes: tuple[Pass, ...] = field(default=())

    @property
    def run(self) -> str:
        """Run id of this replicate."""
        return f"{self.cell}/r{self.replicate}"

    def key(self) -> str:
        """Cache key: the replicate, the channels, every pass, the code."""
        return digest(
            ["beyond-shared", self.scenario, sorted(self.overrides), self.seed, self.replicate,
             list(self.channels), [p.key() for p in self.passes], code_fingerprint()]
        )  # fmt: skip


def severity_pairs(timeline: Any, d0: float = MetricsConfig().d0) -> list[list[Any]]:
    """[channel, d_est, d_true] at every true-positive onset with a finite d_est."""
    on = timeline[timeline["onset"].to_numpy(dtype=bool)]
    d_true = on["d_true"].to_numpy(dtype=np.float64, na_value=np.nan)
    d_est = on["d_est"].to_numpy(dtype=np.float64, na_value=np.nan)
    keep = np.isfinite(d_true) & np.isfinite(d_est) & (d_true <= d0)
    chans = on["channel"].astype(str).to_numpy()
    return [[str(c), float(e), float(t)]
            for c, e, t in zip(chans[keep], d_est[keep], d_true[keep], strict=True)]  # fmt: skip


def run_shared(task: SharedRun) -> dict[str, Any]:
    """Simulate the replicate, run every pass, measure (module docstring)."""
    sim = simulate_replicate(task)
    out: dict[str, Any] = {"run": task.run, "by": {}}
    for p in task.passes:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)
            det = run_detection(sim.telemetry, p.config, p.repertoire, task.channels, task.run)
        m = compute_metrics(det.timeline)
        ons = m.onsets[[c for c in ONSET_KEEP if c in m.onsets.columns]]
        out["by"][p.label] = {
            "rows": rows_json(m.rows),
            "onsets": rows_json(ons),
            "limit": rows_json(m.limit),
            "severity": severity_pairs(det.timeline),
        }
    return out

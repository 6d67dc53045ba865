"""The detector comparison's tasks: fit every detector on training seeds, run all on each replicate.

`FitJob` simulates the training runs (the paper's ``training`` scenario, on seeds that
no evaluation task uses: `TRAIN_SEED_OFFSET`) and fits one detector on them, in a
worker. `CompareTask` simulates one evaluation replicate and runs every fitted
detector on it; its result holds, per detector, the metrics rows and onsets
(`aapd_tools.model.metrics`) and the CPU seconds of its detection pass
(``time.process_time``, one BLAS/OpenMP thread, so the figure is the detector's own
work), plus the simulator's. Cached by everything that fixes it, the fitted models
included (their training fingerprint and learned thresholds).
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

from aapd_tools.model.config import ModelWarning
from aapd_tools.model.detectors import TrainingRun, make_detector
from aapd_tools.model.metrics import compute_metrics, rows_json
from aapd_tools.model.profiles import profile_config
from aapd_tools.reproduce.cache import code_fingerprint, digest
from aapd_tools.reproduce.tasks import ONSET_KEEP, repertoire_digest, simulate_replicate
from aapd_tools.sim import simulate

__all__ = [
    "TRAIN_SCENARIO",
    "TRAIN_SEED_OFFSET",
    "CompareTask",
    "FitJob",
    "detector_key",
    "fit_job",
    "run_compare_task",
]

#: The training runs' scenario: the paper's training set (R1 degrades, others healthy).
TRAIN_SCENARIO = "training"
#: Added to the run seed for the training runs: no evaluation replicate shares a seed.
TRAIN_SEED_OFFSET = 50_000


def _single_thread() -> Any:
    from threadpoolctl import threadpool_limits

    return threadpool_limits(1)


@dataclass(frozen=True)
class FitJob:
    """Fit one detector on the training runs (module docstring).

    Attributes:
        name: the row's name in every output (``aapd-tuned``: the profile carried).
        seed, replicates, duration_s: the training runs.
        params: the detector's parameters.
        detector: the registry name (`make_detector`; default ``name``).
        profile: the model config's profile (`aapd_tools.model.profiles`).
        fit: False: used as made, unfitted (AAPD at order 0); no training run simulated.
    """

    name: str
    seed: int
    replicates: int
    duration_s: float
    params: tuple[tuple[str, Any], ...] = ()
    detector: str = ""
    profile: str = "paper"
    fit: bool = True

    def train_seed(self) -> int:
        """The seed of the training runs."""
        return self.seed + TRAIN_SEED_OFFSET


def fit_job(job: FitJob) -> tuple[Any, float]:
    """The fitted detector and the CPU seconds of its fit (simulation excluded)."""
    det = make_detector(job.detector or job.name, dict(job.params), profile_config(job.profile))
    if not job.fit:
        return det, 0.0
    sims = simulate(
        TRAIN_SCENARIO,
        seed=job.train_seed(),
        replicates=job.replicates,
        overrides={"duration_s": job.duration_s},
    )
    runs = [TrainingRun(f"train/r{k}", s.telemetry) for k, s in enumerate(sims)]
    with _single_thread(), warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        t0 = time.process_time()
        det.fit(runs)
        cpu = time.process_time() - t0
    det.training_ = {**det.training_, "seed": job.train_seed(), "scenario": TRAIN_SCENARIO}
    return det, cpu


def detector_key(det: Any) -> str:
    """What fixes a fitted detector's output: its description, its model config (a
    profile's rows differ there only) and, for AAPD, its Y."""
    rep = getattr(det, "repertoire_", None)
    cfg = getattr(det, "config", None)
    return digest([json.dumps(det.describe(), sort_keys=True, default=str),
                   repertoire_digest(rep),
                   cfg.config_hash() if cfg is not None else None])  # fmt: skip


@dataclass(frozen=True)
class CompareTask:
    """One evaluation replicate of one scenario cell, every detector on it.

    Attributes:
        cell: cell label (runs are named ``cell/r<k>``).
        scenario: simulator scenario; ``overrides`` its ``--set`` values.
        seed: run seed (the evaluation seed, never a training one).
        replicate: replicate index.
        channels: channels the detectors run.
        detectors: (name, fitted detector) pairs.
    """

    cell: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    replicate: int
    channels: tuple[str, ...]
    detectors: tuple[tuple[str, Any], ...] = field(default=())

    @property
    def run(self) -> str:
        """Run id of this replicate."""
        return f"{self.cell}/r{self.replicate}"

    def key(self) -> str:
        """Cache key: the replicate, the channels and every detector's key."""
        return digest(
            [self.scenario, sorted(self.overrides), self.seed, self.replicate,
             list(self.channels), [(n, detector_key(d)) for n, d in self.detectors],
             code_fingerprint()]
        )  # fmt: skip


def run_compare_task(task: CompareTask) -> dict[str, Any]:
    """Simulate the replicate, run every detector, measure (module docstring)."""
    t0 = time.process_time()
    sim = simulate_replicate(task)
    out: dict[str, Any] = {"run": task.run, "sim_cpu_s": time.process_time() - t0, "by": {}}
    table = sim.telemetry
    with _single_thread(), warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        for name, det in task.detectors:
            t0 = time.process_time()
            timeline = det.detect(table, run=task.run, channels=task.channels)
            cpu = time.process_time() - t0
            m = compute_metrics(timeline)
            ons = m.onsets[[c for c in ONSET_KEEP if c in m.onsets.columns]]
            out["by"][name] = {"rows": rows_json(m.rows), "onsets": rows_json(ons), "cpu_s": cpu}
    return out

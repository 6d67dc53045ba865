"""The study of `aapd tune`: seeded TPE over `KNOBS`, a journal file, held-out scoring.

- Optuna's TPE sampler, seeded; the study lives in a journal file (``OUT/journal.log``,
  Optuna's `JournalStorage`), so a tune that is interrupted resumes where it stopped:
  ``--trials N`` is the total, finished trials are kept (a resumed run samples from a
  fresh seeded sampler over the kept history, so it is not bit-identical to an
  uninterrupted one).
- Trial 0 is the paper's parameters (enqueued), so the best is never worse than the
  paper on the training seeds.
- Objectives (`OBJECTIVES`), each per channel and summed over motor and sensor:
  ``delta`` (default) maximises median δ_TP subject to pooled Ψ_F ≤ 0.01 and median
  Ψ_T ≥ 0.8 (``min_psi_t``, `aapd tune --min-psi-t`); ``fbeta`` pooled F_β subject to
  Ψ_F ≤ 0.01; ``latency`` minimises median latency (s) subject to Ψ_F ≤ 0.01. A
  constraint is a penalty (100 per unit of Ψ_F over budget, 2 per unit of Ψ_T short),
  so TPE still learns from infeasible trials;
  a trial is *feasible* when every constraint holds on every channel and the best
  trial is the best feasible one (the best penalised one when none is feasible).
- Only the training `SeedSet` is read by trials; the winner and the paper's parameters
  are then scored once on the held-out one (`evaluate`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aapd_tools.errors import ConfigError
from aapd_tools.execute import Executor
from aapd_tools.model.config import ModelConfig
from aapd_tools.tune.space import KNOBS, config_from, paper_params
from aapd_tools.tune.trial import CHANNELS, SeedSet, TrialJob, run_job, score_results
from aapd_tools.vocab import Objective, choices

__all__ = ["OBJECTIVES", "check_study", "evaluate", "objective_value", "run_study"]

OBJECTIVES = choices(Objective)
PSI_F_BUDGET = 0.01
PSI_T_FLOOR = 0.8
STUDY = "aapd-tune"


def objective_value(
    scores: dict[str, dict[str, float]], objective: str, min_psi_t: float = PSI_T_FLOOR
) -> tuple[float, bool]:
    """(value to maximise, feasible) of per-channel scores (module docstring); ``min_psi_t``
    is the delta objective's Ψ_T floor."""
    value, feasible = 0.0, True
    for ch in CHANNELS:
        s = scores.get(ch)
        if s is None:
            continue
        psi_f = s["psi_f"] if math.isfinite(s["psi_f"]) else 0.0
        psi_t = s["psi_t"] if math.isfinite(s["psi_t"]) else 0.0
        pen = 100.0 * max(0.0, psi_f - PSI_F_BUDGET)
        feasible &= psi_f <= PSI_F_BUDGET
        if objective == "delta":
            pen += 2.0 * max(0.0, min_psi_t - psi_t)
            feasible &= psi_t >= min_psi_t
            gain = s["delta_tp"] if math.isfinite(s["delta_tp"]) else 0.0
        elif objective == "fbeta":
            gain = s["fbeta"] if math.isfinite(s["fbeta"]) else 0.0
        else:
            lat = s["latency_s"] if math.isfinite(s["latency_s"]) else 900.0
            gain = -lat / 100.0
        value += gain - pen
    return value, bool(feasible)


def _jobs(config: ModelConfig, seeds: SeedSet, folder: Path) -> list[TrialJob]:
    return [
        TrialJob(config, ch, seeds, k, str(folder))
        for ch in CHANNELS
        for k in range(seeds.replicates)
    ]


def scores_of(
    config: ModelConfig, seeds: SeedSet, folder: Path, executor: Executor
) -> dict[str, dict[str, float]]:
    """Per-channel scores of ``config`` on a seed set (jobs on the executor)."""
    jobs = _jobs(config, seeds, folder)
    results: list[dict[str, Any]] = [{}] * len(jobs)
    for i, res in executor.map_unordered(run_job, jobs):
        results[i] = res
    return score_results(results)


def check_study(
    *, trials: int, train: SeedSet, held_out: SeedSet, objective: str,
    min_psi_t: float = PSI_T_FLOOR,
) -> None:  # fmt: skip
    """Refuse a study that cannot run, before any work (`run_study`'s Raises)."""
    if not 0.0 <= min_psi_t <= 1.0:
        msg = f"--min-psi-t must be in [0, 1], got {min_psi_t}"
        raise ConfigError(msg)
    if objective not in OBJECTIVES:
        msg = f"unknown objective {objective!r} (choose from {', '.join(OBJECTIVES)})"
        raise ConfigError(msg)
    if trials < 1:
        msg = f"--trials must be >= 1, got {trials}"
        raise ConfigError(msg)
    if train.seed == held_out.seed:
        msg = f"training and held-out seeds must differ (both {train.seed})"
        raise ConfigError(msg)
    if train.replicates < 1 or held_out.replicates < 1:
        msg = "a tune needs at least one training and one held-out replicate per channel"
        raise ConfigError(msg)


def run_study(
    *,
    out: Path,
    trials: int,
    train: SeedSet,
    held_out: SeedSet,
    executor: Executor,
    objective: str = "delta",
    seed: int = 0,
    advance: Callable[[int, float, bool], None] | None = None,
    min_psi_t: float = PSI_T_FLOOR,
):
    """Run (or resume) the study to ``trials`` finished trials; returns the Optuna study.

    Raises:
        ConfigError: an unknown objective, trials < 1, a Ψ_T floor outside [0, 1], or a
            training seed set that overlaps the held-out one.
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    check_study(trials=trials, train=train, held_out=held_out, objective=objective,
                min_psi_t=min_psi_t)  # fmt: skip
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    storage = JournalStorage(JournalFileBackend(str(out / "journal.log")))
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(8, max(1, trials // 3)))
    study = optuna.create_study(study_name=STUDY, storage=storage, sampler=sampler,
                                direction="maximize", load_if_exists=True)  # fmt: skip
    meta = {"objective": objective, "train_seed": train.seed, "train_replicates": train.replicates,
            "knobs": [k.name for k in KNOBS]}  # fmt: skip
    if objective == "delta" and min_psi_t != PSI_T_FLOOR:  # (older journals have no floor)
        meta["min_psi_t"] = min_psi_t
    old = study.user_attrs.get("setup")
    if old is not None and old != meta:
        msg = f"{out / 'journal.log'} holds a tune with other settings ({old}); use another --out"
        raise ConfigError(msg)
    study.set_user_attr("setup", meta)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not study.trials:
        study.enqueue_trial(paper_params())
    folder = out / "telemetry"

    def fn(trial: optuna.Trial) -> float:
        params = {k.name: trial.suggest_float(k.name, k.low, k.high, step=k.step) for k in KNOBS}
        scores = scores_of(config_from(params), train, folder, executor)
        value, feasible = objective_value(scores, objective, min_psi_t)
        trial.set_user_attr("scores", scores)
        trial.set_user_attr("feasible", feasible)
        if advance:
            advance(trial.number, value, feasible)
        return value

    left = trials - len(done)
    if left > 0:
        study.optimize(fn, n_trials=left, catch=())
    return study


def best_trial(study):
    """The best feasible finished trial (else the best penalised one)."""
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    feas = [t for t in done if t.user_attrs.get("feasible")]
    pool = feas or done
    return max(pool, key=lambda t: (t.value, -t.number))


def evaluate(
    params: dict[str, float], held_out: SeedSet, out: Path, executor: Executor
) -> dict[str, dict[str, float]]:
    """Scores of a parameter set on the held-out seeds (after the study only)."""
    return scores_of(config_from(params), held_out, out / "telemetry", executor)


__all__ += ["best_trial", "scores_of"]

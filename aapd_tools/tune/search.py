"""The study of `aapd tune`: seeded TPE over `KNOBS`, a journal file, held-out scoring.

- Optuna's TPE sampler, seeded; the study lives in a journal file (``OUT/journal.log``,
  Optuna's `JournalStorage`), so a tune that is interrupted resumes where it stopped:
  ``--trials N`` is the total, finished trials are kept (a resumed run samples from a
  fresh seeded sampler over the kept history, so it is not bit-identical to an
  uninterrupted one). An interrupted trial is recorded as failed and the enqueued
  trials (the paper's, the start point) are enqueued again until they have finished; a
  journal cut inside a line (the process killed while writing) loses that line only
  (`repair_journal`; docs/decisions.md, "Interrupts").
- Trial 0 is the paper's parameters (enqueued), so the best is never worse than the
  paper on the training seeds. With a start point (``aapd tune --from CONFIG``, e.g. a
  profile to refine) trial 1 is that config, so the best is never worse than it either,
  and TPE's good set holds it from the start; the config's settings no knob sets
  (``fixed``, `aapd_tools.tune.space.start_of`) are kept in every trial (the paper's
  trial 0 too). A tune of one channel enqueues the paper's and the start point's values
  of that channel's knobs.
- Objectives (`OBJECTIVES`), each per channel and summed over motor and sensor:
  ``delta`` (default) maximises median δ_TP subject to pooled Ψ_F ≤ 0.01 and median
  Ψ_T ≥ 0.8 (``min_psi_t``, `aapd tune --min-psi-t`); ``fbeta`` pooled F_β subject to
  Ψ_F ≤ 0.01; ``latency`` minimises median latency (s) subject to Ψ_F ≤ 0.01. A
  constraint is a penalty (100 per unit of Ψ_F over budget, 2 per unit of Ψ_T short),
  so TPE still learns from infeasible trials;
  a trial is *feasible* when every constraint holds on every channel and the best
  trial is the best feasible one (the best penalised one when none is feasible).
- ``sudden`` K > 0 (``aapd tune --sudden K``): every trial also runs half as many
  replicates (at least one) of the `sudden` scenario on the training seed, K robots
  dropping to 2/3 at 5 min (Fig. 11), and their pooled Ψ_F is one more constraint,
  ≤ 0.01 (`SUDDEN_BUDGET`, the single-degrading budget: half the bars' "Ψ_F ≤ 0.02
  everywhere", for a margin on unseen seeds; penalty 100 per unit over): an objective
  that sees one degrading robot among healthy ones rewards a sensitivity that floods
  the healthy half of a swarm with false alarms when several drop at once.
- A tune of one channel (``aapd tune --channel motor``) searches that channel's own knobs
  (`aapd_tools.tune.space.searched`) and scores that channel only; the other knobs are
  held at the start point (the paper's without one). The two channels' Eq. (2) share
  only u and F, so a summed objective over both makes each channel's trials pay for the
  other's noise; one channel at a time halves a trial's work too.
- Only the training `SeedSet` is read by trials; the winner and the paper's parameters
  are then scored once on the held-out one (`evaluate`).
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from aapd_tools.errors import ConfigError
from aapd_tools.execute import Executor
from aapd_tools.model.config import ModelConfig
from aapd_tools.tune.space import KNOBS, config_from, paper_params, searched
from aapd_tools.tune.trial import CHANNELS, SeedSet, TrialJob, run_job, score_results
from aapd_tools.vocab import Objective, ScenarioName, choices

__all__ = [
    "OBJECTIVES",
    "check_study",
    "describe_objective",
    "evaluate",
    "objective_value",
    "run_study",
]

OBJECTIVES = choices(Objective)
PSI_F_BUDGET = 0.01
PSI_T_FLOOR = 0.8
#: pooled Ψ_F after a sudden drop (--sudden K): the single-degrading budget, half the bars'
#: 0.02, so that a winner picked at the budget on noisy training replicates keeps a margin
SUDDEN_BUDGET = PSI_F_BUDGET
#: False-positive onsets per healthy robot-hour a trial may raise (an operator counts
#: alarms: one per 20 robot-hours); penalty 1 per alarm per robot-hour over it.
FP_PER_HOUR_BUDGET = 0.05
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
        fph = s.get("fp_per_robot_hour", math.nan)
        if math.isfinite(fph):
            pen += max(0.0, fph - FP_PER_HOUR_BUDGET)
            feasible &= fph <= FP_PER_HOUR_BUDGET
        if "psi_f_sudden" in s:
            drop = s["psi_f_sudden"] if math.isfinite(s["psi_f_sudden"]) else 0.0
            pen += 100.0 * max(0.0, drop - SUDDEN_BUDGET)
            feasible &= drop <= SUDDEN_BUDGET
        if objective == Objective.delta:
            pen += 2.0 * max(0.0, min_psi_t - psi_t)
            feasible &= psi_t >= min_psi_t
            gain = s["delta_tp"] if math.isfinite(s["delta_tp"]) else 0.0
        elif objective == Objective.fbeta:
            gain = s["fbeta"] if math.isfinite(s["fbeta"]) else 0.0
        else:
            lat = s["latency_s"] if math.isfinite(s["latency_s"]) else 900.0
            gain = -lat / 100.0
        value += gain - pen
    return value, bool(feasible)


def describe_objective(
    objective: str, channels: tuple[str, ...], min_psi_t: float = PSI_T_FLOOR, sudden: int = 0
) -> str:
    """What a trial's value means, in one line (printed once before the trials)."""
    gain = {
        Objective.delta: "median δ_TP (higher: caught earlier)",
        Objective.fbeta: "pooled F_β",
        Objective.latency: "−median latency / 100 s",
    }[Objective(objective)]
    pens = [f"100 per unit of pooled Ψ_F over {PSI_F_BUDGET:g}",
            f"1 per false alarm per healthy robot-hour over {FP_PER_HOUR_BUDGET:g}"]
    if objective == Objective.delta:
        pens.append(f"2 per unit of median Ψ_T under {min_psi_t:g}")
    if sudden:
        pens.append(f"100 per unit of sudden-drop Ψ_F over {SUDDEN_BUDGET:g}")
    return (
        f"trial values: higher is better; {gain} minus penalties ({'; '.join(pens)}), summed "
        f"over {' and '.join(channels)}; 'feasible': every constraint holds on the training "
        "seeds"
        + ("" if objective == Objective.latency else " (below 0: a penalised, infeasible trial)")
    )


def sudden_replicates(seeds: SeedSet) -> int:
    """Replicates of the sudden-drop constraint per channel: half the seed set's, ≥ 1."""
    return max(1, seeds.replicates // 2)


def _jobs(
    config: ModelConfig, seeds: SeedSet, folder: Path, channels: tuple[str, ...],
    sudden: int = 0,
) -> list[TrialJob]:  # fmt: skip
    jobs = [TrialJob(config, ch, seeds, k, str(folder))
            for ch in channels for k in range(seeds.replicates)]  # fmt: skip
    if sudden:
        jobs += [TrialJob(config, ch, seeds, k, str(folder), sudden)
                 for ch in channels for k in range(sudden_replicates(seeds))]  # fmt: skip
    return jobs


def scores_of(
    config: ModelConfig, seeds: SeedSet, folder: Path, executor: Executor,
    channels: tuple[str, ...] = CHANNELS, sudden: int = 0,
) -> dict[str, dict[str, float]]:  # fmt: skip
    """Per-channel scores of ``config`` on a seed set (jobs on the executor); with
    ``sudden`` K > 0 also ``psi_f_sudden``."""
    jobs = _jobs(config, seeds, folder, channels, sudden)
    results: list[dict[str, Any]] = [{}] * len(jobs)
    for i, res in executor.map_unordered(run_job, jobs):
        results[i] = res
    return score_results(results)


def check_study(
    *, trials: int, train: SeedSet, held_out: SeedSet, objective: str,
    min_psi_t: float = PSI_T_FLOOR, sudden: int = 0,
) -> None:  # fmt: skip
    """Refuse a study that cannot run, before any work (`run_study`'s Raises)."""
    from aapd_tools.sim import get_scenario

    robots = get_scenario(ScenarioName.sudden).robots
    if isinstance(sudden, bool) or not isinstance(sudden, int) or not 0 <= sudden < robots:
        msg = (f"--sudden must be 0 (off) to {robots - 1} (robots that drop among the "
               f"{robots}), got {sudden}")  # fmt: skip
        raise ConfigError(msg)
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
    objective: str = Objective.delta,
    seed: int = 0,
    advance: Callable[[int, float, bool], None] | None = None,
    min_psi_t: float = PSI_T_FLOOR,
    start: dict[str, float] | None = None,
    fixed: dict[str, Any] | None = None,
    channels: tuple[str, ...] = CHANNELS,
    sudden: int = 0,
):
    """Run (or resume) the study to ``trials`` finished trials; returns the Optuna study.

    ``start``: knob values enqueued as trial 1 of a new study; ``fixed``: settings kept
    in every trial (`aapd_tools.tune.space.start_of`). Both are part of the journal's
    setup, so a resume with another start is refused. ``channels``: the channels scored
    (one: its own knobs searched, the rest held at ``start``, else the paper's);
    ``sudden``: the sudden-drop constraint's K (0 = off).

    Raises:
        ConfigError: an unknown objective, trials < 1, a Ψ_T floor outside [0, 1], or a
            training seed set that overlaps the held-out one.
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    check_study(trials=trials, train=train, held_out=held_out, objective=objective,
                min_psi_t=min_psi_t, sudden=sudden)  # fmt: skip
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    repair_journal(out / "journal.log")
    storage = JournalStorage(JournalFileBackend(str(out / "journal.log")))
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(8, max(1, trials // 3)))
    study = optuna.create_study(study_name=STUDY, storage=storage, sampler=sampler,
                                direction="maximize", load_if_exists=True)  # fmt: skip
    meta = {"objective": objective, "train_seed": train.seed, "train_replicates": train.replicates,
            "knobs": [k.name for k in KNOBS]}  # fmt: skip
    if objective == Objective.delta and min_psi_t != PSI_T_FLOOR:  # (older journals have no floor)
        meta["min_psi_t"] = min_psi_t
    begin = None if start is None else {k.name: float(start[k.name]) for k in KNOBS}
    if begin is not None:  # (journals without a start point have no key)
        meta["start"] = begin
    if fixed:
        meta["fixed"] = fixed
    if sudden:  # (journals without the constraint have no key)
        meta["sudden"] = sudden
        meta["sudden_budget"] = SUDDEN_BUDGET
    knobs = searched(channels)
    if knobs != KNOBS:  # (journals of both channels have no key)
        meta["channels"] = list(channels)
        meta["knobs"] = [k.name for k in knobs]
    held = {**paper_params(), **(begin or {})}
    old = study.user_attrs.get("setup")
    if old is not None and old != meta:
        msg = f"{out / 'journal.log'} holds a tune with other settings ({old}); use another --out"
        raise ConfigError(msg)
    study.set_user_attr("setup", meta)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    first = {k.name: paper_params()[k.name] for k in knobs}
    own = None if begin is None else {k.name: begin[k.name] for k in knobs}
    for fixed_trial in (first, own if own != first else None):  # (else trial 0 again)
        if fixed_trial is not None and _due(study, fixed_trial):  # a resume: once more
            study.enqueue_trial(fixed_trial)
    folder = out / "telemetry"

    def fn(trial: optuna.Trial) -> float:
        params = {**held, **{k.name: trial.suggest_float(k.name, k.low, k.high, step=k.step)
                             for k in knobs}}  # fmt: skip
        scores = scores_of(config_from(params, fixed), train, folder, executor, channels,
                           sudden)  # fmt: skip
        value, feasible = objective_value(scores, objective, min_psi_t)
        trial.set_user_attr("scores", scores)
        trial.set_user_attr("feasible", feasible)
        if advance:
            advance(trial.number, value, feasible)
        return value

    left = trials - len(done)
    if left > 0:
        with _quiet_interrupt():
            study.optimize(fn, n_trials=left, catch=())
    return study


def _due(study: Any, params: dict[str, float]) -> bool:
    """Whether an enqueued trial's values have neither finished nor are waiting (a new
    study, or one whose enqueued trial was interrupted)."""
    import optuna

    ok = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.WAITING)
    for t in study.get_trials(deepcopy=False, states=ok):
        have = t.system_attrs.get("fixed_params", t.params)
        if all(n in have and math.isclose(float(have[n]), float(v)) for n, v in params.items()):
            return False
    return True


def paper_trial(study: Any, knobs: Any) -> Any:
    """The finished trial of the paper's values of ``knobs`` (trial 0 unless it was
    interrupted and ran again), or None."""
    import optuna

    first = {k.name: paper_params()[k.name] for k in knobs}
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)):
        if all(n in t.params and math.isclose(float(t.params[n]), v) for n, v in first.items()):
            return t
    return None


class _NoInterruptNotes(logging.Filter):
    """Drops Optuna's "Trial N failed ... KeyboardInterrupt" (with its traceback): the
    command says ``error: interrupted`` once (`aapd_tools.interrupt`)."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not isinstance(exc, KeyboardInterrupt) and "KeyboardInterrupt" not in str(record.msg)


@contextlib.contextmanager
def _quiet_interrupt() -> Iterator[None]:
    """Optuna's handlers drop the notes of an interrupted trial while the study runs."""
    handlers = logging.getLogger("optuna").handlers
    note = _NoInterruptNotes()
    for h in handlers:
        h.addFilter(note)
    try:
        yield
    finally:
        for h in handlers:
            h.removeFilter(note)


def repair_journal(path: Path) -> bool:
    """Cut a journal's last line if it was cut short (a process killed while writing):
    Optuna would glue the next record to it and then refuse the whole file. Returns
    whether the file was cut."""
    try:
        with open(path, "rb+") as f:
            data = f.read()
            if not data or data.endswith(b"\n"):
                return False
            f.truncate(data.rfind(b"\n") + 1)
            return True
    except FileNotFoundError:
        return False


def false_alarms(scores: dict[str, dict[str, float]] | None) -> float:
    """The sum of a trial's pooled Ψ_F over channels (and sudden drops): its tie-break."""
    total = 0.0
    for s in (scores or {}).values():
        for key in ("psi_f", "psi_f_sudden"):
            v = s.get(key, 0.0)
            total += v if math.isfinite(v) else 0.0
    return total


def best_trial(study):
    """The best feasible finished trial (else the best penalised one); among equal values
    (δ_TP medians sit on the coefficient's 0.01 grid, so ties are common) the one with the
    fewest false alarms (`false_alarms`), then the earliest."""
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    feas = [t for t in done if t.user_attrs.get("feasible")]
    pool = feas or done
    return max(pool, key=lambda t: (t.value, -false_alarms(t.user_attrs.get("scores")),
                                    -t.number))  # fmt: skip


def evaluate(
    params: dict[str, float], held_out: SeedSet, out: Path, executor: Executor,
    fixed: dict[str, Any] | None = None, sudden: int = 0,
) -> dict[str, dict[str, float]]:  # fmt: skip
    """Scores of a parameter set (with the ``fixed`` settings) on the held-out seeds
    (after the study only; with ``sudden``, the sudden drops of the held-out seed too)."""
    return scores_of(config_from(params, fixed), held_out, out / "telemetry", executor,
                     sudden=sudden)  # fmt: skip


__all__ += ["best_trial", "false_alarms", "paper_trial", "repair_journal", "scores_of"]

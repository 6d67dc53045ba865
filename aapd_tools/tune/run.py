"""`tune`: the whole job of ``aapd tune`` (study, held-out scoring, TOML, report).

``out`` is checked before any work: a new folder (under an existing parent that takes
files), an empty one, or one a tune wrote (its ``journal.log``: the rerun resumes it);
a file or a folder of other things is refused (docs/decisions.md, "Outputs checked
first"). Trials run on an `aapd_tools.execute.Executor` (``--workers``, ``--executor``,
``--scheduler``, as `aapd reproduce`); the warnings for the user (e.g. no trial met
every constraint) go to a `aapd_tools.warnlog.WarningLog` and ``tune.json``
(docs/decisions.md, "Variants through the front door").

Writes into ``out``: ``tuned.toml`` (a config `aapd detect --config` takes),
``tuning.md`` (trial table, best vs paper, train vs held-out, importances),
``trials.csv``, ``convergence.png``, ``importances.png``, ``tune.json`` (the numbers),
``journal.log`` (the study: rerun with more ``--trials`` to resume or extend) and
``telemetry/`` (the simulated training and held-out replicates, re-read by every trial).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aapd_tools.atomic import atomic_file, check_writable, os_error_text
from aapd_tools.errors import OutputError
from aapd_tools.execute import Executor, make_executor
from aapd_tools.model.config import ModelConfig
from aapd_tools.tune.search import (
    PSI_T_FLOOR,
    SUDDEN_BUDGET,
    best_trial,
    check_study,
    evaluate,
    paper_trial,
    run_study,
)
from aapd_tools.tune.space import (
    KNOBS,
    config_from,
    config_toml,
    paper_params,
    searched,
    start_of,
)
from aapd_tools.tune.trial import CHANNELS, HELD_OUT_SEED, TRAIN_SEED, SeedSet
from aapd_tools.vocab import Objective
from aapd_tools.warnlog import WarningLog

__all__ = ["QUICK", "TUNE_FILES", "check_out_dir", "check_tune", "read_start", "tune"]

#: Replicates per channel (training, held-out): quick set and full set.
QUICK = (4, 8)
FULL = (20, 30)  # 10 training replicates overfit (docs/decisions.md, "Tuned profile")
#: The files a tune writes in its folder (``telemetry/`` beside them).
TUNE_FILES = ("journal.log", "tuned.toml", "tuning.md", "trials.csv", "convergence.png",
              "importances.png", "tune.json")  # fmt: skip


def check_out_dir(out: Path, *, make: bool = True) -> Path:
    """The tune folder, checked (module docstring) and, with ``make``, made; nothing
    else is written.

    Raises:
        OutputError: a file, a folder of other things, a missing or read-only parent, or
            one of `TUNE_FILES` that cannot be written (e.g. a folder of that name).
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        msg = f"{out} is a file; a tune writes a folder"
        raise OutputError(msg)
    if out.is_dir() and any(out.iterdir()) and not (out / "journal.log").is_file():
        msg = (f"{out} is a folder of other things (no journal.log of a tune); not writing "
               "into it: give a new folder")  # fmt: skip
        raise OutputError(msg)
    if not out.exists():
        check_writable(out, folder=True)  # its parent exists and takes files
        if not make:
            return out
    try:
        out.mkdir(exist_ok=True)
    except OSError as err:
        msg = f"{out} not made: {os_error_text(err)}"
        raise OutputError(msg) from None
    for name in TUNE_FILES:
        check_writable(out / name, force=True)
    return out


def read_start(
    path: Path, channels: tuple[str, ...] = CHANNELS
) -> tuple[dict[str, float], dict[str, Any], str]:
    """``aapd tune --from``: (knob values, fixed settings, origin) of a config TOML.

    Only the knobs a tune of ``channels`` searches must sit on the grid. The origin is the
    path and the file's leading comment lines (a tuned.toml's provenance, indentation
    kept), for the new tuned.toml's header.

    Raises:
        ConfigError: an unreadable or invalid config, or a knob off the tune's grid.
    """
    params, fixed = start_of(ModelConfig.from_toml(path), str(path), searched(channels))
    lines = [f"{path}:"]
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        text = line[1:]
        lines.append((text[1:] if text.startswith(" ") else text).rstrip())
    return params, fixed, "\n".join(lines)


def check_tune(
    out: Path, *, trials: int, objective: str, quick: bool = False,
    train_seed: int = TRAIN_SEED, held_out_seed: int = HELD_OUT_SEED,
    replicates: tuple[int, int] | None = None, duration_s: float = 900.0, make: bool = True,
    min_psi_t: float = PSI_T_FLOOR, sudden: int = 0,
) -> tuple[Path, SeedSet, SeedSet]:  # fmt: skip
    """Everything a tune is refused for, before any work: the settings
    (`aapd_tools.tune.search.check_study`), then the folder (`check_out_dir`; made with
    ``make``).

    Returns:
        (the folder, the training seed set, the held-out seed set).
    """
    n_train, n_held = replicates or (QUICK if quick else FULL)
    train = SeedSet("train", train_seed, n_train, duration_s)
    held = SeedSet("held-out", held_out_seed, n_held, duration_s)
    check_study(trials=trials, train=train, held_out=held, objective=objective,
                min_psi_t=min_psi_t, sudden=sudden)  # fmt: skip
    return check_out_dir(out, make=make), train, held


def _header(summary: dict[str, Any], best: int, trials: int, origin: str) -> str:
    """tuned.toml's header: the winner, the objective and its constraints, the seeds, the
    command, and the start point's own header (a chain of tunes keeps its provenance)."""
    objective, channels = summary["objective"], summary["channels"]
    train, held, sudden = summary["train"], summary["held_out"], summary["sudden"]
    return "\n".join([
        f"aapd tune: trial {best} of {trials}, objective {objective}"
        + (f" (median Ψ_T ≥ {summary['min_psi_t']:g})" if objective == "delta" else "")
        + ("" if len(channels) > 1 else f", {channels[0]} knobs only (the rest held)")
        + (f", sudden-drop Ψ_F ≤ {SUDDEN_BUDGET:g} at K = {sudden}" if sudden else ""),
        f"training seed {train['seed']} (replicates 0-{train['replicates'] - 1} per channel), "
        f"held-out seed {held['seed']} (0-{held['replicates'] - 1})",
        f"command: {summary['command']}",
        *([f"from {origin.splitlines()[0]}"] + [f"  {h}" for h in origin.splitlines()[1:]]
          if origin else []),
    ])  # fmt: skip


def tune(
    out: Path,
    *,
    trials: int = 20,
    objective: str = Objective.delta,
    quick: bool = False,
    workers: int | None = None,
    executor: Executor | None = None,
    seed: int = 0,
    train_seed: int = TRAIN_SEED,
    held_out_seed: int = HELD_OUT_SEED,
    replicates: tuple[int, int] | None = None,
    duration_s: float = 900.0,
    advance: Callable[[int, float, bool], None] | None = None,
    command: str = "aapd tune",
    log: WarningLog | None = None,
    min_psi_t: float = PSI_T_FLOOR,
    start: dict[str, float] | None = None,
    fixed: dict[str, Any] | None = None,
    channels: tuple[str, ...] = CHANNELS,
    origin: str = "",
    sudden: int = 0,
) -> dict[str, Any]:
    """Run the tune (module docstring); returns the summary written to ``tune.json``.

    ``start``, ``fixed``: knob values to enqueue as trial 1 and settings every trial
    keeps (`aapd_tools.tune.space.start_of` of ``aapd tune --from``'s config);
    ``channels``: the channels the trials score (`aapd_tools.tune.search.run_study`); the
    winner and the paper are scored on both on the held-out seeds. ``origin``: where the
    start point came from (``--from``'s path and its header, e.g. the tune that wrote
    it), carried into tuned.toml's header so a chain of tunes keeps its provenance.
    ``sudden``: K of the sudden-drop constraint (`aapd_tools.tune.search`; 0 = off).

    ``executor``: where the trials' jobs run (not closed here); default one from
    ``workers``. ``log`` collects the warnings (a new one when None).
    """
    out, train, held = check_tune(out, trials=trials, objective=objective, quick=quick,
                                  train_seed=train_seed, held_out_seed=held_out_seed,
                                  replicates=replicates, duration_s=duration_s,
                                  min_psi_t=min_psi_t, sudden=sudden)  # fmt: skip
    log = log if log is not None else WarningLog()
    own = executor is None
    ex = executor or make_executor(workers)
    try:
        with log.capture():
            study = run_study(out=out, trials=trials, train=train, held_out=held,
                              executor=ex, objective=objective, seed=seed,
                              advance=advance, min_psi_t=min_psi_t,
                              start=start, fixed=fixed, channels=channels,
                              sudden=sudden)  # fmt: skip
            best = best_trial(study)
            won = {k.name: float(best.params[k.name]) for k in searched(channels)}
            params = {**paper_params(), **(start or {}), **won}
            paper = paper_params()
            held_best = evaluate(params, held, out, ex, fixed, sudden)
            held_paper = evaluate(paper, held, out, ex, sudden=sudden)
            held_start = None if start is None else evaluate(start, held, out, ex, fixed, sudden)
    finally:
        if own:
            ex.close()
    if not best.user_attrs.get("feasible"):
        log.add(f"no trial met every constraint of the {objective} objective on the "
                f"training seeds: tuned.toml holds the best penalised one (trial "
                f"{best.number})")  # fmt: skip
    trial_0 = paper_trial(study, searched(channels))
    summary = {
        "command": command,
        "objective": objective,
        "min_psi_t": min_psi_t,
        "sudden": sudden,
        "sampler_seed": seed,
        "start_params": start,
        "channels": list(channels),
        "searched": [k.name for k in searched(channels)],
        "fixed": fixed or {},
        "train": {"seed": train.seed, "replicates": train.replicates},
        "held_out": {"seed": held.seed, "replicates": held.replicates},
        "trials": len(study.trials),
        "best_trial": best.number,
        "best_feasible": bool(best.user_attrs.get("feasible")),
        "best_params": params,
        "paper_params": paper,
        "train_scores": {"best": best.user_attrs.get("scores"),
                         "paper": trial_0.user_attrs.get("scores") if trial_0 else None},
        "held_out_scores": {"best": held_best, "paper": held_paper, "start": held_start},
        "config": config_from(params, fixed).to_dict(),
        "warnings": log.lines,
    }  # fmt: skip
    header = _header(summary, best.number, len(study.trials), origin)
    with atomic_file(out / "tuned.toml", force=True) as tmp:
        Path(tmp).write_text(config_toml(params, header, fixed), encoding="utf-8")
    _report(out, study, summary)
    with atomic_file(out / "tune.json", force=True) as tmp:
        Path(tmp).write_text(json.dumps(summary, indent=2, default=_nan), encoding="utf-8")
    return summary


def _nan(x: Any) -> Any:
    return None if isinstance(x, float) and math.isnan(x) else str(x)


def _fmt(x: Any, nd: int = 2) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{nd}f}"


def _score_rows(scores: dict[str, Any] | None) -> list[str]:
    out = []
    for ch in CHANNELS:
        if scores and ch not in scores:
            continue  # a one-channel tune's trials score that channel only
        s = (scores or {}).get(ch, {})
        out.append(f"{ch} Ψ_T {_fmt(s.get('psi_t'))}, Ψ_F {_fmt(s.get('psi_f'), 3)}, "
                   f"δ_TP {_fmt(s.get('delta_tp'))}, F1 {_fmt(s.get('fbeta'))}, "
                   f"latency {_fmt(s.get('latency_s'), 0)} s, FP/robot-h "
                   f"{_fmt(s.get('fp_per_robot_hour'), 2)}"
                   + (f", sudden-drop Ψ_F {_fmt(s['psi_f_sudden'], 3)}"
                      if "psi_f_sudden" in s else ""))  # fmt: skip
    return out


def _report(out: Path, study: Any, summary: dict[str, Any]) -> None:
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    names = summary["searched"]
    with atomic_file(out / "trials.csv", force=True) as tmp:
        lines = [",".join(["trial", "value", "feasible", *names])]
        for t in done:
            vals = [f"{t.params.get(n, float('nan')):g}" for n in names]
            lines.append(",".join([str(t.number), f"{t.value:.4f}",
                                   str(bool(t.user_attrs.get("feasible"))), *vals]))  # fmt: skip
        Path(tmp).write_text("\n".join(lines) + "\n", encoding="utf-8")
    imp = _importances(study)
    figs = _figures(out, done, imp)
    s = summary
    md = [f"# aapd tune ({s['objective']})", "",
          f"`{s['command']}`: {s['trials']} trials, TPE seed {s['sampler_seed']}; trials on "
          f"training seed {s['train']['seed']} (replicates 0-{s['train']['replicates'] - 1} "
          f"per channel), the winner once on held-out seed {s['held_out']['seed']} "
          f"(0-{s['held_out']['replicates'] - 1}). Best: trial {s['best_trial']} "
          f"({'feasible' if s['best_feasible'] else 'no trial met every constraint'}).", "",
          "## Best parameters beside the paper's", "",
          "| knob | paper | best |", "|---|---|---|"]  # fmt: skip
    md += [f"| {k.name} | {s['paper_params'][k.name]:g} | {s['best_params'][k.name]:g}"
           f"{'' if k.name in names else ' (held)'} |" for k in KNOBS]  # fmt: skip
    md += ["", "## Scores: train vs held-out", ""]
    whole = len(names) == len(KNOBS) and not s["fixed"]  # trial 0 is then the paper itself
    first = "paper" if whole else "trial 0 (the paper's values of the searched knobs)"
    for label, sc in ((f"{first}, train", s["train_scores"]["paper"]),
                      ("best, train", s["train_scores"]["best"]),
                      ("paper, held-out", s["held_out_scores"]["paper"]),
                      ("start (--from), held-out", s["held_out_scores"].get("start")),
                      ("best, held-out", s["held_out_scores"]["best"])):  # fmt: skip
        if sc is not None or not label.startswith("start"):
            md += [f"- {label}: " + "; ".join(_score_rows(sc))]
    md += ["", "## Parameter importances (fANOVA, or PED-ANOVA without scikit-learn)", ""]
    md += [f"- {k}: {v:.3f}" for k, v in imp.items()] or ["- (too few trials)"]
    md += ["", "## Trials", "", "| trial | value | feasible | " + " | ".join(names) + " |",
           "|" + "---|" * (3 + len(names))]  # fmt: skip
    for t in done:
        md.append(
            f"| {t.number} | {t.value:.3f} | {bool(t.user_attrs.get('feasible'))} | "
            + " | ".join(f"{t.params.get(n, float('nan')):g}" for n in names)
            + " |"
        )
    md += ["", *[f"![{f}]({f})" for f in figs], ""]
    with atomic_file(out / "tuning.md", force=True) as tmp:
        Path(tmp).write_text("\n".join(md), encoding="utf-8")


def _importances(study: Any) -> dict[str, float]:
    try:  # fANOVA needs scikit-learn; PED-ANOVA (Optuna's own) when it is not installed
        with warnings.catch_warnings():  # its notes on tiny studies are not the user's concern
            warnings.simplefilter("ignore")
            return _importances_of(study)
    except (RuntimeError, ValueError, ZeroDivisionError):
        return {}


def _importances_of(study: Any) -> dict[str, float]:
    import optuna

    try:
        ev: Any = optuna.importance.FanovaImportanceEvaluator(seed=0)
        imp = optuna.importance.get_param_importances(study, evaluator=ev)
    except ImportError:
        ev = optuna.importance.PedAnovaImportanceEvaluator()
        imp = optuna.importance.get_param_importances(study, evaluator=ev)
    return {k: float(v) for k, v in imp.items()}


def _figures(out: Path, done: list[Any], imp: dict[str, float]) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    fig, ax = plt.subplots(figsize=(6, 3.5))
    xs = [t.number for t in done]
    vals = [t.value for t in done]
    best, run = [], -math.inf
    for v in vals:
        run = max(run, v)
        best.append(run)
    ax.plot(xs, vals, "o", ms=3, label="trial")
    ax.step(xs, best, where="post", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (penalised)")
    ax.legend()
    fig.tight_layout()
    with atomic_file(out / "convergence.png", force=True) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
    files.append("convergence.png")
    if imp:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.barh(list(imp)[::-1], list(imp.values())[::-1])
        ax.set_xlabel("importance (fANOVA)")
        fig.tight_layout()
        with atomic_file(out / "importances.png", force=True) as tmp:
            fig.savefig(tmp, format="png", dpi=100)
        plt.close(fig)
        files.append("importances.png")
    return files

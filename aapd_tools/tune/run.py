"""`tune`: the whole job of ``aapd tune`` (study, held-out scoring, TOML, report).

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

from aapd_tools.atomic import atomic_file
from aapd_tools.reproduce.executor import make_executor
from aapd_tools.tune.search import best_trial, evaluate, run_study
from aapd_tools.tune.space import KNOBS, config_from, config_toml, paper_params
from aapd_tools.tune.trial import CHANNELS, HELD_OUT_SEED, TRAIN_SEED, SeedSet

__all__ = ["QUICK", "tune"]

#: Replicates per channel (training, held-out): quick set and full set.
QUICK = (4, 8)
FULL = (10, 30)


def tune(
    out: Path,
    *,
    trials: int = 20,
    objective: str = "delta",
    quick: bool = False,
    workers: int | None = None,
    seed: int = 0,
    train_seed: int = TRAIN_SEED,
    held_out_seed: int = HELD_OUT_SEED,
    replicates: tuple[int, int] | None = None,
    duration_s: float = 900.0,
    advance: Callable[[int, float, bool], None] | None = None,
    command: str = "aapd tune",
) -> dict[str, Any]:
    """Run the tune (module docstring); returns the summary written to ``tune.json``."""
    n_train, n_held = replicates or (QUICK if quick else FULL)
    train = SeedSet("train", train_seed, n_train, duration_s)
    held = SeedSet("held-out", held_out_seed, n_held, duration_s)
    executor = make_executor(workers)
    try:
        study = run_study(out=out, trials=trials, train=train, held_out=held,
                          executor=executor, objective=objective, seed=seed,
                          advance=advance)  # fmt: skip
        best = best_trial(study)
        params = {k.name: float(best.params[k.name]) for k in KNOBS}
        paper = paper_params()
        held_best = evaluate(params, held, out, executor)
        held_paper = evaluate(paper, held, out, executor)
    finally:
        executor.close()
    paper_trial = next((t for t in study.trials if t.number == 0), None)
    summary = {
        "command": command,
        "objective": objective,
        "sampler_seed": seed,
        "train": {"seed": train.seed, "replicates": train.replicates},
        "held_out": {"seed": held.seed, "replicates": held.replicates},
        "trials": len(study.trials),
        "best_trial": best.number,
        "best_feasible": bool(best.user_attrs.get("feasible")),
        "best_params": params,
        "paper_params": paper,
        "train_scores": {"best": best.user_attrs.get("scores"),
                         "paper": paper_trial.user_attrs.get("scores") if paper_trial else None},
        "held_out_scores": {"best": held_best, "paper": held_paper},
        "config": config_from(params).to_dict(),
    }  # fmt: skip
    header = "\n".join([
        f"aapd tune: trial {best.number} of {len(study.trials)}, objective {objective}",
        f"training seed {train.seed} (replicates 0-{train.replicates - 1} per channel), "
        f"held-out seed {held.seed} (0-{held.replicates - 1})",
        f"command: {command}",
    ])  # fmt: skip
    with atomic_file(out / "tuned.toml", force=True) as tmp:
        Path(tmp).write_text(config_toml(params, header), encoding="utf-8")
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
        s = (scores or {}).get(ch, {})
        out.append(f"{ch} Ψ_T {_fmt(s.get('psi_t'))}, Ψ_F {_fmt(s.get('psi_f'), 3)}, "
                   f"δ_TP {_fmt(s.get('delta_tp'))}, F1 {_fmt(s.get('fbeta'))}, "
                   f"latency {_fmt(s.get('latency_s'), 0)} s")  # fmt: skip
    return out


def _report(out: Path, study: Any, summary: dict[str, Any]) -> None:
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    names = [k.name for k in KNOBS]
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
    md += [f"| {n} | {s['paper_params'][n]:g} | {s['best_params'][n]:g} |" for n in names]
    md += ["", "## Scores: train vs held-out", ""]
    for label, sc in (("paper, train", s["train_scores"]["paper"]),
                      ("best, train", s["train_scores"]["best"]),
                      ("paper, held-out", s["held_out_scores"]["paper"]),
                      ("best, held-out", s["held_out_scores"]["best"])):  # fmt: skip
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

"""`compare`: AAPD and its peers on the same replicates, thresholds set on training seeds.

Every detector of `aapd_tools.model.detectors` is fitted once on the training runs
(the paper's training scenario on seeds `TRAIN_SEED_OFFSET` away from every evaluation
seed; AAPD's fit is its Y_1, so AAPD runs at order 1, as a user who trains it would;
`ROWS` adds AAPD with the tuned profile, `aapd-tuned` at order 1 with a Y_1 built with
its own config and `aapd-tuned-o0` at order 0), then all run on each evaluation
replicate of every cell. Each row says what it needed to be fitted (`needs`). Cells:

- Table 2's six cells: one robot wears its motors or its sensor, the others healthy in
  (0.75, 1), (0.85, 1) or (0.95, 1);
- complete failures H1-H3 of one robot at N = 10 (healthy in (0.75, 1)) and at N = 20
  with ideal healthy robots (d = 1, the set-up of the CRM-B / ML-B numbers the paper
  quotes);
- a sudden drop to 2/3 of K = 1, 3, 6 robots (both channels);
- K = 1, 3, 6, 10 robots wearing their motors.

Quick: two training runs, three cells (motor and sensor 0.75, H1 at N = 10), R
replicates of 450 s, smaller forests and boosting (a smoke run, not a result).
Medians and IQRs are over robots × replicates (Ψ_T over the
faulty robots, Ψ_F over all; δ over TP onsets, latency over the faulty robots a
detector caught); F_β, Ψ_F (pooled) and FP onsets per healthy robot-hour are pooled.
"""

from __future__ import annotations

import math
from typing import Any

from aapd_tools.model.detectors import DETECTORS
from aapd_tools.report.format import num
from aapd_tools.reproduce.compare_tasks import (
    TRAIN_SCENARIO,
    TRAIN_SEED_OFFSET,
    CompareTask,
    FitJob,
    fit_job,
    run_compare_task,
)
from aapd_tools.reproduce.context import Context, Section, summary_of
from aapd_tools.reproduce.experiments.common import med, notes, table
from aapd_tools.reproduce.experiments.compare_view import (
    compare_figure,
    readme_table,
    verdict,
)
from aapd_tools.vocab import Channel

__all__ = ["CELLS", "ROWS", "cells", "exp_compare", "fitted_detectors", "needs"]

M, S = Channel.motor.value, Channel.sensor.value

#: label -> (scenario, overrides, channels reported, group)
CELLS: dict[str, tuple[str, dict[str, Any], tuple[str, ...], str]] = {
    **{
        f"{ch}-{lo}": (
            "single-degrading",
            {"channel": ch, "healthy_range": f"{lo},1"},
            (ch,),
            "Table 2",
        )
        for ch in (M, S)
        for lo in ("0.75", "0.85", "0.95")
    },
    **{
        f"{h}-N10": ("complete-failure", {"fault": h, "robots": 10}, (ch,), "complete, N = 10")
        for h, ch in (("H1", M), ("H2", M), ("H3", S))
    },
    **{
        f"{h}-N20-ideal": (
            "complete-failure",
            {"fault": h, "robots": 20, "healthy_range": "1,1"},
            (ch,),
            "complete, N = 20, d = 1",
        )
        for h, ch in (("H1", M), ("H2", M), ("H3", S))
    },
    **{f"sudden-K{k}": ("sudden", {"sudden_robots": k}, (M, S), "sudden 2/3") for k in (1, 3, 6)},
    **{
        f"multi-K{k}": ("multi-degrading", {"n_degrading": k}, (M,), "several degrading")
        for k in (1, 3, 6, 10)
    },
}
_QUICK = ("motor-0.75", "sensor-0.75", "H1-N10")
#: Smaller models in quick mode (a smoke run, not a result).
_QUICK_PARAMS: dict[str, tuple[tuple[str, Any], ...]] = {
    "gbm": (("folds", 2), ("max_iter", 50)),
    "iforest": (("n_estimators", 50),),
}


def cells(ctx: Context) -> list[str]:
    """The cells this run evaluates (all, or the quick four)."""
    return list(_QUICK) if ctx.quick else list(CELLS)


#: The rows: (name in every output, registry detector, profile, fitted). AAPD runs with
#: the paper's parameters at order 1 (Y_1 from the training runs), and with the tuned
#: profile at order 1 (its Y_1 built with its own config) and at order 0, the order the
#: profile was validated at (docs/decisions.md, "Tuned profile").
ROWS: tuple[tuple[str, str, str, bool], ...] = (
    ("aapd", "aapd", "paper", True),
    ("aapd-tuned", "aapd", "tuned", True),
    ("aapd-tuned-o0", "aapd", "tuned", False),
    *((n, n, "paper", True) for n in DETECTORS if n != "aapd"),
)
#: What each row needs to be fitted (`needs`).
LABELLED, HEALTHY, NOTHING = "labelled faulty runs", "runs known to be healthy", "nothing"


def needs(det: Any) -> str:
    """What a fitted detector needed to be fitted: labelled faulty runs (a supervised
    model; AAPD's Y at order 1-2, whose labels come from runs with known degradation),
    runs known to be healthy (a threshold set at a training false-positive budget), or
    nothing (AAPD at order 0, an unfitted peer)."""
    if getattr(det, "supervised", False):
        return LABELLED
    order = getattr(det, "order", None)
    if order is not None:
        return LABELLED if order >= 1 else NOTHING
    return HEALTHY if det.fitted else NOTHING


def fitted_detectors(ctx: Context) -> tuple[dict[str, Any], dict[str, float], int]:
    """Every row's detector fitted on the training runs (in the executor), its fit CPU s,
    the number of training runs."""
    if "compare-fit" in ctx.store:
        return ctx.store["compare-fit"]
    n_train = 2 if ctx.quick else ctx.reps(minimum=2)
    jobs = [
        FitJob(
            name,
            ctx.seed,
            n_train,
            ctx.duration_s,
            _QUICK_PARAMS.get(det, ()) if ctx.quick else (),
            detector=det,
            profile=profile,
            fit=fit,
        )
        for name, det, profile, fit in ROWS
    ]
    fitted: dict[str, Any] = {}
    cpu: dict[str, float] = {}
    if ctx.grow:
        ctx.grow(len(jobs))
    for i, (det, s) in ctx.executor.map_unordered(fit_job, jobs):
        fitted[jobs[i].name] = det
        cpu[jobs[i].name] = s
        if ctx.advance:
            ctx.advance(1)
    names = [r[0] for r in ROWS]
    out = ({n: fitted[n] for n in names}, {n: cpu[n] for n in names}, n_train)
    ctx.store["compare-fit"] = out
    return out


def _tasks(ctx: Context, fitted: dict[str, Any]) -> dict[str, list[CompareTask]]:
    dets = tuple(fitted.items())
    out = {}
    for label in cells(ctx):
        scenario, ov, chans, _ = CELLS[label]
        overrides = tuple(sorted({**ov, "duration_s": ctx.duration_s}.items()))
        out[label] = [
            CompareTask(label, scenario, overrides, ctx.seed, k, chans, dets)
            for k in range(ctx.replicates)
        ]
    return out


def _stats(results: list[dict[str, Any]], name: str, ch: str) -> dict[str, Any]:
    per = [r["by"][name] for r in results]
    s = summary_of(per, ch)
    if not s:
        return {}
    pooled = s.get("pooled", {})
    return {
        "psi_t": s.get("psi_t"), "psi_t_iqr": s["iqr"].get("psi_t"),
        "psi_f": s.get("psi_f"), "psi_f_iqr": s["iqr"].get("psi_f"),
        "psi_f_pooled": pooled.get("psi_f"), "delta_tp": s.get("delta_tp"),
        "delta_tp_iqr": s["iqr"].get("delta_tp"), "tp_onsets": s.get("tp_onsets"),
        "fbeta": s.get("fbeta"), "latency_s": s.get("latency_s"),
        "latency_iqr": s["iqr"].get("latency_s"), "latency_missed": s.get("latency_missed"),
        "fp_per_robot_hour": s.get("fp_per_robot_hour"),
        "cpu_s": med([p["cpu_s"] for p in per]),
    }  # fmt: skip


def _iqr(v: Any, iqr: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return num(None)
    lo, hi = (iqr or [None, None])[:2]
    return f"{num(v, digits)} [{num(lo, digits)}–{num(hi, digits)}]"


def _rows(
    label: str, ch: str, stats: dict[str, dict[str, Any]], need: dict[str, str]
) -> list[list[str]]:
    out = []
    for name, s in stats.items():
        if not s:
            continue
        out.append([
            label, ch, name, need[name], _iqr(s["psi_t"], s["psi_t_iqr"]),
            num(s["psi_f_pooled"], 3),
            _iqr(s["delta_tp"], s["delta_tp_iqr"]), num(s["fbeta"]),
            _iqr(s["latency_s"], s["latency_iqr"], 0), str(s["latency_missed"]),
            num(s["fp_per_robot_hour"], 2), num(s["cpu_s"], 3),
        ])  # fmt: skip
    return out


def exp_compare(ctx: Context) -> Section:
    """AAPD and its peers on the same replicates (module docstring)."""
    fitted, fit_cpu, n_train = fitted_detectors(ctx)
    tasks = _tasks(ctx, fitted)
    need = {n: needs(d) for n, d in fitted.items()}
    data: dict[str, Any] = {"cells": {}, "fit_cpu_s": fit_cpu, "train_runs": n_train,
                            "needs": need}  # fmt: skip
    rows: list[list[str]] = []
    verdicts: list[str] = []
    sim_cpu: list[float] = []
    for label, ts in tasks.items():
        results = ctx.run_with(run_compare_task, ts, "compare")
        sim_cpu += [r["sim_cpu_s"] for r in results]
        for ch in CELLS[label][2]:
            stats = {name: _stats(results, name, ch) for name in fitted}
            data["cells"][f"{label}/{ch}"] = stats
            rows += _rows(label, ch, stats, need)
            verdicts.append(verdict(f"{label} ({ch})", stats))
    fig = compare_figure(ctx.figures / "compare_detectors.png", data["cells"], list(fitted))
    data["readme_table"] = readme_table(data["cells"], CELLS, list(fitted), need)
    checks = []
    for h1 in ("H1-N10",):
        for name in ("zscore", "iforest"):
            s = data["cells"].get(f"{h1}/{M}", {}).get(name, {})
            pt = s.get("psi_t")
            checks.append((f"{name} sees H1 at N = 10 (Ψ_T ≥ 0.9)", pt is not None and pt >= 0.9))
    header = ["cell", "channel", "detector", "needs", "Ψ_T [IQR]", "Ψ_F pooled", "δ_TP [IQR]",
              "F_β", "latency s [IQR]", "missed", "FP/robot-h", "CPU s/run"]  # fmt: skip
    thresholds = {
        n: d.describe().get("thresholds") or {"order": d.describe().get("order")}
        for n, d in fitted.items()
    }
    body = "\n\n".join(
        [
            f"Every detector fitted once on {n_train} training runs (scenario "
            f"`{TRAIN_SCENARIO}`, seed {ctx.seed} + {TRAIN_SEED_OFFSET}, never an evaluation "
            f"seed), each baseline's threshold set on them at training Ψ_F ≤ 0.01 (AAPD: its "
            "Y_1, order 1, with the paper's parameters (`aapd`) and with the tuned profile "
            "(`aapd-tuned`, its Y_1 built with its own config); `aapd-tuned-o0`: the tuned "
            "profile at order 0, the order it was validated at, unfitted); 'needs': what "
            "the detector needed to be fitted (labelled faulty runs: a lab without "
            "labelled faults cannot use it; runs known to be healthy; nothing). Then all "
            f"on the same {ctx.replicates} replicates per cell "
            f"(seed {ctx.seed}, {ctx.duration_s:.0f} s). Medians [IQR] over robots × "
            "replicates; Ψ_F, F_β (β = 1) and FP onsets per healthy robot-hour pooled; "
            "latency from the first counted faulty sample to the first detected faulty one "
            "('missed': faulty robots never caught); CPU s of each detection pass (one "
            f"thread; simulation {num(med(sim_cpu), 2)} s per replicate).",
            table(header, rows),
            "Who wins, per cell (highest pooled F_β; the reason read off the same numbers):",
            notes(*verdicts),
            "Fitted thresholds: "
            + ", ".join(f"{n} {t}" for n, t in thresholds.items())
            + ". Fit CPU s: "
            + ", ".join(f"{n} {num(c, 1)}" for n, c in fit_cpu.items())
            + ".",
        ]
    )
    return Section("compare", "AAPD against its peers (detectors side by side)", body, [fig],
                   data, checks)  # fmt: skip

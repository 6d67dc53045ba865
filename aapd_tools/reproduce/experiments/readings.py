"""Readings of Ψ_T and δ the paper's text allows, measured on Table 2's runs.

A `Reading` names a simulator set-up (scenario overrides, e.g. the degradation clock)
and a way of counting (where δ is taken, from when time counts, per channel or per
robot). `pairs` turns task results into each Table 2 cell's (δ, Ψ_T) under a reading,
`frontier` reads the earliness limit (`aapd_tools.model.earliness`) off the same
results, at any δ. Readings that change what a task must compute (counting from t = 0,
Ψ_T per robot) run `reading_task` (order 0: simulate, detect, measure that way); the
rest reuse the offline protocol's results (every order).

δ readings (the δ of §Methods and §Problem Definition and Parameter Tuning, arXiv
2412.19942):
- ``onsets``: δ at every true-positive detection onset of the robot (ours, default);
- ``first``: δ at the robot's first true-positive onset only (one value per robot);
- ``populations``: δ at the moment each artificial antibody population is stimulated
  to x_i > F (every population once, its first crossing; true positives only), the
  §Methods wording; a robot already detected adds a δ each time another of its
  populations crosses F.

Per robot (``robot``): one block per (run, robot): faulty when any of d_l, d_r, d_S is
≤ d0, detected when any channel is, δ = the lowest coefficient at the onset (§Problem
Definition's "one or more d_{l,r,S} ≤ 0.75"; each Table 2 column's block is labelled
with the column's channel).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.execute.executor import run_tasks
from aapd_tools.model.config import ModelWarning
from aapd_tools.model.earliness import PROFILE_COLUMNS, ideal_psi_t
from aapd_tools.model.metrics import FIRST_COMPUTATION, compute_metrics, rows_json
from aapd_tools.model.timeline import validate_timeline
from aapd_tools.reproduce.cache import code_fingerprint, digest
from aapd_tools.reproduce.context import Context, summary_of
from aapd_tools.reproduce.tasks import ONSET_KEEP, Task
from aapd_tools.vocab import Channel

__all__ = [
    "Reading",
    "ReadingJob",
    "base_tasks",
    "frontier",
    "pairs",
    "reading_task",
    "robot_timeline",
    "run_reading",
]


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's Ψ_T/δ (module docstring).

    Attributes:
        name: label in the candidates table.
        overrides: scenario overrides of its simulations ({} = Table 2's own runs).
        delta: ``onsets``, ``first`` or ``populations``.
        count_from: ``"first-computation"`` or 0.
        robot: Ψ_T and δ per robot (both channels detected, any coefficient).
        own_task: needs `reading_task` (order 0) instead of the offline protocol.
    """

    name: str
    overrides: dict[str, Any] = field(default_factory=dict)
    delta: str = "onsets"
    count_from: str | int = FIRST_COMPUTATION
    robot: bool = False

    @property
    def own_task(self) -> bool:
        """Whether the offline results cannot serve (another counting window or per robot)."""
        return self.robot or self.count_from != FIRST_COMPUTATION


@dataclass(frozen=True)
class ReadingJob:
    """`reading_task`'s input: the order-0 task of one replicate and the counting."""

    task: Task
    count_from: str | int = FIRST_COMPUTATION
    robot: bool = False

    def key(self) -> str:
        """Cache key."""
        return digest(["earliness-reading", self.task.key(), self.count_from, self.robot,
                       code_fingerprint()])  # fmt: skip


def robot_timeline(timeline: pd.DataFrame, label: str) -> pd.DataFrame:
    """One block per (run, robot): any channel detected, the lowest coefficient as d_true.

    Rows are the union of the channels' samples; ``computed`` where any channel computed,
    ``onset`` at rising edges of the merged ``detected``; the block's channel is
    ``label``.
    """
    tl = timeline.sort_values(["run", "robot", "t_ns"], kind="stable")
    if "d_est" not in tl:  # another detector's table: no severity estimate
        tl = tl.assign(d_est=np.nan)
    keys = ["run", "robot", "t_ns"]
    g = tl.groupby(keys, observed=True, sort=True)
    m = g.agg(computed=("computed", "any"), detected=("detected", "any"), x=("x", "max"),
              d_l=("d_l", "first"), d_r=("d_r", "first"), d_s=("d_s", "first"),
              n_populations=("n_populations", "sum"),
              population_id=("population_id", "max"),
              d_est=("d_est", "min")).reset_index()  # fmt: skip
    det = m["detected"].to_numpy(dtype=bool)
    same = (m["run"].to_numpy() == np.roll(m["run"].to_numpy(), 1)) & (
        m["robot"].to_numpy() == np.roll(m["robot"].to_numpy(), 1)
    )
    same[0] = False
    prev = np.where(same, np.roll(det, 1), False)
    low = np.fmin(np.fmin(m["d_l"].to_numpy(float), m["d_r"].to_numpy(float)),
                  m["d_s"].to_numpy(float))  # fmt: skip
    out = pd.DataFrame(
        {
            "run": pd.Categorical(m["run"].astype(str)),
            "robot": pd.Categorical(m["robot"].astype(str)),
            "channel": pd.Categorical([label] * len(m)),
            "t_ns": m["t_ns"].to_numpy(dtype=np.int64),
            "computed": m["computed"].to_numpy(dtype=bool),
            "detected": det,
            "onset": det & ~prev,
            "n_populations": m["n_populations"].to_numpy(dtype=np.int64),
            "population_id": m["population_id"].to_numpy(dtype=np.int64),
            "x": m["x"].to_numpy(dtype=float),
            "diagnosis": pd.Categorical([None] * len(m), categories=["undiagnosed"]),
            "d_est": m["d_est"].to_numpy(dtype=float),  # the lowest of the channels'
            "d_true": low,
            "d_l": m["d_l"].to_numpy(dtype=float),
            "d_r": m["d_r"].to_numpy(dtype=float),
            "d_s": m["d_s"].to_numpy(dtype=float),
        }
    )
    validate_timeline(out)
    return out


def reading_task(job: ReadingJob) -> dict[str, Any]:
    """Order 0 of one replicate measured under a reading: rows, onsets, limit, candidates."""
    from aapd_tools.model.detect import run_detection
    from aapd_tools.reproduce.tasks import simulate_replicate

    t = job.task
    res = simulate_replicate(t)
    channels = (Channel.motor, Channel.sensor) if job.robot else t.channels
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        det = run_detection(res.telemetry, t.config, None, channels, t.run)
    tl = robot_timeline(det.timeline, str(t.channels[0])) if job.robot else det.timeline
    m = compute_metrics(tl, count_from=job.count_from)
    ons = m.onsets[[c for c in ONSET_KEEP if c in m.onsets.columns]]
    cands = [
        {"robot": c.robot, "channel": c.channel, "d_l": c.d_l, "d_r": c.d_r, "d_s": c.d_s}
        for c in det.candidates
    ]
    return {"run": t.run, "rows": rows_json(m.rows), "onsets": rows_json(ons),
            "limit": rows_json(m.limit), "candidates": cands}  # fmt: skip


def base_tasks(
    ctx: Context,
    *,
    seed: int,
    label: str,
    overrides: dict[str, Any],
    channels: Sequence[Channel] = (Channel.motor, Channel.sensor),
    ranges: Sequence[float] = (0.75, 0.85, 0.95),
) -> dict[tuple[Channel, float], list[Task]]:
    """The order-0 tasks of Table 2's cells (`table2_cells`'s, not run), per cell."""
    out = {}
    for ch in channels:
        for lo in ranges:
            ov = {"channel": ch, "healthy_range": (lo, 1.0), **overrides}
            cell = f"t2{label}-{ch}-{lo}"
            out[(ch, lo)] = [
                ctx.task(
                    cell, "single-degrading", ov, replicate=k, order=0, channels=(ch,), seed=seed
                )
                for k in range(ctx.reps(minimum=2))
            ]
    return out


def run_reading(ctx: Context, tasks: Sequence[Task], reading: Reading) -> list[dict[str, Any]]:
    """`reading_task` of every task (cached, on the context's executor)."""
    jobs = [ReadingJob(t, reading.count_from, reading.robot) for t in tasks]
    if ctx.grow:
        ctx.grow(len(jobs))
    return run_tasks(reading_task, jobs, executor=ctx.executor, cache=ctx.cache,
                     experiment="earliness", keys=[j.key() for j in jobs],
                     advance=ctx.advance)  # fmt: skip


def _delta(results: Sequence[dict[str, Any]], ch: str, how: str, d0: float) -> float:
    """Median δ of a cell's results under a δ reading (module docstring)."""
    if how == "onsets":
        return float(summary_of(results, ch).get("delta_tp", math.nan))
    if how == "first":
        ons = [o for res in results for o in res.get("onsets", [])
               if o["channel"] == ch and o["tp"]]  # fmt: skip
        first: dict[tuple[str, str], tuple[float, float]] = {}
        for o in ons:
            k = (o["run"], o["robot"])
            if k not in first or o["t_s"] < first[k][0]:
                first[k] = (o["t_s"], o["delta"])
        vals = [d for _, d in first.values() if d is not None]
    else:
        vals = []
        for res in results:
            for c in res.get("candidates", []):
                if c["channel"] != ch:
                    continue
                d = c["d_s"] if ch == Channel.sensor else _fmin(c["d_l"], c["d_r"])
                if d is not None and math.isfinite(d) and d <= d0:
                    vals.append(d)
    return float(np.median(vals)) if vals else math.nan


def _fmin(a: float | None, b: float | None) -> float:
    vals = [v for v in (a, b) if v is not None and math.isfinite(v)]
    return min(vals) if vals else math.nan


def pairs(results: Sequence[dict[str, Any]], ch: str, reading: Reading) -> tuple[float, float]:
    """(δ, Ψ_T) medians of one cell's results under ``reading``."""
    psi = float(summary_of(results, ch).get("psi_t", math.nan))
    return _delta(results, ch, reading.delta, 0.75), psi


def frontier(results: Sequence[dict[str, Any]], ch: str, deltas: Sequence[float]) -> np.ndarray:
    """Median ideal Ψ_T at each δ over the results' rows where Ψ_T is defined."""
    rows = pd.DataFrame([r for res in results for r in res.get("rows", [])
                         if r["channel"] == ch])  # fmt: skip
    lim = pd.DataFrame([p for res in results for p in res.get("limit", [])
                        if p["channel"] == ch], columns=list(PROFILE_COLUMNS))  # fmt: skip
    if rows.empty:
        return np.full(len(deltas), np.nan)
    rows["psi_t"] = pd.to_numeric(rows["psi_t"], errors="coerce").astype(float)
    lim = lim.astype({"d_true": float, "psi_t": float})
    ideal = ideal_psi_t(rows, lim, deltas)
    ok = np.isfinite(ideal[:, 0]) if len(deltas) else np.zeros(len(rows), bool)
    return np.median(ideal[ok], axis=0) if ok.any() else np.full(len(deltas), np.nan)

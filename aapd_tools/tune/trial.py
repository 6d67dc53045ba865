"""One trial of `aapd tune`: a config scored on a seed set of single-degrading runs.

Seed sets (`SeedSet`): trials see only the *training* seeds; the winner (and the
paper's parameters beside it) are scored once on the *held-out* seeds, a different base
seed that no trial reads (`tests/tune` proves it). Defaults: training seed 1000,
held-out seed 9000 (neither is the seed 0 of `aapd reproduce`).

A trial runs the `single-degrading` scenario of Table 2 (one degrading robot, healthy
robots in (0.75, 1), order 0) per channel; each replicate is simulated once, its
telemetry kept under the tune folder and re-read by every later trial, and detected on
an `aapd_tools.execute` executor (as `aapd reproduce`). Scores per channel (d0 = 0.75):
median Ψ_T over the degrading robots, pooled Ψ_F (time-pooled over every healthy
robot-time: the median is 0 almost always, so it could not hold a budget), median
δ_TP, pooled F_β (β = 1), median latency (s from the first counted faulty sample to the
first true-positive onset; a degrading robot never caught counts the rest of its run).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import run_detection
from aapd_tools.model.metrics import compute_metrics
from aapd_tools.telemetry import read_table, write_table
from aapd_tools.units import NS_PER_S
from aapd_tools.vocab import Channel

__all__ = ["HELD_OUT_SEED", "TRAIN_SEED", "SeedSet", "TrialJob", "run_job", "score_results"]

TRAIN_SEED = 1000
HELD_OUT_SEED = 9000
CHANNELS = (Channel.motor.value, Channel.sensor.value)


@dataclass(frozen=True)
class SeedSet:
    """A base seed and replicates 0..n−1 of it, per channel."""

    name: str
    seed: int
    replicates: int
    duration_s: float = 900.0


@dataclass(frozen=True)
class TrialJob:
    """One replicate of one channel detected with one config (picklable).

    ``sudden`` > 0: a replicate of the `sudden` scenario (Fig. 11: that many robots drop to
    2/3 of their coefficients at 5 min, the rest static in (0.75, 1)) instead of the
    single-degrading one; only its false-positive time is scored (`score_results`).
    """

    config: ModelConfig
    channel: str
    seeds: SeedSet
    replicate: int
    folder: str  # where the replicate's telemetry is kept
    sudden: int = 0

    @property
    def telemetry(self) -> Path:
        s = self.seeds
        what = f"sudden{self.sudden}" if self.sudden else self.channel  # sudden: both channels
        return Path(self.folder) / f"{s.name}-{s.seed}-{what}-r{self.replicate}.parquet"


def _table(job: TrialJob):
    path = job.telemetry
    if path.is_file():
        return read_table(path)[0]
    from aapd_tools.sim import simulate  # the tuner drives the simulator, as reproduce does

    if job.sudden:
        scenario = "sudden"
        ov: dict[str, Any] = {"sudden_robots": job.sudden, "duration_s": job.seeds.duration_s}
    else:
        scenario = "single-degrading"
        ov = {"channel": job.channel, "healthy_range": (0.75, 1.0),
              "duration_s": job.seeds.duration_s}  # fmt: skip
    res = simulate(scenario, seed=job.seeds.seed, replicates=1,
                   first_replicate=job.replicate, overrides=ov)[0]  # fmt: skip
    path.parent.mkdir(parents=True, exist_ok=True)
    write_table(res.telemetry, path, force=True)
    return res.telemetry


def run_job(job: TrialJob) -> dict[str, Any]:
    """Detect one replicate; its metric rows and onsets (JSON-able)."""
    table = _table(job)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        det = run_detection(table, job.config, None, (job.channel,), f"r{job.replicate}")
    tl = det.timeline
    m = compute_metrics(tl)
    rows = m.rows
    ons = m.onsets
    out_rows = []
    for r in rows.itertuples(index=False):
        out_rows.append({
            "robot": str(r.robot),
            "psi_t": None if not math.isfinite(r.psi_t) else float(r.psi_t),
            "time_tp_s": float(r.time_tp_s), "time_fp_s": float(r.time_fp_s),
            "time_fn_s": float(r.time_fn_s), "time_healthy_s": float(r.time_healthy_s),
            "time_faulty_s": float(r.time_faulty_s),
        })  # fmt: skip
    tp = ons[ons["tp"].astype(bool)]
    return {
        "channel": job.channel,
        "replicate": job.replicate,
        "sudden": job.sudden,
        "rows": out_rows,
        "delta_tp": [float(d) for d in tp["delta"]],
        "latency_s": _latency(tl, tp),
        "fp_onsets": int(ons["fp"].astype(bool).sum()),
    }


def _latency(tl, tp) -> list[float]:
    """Per degrading robot: s from its first counted faulty sample to its first TP onset."""
    out = []
    counted = tl.groupby("robot", observed=True)["computed"].cummax().to_numpy(dtype=bool)
    faulty = (tl["d_true"].to_numpy() <= 0.75) & counted
    t = tl["t_ns"].to_numpy()
    robots = tl["robot"].astype(str).to_numpy()
    for robot in np.unique(robots[faulty]):
        sel = faulty & (robots == robot)
        first = t[sel].min()
        last = t[robots == robot].max()
        hits = tp.loc[tp["robot"].astype(str) == robot, "t_ns"].to_numpy()
        hits = hits[hits >= first]
        end = hits.min() if hits.size else last
        out.append(float((end - first) / NS_PER_S))
    return out


def score_results(results: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Per channel: psi_t (median), psi_f (pooled), delta_tp (median), fbeta, latency_s,
    fp_per_robot_hour (false-positive onsets per healthy robot-hour, pooled) of the
    single-degrading results; with sudden-drop results also ``psi_f_sudden``, their
    pooled Ψ_F."""
    out = {}
    for ch in CHANNELS:
        res = [r for r in results if r["channel"] == ch and not r.get("sudden")]
        drops = [row for r in results if r["channel"] == ch and r.get("sudden")
                 for row in r["rows"]]  # fmt: skip
        if not res:
            continue
        rows = [row for r in res for row in r["rows"]]
        psi_t = [row["psi_t"] for row in rows if row["psi_t"] is not None]
        healthy = sum(row["time_healthy_s"] for row in rows)
        fp = sum(row["time_fp_s"] for row in rows)
        tp = sum(row["time_tp_s"] for row in rows)
        fn = sum(row["time_fn_s"] for row in rows)
        deltas = [d for r in res for d in r["delta_tp"]]
        lat = [x for r in res for x in r["latency_s"]]
        denom = 2 * tp + fn + fp
        out[ch] = {
            "psi_t": float(np.median(psi_t)) if psi_t else math.nan,
            "psi_f": fp / healthy if healthy else math.nan,
            "delta_tp": float(np.median(deltas)) if deltas else math.nan,
            "fbeta": 2 * tp / denom if denom else math.nan,
            "latency_s": float(np.median(lat)) if lat else math.nan,
            "tp_onsets": float(len(deltas)),
        }
        if healthy and all("fp_onsets" in r for r in res):  # (results cached before it lack it)
            fp_on = sum(int(r["fp_onsets"]) for r in res)
            out[ch]["fp_per_robot_hour"] = fp_on / (healthy / 3600.0)
        if drops:
            dh = sum(row["time_healthy_s"] for row in drops)
            dfp = sum(row["time_fp_s"] for row in drops)
            out[ch]["psi_f_sudden"] = dfp / dh if dh else math.nan
    return out

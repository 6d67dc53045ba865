"""One replicate of one experiment cell: simulate (open or closed loop), detect, measure.

`Task` is a picklable description; `run_task` runs it in a worker and returns a small
JSON-able dict (`aapd_tools.reproduce.cache` stores it):

- ``rows``/``onsets``/``limit``: `aapd_tools.model.metrics` rows, onsets and
  earliness-limit profile of an offline detection pass (order given by the task's
  repertoire), when ``order`` is set;
- ``candidates``: the pass's candidates for the next order's Y (paratopes as lists);
- ``recalls``: the closed-loop monitor's recalls (time, robot, channel, diagnosis,
  ground truth at the recall), when ``closed_loop`` is set;
- ``swarm``: resources deposited, power consumed, robots lost (battery / immobile),
  final d_l, d_r of every robot.

Offline orders 1-2 re-read the replicate's telemetry from ``telemetry_path`` (written by
the order-0 task) instead of simulating again.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import run_detection
from aapd_tools.model.metrics import compute_metrics, rows_json
from aapd_tools.model.repertoire import Candidate, Repertoire
from aapd_tools.reproduce.cache import code_fingerprint, digest
from aapd_tools.reproduce.closed_loop import AapdPolicyFactory
from aapd_tools.sim import SimResult, simulate
from aapd_tools.telemetry import read_table, write_table
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S
from aapd_tools.vocab import Channel

__all__ = [
    "ClosedLoop",
    "ReplicateSpec",
    "Task",
    "candidates_from",
    "repertoire_digest",
    "run_task",
    "simulate_replicate",
]

#: The onset columns a task keeps (and a context rebuilds its onsets table with).
ONSET_KEEP = (
    "run",
    "robot",
    "channel",
    "t_s",
    "delta",
    "tp",
    "fp",
    "diagnosis",
    "true_category",
    "diagnosed",
    "correct",
)


def repertoire_digest(rep: Repertoire | None) -> str | None:
    """Hash of a repertoire's contents (order, channels, paratope bytes)."""
    if rep is None:
        return None
    parts = [str(rep.order)]
    for ch in rep.channels:
        arr = np.ascontiguousarray(rep.paratopes[ch], dtype=np.float64)
        parts.append(f"{ch}:{digest(arr.tobytes())}:{'|'.join(map(str, rep.labels(ch)))}")
    return digest(parts)


@dataclass(frozen=True)
class ClosedLoop:
    """The AAPD monitor live in the simulator (`aapd_tools.reproduce.closed_loop`).

    Attributes:
        repertoires: per channel its Y (None: order 0 on it).
        channels: channels monitored.
        instant: reset in place (Figs. 7-8) or return to base (Figs. 9, 13).
        oracle: (channel, d0) pairs recalled by ground truth instead of a monitor
            (`AapdPolicy`'s ``oracle``; the foraging section's split by channel).
        recall: (slots, order) of `AapdPolicy`'s recall slots (None: every detection
            recalled at once, the paper's policy).
    """

    repertoires: dict[str, Repertoire | None] = field(default_factory=dict)
    channels: tuple[str, ...] = (Channel.motor, Channel.sensor)
    instant: bool = False
    oracle: tuple[tuple[str, float], ...] = ()
    recall: tuple[int, str] | None = None

    def key(self) -> dict[str, Any]:
        """What identifies it in a cache key."""
        key = {
            "y": {c: repertoire_digest(r) for c, r in sorted(self.repertoires.items())},
            "channels": list(self.channels),
            "instant": self.instant,
        }
        if self.oracle:  # (absent otherwise, so earlier cache keys stay valid)
            key["oracle"] = [list(o) for o in self.oracle]
        if self.recall is not None:  # (likewise)
            key["recall"] = list(self.recall)
        return key


@dataclass(frozen=True)
class Task:
    """One replicate of one cell (see module docstring).

    Attributes:
        cell: label of the cell (e.g. ``motor-0.75``); runs are named ``cell/r<k>``.
        scenario: simulator scenario name.
        overrides: scenario ``--set`` values.
        seed: run seed.
        replicate: replicate index k.
        config: model parameters (detection and closed loop).
        order: offline detection order (None: no offline pass).
        repertoire: Y of the offline pass (order ≥ 1).
        channels: offline channels.
        closed_loop: run the monitor live (None: open loop / built-in maintenance).
        telemetry_path: where the replicate's telemetry is kept for later orders.
        swarm: also return the foraging statistics.
    """

    cell: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...] = ()
    seed: int = 0
    replicate: int = 0
    config: ModelConfig = field(default_factory=ModelConfig)
    order: int | None = None
    repertoire: Repertoire | None = None
    channels: tuple[str, ...] = (Channel.motor, Channel.sensor)
    closed_loop: ClosedLoop | None = None
    telemetry_path: str | None = None
    swarm: bool = False

    @property
    def run(self) -> str:
        """Run id of this replicate."""
        return f"{self.cell}/r{self.replicate}"

    def sim_key(self) -> str:
        """Hash of what fixes the simulated telemetry."""
        loop = self.closed_loop.key() if self.closed_loop else None
        cfg = self.config.config_hash() if self.closed_loop else None
        return digest(
            [self.scenario, sorted(self.overrides), self.seed, self.replicate, loop, cfg,
             code_fingerprint()]
        )  # fmt: skip

    def key(self) -> str:
        """Cache key: everything that fixes the result."""
        return digest(
            [
                self.sim_key(),
                self.cell,
                self.order,
                repertoire_digest(self.repertoire),
                list(self.channels),
                self.config.config_hash(),
                self.swarm,
            ]
        )


class ReplicateSpec(Protocol):
    """What names one simulated replicate: every reproduce task carries these fields."""

    @property
    def scenario(self) -> str: ...
    @property
    def overrides(self) -> tuple[tuple[str, Any], ...]: ...
    @property
    def seed(self) -> int: ...
    @property
    def replicate(self) -> int: ...


def simulate_replicate(task: ReplicateSpec, **kw: Any) -> SimResult:
    """The one replicate ``task`` names, simulated (``kw``: more `simulate` options)."""
    return simulate(
        task.scenario,
        seed=task.seed,
        replicates=1,
        first_replicate=task.replicate,
        overrides=dict(task.overrides),
        **kw,
    )[0]


def _simulate(task: Task):
    factory = None
    if task.closed_loop is not None:
        cl = task.closed_loop
        factory = AapdPolicyFactory(
            config=task.config,
            repertoires=dict(cl.repertoires),
            channels=cl.channels,
            instant=cl.instant,
            oracle=dict(cl.oracle),
            recall_slots=None if cl.recall is None else cl.recall[0],
            recall_order="severity" if cl.recall is None else cl.recall[1],
        )
    res = simulate_replicate(task, policy_factory=factory)
    policy = factory.made.get(task.replicate) if factory else None
    return res, policy


def _swarm_stats(table: pd.DataFrame, events: pd.DataFrame) -> dict[str, Any]:
    kinds = events["kind"].astype(object).to_numpy()
    detail = events["detail"].astype(object).to_numpy()
    last = table.groupby("robot", observed=True).tail(1)
    power = table["power"].to_numpy(dtype=np.float64, na_value=np.nan)
    return {
        "deposited": int((kinds == "deposited").sum()),
        "collected": int((kinds == "collected").sum()),
        "power": float(np.nansum(power) * SAMPLE_PERIOD_S),
        "lost_battery": int(((kinds == "lost") & (detail == "battery")).sum()),
        "lost_immobile": int(((kinds == "lost") & (detail == "immobile")).sum()),
        "recalled": int((kinds == "recalled").sum()),
        "final": {
            str(r): [float(a), float(b)]
            for r, a, b in zip(last["robot"].astype(object), last["d_l"], last["d_r"], strict=True)
        },
    }


def run_task(task: Task) -> dict[str, Any]:
    """Run one task (module docstring); a JSON-able dict."""
    out: dict[str, Any] = {"cell": task.cell, "replicate": task.replicate, "run": task.run}
    path = Path(task.telemetry_path) if task.telemetry_path else None
    policy = None
    events = None
    if path is not None and path.is_file():
        table, _ = read_table(path)
    else:
        res, policy = _simulate(task)
        table, events = res.telemetry, res.events
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write_table(table, path, force=True)
    if task.swarm and events is not None:
        out["swarm"] = _swarm_stats(table, events)
    if policy is not None:
        out["recalls"] = [
            {
                "t_s": r.t_ns / NS_PER_S,
                "robot": r.robot,
                "channel": r.channel,
                "diagnosis": r.diagnosis,
                "d_l": r.d_l,
                "d_r": r.d_r,
                "d_s": r.d_s,
                "d_est": None if math.isnan(r.d_est) else r.d_est,
            }
            for r in policy.recalls
        ]
    if task.order is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)
            det = run_detection(table, task.config, task.repertoire, task.channels, task.run)
        m = compute_metrics(det.timeline)
        out["rows"] = rows_json(m.rows)
        ons = m.onsets[[c for c in ONSET_KEEP if c in m.onsets.columns]]
        out["onsets"] = rows_json(ons)
        out["limit"] = rows_json(m.limit)
        out["candidates"] = [
            {
                "run": c.run,
                "robot": c.robot,
                "channel": c.channel,
                "t_ns": int(c.t_ns),
                "population_id": int(c.population_id),
                "x": float(c.x),
                "paratope": np.asarray(c.paratope).tolist(),
                "d_l": c.d_l,
                "d_r": c.d_r,
                "d_s": c.d_s,
            }
            for c in det.candidates
        ]
    return out


def candidates_from(results: list[dict[str, Any]]) -> list[Candidate]:
    """The candidates of task results, as `Candidate` records, in run then time order."""
    out = []
    for res in results:
        for c in res.get("candidates", []):
            nan = float("nan")
            out.append(
                Candidate(
                    c["run"],
                    c["robot"],
                    c["channel"],
                    int(c["t_ns"]),
                    int(c["population_id"]),
                    float(c["x"]),
                    np.asarray(c["paratope"], dtype=np.float64),
                    nan if c["d_l"] is None else float(c["d_l"]),
                    nan if c["d_r"] is None else float(c["d_r"]),
                    nan if c["d_s"] is None else float(c["d_s"]),
                )
            )
    return out

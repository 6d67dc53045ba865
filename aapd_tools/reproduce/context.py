"""What every experiment gets: executor, cache, replicate counts, run helpers, figures.

`Context.offline` is the paper's offline protocol (Table 2, Figs. 10-11): simulate and
run order 0 on every replicate, then for n = 1, 2 give replicate i the Y_n built from
every *other* replicate's order-(n−1) detections (leave-one-out, as in the training
protocol of §Problem Definition and Parameter Tuning, arXiv 2412.19942) and run order n
on it; Y_n built from all replicates is returned too (for deployment on other
experiments).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from aapd_tools.execute.cache import Cache
from aapd_tools.execute.executor import Executor, run_tasks
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.earliness import PROFILE_COLUMNS
from aapd_tools.model.metrics import MetricsConfig, summarise
from aapd_tools.model.paratopes import CHANNEL_COLUMNS
from aapd_tools.model.repertoire import Candidate, Repertoire, build_repertoire
from aapd_tools.reproduce.tasks import ONSET_KEEP, Task, candidates_from, run_task

__all__ = ["Context", "Offline", "Section", "summary_of"]


@dataclass
class Section:
    """One section of REPRODUCTION.md.

    Attributes:
        name: experiment target name.
        title: heading.
        body: markdown (tables, notes).
        figures: file names under ``figures/``.
        data: JSON-able numbers (``--json`` and reproduction.json).
        checks: (bar, passed) pairs of the fidelity bars it tests (docs/design.md §8).
    """

    name: str
    title: str
    body: str
    figures: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    checks: list[tuple[str, bool]] = field(default_factory=list)


@dataclass
class Offline:
    """Results of `Context.offline`: per order the task results, the Ys used."""

    results: dict[int, list[dict[str, Any]]]
    loo: dict[int, dict[str, Repertoire]]
    full: dict[int, Repertoire]
    base: list[Task] = field(default_factory=list)


def summary_of(results: Sequence[dict[str, Any]], channel: str, **filters: Any) -> dict[str, Any]:
    """`aapd_tools.model.metrics.summarise` of task results for one channel ({} if none).

    ``filters``: ``robot="tb3_0"`` keeps only that robot's rows and onsets.
    """
    rows = [r for res in results for r in res.get("rows", [])]
    ons = [o for res in results for o in res.get("onsets", [])]
    lim = [p for res in results for p in res.get("limit", [])]
    for k, v in filters.items():
        rows = [r for r in rows if r.get(k) == v]
        ons = [o for o in ons if o.get(k) == v]
        lim = [p for p in lim if p.get(k) == v]
    if not rows:
        return {}
    rdf = pd.DataFrame(rows)
    for c in ("psi_t", "psi_f", "fbeta"):
        rdf[c] = pd.to_numeric(rdf[c], errors="coerce").astype(float)
    odf = pd.DataFrame(ons, columns=list(ONSET_KEEP))
    odf["delta"] = pd.to_numeric(odf["delta"], errors="coerce").astype(float)
    for c in ("tp", "fp", "diagnosed", "correct"):
        odf[c] = odf[c].fillna(False).astype(bool)
    ldf = pd.DataFrame(lim, columns=list(PROFILE_COLUMNS))
    ldf = ldf.astype({"d_true": float, "psi_t": float})
    return summarise(rdf, odf, MetricsConfig(), ldf).get(channel, {})


@dataclass
class Context:
    """Shared state of one reproduction run.

    Attributes:
        executor: where replicate tasks run.
        cache: the result cache (``OUT/cache``).
        out: output folder (figures go to ``out/figures``).
        replicates: R (paper: 10).
        quick: fewer replicates, shorter runs, coarser grids.
        seed: base run seed.
        config: model parameters (the paper's, joint reading).
        advance: progress callback (tasks finished).
        grow: progress callback (tasks added).
        store: results shared between experiments of one run (training Ys, Fig. 12).
        duration_override_s: run length instead of 900 / 450 s (smoke tests).
    """

    executor: Executor
    cache: Cache
    out: Path
    replicates: int = 10
    quick: bool = False
    seed: int = 0
    config: ModelConfig = field(default_factory=ModelConfig)
    advance: Callable[[int], None] | None = None
    grow: Callable[[int], None] | None = None
    store: dict[str, Any] = field(default_factory=dict)
    duration_override_s: float | None = None

    # -- sizes ------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Simulated seconds per replicate: 900 (paper), 450 in quick mode."""
        if self.duration_override_s is not None:
            return float(self.duration_override_s)
        return 450.0 if self.quick else 900.0

    def reps(self, fraction: float = 1.0, minimum: int = 1) -> int:
        """Replicates for a grid: ``fraction`` of R (at least ``minimum``)."""
        return max(minimum, round(self.replicates * fraction))

    def per_point(self, fraction: float = 1.0) -> int:
        """Replicates per point of a sweep: ``fraction`` of R (≥ 1), one when quick."""
        return 1 if self.quick else self.reps(fraction, minimum=1)

    def grid(self, full: Sequence[Any], quick: Sequence[Any]) -> list[Any]:
        """The full grid, or the quick one."""
        return list(quick if self.quick else full)

    @property
    def figures(self) -> Path:
        """Folder of the figures (created)."""
        p = self.out / "figures"
        p.mkdir(parents=True, exist_ok=True)
        return p

    # -- running ----------------------------------------------------------------
    def task(
        self, cell: str, scenario: str, overrides: dict[str, Any] | None = None, **kwargs: Any
    ) -> Task:
        """A task with the run's seed, config and duration filled in."""
        ov = {"duration_s": self.duration_s, **(overrides or {})}
        kwargs.setdefault("seed", self.seed)
        kwargs.setdefault("config", self.config)
        return Task(cell, scenario, tuple(sorted(ov.items())), **kwargs)

    def run(self, tasks: Sequence[Task]) -> list[dict[str, Any]]:
        """Results of the tasks (cached ones are not run again), in task order."""
        if self.grow:
            self.grow(len(tasks))
        return run_tasks(
            run_task,
            tasks,
            executor=self.executor,
            cache=self.cache,
            experiment="tasks",
            keys=[t.key() for t in tasks],
            advance=self.advance,
        )

    def run_with(
        self, fn: Callable[[Any], dict[str, Any]], tasks: Sequence[Any], experiment: str
    ) -> list[dict[str, Any]]:
        """Results of ``fn`` over tasks that carry their own ``key()`` (cached alike)."""
        if self.grow:
            self.grow(len(tasks))
        return run_tasks(
            fn, tasks, executor=self.executor, cache=self.cache, experiment=experiment,
            keys=[t.key() for t in tasks], advance=self.advance,
        )  # fmt: skip

    def telemetry_path(self, task: Task) -> str | None:
        """Where a replicate's telemetry is kept between offline orders."""
        if self.cache.root is None:
            return None
        return str(self.cache.root / "telemetry" / f"{task.sim_key()}.parquet")

    def offline(
        self,
        cell: str,
        scenario: str,
        overrides: dict[str, Any] | None,
        channels: Sequence[str],
        max_order: int,
        *,
        reps: int | None = None,
        seed: int | None = None,
        config: ModelConfig | None = None,
        keep: Callable[[Candidate], bool] | None = None,
        fixed: Mapping[int, Repertoire | None] | None = None,
        cleanup: bool = True,
    ) -> Offline:
        """The offline protocol of the module docstring.

        Args:
            cell: cell label.
            scenario: scenario name; ``overrides`` its ``--set`` values.
            channels: channels detected.
            max_order: highest order run (0-2).
            reps: replicates (default R).
            seed: run seed (default the context's).
            config: model config (default the context's).
            keep: which candidates may enter Y (default all).
            fixed: per order a given Y for every replicate instead of leave-one-out
                (e.g. the training Ys).
            cleanup: delete the kept telemetry at the end (else call `cleanup`).
        """
        cfg = config or self.config
        n = reps or self.replicates
        base = [
            self.task(
                cell,
                scenario,
                overrides,
                replicate=k,
                order=0,
                channels=tuple(channels),
                seed=self.seed if seed is None else seed,
                config=cfg,
            )
            for k in range(n)
        ]
        base = [dataclasses.replace(t, telemetry_path=self.telemetry_path(t)) for t in base]
        results = {0: self.run(base)}
        loo: dict[int, dict[str, Repertoire]] = {}
        full: dict[int, Repertoire] = {}
        dims = {c: CHANNEL_COLUMNS[c] for c in channels}
        for order in range(1, max_order + 1):
            if fixed is not None:
                y = fixed[order]
                tasks = [dataclasses.replace(t, order=order, repertoire=y) for t in base]
                results[order] = self.run(tasks)
                continue
            cands = [c for c in candidates_from(results[order - 1]) if keep is None or keep(c)]
            kw: dict[str, Any] = {"order": order, "config": cfg, "channels": tuple(channels),
                                  "dims": dims}  # fmt: skip
            built = self.build_repertoires(cands, [()] + [(t.run,) for t in base], **kw)
            full[order] = built[0]
            loo[order] = {t.run: y for t, y in zip(base, built[1:], strict=True)}
            tasks = [
                dataclasses.replace(t, order=order, repertoire=loo[order][t.run]) for t in base
            ]
            results[order] = self.run(tasks)
        off = Offline(results, loo, full, base)
        if cleanup:
            self.cleanup(off)
        return off

    def build_repertoires(
        self, cands: Sequence[Candidate], excludes: Sequence[tuple[str, ...]], **kw: Any
    ) -> list[Repertoire]:
        """`build_repertoire` of ``cands`` once per ``excludes`` entry (runs left out).

        The builds are independent, so they run on the executor (each u test of a
        leave-one-out Y over ~1700 candidates takes ~1 s); results in ``excludes`` order,
        the same as building them here.
        """
        jobs = [(list(cands), tuple(ex), dict(kw)) for ex in excludes]
        if len(jobs) <= 1 or self.executor.workers <= 1:
            return [_build(job) for job in jobs]
        out: list[Repertoire | None] = [None] * len(jobs)
        for i, rep in self.executor.map_unordered(_build, jobs):
            out[i] = rep
        return [r for r in out if r is not None]

    def cleanup(self, off: Offline) -> None:
        """Delete the telemetry an offline run kept for its later orders."""
        for t in off.base:
            if t.telemetry_path:
                Path(t.telemetry_path).unlink(missing_ok=True)


def _build(job: tuple[list[Candidate], tuple[str, ...], dict[str, Any]]) -> Repertoire:
    """One `build_repertoire` (a picklable top-level function for the executor)."""
    cands, exclude, kw = job
    return build_repertoire(cands, exclude_runs=exclude, **kw)


def mean_size(reps: dict[str, Repertoire], channel: str) -> float:
    """Mean |Y| over leave-one-out repertoires."""
    return float(np.mean([r.size(channel) for r in reps.values()])) if reps else float("nan")


__all__ += ["mean_size"]

"""`reproduce`: run the named experiments and write OUT/REPRODUCTION.md (+ .html, figures, JSON)."""

from __future__ import annotations

import json
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from aapd_tools.atomic import atomic_file, check_writable, os_error_text
from aapd_tools.errors import ConfigError, OutputError
from aapd_tools.execute.cache import Cache, to_json
from aapd_tools.execute.executor import Executor, make_executor
from aapd_tools.model.config import ModelConfig
from aapd_tools.reproduce.context import Context, Section
from aapd_tools.reproduce.experiments import EXPERIMENTS, ORDER
from aapd_tools.reproduce.writer import html_beside, render, splice

__all__ = ["ReproduceResult", "reproduce", "resolve_targets"]

#: Experiments ``all`` leaves out (run by name): `beyond` reruns most of the paper's
#: scenarios once per variant, so it is not part of the paper's reproduction.
ON_REQUEST = frozenset({"beyond"})

#: Default replicates per mode.
DEFAULT_REPLICATES = {False: 10, True: 2}


@dataclass(frozen=True)
class ReproduceResult:
    """What a reproduction wrote."""

    report: Path
    sections: list[Section]
    elapsed_s: float
    tasks: int
    cache_hits: int
    cache_shared: int = 0  # hits on results this run stored (tasks experiments share)
    cache_dir: Path | None = None
    quick: bool = False


def resolve_targets(names: Sequence[str]) -> list[str]:
    """Experiment names in report order; ``all`` (or none) means every one but `ON_REQUEST`.

    Raises:
        ConfigError: an unknown name (the known ones are listed).
    """
    if not names or "all" in names:
        return [n for n in ORDER if n not in ON_REQUEST or n in names]
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        msg = f"unknown experiment {unknown[0]!r} (known: all, {', '.join(ORDER)})"
        raise ConfigError(msg)
    return [n for n in ORDER if n in set(names)]


def reproduce(
    names: Sequence[str],
    *,
    out: Path | str,
    replicates: int | None = None,
    quick: bool = False,
    workers: int | None = None,
    seed: int = 0,
    config: ModelConfig | None = None,
    executor: Executor | None = None,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
    command: str | None = None,
    duration_s: float | None = None,
    into: Path | str | None = None,
) -> ReproduceResult:
    """Run experiments and write ``out/REPRODUCTION.md``, ``out/reproduction.json``.

    Args:
        names: experiment targets (`EXPERIMENTS` keys) or ``all``.
        out: output folder (created); ``out/cache`` keeps per-replicate results, so a
            rerun (or an interrupted run) only computes what is missing.
        replicates: R (default 10, quick 2).
        quick: shorter runs and coarser grids (the CI smoke test).
        workers: processes (default: one per core; 1 runs in this process).
        seed: base run seed.
        config: model parameters (default: the paper's).
        executor: an `Executor` to use instead of a local pool (not closed here); every
            executor gives the same numbers (`aapd_tools.execute`).
        force: replace an existing REPRODUCTION.md (the cache is always reused).
        progress: ``(done, total)`` callback per finished task.
        command: the command line written at the top of the report.
        duration_s: simulated seconds per replicate instead of 900 (quick: 450); for
            smoke tests, the report says so.
        into: an existing REPRODUCTION.md whose sections of this run are replaced (or
            appended) one by one (`writer.splice`), every other line kept; each with
            this run's provenance under its heading.

    Raises:
        ConfigError: unknown experiment or bad replicates.
        OutputError: the report exists and ``force`` is not set, or ``out`` is a file.
    """
    targets = resolve_targets(names)
    into_path = None if into is None else _into(Path(into))
    reps = _replicates(quick, replicates, duration_s)
    out, report = _out_dir(Path(out), force)
    cache = Cache(out / "cache")
    own = executor is None
    ex = executor or make_executor(workers)
    count, grow, advance = _counters(progress)
    ctx = Context(
        ex,
        cache,
        out,
        replicates=reps,
        quick=quick,
        seed=seed,
        config=config or ModelConfig(),
        advance=advance,
        grow=grow,
        duration_override_s=duration_s,
    )
    t0 = time.perf_counter()
    sections = []
    try:
        for name in targets:
            sections.append(EXPERIMENTS[name](ctx))
    finally:
        if own:
            ex.close()
    elapsed = time.perf_counter() - t0
    header = {
        "command": command or "aapd reproduce " + shlex.join(sys.argv[2:]),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "replicates": reps,
        "quick": quick,
        "workers": ex.workers,
        "executor": getattr(ex, "kind", type(ex).__name__),
        "elapsed_s": elapsed,
        "tasks": count["total"],
        "cache_hits": cache.hits,
        "cache_shared": cache.shared,
        "cache_dir": str(cache.root),
        "matching": ctx.config.matching,
        "note": None if duration_s is None else f"Runs shortened to {duration_s:g} s.",
    }
    _write(report, out / "reproduction.json", sections, header)
    if into_path is not None:
        _splice_into(into_path, sections, header)
    return ReproduceResult(report, sections, elapsed, count["total"], cache.hits,
                           cache.shared, cache.root, quick)  # fmt: skip


def cache_line(result: ReproduceResult) -> str:
    """How many tasks ran and where the reused ones came from, in words."""
    earlier = result.cache_hits - result.cache_shared
    ran = result.tasks - result.cache_hits
    return (
        f"{result.tasks} replicate tasks: {ran} computed, {result.cache_shared} shared "
        f"between the figures and experiments of this run, {earlier} reused from an earlier run "
        f"(cache: {result.cache_dir})"
    )


__all__ += ["cache_line"]


def _replicates(quick: bool, replicates: int | None, duration_s: float | None) -> int:
    """R for the run (the mode's default when None); checks R and the run length."""
    reps = DEFAULT_REPLICATES[quick] if replicates is None else replicates
    if duration_s is not None and not duration_s > 0:
        msg = f"duration_s must be > 0, got {duration_s!r}"
        raise ConfigError(msg)
    if not isinstance(reps, int) or reps < 1:
        msg = f"replicates must be an integer ≥ 1, got {reps!r}"
        raise ConfigError(msg)
    return reps


def _out_dir(out: Path, force: bool) -> tuple[Path, Path]:
    """The output folder (created) and its REPRODUCTION.md, refused if it exists unforced."""
    if out.exists() and not out.is_dir():
        msg = f"{out}: exists and is not a directory"
        raise OutputError(msg)
    report = out / "REPRODUCTION.md"
    if report.exists() and not force:
        msg = f"{report} exists already, not overwriting (use --force)"
        raise OutputError(msg)
    if not out.exists():
        check_writable(out, folder=True)  # its parent exists and takes files
    try:
        out.mkdir(exist_ok=True)
    except OSError as err:
        msg = f"{out} not made: {os_error_text(err)}"
        raise OutputError(msg) from None
    check_writable(report, force=True)
    return out, report


def _into(path: Path) -> Path:
    """The report to splice into, checked before any work (it must exist and be writable)."""
    if not path.is_file():
        msg = f"{path}: no such report to update (--into needs an existing REPRODUCTION.md)"
        raise OutputError(msg)
    check_writable(path, force=True)
    return path


def _splice_into(path: Path, sections: list[Section], header: dict[str, Any]) -> None:
    """Replace (or append) each section in ``path``, with this run's provenance."""
    note = (
        f"**Provenance of this section.** Generated by `{header['command']}` on "
        f"{header['date']} ({header['elapsed_s']:.0f} s wall, {header['workers']} worker(s), "
        f"{header['tasks']} replicate tasks, {header['cache_hits']} of them read from the "
        "result cache of an earlier run of the same code), "
        f"R = {header['replicates']}{' (quick mode)' if header['quick'] else ''}; inserted "
        "into this file by `aapd reproduce --into`, the rest of the file untouched."
    )
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        msg = f"{path} not read: {os_error_text(err)}"
        raise OutputError(msg) from None
    for s in sections:
        text = splice(text, s, note)
    with atomic_file(path, force=True) as tmp:
        tmp.write_text(text, encoding="utf-8")
    html_beside(path, text)


def _counters(
    progress: Callable[[int, int], None] | None,
) -> tuple[dict[str, int], Callable[[int], None], Callable[[int], None]]:
    """Task counts and the context's ``grow``/``advance`` callbacks feeding ``progress``."""
    count = {"done": 0, "total": 0}

    def grow(n: int) -> None:
        count["total"] += n
        if progress:
            progress(count["done"], count["total"])

    def advance(n: int) -> None:
        count["done"] += n
        if progress:
            progress(count["done"], count["total"])

    return count, grow, advance


def _write(report: Path, doc_path: Path, sections: list[Section], header: dict[str, Any]) -> None:
    """REPRODUCTION.md, REPRODUCTION.html and reproduction.json, each written atomically."""
    text = render(sections, header)
    with atomic_file(report, force=True) as tmp:
        tmp.write_text(text, encoding="utf-8")
    html_beside(report, text)
    doc = {
        "header": header,
        "sections": {
            s.name: {"title": s.title, "data": s.data, "checks": [[b, ok] for b, ok in s.checks]}
            for s in sections
        },
    }
    with atomic_file(doc_path, force=True) as tmp:
        tmp.write_text(json.dumps(to_json(doc), sort_keys=True, indent=1), encoding="utf-8")


def summary(result: ReproduceResult) -> dict[str, Any]:
    """The ``--json`` object of a run."""
    return to_json(
        {
            "report": str(result.report),
            "elapsed_s": result.elapsed_s,
            "tasks": result.tasks,
            "cache_hits": result.cache_hits,
            "cache_shared": result.cache_shared,
            "cache_dir": str(result.cache_dir),
            "quick": result.quick,
            "warnings": [],
            "sections": [s.name for s in result.sections],
            "checks": {f"{s.name}: {b}": ok for s in result.sections for b, ok in s.checks},
        }
    )


__all__ += ["summary"]

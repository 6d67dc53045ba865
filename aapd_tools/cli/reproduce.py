"""``aapd reproduce``: every experiment of the paper beside the paper's numbers."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli import common as c
from aapd_tools.cli.common import fail, handle_errors, out_console, print_json
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import ExecutorOpt, Force, Json, Scheduler, Workers
from aapd_tools.vocab import ExperimentName, choices

__all__ = ["register"]


@contextlib.contextmanager
def _bar() -> Iterator[Callable[[int, int], None] | None]:
    """One rich bar on stderr (none when stderr is not a terminal)."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich import progress as rp

    columns = (rp.TextColumn("reproduce"), rp.BarColumn(), rp.MofNCompleteColumn(),
               rp.TimeElapsedColumn())  # fmt: skip
    with rp.Progress(*columns, console=c.real_console(c.err_console), transient=True) as bar:
        task = bar.add_task("reproduce", total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


@handle_errors
def reproduce_command(
    experiments: Annotated[
        list[str] | None,
        typer.Argument(
            metavar="EXPERIMENT",
            help=f"Experiments to run: {', '.join(choices(ExperimentName))}. [default: all]",
        ),
    ] = None,
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            metavar="DIR",
            help="Output folder: REPRODUCTION.md (and .html), figures/, cache/.",
        ),
    ] = ...,  # type: ignore[assignment]
    replicates: Annotated[
        int | None,
        typer.Option(metavar="R", help="Replicates per cell. [default: 10; 2 with --quick]"),
    ] = None,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick",
            help="A smoke test (2 replicates, 450 s runs, coarse grids), not the fidelity run.",
        ),
    ] = False,
    workers: Workers = None,
    executor: ExecutorOpt = None,
    scheduler: Scheduler = None,
    seed: Annotated[int, typer.Option(metavar="S", help="Base run seed.")] = 0,
    force: Force = False,
    into: Annotated[
        Path | None,
        typer.Option(metavar="FILE", help="Also replace (or append) these sections in FILE."),
    ] = None,
    json_out: Json = False,
) -> None:
    """Run the paper's experiments on the simulator and write DIR/REPRODUCTION.md (.html).

    Experiments: repertoires, d0-sweep, single-degrading, earliness, swarm-size,
    multi-degrading, diagnosis, complete-failure, sudden, foraging, comparison,
    compare (AAPD beside its peers), calibration, beyond (the variants and the tuned
    profile beside the paper's model) (or all).
    Results are cached per replicate under DIR/cache, so a rerun resumes. The same
    seeds give the same numbers on every executor.
    """
    from aapd_tools.execute import make_executor
    from aapd_tools.reproduce.run import cache_line, reproduce, summary

    if workers is not None and workers < 1:
        raise fail(f"--workers must be ≥ 1, got {workers}")
    ex = make_executor(workers, kind=executor, scheduler=scheduler)
    try:
        with _bar() as update:
            result = reproduce(experiments or ["all"], out=out, replicates=replicates,
                               quick=quick, executor=ex, seed=seed, force=force,
                               progress=update, into=into)  # fmt: skip
    finally:
        ex.close()
    if json_out:
        print_json(summary(result))
        return
    say = out_console.print
    say(f"wrote {result.report} ({result.elapsed_s:.0f} s)", markup=False, highlight=False)
    say(cache_line(result), markup=False, highlight=False)
    if quick:
        say("quick mode: a smoke test of the pipeline (2 replicates, short runs, coarse "
            "grids); its numbers are not the fidelity result", markup=False)  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``aapd reproduce`` to the application."""
    app.command(
        "reproduce", cls=AapdCommand, short_help="Run the paper's experiments beside its numbers."
    )(reproduce_command)

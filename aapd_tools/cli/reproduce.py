"""``aapd reproduce``: every experiment of the paper beside the paper's numbers."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from aapd_tools.cli.common import err_console, fail, handle_errors, print_json
from aapd_tools.cli.options import ExecutorOpt, Force, Json, Scheduler, Workers

__all__ = ["register"]


@contextlib.contextmanager
def _bar() -> Iterator[Callable[[int, int], None] | None]:
    """One rich bar on stderr (none when stderr is not a terminal)."""
    if not err_console.is_terminal:
        yield None
        return
    with Progress(
        TextColumn("reproduce"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("reproduce", total=None)

        def update(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        yield update


@handle_errors
def reproduce_command(
    experiments: Annotated[
        list[str] | None,
        typer.Argument(help="Experiments to run (default: all); see the list below."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (REPRODUCTION.md, figures, cache).")
    ] = None,
    replicates: Annotated[
        int | None, typer.Option(help="Replicates R (default 10; quick 2).")
    ] = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="Fewer replicates, 450 s runs, coarse grids.")
    ] = False,
    workers: Workers = None,
    executor: ExecutorOpt = None,
    scheduler: Scheduler = None,
    seed: Annotated[int, typer.Option(help="Base run seed.")] = 0,
    force: Force = False,
    json_out: Json = False,
) -> None:
    """Run the paper's experiments on the simulator and write OUT/REPRODUCTION.md.

    Experiments: repertoires, d0-sweep, single-degrading, swarm-size, multi-degrading,
    diagnosis, complete-failure, sudden, foraging, comparison, calibration (or all).
    Results are cached per replicate under OUT/cache, so a rerun resumes. The same
    seeds give the same numbers on every executor.
    """
    from aapd_tools.execute import make_executor
    from aapd_tools.reproduce.run import reproduce, summary

    if out is None:
        raise fail("--out DIR is required")
    if workers is not None and workers < 1:
        raise fail(f"--workers must be ≥ 1, got {workers}")
    ex = make_executor(workers, kind=executor, scheduler=scheduler)
    try:
        with _bar() as update:
            result = reproduce(experiments or ["all"], out=out, replicates=replicates,
                               quick=quick, executor=ex, seed=seed, force=force,
                               progress=update)  # fmt: skip
    finally:
        ex.close()
    if json_out:
        print_json(summary(result))
    else:
        err_console.print(
            f"wrote {result.report} ({result.elapsed_s:.0f} s, "
            f"{result.tasks} tasks, {result.cache_hits} cached)"
        )


def register(app: typer.Typer) -> None:
    """Add ``aapd reproduce`` to the application."""
    app.command("reproduce")(reproduce_command)

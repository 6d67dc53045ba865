"""``aapd tune``: search the model's parameters on training seeds (Optuna), write a config."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import (
    fail,
    handle_errors,
    new_log,
    out_console,
    print_json,
    print_warnings,
)
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import (
    ExecutorOpt,
    HeldOutSeed,
    Json,
    MinPsiT,
    Scheduler,
    StartConfig,
    Sudden,
    TrainSeed,
    TuneChannel,
    TuneObjective,
    Workers,
)
from aapd_tools.vocab import ChannelSelection, Objective

__all__ = ["register"]


@handle_errors
def tune_command(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            metavar="DIR",
            help="The tune folder: new, empty, or one a tune wrote (resumed); a folder of "
            "other things is refused.",
        ),
    ] = ...,  # type: ignore[assignment]
    trials: Annotated[
        int, typer.Option("--trials", metavar="N", help="Total trials (a rerun resumes).")
    ] = 20,
    objective: TuneObjective = Objective.delta,
    min_psi_t: MinPsiT = 0.8,
    start: StartConfig = None,
    channel: TuneChannel = ChannelSelection.both,
    sudden: Sudden = 0,
    quick: Annotated[
        bool, typer.Option("--quick", help="4 training / 8 held-out replicates per channel.")
    ] = False,
    workers: Workers = None,
    executor: ExecutorOpt = None,
    scheduler: Scheduler = None,
    seed: Annotated[int, typer.Option("--seed", metavar="S", help="TPE sampler seed.")] = 0,
    train_seed: TrainSeed = 1000,
    held_out_seed: HeldOutSeed = 9000,
    json_out: Json = False,
) -> None:
    """Tune the AAPD parameters (the paper's granularity) on training seeds; write
    DIR/tuned.toml (for aapd detect --config).

    Also DIR/tuning.md (trials, best vs paper, train vs held-out, importances), figures,
    tune.json and DIR/journal.log: rerun with the same --out to resume or extend (a
    folder of other things is refused). The winner is scored once on the held-out seed.
    """
    from aapd_tools.execute import make_executor
    from aapd_tools.tune.run import check_tune, read_start, tune

    if workers is not None and workers < 1:
        raise fail(f"--workers must be ≥ 1, got {workers}")
    # every refusal before any work (the executor not started yet)
    check_tune(out, trials=trials, objective=objective.value, quick=quick,
               train_seed=train_seed, held_out_seed=held_out_seed, make=False,
               min_psi_t=min_psi_t, sudden=sudden)  # fmt: skip
    chans = tuple(map(str, channel.channels))
    begin, fixed, origin = (None, None, "") if start is None else read_start(start, chans)

    from aapd_tools.cli.tables import trial_printer

    tick = trial_printer(objective.value, chans, min_psi_t, sudden)

    cmd = "aapd " + shlex.join(sys.argv[1:]) if sys.argv[1:] else "aapd tune"
    log = new_log()
    ex = make_executor(workers, kind=executor, scheduler=scheduler)
    try:
        summary = tune(out, trials=trials, objective=objective.value, quick=quick,
                       executor=ex, seed=seed, train_seed=train_seed,
                       held_out_seed=held_out_seed, advance=None if json_out else tick,
                       command=cmd, log=log, min_psi_t=min_psi_t, start=begin, fixed=fixed,
                       channels=chans, origin=origin,
                       sudden=sudden)  # fmt: skip
    finally:
        ex.close()
    print_warnings(log)
    if json_out:
        print_json(summary)
        return
    out_console.print(
        f"wrote {out / 'tuned.toml'} and {out / 'tuning.md'} (best: trial "
        f"{summary['best_trial']} of {summary['trials']})",
        markup=False, highlight=False,
    )  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``aapd tune`` to the application."""
    app.command(
        "tune", cls=AapdCommand, short_help="Search the model's parameters (Optuna, held out)."
    )(tune_command)

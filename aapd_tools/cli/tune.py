"""``aapd tune``: search the model's parameters on training seeds (Optuna), write a config."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import err_console, fail, handle_errors, print_json
from aapd_tools.cli.options import Json

__all__ = ["register"]


@handle_errors
def tune_command(
    out: Annotated[Path | None, typer.Option("--out", help="Output folder.")] = None,
    trials: Annotated[int, typer.Option(help="Total trials (a rerun resumes).")] = 20,
    objective: Annotated[
        str, typer.Option(help="delta (default; δ_TP s.t. Ψ_F ≤ 0.01, Ψ_T ≥ 0.8), fbeta, latency.")
    ] = "delta",
    quick: Annotated[
        bool, typer.Option("--quick", help="4 training / 8 held-out replicates per channel.")
    ] = False,
    workers: Annotated[int | None, typer.Option(help="Worker processes.")] = None,
    seed: Annotated[int, typer.Option(help="TPE sampler seed.")] = 0,
    train_seed: Annotated[int, typer.Option(help="Training seed of the trials.")] = 1000,
    held_out_seed: Annotated[int, typer.Option(help="Held-out seed of the winner.")] = 9000,
    json_out: Json = False,
) -> None:
    """Tune the AAPD parameters (paper's granularity) on training seeds; write OUT/tuned.toml.

    Also OUT/tuning.md (trials, best vs paper, train vs held-out, importances), figures and
    OUT/journal.log (rerun with the same --out to resume or extend).
    """
    from aapd_tools.tune.run import tune

    if out is None:
        raise fail("--out DIR is required")
    if workers is not None and workers < 1:
        raise fail(f"--workers must be ≥ 1, got {workers}")

    def tick(number: int, value: float, feasible: bool) -> None:
        err_console.print(f"trial {number}: {value:.3f}{' feasible' if feasible else ''}")

    cmd = "aapd " + shlex.join(sys.argv[1:]) if sys.argv[1:] else "aapd tune"
    summary = tune(out, trials=trials, objective=objective, quick=quick, workers=workers,
                   seed=seed, train_seed=train_seed, held_out_seed=held_out_seed,
                   advance=None if json_out else tick, command=cmd)  # fmt: skip
    if json_out:
        print_json(summary)
    else:
        err_console.print(f"wrote {out / 'tuned.toml'} and {out / 'tuning.md'}")


def register(app: typer.Typer) -> None:
    """Add ``aapd tune`` to the application."""
    app.command("tune")(tune_command)

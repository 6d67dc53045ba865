"""``aapd demo``: the main job on an embedded default (`aapd_tools.workflows.demo`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import (
    err_console,
    handle_errors,
    new_log,
    out_console,
    print_json,
    print_warnings,
)
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import Force, Json

__all__ = ["demo", "register"]


@handle_errors
def demo(
    out: Annotated[
        Path,
        typer.Option(
            "--out",
            metavar="DIR",
            help="The output folder (refused if it exists, unless --force); the default "
            "out/demo is made under out/, which git ignores.",
        ),
    ] = Path("out/demo"),
    force: Force = False,
    json_out: Json = False,
) -> None:
    """Run the main job on an embedded default and write everything into --out.

    Simulates 10 robots for 900 s (seed 1; tb3_0's motors wear out), writes the MCAP,
    ingests it, trains Y_1 on 4 training runs (seed 1001), detects with orders 0 and 1,
    prints the table and writes the report. The set-up is fixed (no model or scenario
    options): aapd simulate, train-repertoire, detect and report do each step with
    yours (README: Worked example).
    """
    from aapd_tools.cli.tables import demo_robots_table, demo_summary_table
    from aapd_tools.workflows.demo import DEMO_STEPS, run_demo

    def on_step(name: str, i: int) -> None:
        err_console.print(f"[{i + 1}/{len(DEMO_STEPS)}] {name}", highlight=False, markup=False)

    result = run_demo(out, force=force, on_step=on_step, log=new_log())
    print_warnings(result.warnings)
    if json_out:
        print_json(result.to_json())
        return
    say = out_console.print
    say(demo_robots_table(result.robots.to_dict(orient="records")))
    say(demo_summary_table(result.summary))
    sizes = ", ".join(f"{k} {v}" for k, v in result.repertoire_sizes.items())
    say(f"Y_1: {sizes} paratopes", highlight=False, markup=False)
    say(
        f"wrote {result.out}: report {result.out / 'report.md'} (open "
        f"{result.out / 'report.html'} in a browser) and {len(result.files)} files",
        highlight=False,
        markup=False,
    )
    say(f"Done in {result.timings_s['total']:.1f} s", highlight=False, markup=False)


def register(app: typer.Typer) -> None:
    """Add ``demo`` to the application."""
    app.command(
        "demo", cls=AapdCommand, short_help="Simulate, ingest, train, detect and report in one go."
    )(demo)

"""``aapd report``: turn detections files into report.md, report.html, metrics.json and
figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import (
    handle_errors,
    new_log,
    out_console,
    print_json,
    print_warnings,
)
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import Force, Json, OutDir
from aapd_tools.vocab import CountFrom

__all__ = ["register", "report"]

#: Timeline figures drawn at most by default (`aapd_tools.report.MAX_TIMELINES`).
MAX_TIMELINES = 12
#: "Not judged" below this many computations (`aapd_tools.model.metrics.MIN_COMPUTATIONS`).
MIN_COMPUTATIONS = 3


@handle_errors
def report(
    detections: Annotated[
        list[Path],
        typer.Argument(
            metavar="DETECTIONS",
            help="Detections Parquet files or dataset folders (DET_DIR) from aapd detect.",
        ),
    ],
    out: OutDir,
    force: Force = False,
    json_out: Json = False,
    d0: Annotated[
        float,
        typer.Option("--d0", metavar="X", help="Faulty when the true coefficient d_true ≤ d0."),
    ] = 0.75,
    beta: Annotated[float, typer.Option("--beta", metavar="X", help="β of the F_β score.")] = 1.0,
    count_from: Annotated[
        CountFrom,
        typer.Option(
            "--count-from",
            metavar="first-computation|0",
            help="Count each robot's time from its first computation, or from 0 (the run).",
        ),
    ] = CountFrom.first_computation,
    max_timelines: Annotated[
        int, typer.Option("--max-timelines", metavar="N", help="Draw at most N run timelines.")
    ] = MAX_TIMELINES,
    min_computations: Annotated[
        int,
        typer.Option(
            "--min-computations",
            metavar="N",
            min=1,
            help="A robot × channel with fewer computations is reported as not judged.",
        ),
    ] = MIN_COMPUTATIONS,
) -> None:
    """Write DIR/report.md, DIR/report.html, DIR/metrics.json and DIR/*.png from detections.

    report.html is one self-contained page (opens offline): the verdict, warnings and
    provenance, a sortable robot × channel table, a zoomable timeline per robot × channel.

    Metrics need ground truth; for real bags the report lists detections and timelines.
    """
    from aapd_tools.report import summary_json, write_report
    from aapd_tools.report.format import num

    log = new_log()
    result = write_report(detections, out, d0=d0, beta=beta, count_from=count_from.value,
                          force=force, max_timelines=max_timelines,
                          min_computations=min_computations)  # fmt: skip
    log.extend(result.warnings)
    print_warnings(log)
    if json_out:
        print_json(summary_json(result))
        return
    say = out_console.print
    say(f"wrote {result.out} ({len(result.files)} files)", markup=False, highlight=False)
    if not result.ground_truth:
        say("no ground truth: metrics not computed, detections listed", markup=False)
        return
    for ch, s in result.summary.items():
        unjudged = s.get("not_judged", 0)
        say(
            f"{ch}: Ψ_T {num(s['psi_t'])} Ψ_F {num(s['psi_f'])} δ_TP {num(s['delta_tp'])} "
            f"TP/FP onsets {s['tp_onsets']}/{s['fp_onsets']} (medians over all inputs)"
            + (f"; {unjudged} of {s['robots']} robot rows not judged (too few computations)"
               if unjudged else ""),
            markup=False, highlight=False,
        )  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``aapd report`` to the application."""
    app.command(
        "report",
        cls=AapdCommand,
        short_help="Write report.md, report.html, metrics.json and figures from detections.",
    )(report)

"""``aapd report``: turn detections files into report.md, metrics.json and figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import err_console, handle_errors, print_json
from aapd_tools.cli.options import Force, Json, OutDir
from aapd_tools.vocab import CountFrom

__all__ = ["register", "report"]

#: Timeline figures drawn at most by default (`aapd_tools.report.MAX_TIMELINES`).
MAX_TIMELINES = 12


@handle_errors
def report(
    detections: Annotated[
        list[Path],
        typer.Argument(help="Detections files or dataset folders written by `aapd detect`."),
    ],
    out: OutDir,
    force: Force = False,
    json_out: Json = False,
    d0: Annotated[
        float, typer.Option("--d0", help="Faulty when the true coefficient d_true ≤ d0.")
    ] = 0.75,
    beta: Annotated[float, typer.Option("--beta", help="β of the F_β score.")] = 1.0,
    count_from: Annotated[
        str,
        typer.Option(
            "--count-from",
            help="'first-computation' (each robot from its first computation) or '0'.",
        ),
    ] = CountFrom.first_computation.value,
    max_timelines: Annotated[
        int, typer.Option("--max-timelines", help="Draw at most this many run timelines.")
    ] = MAX_TIMELINES,
) -> None:
    """Write DIR/report.md, DIR/metrics.json and DIR/*.png from detections files.

    Metrics need ground truth; for real bags the report lists detections and timelines.
    """
    from aapd_tools.report import summary_json, write_report
    from aapd_tools.report.format import num

    result = write_report(detections, out, d0=d0, beta=beta, count_from=count_from,
                          force=force, max_timelines=max_timelines)  # fmt: skip
    if json_out:
        print_json(summary_json(result))
        return
    err_console.print(f"wrote {result.out} ({len(result.files)} files)")
    if not result.ground_truth:
        err_console.print("no ground truth: metrics not computed, detections listed")
        return
    for ch, s in result.summary.items():
        err_console.print(
            f"{ch}: Ψ_T {num(s['psi_t'])} Ψ_F {num(s['psi_f'])} δ_TP {num(s['delta_tp'])} "
            f"TP/FP onsets {s['tp_onsets']}/{s['fp_onsets']} (medians over all inputs)"
        )


def register(app: typer.Typer) -> None:
    """Add ``aapd report`` to the application."""
    app.command("report")(report)

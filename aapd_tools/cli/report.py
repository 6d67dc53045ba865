"""``aapd report``: turn detections files into report.md, metrics.json and figures."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import err_console, handle_errors, print_json
from aapd_tools.report import MAX_TIMELINES, summary_json, write_report

__all__ = ["register", "report"]


@handle_errors
def report(
    detections: Annotated[
        list[Path], typer.Argument(help="Detections Parquet files written by `aapd detect`.")
    ],
    out: Annotated[Path, typer.Option("--out", help="Report folder to write.")],
    force: Annotated[bool, typer.Option("--force", help="Replace an existing folder.")] = False,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the summary as one JSON object on stdout.")
    ] = False,
    d0: Annotated[float, typer.Option("--d0", help="Faulty when severity ≤ d0.")] = 0.75,
    beta: Annotated[float, typer.Option("--beta", help="β of the F_β score.")] = 1.0,
    count_from: Annotated[
        str,
        typer.Option(
            "--count-from",
            help="'first-computation' (each robot from its first computation) or '0'.",
        ),
    ] = "first-computation",
    max_timelines: Annotated[
        int, typer.Option("--max-timelines", help="Draw at most this many run timelines.")
    ] = MAX_TIMELINES,
) -> None:
    """Write DIR/report.md, DIR/metrics.json and DIR/*.png from detections files.

    Metrics need ground truth; for real bags the report lists detections and timelines.
    """
    result = write_report(
        detections,
        out,
        d0=d0,
        beta=beta,
        count_from=count_from,
        force=force,
        max_timelines=max_timelines,
    )
    if json_out:
        print_json(summary_json(result))
        return
    err_console.print(f"wrote {result.out} ({len(result.files)} files)")
    if not result.ground_truth:
        err_console.print("no ground truth: metrics not computed, detections listed")
        return
    for ch, s in result.summary.items():
        err_console.print(
            f"{ch}: Ψ_T {_f(s['psi_t'])} Ψ_F {_f(s['psi_f'])} δ_TP {_f(s['delta_tp'])} "
            f"TP/FP onsets {s['tp_onsets']}/{s['fp_onsets']} (medians over all inputs)"
        )


def _f(v: float | None) -> str:
    return "—" if v is None else f"{v:.2f}"


def register(app: typer.Typer) -> None:
    """Add ``aapd report`` to the application."""
    app.command("report")(report)

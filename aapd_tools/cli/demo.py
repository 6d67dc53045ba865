"""``aapd demo``: the main job on an embedded default (`aapd_tools.demo.run_demo`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.table import Table

from aapd_tools.cli.common import err_console, handle_errors, out_console, print_json
from aapd_tools.demo import DEMO_STEPS, DemoResult, run_demo

__all__ = ["demo", "register"]


def _f(v: Any, digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def _robots_table(result: DemoResult) -> Table:
    table = Table(
        title="Per robot: Ψ_T, Ψ_F and first onset (s) with Y_0 (order 0) and Y_1 (order 1)",
        box=box.SIMPLE_HEAD, pad_edge=False,
    )  # fmt: skip
    for name in ("robot", "ch", "min d", "ΨT Y0", "ΨF Y0", "onset Y0", "ΨT Y1", "ΨF Y1",
                 "onset Y1", "diag Y1"):  # fmt: skip
        table.add_column(
            name,
            justify="left" if name in ("robot", "ch", "order", "channel") else "right",
            no_wrap=True,
        )
    for r in result.robots.to_dict(orient="records"):
        table.add_row(
            r["robot"], r["channel"], _f(r["min_severity"]),
            _f(r["psi_t_0"]), _f(r["psi_f_0"]), _f(r["first_onset_s_0"], 0),
            _f(r["psi_t_1"]), _f(r["psi_f_1"]), _f(r["first_onset_s_1"], 0),
            r["diagnosis_1"] or "-",
        )  # fmt: skip
    return table


def _summary_table(result: DemoResult) -> Table:
    table = Table(
        title="Summary (medians over robots; δ over onsets)", box=box.SIMPLE_HEAD, pad_edge=False
    )
    for name in ("order", "channel", "Ψ_T", "Ψ_F", "δ TP", "δ all", "TP onsets", "FP onsets"):
        table.add_column(name, justify="left" if name in ("order", "channel") else "right")
    for order, chans in sorted(result.summary.items()):
        for ch, s in chans.items():
            table.add_row(
                f"Y_{order}", ch, _f(s["psi_t"]), _f(s["psi_f"]), _f(s["delta_tp"]),
                _f(s["delta_all"]), str(s["tp_onsets"]), str(s["fp_onsets"]),
            )  # fmt: skip
    return table


@handle_errors
def demo(
    out: Annotated[
        Path, typer.Option("--out", help="Output folder (refused if it exists).")
    ] = Path("aapd-demo"),
    force: Annotated[bool, typer.Option("--force", help="Replace an existing folder.")] = False,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print one JSON summary on stdout, nothing else.")
    ] = False,
) -> None:
    """Simulate 10 robots (tb3_0 wears out), write the MCAP, ingest it, train Y_1, detect
    with orders 0 and 1, print the table and write the report into OUT."""

    def on_step(name: str, i: int) -> None:
        err_console.print(f"[{i + 1}/{len(DEMO_STEPS)}] {name}", highlight=False)

    result = run_demo(out, force=force, on_step=on_step)
    if json_out:
        print_json(result.to_json())
        return
    out_console.print(_robots_table(result))
    out_console.print(_summary_table(result))
    sizes = ", ".join(f"{k} {v}" for k, v in result.repertoire_sizes.items())
    out_console.print(f"Y_1: {sizes} paratopes", highlight=False)
    out_console.print(
        f"Report: {result.out / 'report.md'} ({len(result.files)} files in {result.out})",
        highlight=False,
    )
    out_console.print(f"Done in {result.timings_s['total']:.1f} s", highlight=False)


def register(app: typer.Typer) -> None:
    """Add ``demo`` to the application."""
    app.command("demo")(demo)

"""``aapd detect``: run the AAPD model over recordings and write the detections timeline."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import (
    bar,
    err_console,
    fail,
    handle_errors,
    out_console,
    print_json,
    print_warning,
)
from aapd_tools.cli.options import Channels, Config, Force, Json, OutFile, Recordings
from aapd_tools.vocab import ChannelSelection

__all__ = ["detect", "register"]


@handle_errors
def detect(
    inputs: Recordings,
    out: OutFile,
    order: Annotated[
        int | None,
        typer.Option("--order", min=0, max=2, help="Model order: 0 (no Y) or Y's order."),
    ] = None,
    repertoire: Annotated[
        Path | None,
        typer.Option("--repertoire", help="Learned repertoire Y_n (from train-repertoire)."),
    ] = None,
    channel: Channels = ChannelSelection.both,
    config: Config = None,
    profile: Annotated[
        str,
        typer.Option("--profile", help="paper (Table 1, default) or tuned (aapd tune)."),
    ] = "paper",
    force: Force = False,
    json_out: Json = False,
    annotate: Annotated[
        Path | None,
        typer.Option(
            "--annotate",
            help="Also write OUT.mcap: the input's messages plus /<robot>/aapd/detection "
            "topics (for Foxglove; one input only).",
        ),
    ] = None,
) -> None:
    """Find degrading robots: write the detections timeline and print a per-robot summary.

    An order-n model uses a learned Y_n (``--repertoire``; Y_1 is built by
    train-repertoire from order-0 runs); order 0 uses none. With ground truth in the
    input it also prints Ψ_T, Ψ_F and δ.
    """
    from aapd_tools.cli.tables import detections_table, metrics_lines
    from aapd_tools.model.profiles import profile_path
    from aapd_tools.workflows.detect import detect_files

    if config is not None and profile != "paper":
        raise fail("give --config or --profile, not both")
    config = config if config is not None else profile_path(profile)

    res = detect_files(
        inputs, out, repertoire=repertoire, order=order, channel=channel, config=config,
        annotate=annotate, force=force, on_warning=print_warning, progress=bar("detect"),
    )  # fmt: skip
    if json_out:
        print_json(
            {
                "out": str(out),
                "order": res.order,
                "matching": res.matching,
                "robots": res.robots,
                "metrics": res.metrics,
                "rows": len(res.timeline),
            }
        )
        return
    out_console.print(detections_table(res.robots))
    for line in metrics_lines(res.metrics or {}):
        out_console.print(line)
    err_console.print(
        f"wrote {out} ({len(res.timeline)} rows, order {res.order}, {res.matching} matching)"
    )


def register(app: typer.Typer) -> None:
    """Add ``detect`` to the application."""
    app.command("detect")(detect)

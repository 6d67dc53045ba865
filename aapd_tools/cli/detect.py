"""``aapd detect``: run the AAPD model over recordings and write the detections timeline."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli.common import bar, handle_errors, new_log, print_json, print_warnings
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import (
    Channels,
    Config,
    Force,
    Json,
    OutFile,
    Recordings,
    TopicMapOption,
)
from aapd_tools.vocab import ChannelSelection

__all__ = ["detect", "register"]


@handle_errors
def detect(
    inputs: Recordings,
    out: OutFile,
    order: Annotated[
        int | None,
        typer.Option(
            "--order",
            min=0,
            max=2,
            metavar="0|1|2",
            help="Model order: 0 (no learned repertoire) or the order of --repertoire. "
            "[default: the repertoire's, 0 without one]",
        ),
    ] = None,
    repertoire: Annotated[
        Path | None,
        typer.Option(
            "--repertoire",
            metavar="Y.parquet",
            help="Learned repertoire Y_n (from train-repertoire); the model runs at order n.",
        ),
    ] = None,
    channel: Channels = ChannelSelection.both,
    config: Config = None,
    topic_map: TopicMapOption = None,
    force: Force = False,
    json_out: Json = False,
    annotate: Annotated[
        Path | None,
        typer.Option(
            "--annotate",
            metavar="OUT.mcap",
            help="Also write an MCAP for Foxglove: the input's messages plus a "
            "/<robot>/aapd/detection topic per robot (one input only).",
        ),
    ] = None,
) -> None:
    """Find degrading robots: write the detections timeline, print a per-robot summary.

    Order 0 needs no learned repertoire; an order-n model uses a Y_n from
    train-repertoire (--repertoire). With ground truth in the input it also prints
    Ψ_T, Ψ_F and δ. A robot × channel with fewer than 3 computations of the model (one
    per 50 s window) is reported as not judged, never as healthy.
    """
    from aapd_tools.cli.tables import print_detect
    from aapd_tools.workflows.detect import detect_files

    log = new_log()
    res = detect_files(
        inputs, out, repertoire=repertoire, order=order, channel=channel, config=config,
        topic_map=topic_map, annotate=annotate, force=force, log=log, progress=bar("detect"),
    )  # fmt: skip
    print_warnings(res.warnings)
    if json_out:
        print_json(
            {
                "out": str(out),
                "order": res.order,
                "matching": res.matching,
                "robots": res.robots,
                "metrics": res.metrics,
                "rows": len(res.timeline),
                "judged": res.judged,
                "annotate": res.annotated.to_dict() if res.annotated else None,
                "warnings": res.warnings,
            }
        )
        return
    print_detect(res)


def register(app: typer.Typer) -> None:
    """Add ``detect`` to the application."""
    app.command(
        "detect",
        cls=AapdCommand,
        short_help="Find degrading robots in recordings (the AAPD model).",
    )(detect)

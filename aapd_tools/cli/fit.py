"""``aapd fit``: fit a detector (AAPD or a peer) on training recordings, write a model file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli import options as opt
from aapd_tools.cli.common import (
    bar,
    handle_errors,
    new_log,
    out_console,
    print_json,
    print_warnings,
)
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import (
    Config,
    DetectorOpt,
    Force,
    Json,
    OutFile,
    Settings,
    TopicMapOption,
)
from aapd_tools.vocab import DetectorName

__all__ = ["fit", "register"]


@handle_errors
def fit(
    inputs: Annotated[
        list[Path],
        typer.Argument(
            help="Training recordings: bags, telemetry Parquet files or folders of them.",
            metavar="TRAIN",
        ),
    ],
    out: OutFile,
    detector: DetectorOpt = DetectorName.aapd,
    config: Config = None,
    settings: Settings = None,
    topic_map: TopicMapOption = None,
    channels: opt.ChannelFile = None,
    force: Force = False,
    json_out: Json = False,
) -> None:
    """Fit a detector on training recordings and write it (detect --model reads it).

    AAPD's fit is train-repertoire (Y_1 from order-0 runs); the peers learn their
    features and set their thresholds at training Ψ_F ≤ 0.01. --set KEY=VALUE sets a
    detector parameter (an unknown key or a bad value is refused). The file is a zip of
    JSON, numpy arrays and skops estimators: safe to load, nothing is unpickled.
    """
    from aapd_tools.workflows.detectors import fit_files, parse_settings

    log = new_log()
    res = fit_files(
        inputs, out, detector=detector.value, config=config, topic_map=topic_map,
        channels=channels, force=force, params=parse_settings(settings or ()), log=log,
        progress=bar("fit"),
    )  # fmt: skip
    desc = res.describe
    print_warnings(log)
    if json_out:
        print_json({"out": str(out), "runs": res.runs, **desc, "warnings": log.lines})
        return
    extra = desc.get("thresholds") or {"order": desc.get("order")}
    out_console.print(f"wrote {out} ({detector.value}, {res.runs} training runs, {extra})",
                      markup=False, highlight=False)  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``fit`` to the application."""
    app.command(
        "fit",
        cls=AapdCommand,
        short_help="Fit a detector (AAPD or a peer) on training recordings.",
    )(fit)

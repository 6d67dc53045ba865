"""``aapd fit``: fit a detector (AAPD or a peer) on training recordings, write a model file."""

from __future__ import annotations

from typing import Annotated

import typer

from aapd_tools.cli.common import bar, err_console, handle_errors, print_json, print_warning
from aapd_tools.cli.options import Config, DetectorOpt, Force, Json, OutFile, Settings
from aapd_tools.vocab import DetectorName

__all__ = ["fit", "register"]


@handle_errors
def fit(
    inputs: Annotated[
        list[str],
        typer.Argument(
            help="Training recordings: bags, telemetry Parquet files or folders of them.",
            metavar="TRAIN...",
        ),
    ],
    out: OutFile,
    detector: DetectorOpt = DetectorName.aapd,
    config: Config = None,
    settings: Settings = None,
    force: Force = False,
    json_out: Json = False,
) -> None:
    """Fit a detector on training recordings and write it (detect --model reads it).

    AAPD's fit is train-repertoire (Y_1 from order-0 runs); the peers learn their
    features and set their thresholds at training Ψ_F ≤ 0.01. ``--set KEY=VALUE`` sets
    a detector parameter (an unknown key or a bad value is refused). The file is a zip of
    JSON, numpy arrays and skops estimators: safe to load, nothing is unpickled.
    """
    from pathlib import Path

    from aapd_tools.workflows.detectors import fit_files, parse_settings

    res = fit_files(
        [Path(p) for p in inputs], out, detector=detector.value, config=config, force=force,
        params=parse_settings(settings or ()), on_warning=print_warning, progress=bar("fit"),
    )  # fmt: skip
    desc = res.describe
    if json_out:
        print_json({"out": str(out), "runs": res.runs, **desc})
        return
    extra = desc.get("thresholds") or {"order": desc.get("order")}
    err_console.print(f"wrote {out} ({detector.value}, {res.runs} training runs, {extra})")


def register(app: typer.Typer) -> None:
    """Add ``fit`` to the application."""
    app.command("fit")(fit)

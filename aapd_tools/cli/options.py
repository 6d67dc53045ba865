"""Options several commands share, as `Annotated` aliases: one spelling, one help text.

A command declares ``force: Force = False`` instead of repeating the `typer.Option`.
Only cheap modules are imported here (``aapd --help`` loads this file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.vocab import ChannelSelection, DetectorName

__all__ = [
    "Channels",
    "Config",
    "DetectorOpt",
    "Force",
    "Json",
    "ModelFile",
    "OutDir",
    "OutFile",
    "Recordings",
    "Settings",
    "Train",
]

#: ``--force``: replace what ``--out`` names instead of refusing it.
Force = Annotated[bool, typer.Option("--force", help="Replace an existing output.")]

#: ``--json``: the result as one JSON object on stdout.
Json = Annotated[
    bool, typer.Option("--json", help="Print one JSON object on stdout, nothing else.")
]

#: ``--config``: a model parameters TOML file (`aapd_tools.model.config`).
Config = Annotated[Path | None, typer.Option("--config", help="Model parameters (TOML).")]

#: ``--channel``: motor, sensor or both.
Channels = Annotated[ChannelSelection, typer.Option("--channel", help="Channels to run.")]

#: ``--out`` of a command that writes one file.
OutFile = Annotated[
    Path, typer.Option("--out", help="The output file (refused if it exists, unless --force).")
]

#: ``--out`` of a command that writes a folder.
OutDir = Annotated[
    Path, typer.Option("--out", help="The output folder (refused if it exists, unless --force).")
]

#: The recordings a model command reads.
Recordings = Annotated[
    list[Path],
    typer.Argument(help="Recordings: bags (MCAP, rosbag2, ROS 1) or telemetry Parquet files."),
]

#: ``--detector``: AAPD or one of its peers (docs/design.md §5 "Detectors").
DetectorOpt = Annotated[
    DetectorName,
    typer.Option(
        "--detector",
        help="aapd (the model, default), zscore, iforest, crm or gbm (its peers).",
    ),
]

#: ``--train``: training recordings a detector is fitted on first (repeatable).
Train = Annotated[
    list[Path] | None,
    typer.Option(
        "--train",
        help="Fit the detector on this recording first (a bag, a telemetry Parquet file "
        "or a folder of them; repeat for more).",
    ),
]

#: ``--model``: a fitted detector written by ``aapd fit``.
ModelFile = Annotated[
    Path | None, typer.Option("--model", help="A fitted detector (from aapd fit).")
]

#: ``--set KEY=VALUE``: a detector parameter (repeatable; checked by the detector's params).
Settings = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY=VALUE",
        help="Set a detector parameter before it is fitted, e.g. --set n_estimators=50 "
        "(repeat for more; lists as 0.9,0.99).",
    ),
]

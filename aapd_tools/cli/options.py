"""Options several commands share, as `Annotated` aliases: one spelling, one help text.

A command declares ``force: Force = False`` instead of repeating the `typer.Option`.
Only cheap modules are imported here (``aapd --help`` loads this file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.vocab import ChannelSelection, ExecutorKind

__all__ = ["Channels", "Config", "Force", "Json", "OutDir", "OutFile", "Recordings"]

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

__all__ += ["ExecutorOpt", "GoldenIn", "GoldenOut", "GoldenTolerance", "Scheduler", "Workers"]

#: ``--workers``: how many worker processes a parallel command uses.
Workers = Annotated[
    int | None, typer.Option("--workers", help="Worker processes (default: one per core).")
]

#: ``--executor``: where parallel tasks run (`aapd_tools.vocab.ExecutorKind`).
ExecutorOpt = Annotated[
    ExecutorKind | None,
    typer.Option(
        "--executor",
        help="process: a process pool here (default); dask: a Dask LocalCluster of "
        "--workers processes (or the cluster of --scheduler).",
    ),
]

#: ``--scheduler``: join a running Dask cluster.
Scheduler = Annotated[
    str | None,
    typer.Option("--scheduler", help="Address of a running Dask scheduler (tcp://HOST:8786)."),
]

#: ``--golden``: compare per-run results with a golden file (exit 1 on drift).
GoldenIn = Annotated[
    Path | None,
    typer.Option("--golden", help="Compare with this golden file; exit 1 if anything moved."),
]

#: ``--write-golden``: record per-run results as a golden file.
GoldenOut = Annotated[
    Path | None,
    typer.Option("--write-golden", help="Record per-run onsets and metrics in this file."),
]

#: ``--golden-tolerance``: relative tolerance of floats in a golden comparison.
GoldenTolerance = Annotated[
    float,
    typer.Option(
        "--golden-tolerance",
        min=0.0,
        help="Relative tolerance for floats (x, δ, Ψ); counts, times, labels are exact.",
    ),
]

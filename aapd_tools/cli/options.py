"""Options several commands share, as `Annotated` aliases: one spelling, one help text.

A command declares ``force: Force = False`` instead of repeating the `typer.Option`.
Every command that reads bags takes the same input options (`TopicMapOption`), passed
to the one reader (`aapd_tools.ingest.load.load_input`). Each option names its value
word (``FILE``, ``DIR``, ``MAP.toml``) for the man-page help (`aapd_tools.cli.manpage`).
Only cheap modules are imported here (``aapd --help`` loads this file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.vocab import (
    ChannelSelection,
    DetectorName,
    ExecutorKind,
    Objective,
    Profile,
    choices,
)

__all__ = [
    "Bags",
    "Channels",
    "Config",
    "DetectorOpt",
    "ExecutorOpt",
    "Force",
    "GoldenIn",
    "GoldenOut",
    "GoldenTolerance",
    "HeldOutSeed",
    "Json",
    "MinPsiT",
    "ModelFile",
    "OutDir",
    "OutFile",
    "OutFileOrDir",
    "ProfileOpt",
    "Recordings",
    "Scheduler",
    "Settings",
    "StartConfig",
    "Sudden",
    "TopicMapOption",
    "Train",
    "TrainSeed",
    "TuneChannel",
    "TuneObjective",
    "Workers",
]

#: ``--force``: replace what ``--out`` names instead of refusing it.
Force = Annotated[
    bool, typer.Option("--force", help="Replace existing outputs instead of refusing them.")
]

#: ``--json``: the result as one JSON object on stdout.
Json = Annotated[
    bool,
    typer.Option(
        "--json",
        help="Print the result as one JSON object on stdout (with its 'warnings' list), "
        "nothing else there.",
    ),
]

#: ``--config``: a model parameters TOML file (`aapd_tools.model.config`).
Config = Annotated[
    Path | None,
    typer.Option(
        "--config", metavar="AAPD.toml", help="Model parameters (TOML); default: the paper's."
    ),
]

#: ``--profile``: a named parameter set (`aapd_tools.model.profiles`) when no ``--config``.
ProfileOpt = Annotated[
    Profile,
    typer.Option(
        "--profile",
        metavar="paper|tuned|normal",
        help="Model parameters when no --config: paper (Table 1), tuned (the committed "
        "aapd tune result; docs/decisions.md, 'Tuned profile') or normal (a committed "
        "normal-behaviour repertoire Y_N; docs/decisions.md, 'Normal-behaviour repertoire').",
    ),
]

#: ``--channel``: motor, sensor or both.
Channels = Annotated[
    ChannelSelection,
    typer.Option(
        "--channel",
        metavar="motor|sensor|both",
        help="Channels to run: the motors (X_M), the sensor (X_S) or both.",
    ),
]

#: ``--channel`` where a channel file's channels can be chosen by name.
NamedChannels = Annotated[
    str,
    typer.Option(
        "--channel",
        metavar="motor|sensor|both|NAME[,NAME...]",
        help="Channels to run: the motors (X_M), the sensor (X_S), both (with --channels: "
        "every channel of the file too), or channels by name.",
    ),
]

#: ``detect --annotate``: an MCAP copy of the input with the detections.
AnnotateOut = Annotated[
    Path | None,
    typer.Option(
        "--annotate",
        metavar="OUT.mcap",
        help="Also write an MCAP for Foxglove: the input's messages plus a "
        "/<robot>/aapd/detection topic per robot (one input only).",
    ),
]

#: ``detect --as-swarm``: single-robot runs judged as one swarm.
AsSwarm = Annotated[
    bool,
    typer.Option(
        "--as-swarm",
        help="The recordings are runs of one robot: judge them as one swarm, aligned by "
        "time since each start, each member named after its file stem.",
    ),
]

#: ``--channels``: a channel file (AAPD channels from any topic and field).
ChannelFile = Annotated[
    Path | None,
    typer.Option(
        "--channels",
        metavar="FILE.toml",
        help="Channel file: channels from any topic and field, beside motor and sensor "
        "(README: Your own robot).",
    ),
]

#: ``--topic-map``: how a bag's topics and fields map to the telemetry columns.
TopicMapOption = Annotated[
    Path | None,
    typer.Option(
        "--topic-map",
        metavar="MAP.toml",
        help="TOML map of topics, fields and robot ids, for bags whose topics are not "
        "found by type (README: Topic maps).",
    ),
]

#: ``--out`` of a command that writes one file.
OutFile = Annotated[
    Path,
    typer.Option(
        "--out", metavar="FILE", help="The output file (refused if it exists, unless --force)."
    ),
]

#: ``--out`` of ``detect`` and ``ingest``: one file, or a folder of one output per input.
OutFileOrDir = Annotated[
    Path,
    typer.Option(
        "--out",
        metavar="FILE|DIR",
        help="FILE.parquet: one file for all inputs; DIR (any other name, or a folder): one "
        "output per recording, made in parallel. Refused if it exists, unless --force.",
    ),
]

#: ``--out`` of a command that writes a folder.
OutDir = Annotated[
    Path,
    typer.Option(
        "--out", metavar="DIR", help="The output folder (refused if it exists, unless --force)."
    ),
]

#: The recordings a model command reads.
Recordings = Annotated[
    list[Path],
    typer.Argument(
        metavar="INPUT",
        help="Recordings: bags (MCAP, rosbag2 folder, .db3, ROS 1 .bag) or telemetry "
        "Parquet files; each is its own run, named by its file stem.",
    ),
]

#: The parts of one recording ``aapd ingest`` reads.
Bags = Annotated[
    list[Path],
    typer.Argument(
        metavar="BAG",
        help="MCAP files, rosbag2 folders, .db3 files or ROS 1 .bag files: the parts of "
        "one recording (their clocks must overlap); with --out DIR, each bag is its own "
        "recording (folders of bags and glob patterns too).",
    ),
]

#: ``--workers``: how many worker processes a parallel command uses.
Workers = Annotated[
    int | None,
    typer.Option("--workers", metavar="N", help="Worker processes. [default: one per core]"),
]

#: ``--executor``: where parallel tasks run (`aapd_tools.vocab.ExecutorKind`).
ExecutorOpt = Annotated[
    ExecutorKind | None,
    typer.Option(
        "--executor",
        metavar="process|dask",
        help="process: a process pool here; dask: a Dask LocalCluster of --workers "
        "processes (or the cluster of --scheduler). [default: process]",
    ),
]

#: ``--scheduler``: join a running Dask cluster.
Scheduler = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        metavar="tcp://HOST:8786",
        help="Address of a running Dask scheduler (its workers run the tasks).",
    ),
]

#: ``--golden``: compare per-run results with a golden file (exit 1 on drift).
GoldenIn = Annotated[
    Path | None,
    typer.Option(
        "--golden",
        metavar="GOLDEN.json",
        help="Compare each run with this golden file; exit 1 if anything moved.",
    ),
]

#: ``--write-golden``: record per-run results as a golden file.
GoldenOut = Annotated[
    Path | None,
    typer.Option(
        "--write-golden",
        metavar="GOLDEN.json",
        help="Record each run's onsets and metrics in this golden file.",
    ),
]

#: ``--golden-tolerance``: relative tolerance of floats in a golden comparison.
GoldenTolerance = Annotated[
    float,
    typer.Option(
        "--golden-tolerance",
        min=0.0,
        metavar="X",
        help="Relative tolerance for floats (x, δ, Ψ); counts, times, labels are exact.",
    ),
]

#: ``--detector``: AAPD or one of its peers (docs/design.md §5 "Detectors").
DetectorOpt = Annotated[
    DetectorName,
    typer.Option(
        "--detector",
        metavar="aapd|zscore|iforest|crm|gbm",
        help="aapd (the model, default), zscore, iforest, crm or gbm (its peers).",
    ),
]

#: ``--train``: training recordings a detector is fitted on first (repeatable).
Train = Annotated[
    list[Path] | None,
    typer.Option(
        "--train",
        metavar="TRAIN",
        help="Fit the detector on this recording first (a bag, a telemetry Parquet file "
        "or a folder of them; repeat for more).",
    ),
]

#: ``--model``: a fitted detector written by ``aapd fit``.
ModelFile = Annotated[
    Path | None,
    typer.Option("--model", metavar="MODEL", help="A fitted detector (from aapd fit)."),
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

# -- aapd tune ------------------------------------------------------------------------
#: ``--objective``: what the tune maximises.
TuneObjective = Annotated[
    Objective,
    typer.Option(
        "--objective",
        metavar="|".join(choices(Objective)),
        help="delta: median δ_TP s.t. pooled Ψ_F ≤ 0.01 and median Ψ_T ≥ 0.8 (--min-psi-t); "
        "fbeta: pooled F_β s.t. Ψ_F ≤ 0.01; latency: median latency s.t. Ψ_F ≤ 0.01.",
    ),
]

#: ``--min-psi-t``: the delta objective's floor.
MinPsiT = Annotated[
    float, typer.Option("--min-psi-t", metavar="X", help="delta's floor on median Ψ_T.")
]

#: ``--from``: a config to start the search at.
StartConfig = Annotated[
    Path | None,
    typer.Option(
        "--from",
        metavar="CONFIG.toml",
        help="Start point (trial 1), e.g. a profile to refine: its searched values "
        "(on the tune's grid) start the search, its other settings stay in every trial.",
    ),
]

#: ``--channel`` of a tune: the channels its trials score.
TuneChannel = Annotated[
    ChannelSelection,
    typer.Option(
        "--channel",
        metavar="motor|sensor|both",
        help="Channels the trials score: both (every knob), or one (its own knobs; "
        "the rest held at --from's values, else the paper's).",
    ),
]

#: ``--sudden``: the sudden-drop constraint's K.
Sudden = Annotated[
    int,
    typer.Option(
        "--sudden",
        metavar="K",
        help="Also score a sudden drop of K robots to 2/3 (Fig. 11) on the training "
        "seed: its pooled Ψ_F must stay ≤ 0.01 (0: off).",
    ),
]

#: ``--train-seed`` / ``--held-out-seed``: a tune's two seed sets.
TrainSeed = Annotated[
    int, typer.Option("--train-seed", metavar="S", help="Training seed of the trials.")
]
HeldOutSeed = Annotated[
    int, typer.Option("--held-out-seed", metavar="S", help="Held-out seed of the winner.")
]

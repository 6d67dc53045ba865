"""``aapd detect``: run the AAPD model over recordings and write the detections timeline."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli import options as opt
from aapd_tools.cli.common import fail, handle_errors
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import (
    Config,
    Force,
    Json,
    OutFileOrDir,
    Recordings,
    TopicMapOption,
)
from aapd_tools.vocab import DetectorName, Profile, channel_choice

__all__ = ["detect", "register"]


@handle_errors
def detect(
    inputs: Recordings,
    out: OutFileOrDir,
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
    channel: opt.NamedChannels = "both",
    channels: opt.ChannelFile = None,
    config: Config = None,
    profile: opt.ProfileOpt = Profile.paper,
    topic_map: TopicMapOption = None,
    force: Force = False,
    json_out: Json = False,
    annotate: opt.AnnotateOut = None,
    as_swarm: opt.AsSwarm = False,
    workers: opt.Workers = None,
    executor: opt.ExecutorOpt = None,
    scheduler: opt.Scheduler = None,
    golden: opt.GoldenIn = None,
    write_golden: opt.GoldenOut = None,
    golden_tolerance: opt.GoldenTolerance = 1e-9,
    detector: opt.DetectorOpt = DetectorName.aapd,
    train: opt.Train = None,
    model_file: opt.ModelFile = None,
    settings: opt.Settings = None,
) -> None:
    """Find degrading robots: write the detections, print a per-robot summary.

    Order 0 needs no learned repertoire; an order-n model uses a Y_n from
    train-repertoire (--repertoire). With ground truth in the input it also prints
    Ψ_T, Ψ_F and δ. A robot × channel with fewer than 3 computations of the model (one
    per 50 s window) is reported as not judged, never as healthy. With --out FILE.parquet
    the inputs run here, in turn, into one file; with --out DIR (any other name, or a
    folder) each recording (files, folders of them, glob patterns) is its own run, in
    parallel, and DIR a Parquet dataset partitioned by run; a bad input is skipped (exit
    status 1). --golden exits 1 when a run's onsets or metrics moved from the golden file.
    --detector runs one of AAPD's peers instead, fitted once on --train recordings or
    loaded from --model (aapd fit); --set sets its parameters (not with --model).
    --profile tuned runs the committed aapd tune parameters instead of the paper's.
    """
    from aapd_tools.cli import batch
    from aapd_tools.workflows.detectors import parse_settings

    config = batch.profile_config_path(config, profile)
    par = batch.Parallel(workers, executor, scheduler)
    gold = batch.GoldenOptions(golden, write_golden, golden_tolerance)
    opts = {"repertoire": repertoire, "order": order, "channel": channel_choice(channel),
            "config": config,
            "topic_map": topic_map, "detector": detector.value, "train": tuple(train or ()),
            "model": model_file, "params": parse_settings(settings or ())}  # fmt: skip
    if channels is not None or as_swarm:  # the inputs run here, read whole
        opts |= {"channels": channels, "as_swarm": as_swarm}
    if batch.wants_dataset(out):
        if annotate is not None or channels is not None or as_swarm:
            raise fail("--annotate, --channels and --as-swarm need --out FILE.parquet")
        batch.detect_many_command(inputs, out, par, gold, json_out=json_out, force=force, **opts)
        return
    par.refuse("--out DIR (many runs); --out FILE.parquet runs its inputs here, in turn")
    batch.detect_file_command(inputs, out, gold, annotate=annotate, json_out=json_out,
                              force=force, **opts)  # fmt: skip


def register(app: typer.Typer) -> None:
    """Add ``detect`` to the application."""
    app.command(
        "detect",
        cls=AapdCommand,
        short_help="Find degrading robots in recordings (the AAPD model or a peer).",
    )(detect)

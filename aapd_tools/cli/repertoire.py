"""``aapd train-repertoire``: build a learned repertoire Y_(n+1) from order-n runs."""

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
    Force,
    Json,
    OutFile,
    Recordings,
    TopicMapOption,
)
from aapd_tools.vocab import channel_choice

__all__ = ["register", "train_repertoire"]


@handle_errors
def train_repertoire(
    inputs: Recordings,
    out: OutFile,
    from_: Annotated[
        Path | None,
        typer.Option(
            "--from",
            metavar="Y.parquet",
            help="Y_n to run the inputs at order n. [default: none, order 0]",
        ),
    ] = None,
    channel: opt.NamedChannels = "both",
    channels: opt.ChannelFile = None,
    config: Config = None,
    topic_map: TopicMapOption = None,
    d0: Annotated[
        float, typer.Option("--d0", metavar="X", help="Ground-truth threshold of the ŷ labels.")
    ] = 0.75,
    maintenance_log: Annotated[
        Path | None,
        typer.Option(
            "--maintenance-log",
            metavar="LOG.csv",
            help="CSV robot,time_s,part[,run] labelling ŷ where there is no ground truth.",
        ),
    ] = None,
    normal: Annotated[
        bool,
        typer.Option(
            "--normal",
            help="Learn a normal-behaviour repertoire Y_N instead (healthy robots' "
            "populations above the config's normal_f; name it in normal_repertoire).",
        ),
    ] = False,
    force: Force = False,
    json_out: Json = False,
) -> None:
    """Build Y_(n+1) from recordings run at order n (or Y_N with --normal).

    Runs the inputs at order n (Y_n from --from, or none) and keeps every paratope whose
    population exceeded F, unless Y already holds a similar one.
    """
    from aapd_tools.workflows.train import train_files

    log = new_log()
    res = train_files(
        inputs, out, start=from_, channel=channel_choice(channel), config=config, d0=d0,
        channels=channels,
        maintenance_log=maintenance_log, topic_map=topic_map, force=force, log=log,
        progress=bar("detect"), normal=normal,
    )  # fmt: skip
    print_warnings(res.warnings)
    if json_out:
        print_json(
            {
                "out": str(out),
                "order": res.order,
                "sizes": res.sizes,
                "labels": res.labels,
                "candidates": res.candidates,
                "runs": res.runs,
                "warnings": res.warnings,
            }
        )
        return
    name = "Y_N" if normal else f"Y_{res.order}"
    for c in res.channels:
        lab = ", ".join(f"{k} {v}" for k, v in sorted(res.labels[c].items())) or "none"
        out_console.print(f"{name} {c}: {res.sizes[c]} paratopes ({lab})", markup=False)
    out_console.print(
        f"wrote {out} (from {res.candidates} candidates in {res.runs} runs)", markup=False
    )


def register(app: typer.Typer) -> None:
    """Add ``train-repertoire`` to the application."""
    app.command(
        "train-repertoire",
        cls=AapdCommand,
        short_help="Learn a repertoire Y_(n+1) from order-n runs.",
    )(train_repertoire)

"""``aapd ingest BAG... --out TELEMETRY.parquet``: bags -> a telemetry table.

Several BAG arguments are parts of one recording (e.g. split files), merged in time
order. With ``--out DIR`` (a folder, not FILE.parquet) each bag (files, folders of them,
glob patterns) becomes its own ``DIR/<name>.parquet``, in parallel, a bad bag skipped
(exit status 1; `aapd_tools.workflows.batch_ingest`). Prints what was mapped (a table
on stderr; ``--json``: one JSON object on stdout), and every oddity of the input as a
``warning: ...`` line on stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from aapd_tools.cli import options as opt
from aapd_tools.cli.common import err_console, handle_errors, print_json
from aapd_tools.cli.options import Force, Json, OutFile

__all__ = ["ingest_command", "register"]


@handle_errors
def ingest_command(
    bags: Annotated[
        list[Path],
        typer.Argument(help="MCAP files, rosbag2 folders, .db3 files or ROS 1 .bag files."),
    ],
    out: OutFile,
    topic_map: Annotated[
        Path | None,
        typer.Option("--topic-map", help="TOML map of topics/fields/robot ids (overrides)."),
    ] = None,
    force: Force = False,
    json_out: Json = False,
    workers: opt.Workers = None,
    executor: opt.ExecutorOpt = None,
    scheduler: opt.Scheduler = None,
) -> None:
    """Read robot bags into a 6 Hz telemetry table (topics found by message type).

    With --out DIR each bag is its own table DIR/<name>.parquet, made in parallel.
    """
    from aapd_tools.atomic import check_writable
    from aapd_tools.cli import batch
    from aapd_tools.cli.tables import ingest_table
    from aapd_tools.ingest import ingest, load_topic_map
    from aapd_tools.telemetry import write_table

    tmap = load_topic_map(topic_map) if topic_map is not None else None
    par = batch.Parallel(workers, executor, scheduler)
    if batch.wants_dataset(out):
        return batch.ingest_many_command(bags, out, par, tmap, force=force, json_out=json_out)
    par.refuse("--out DIR (one table per bag); --out FILE.parquet merges its bags")
    check_writable(out, force=force)
    result = ingest(bags, topic_map=tmap)
    for line in result.report.warnings:
        sys.stderr.write(f"warning: {' '.join(line.split())}\n")
    meta = dict(result.meta)
    meta.setdefault("aapd.source", ", ".join(str(b) for b in bags))
    write_table(result.telemetry, out, meta=meta, force=force)
    report = result.report
    if json_out:
        print_json({"out": str(out), "rows": len(result.telemetry), "events": len(result.events),
                    "meta": meta, **report.to_dict()})  # fmt: skip
        return
    err_console.print(ingest_table(out, len(result.telemetry), report.robots))
    err_console.print(
        f"{report.messages} messages read, {len(result.events)} events, "
        f"{len(report.warnings)} warnings"
    )


def register(app: typer.Typer) -> None:
    """Add ``aapd ingest`` to the application."""
    app.command("ingest")(ingest_command)

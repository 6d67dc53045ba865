"""``aapd ingest BAG... --out TELEMETRY.parquet``: bags -> a telemetry table.

Several BAG arguments are parts of one recording (e.g. split files), merged in time
order; their clocks must overlap (`aapd_tools.ingest.core.check_clocks`). Prints what was
mapped (a table on stdout; ``--json``: one JSON object), and every oddity of the input
as a ``warning: ...`` line on stderr (`aapd_tools.workflows.ingest`). With ``--out DIR``
(a folder, not FILE.parquet) each bag (files, folders of them, glob patterns) becomes
its own ``DIR/<name>.parquet``, in parallel, a bad bag skipped (exit status 1;
`aapd_tools.workflows.batch_ingest`, `aapd_tools.cli.batch`).
"""

from __future__ import annotations

from typing import Annotated, Any

import typer

from aapd_tools.cli import options as opt
from aapd_tools.cli.common import (
    fail,
    handle_errors,
    new_log,
    out_console,
    print_json,
    print_warnings,
)
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import Bags, Force, Json, OutFileOrDir, TopicMapOption

__all__ = ["ingest_command", "register"]


@handle_errors
def ingest_command(
    bags: Bags,
    out: OutFileOrDir,
    topic_map: TopicMapOption = None,
    channels: opt.ChannelFile = None,
    explain: Annotated[
        bool,
        typer.Option("--explain", help="With --channels: print, per robot, the topic and "
                     "field each channel field resolved to."),
    ] = False,
    force: Force = False,
    json_out: Json = False,
    workers: opt.Workers = None,
    executor: opt.ExecutorOpt = None,
    scheduler: opt.Scheduler = None,
) -> None:
    """Read the bags of one recording into a 6 Hz telemetry table (Parquet).

    Topics are found by message type (nav_msgs/msg/Odometry, Twist, BatteryState, the
    aapd_msgs types) and robots by namespace; a topic map names other topics and fields.
    With --out DIR each bag is its own recording, its table DIR/<name>.parquet, made in
    parallel; a bag that cannot be read is skipped (exit status 1).
    """
    from aapd_tools.cli import batch
    from aapd_tools.cli.tables import ingest_table
    from aapd_tools.workflows.ingest import ingest_files

    par = batch.Parallel(workers, executor, scheduler)
    if explain and channels is None:
        raise fail("--explain needs --channels FILE.toml")
    if batch.wants_dataset(out):
        if channels is not None:
            raise fail("--channels needs --out FILE.parquet (one recording)")
        batch.ingest_many_command(bags, out, par, topic_map, force=force, json_out=json_out)
        return
    par.refuse("--out DIR (one table per bag); --out FILE.parquet merges its bags")
    log = new_log()
    result, meta = ingest_files(bags, out, topic_map=topic_map, force=force, log=log,
                                channels=channels)  # fmt: skip
    report = result.report
    if explain and not json_out:
        for line in explain_lines(report.robots):
            out_console.print(line, markup=False, highlight=False)
    print_warnings(log)
    if json_out:
        print_json({"out": str(out), "rows": result.rows, "events": len(result.events),
                    "meta": meta, **report.to_dict(), "warnings": log.lines})  # fmt: skip
        return
    out_console.print(ingest_table(out, result.rows, report.robots))
    out_console.print(
        f"wrote {out}: {report.messages} messages read, {len(result.events)} events, "
        f"{len(log)} warnings",
        markup=False,
        highlight=False,
    )


def explain_lines(robots: dict[str, dict[str, Any]]) -> list[str]:
    """``--explain``: one line per robot, channel and field: its topic and resolved field."""
    out = []
    for robot, info in sorted(robots.items()):
        for name, doc in info.get("channels", {}).items():
            topic = doc.get("topic") or "(no topic)"
            for fld, got in doc.get("fields", {}).items():
                where = f"{topic} {got}" if got else f"{topic}: not found"
                out.append(f"{robot}  {name}  {fld} <- {where}")
            if "truth" in doc:
                out.append(f"{robot}  {name}  truth <- {doc['truth'] or '(no topic)'}")
    return out


def register(app: typer.Typer) -> None:
    """Add ``aapd ingest`` to the application."""
    app.command(
        "ingest",
        cls=AapdCommand,
        short_help="Read the bags of one recording into a telemetry table.",
    )(ingest_command)

"""``aapd watch``: follow a recording while it is written (`aapd_tools.workflows.watch`).

Events on stdout as they happen (``--json``: one JSON object per line, the only command
whose ``--json`` is not a single object), progress and warnings on stderr. SIGINT is the
normal way to stop: the final table is printed, ``--out`` written, exit 0.
"""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path
from typing import Annotated, Any

import typer

from aapd_tools.cli import options as opt
from aapd_tools.cli.common import handle_errors, new_log, print_json, print_warning
from aapd_tools.cli.manpage import AapdCommand
from aapd_tools.cli.options import Config, Force, Json, TopicMapOption
from aapd_tools.vocab import DetectorName, Profile, channel_choice
from aapd_tools.workflows.watch_hooks import EXEC_TIMEOUT_S

__all__ = ["register", "watch"]

@handle_errors
def watch(
    recording: Annotated[
        Path,
        typer.Argument(metavar="REC", help="An MCAP file or a rosbag2 folder (MCAP storage) "
                       "being recorded; it may not exist yet.", show_default=False),
    ],
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.parquet", help="Write the detections here at the "
                     "end (as aapd detect on the recording as the watch ended)."),
    ] = None,
    order: Annotated[int | None, typer.Option("--order", min=0, max=2, metavar="0|1|2",
                     help="Model order (as aapd detect).")] = None,
    repertoire: Annotated[Path | None, typer.Option("--repertoire", metavar="Y.parquet",
                          help="Learned repertoire Y_n (as aapd detect).")] = None,
    channel: opt.NamedChannels = "both",
    channels: opt.ChannelFile = None,
    config: Config = None,
    profile: opt.ProfileOpt = Profile.paper,
    topic_map: TopicMapOption = None,
    idle: Annotated[float, typer.Option("--idle", metavar="S", min=0.1,
                    help="End after S seconds without growth (a recorder that died), and "
                    "wait at most that long for REC to appear.")] = 30.0,
    exec_cmd: Annotated[str | None, typer.Option("--exec", metavar="CMD",
                        help="Run CMD on each event (an argument list, no shell) with "
                        "AAPD_EVENT, AAPD_ROBOT, AAPD_CHANNEL, AAPD_T_S in its environment; "
                        f"stopped after {EXEC_TIMEOUT_S:g} s.")] = None,
    detector: opt.DetectorOpt = DetectorName.aapd,
    force: Force = False,
    json_out: Json = False,
) -> None:
    """Follow a recording while it is written; print each detection as it happens.

    Reads each chunk once it has landed whole and runs the model on what has arrived,
    with aapd detect's options; prints one line per event (a robot x channel detected,
    cleared, or not judged yet). Ends when the recorder closes the file (its MCAP
    footer; a rosbag2 folder's metadata.yaml), after --idle seconds without growth, or
    on Ctrl-C (SIGINT), the normal way to stop: the final table is printed and --out
    written, exit 0. --json prints one JSON object per event, one per line, and a last
    one with "event": "end".
    """
    from aapd_tools.cli import batch
    from aapd_tools.cli.tables import event_line, print_detect
    from aapd_tools.workflows.watch import watch_recording
    from aapd_tools.workflows.watch_hooks import ExecHook

    config = batch.profile_config_path(config, profile)
    log = new_log()
    stop = threading.Event()
    runner = ExecHook(exec_cmd, log, print_warning)

    def on_event(ev: Any) -> None:
        if json_out:
            print_json(ev.to_dict())
        else:
            sys.stdout.write(event_line(ev) + "\n")
            sys.stdout.flush()
        runner(ev)

    def on_status(text: str) -> None:
        if sys.stderr.isatty():
            sys.stderr.write(f"\r{text}\x1b[K")

    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        res = watch_recording(recording, out, idle_s=idle, on_event=on_event,
                              on_status=on_status, stop=stop, log=log, force=force,
                              detector=detector.value, repertoire=repertoire, order=order,
                              channel=channel_choice(channel), config=config,
                              topic_map=topic_map, channels=channels)  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, previous)
        runner.close()
        if sys.stderr.isatty():
            sys.stderr.write("\r\x1b[K")
    for w in log.lines:
        if not w.startswith("--exec "):
            print_warning(w)
    if json_out:
        det = res.result
        print_json({"event": "end", "ended": res.ended, "out": str(out) if out else None,
                    "passes": res.passes, "robots": det.robots, "metrics": det.metrics,
                    "warnings": log.lines})  # fmt: skip
        return
    print_detect(res.result, written=out is not None)
    sys.stdout.write(f"watch ended: {res.ended} ({res.passes} passes, {len(res.events)} events)\n")


def register(app: typer.Typer) -> None:
    """Add ``watch`` to the application."""
    app.command("watch", cls=AapdCommand, short_help="Follow a recording being written.")(watch)

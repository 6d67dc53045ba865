"""``aapd watch``'s job: follow a recording while it is written and say what changes.

`watch_recording` polls the recording (`aapd_tools.rosio.read.follow.Follow`: an MCAP
file, or a rosbag2 folder of MCAP splits) every ``poll_s`` seconds. When whole chunks
have landed and the recording clock has moved on by a block of l samples (5 s, the
finest step at which any robot's computation can fall), it runs a pass: what has landed
whole is copied aside (never a chunk still being written) and detected exactly as
``aapd detect`` does (`aapd_tools.workflows.detect.detect_files`, the same options); the
events are what changed since the last pass, each printed once:

- ``detected``: an onset (robot, channel, time, x, d_est, diagnosis);
- ``cleared``: a robot × channel detected before is no longer detected at a computation;
- ``not judged yet``: a robot × channel seen with fewer than `MIN_COMPUTATIONS`
  computations (once, when it appears: a robot that joins late, a channel whose topics
  appear late).

A pass reads the whole prefix again, so the whole-recording facts (the channel plan,
the recording start, each robot's P_max) are those of the data landed so far, and the
final pass is on the finished file itself: ``--out`` is, row for row, ``aapd detect`` of
the recording as the watch ended. The watch ends when the recorder closes the recording
(the MCAP footer; a rosbag2 folder's ``metadata.yaml``), after ``idle_s`` seconds
without growth (a recorder that died: a warning says what was read and how many bytes
were cut), or when ``stop`` is set (SIGINT). Passes cost the prefix's ingest and model
time; a pass starts only when the previous one is done, so on a long recording events
come later than the 2 s a 15-minute one keeps (docs/decisions.md, "Watching a recording").
"""

from __future__ import annotations

import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.atomic import check_outputs
from aapd_tools.errors import ModelError
from aapd_tools.model.metrics import MIN_COMPUTATIONS
from aapd_tools.rosio.read.follow import Follow
from aapd_tools.units import NS_PER_S
from aapd_tools.vocab import DetectorName
from aapd_tools.warnlog import WarningLog
from aapd_tools.workflows.detect import DetectResult, detect_files

__all__ = ["WatchEvent", "WatchResult", "events_between", "watch_recording"]

#: Seconds of recording clock between passes: one block of l = 30 samples at 6 Hz.
PASS_STEP_S = 5.0


class WatchEvent(NamedTuple):
    """One change the watch prints."""

    kind: str  # "detected", "cleared", "not judged yet"
    run: str
    robot: str
    channel: str
    t_s: float | None
    x: float | None = None
    d_est: float | None = None
    diagnosis: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON line of the event."""
        return {"event": self.kind, **{k: v for k, v in self._asdict().items() if k != "kind"}}


class WatchResult(NamedTuple):
    """How the watch ended and what it wrote."""

    ended: str  # "closed", "idle", "interrupted"
    result: DetectResult
    events: list[WatchEvent]
    passes: int
    warnings: list[str]


def _num(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def events_between(timeline: pd.DataFrame, seen: set[tuple]) -> list[WatchEvent]:
    """The events of a pass's detections ``timeline`` not in ``seen`` (which it grows),
    in time order."""
    out: list[WatchEvent] = []
    comp = timeline[timeline["computed"].to_numpy(dtype=bool)]
    keys = ["run", "robot", "channel"]
    for (run, robot, ch), g in timeline.groupby(keys, observed=True, sort=True):
        n = int(g["computed"].sum())
        if n < MIN_COMPUTATIONS and ("nj", run, robot, ch) not in seen:
            seen.add(("nj", run, robot, ch))
            t0 = _num(g["t_ns"].iloc[0])
            out.append(WatchEvent("not judged yet", str(run), str(robot), str(ch),
                                  None if t0 is None else t0 / NS_PER_S))  # fmt: skip
    for (run, robot, ch), g in comp.groupby(keys, observed=True, sort=True):
        det = g["detected"].to_numpy(dtype=bool)
        t = g["t_ns"].to_numpy()
        onset = g["onset"].to_numpy(dtype=bool)
        cleared = np.flatnonzero(~det[1:] & det[:-1]) + 1
        for i in np.flatnonzero(onset):
            key = ("on", run, robot, ch, int(t[i]))
            if key not in seen:
                seen.add(key)
                row = g.iloc[i]
                diag = row.get("diagnosis") if "diagnosis" in g.columns else None
                said = None if diag is None or pd.isna(diag) else str(diag)
                out.append(WatchEvent("detected", str(run), str(robot), str(ch),
                                      int(t[i]) / NS_PER_S, _num(row.get("x")),
                                      _num(row.get("d_est")), said))  # fmt: skip
        for i in cleared:
            key = ("off", run, robot, ch, int(t[i]))
            if key not in seen:
                seen.add(key)
                out.append(WatchEvent("cleared", str(run), str(robot), str(ch),
                                      int(t[i]) / NS_PER_S))  # fmt: skip
    return sorted(out, key=lambda e: (e.t_s if e.t_s is not None else -1.0, e.robot, e.channel))


def watch_recording(
    path: Path,
    out: Path | None,
    *,
    idle_s: float = 30.0,
    poll_s: float = 0.25,
    on_event: Callable[[WatchEvent], None] | None = None,
    on_status: Callable[[str], None] | None = None,
    stop: threading.Event | None = None,
    log: WarningLog | None = None,
    force: bool = False,
    detector: str = DetectorName.aapd.value,
    **opts: Any,
) -> WatchResult:
    """Follow ``path`` until it is closed, idle or ``stop`` is set (module docstring).

    Args:
        path: an MCAP file or a rosbag2 folder being recorded (may not exist yet).
        out: the detections file written at the end (None: none).
        idle_s: seconds without growth that end the watch (and the wait for ``path``).
        poll_s: seconds between looks at the file.
        on_event: called with each event as it happens.
        on_status: called with progress lines (for stderr).
        stop: set it to end the watch (SIGINT); the final pass still runs.
        log: collects the warnings.
        force: replace an existing ``out``.
        detector: AAPD only (a peer is refused).
        **opts: `detect_files`' model options (repertoire, order, channel, config,
            topic_map).

    Raises:
        ModelError: a peer detector, or the recording never appeared.
        AapdError: what `detect_files` refuses (checked before the first pass).
    """
    if detector != DetectorName.aapd.value:
        msg = (f"aapd watch runs AAPD; --detector {detector} takes a whole recording: run "
               "aapd detect on it once it is finished")  # fmt: skip
        raise ModelError(msg)
    if out is not None:
        check_outputs({"--out": out}, inputs=[path, *(v for v in opts.values()
                                                       if isinstance(v, Path))], force=force)
    if opts.get("channels") is None:
        opts.pop("channels", None)  # the paper's channels stream as aapd detect's do
    log = log if log is not None else WarningLog()
    stop = stop or threading.Event()
    say = on_status or (lambda _t: None)
    follow = Follow(Path(path))
    _wait_for(follow, idle_s, poll_s, stop)
    scratch = Path(tempfile.mkdtemp(prefix="aapd-watch-"))
    seen: set[tuple] = set()
    events: list[WatchEvent] = []
    passes, last_pass_ns, last_growth = 0, None, time.monotonic()
    ended = "interrupted"
    try:
        while True:
            grew = follow.poll()
            now = time.monotonic()
            if grew:
                last_growth = now
            if follow.closed:
                ended = "closed"
                break
            if stop.is_set():
                break
            if now - last_growth > idle_s:
                ended = "idle"
                break
            end_ns = follow.end_ns
            due = end_ns is not None and (
                last_pass_ns is None or end_ns - last_pass_ns >= PASS_STEP_S * NS_PER_S
            )
            if grew and due:
                new = _pass(follow, scratch, seen, opts)
                if new is not None:
                    passes += 1
                    last_pass_ns = end_ns
                    for ev in new:
                        events.append(ev)
                        if on_event is not None:
                            on_event(ev)
                    say(f"read {follow.chunks} chunks, t = {(end_ns or 0) / NS_PER_S:.0f} s")
                continue
            stop.wait(poll_s)
        result = _final(follow, ended, out, scratch, seen, events, on_event, log, force, idle_s,
                        opts)  # fmt: skip
        passes += 1
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return WatchResult(ended, result, events, passes, log.lines)


def _wait_for(follow: Follow, idle_s: float, poll_s: float, stop: threading.Event) -> None:
    t0 = time.monotonic()
    while not follow.exists():
        if stop.is_set() or time.monotonic() - t0 > idle_s:
            msg = f"{follow.path}: no recording appeared within --idle {idle_s:g} s"
            raise ModelError(msg)
        stop.wait(poll_s)


def _pass(follow: Follow, scratch: Path, seen: set[tuple], opts: dict[str, Any]
          ) -> list[WatchEvent] | None:  # fmt: skip
    """Detect on what has landed whole; its new events (None: nothing to detect yet)."""
    res = _detect_prefix(follow, scratch, opts, None, WarningLog(), True)
    if res is None or res.timeline is None:
        return None
    return events_between(res.timeline, seen)


def _detect_prefix(
    follow: Follow, scratch: Path, opts: dict[str, Any], out: Path | None, log: WarningLog,
    live: bool,
) -> DetectResult | None:  # fmt: skip
    from aapd_tools.errors import AapdError

    shutil.rmtree(scratch / "p", ignore_errors=True)
    base = scratch / "p" / (follow.path.name if follow.path.is_dir() else "")
    rec = follow.prefix(base)
    target = out if out is not None else scratch / "live.parquet"
    try:
        return detect_files([rec], target, log=log, force=True, stream=not live, **opts)
    except AapdError:
        if live:  # too little landed yet (no odometry topic so far, no robot rows)
            return None
        raise


def _final(
    follow: Follow, ended: str, out: Path | None, scratch: Path, seen: set[tuple],
    events: list[WatchEvent], on_event: Callable[[WatchEvent], None] | None,
    log: WarningLog, force: bool, idle_s: float, opts: dict[str, Any],
) -> DetectResult:  # fmt: skip
    """The last pass: on the closed recording itself, or on what landed whole."""
    target = out if out is not None else scratch / "final.parquet"
    if ended == "closed":  # exactly aapd detect on the finished recording
        res = detect_files([follow.path], target, log=log, force=force or out is None,
                           **opts)  # fmt: skip
    else:
        if ended == "idle":
            torn = follow.torn_bytes
            log.add(
                f"{follow.path}: no growth for {idle_s:g} s: the recorder stopped without "
                f"closing it; read {follow.chunks} whole chunks (to t = "
                f"{(follow.end_ns or 0) / NS_PER_S:.1f} s of its clock)"
                + (f", {torn} bytes after them were cut" if torn else "")
            )
        got = _detect_prefix(follow, scratch, opts, target, log, False)
        assert got is not None  # (not live: a refusal raised)
        res = got
    timeline = res.timeline
    if timeline is None:
        from aapd_tools.model.timeline import read_timeline

        timeline = read_timeline(target)[0]
    for ev in events_between(timeline, seen):
        events.append(ev)
        if on_event is not None:
            on_event(ev)
    return res

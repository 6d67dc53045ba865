"""Benchmark: ``aapd watch`` latency on a recording written while it runs, and idle CPU.

Bar (issue 28): each detection printed within 2 s of the data that triggers it landing
on disk. A finished recording (simulated single-degrading, N = 10, 900 s, seed 7 unless
given) is copied message by message into a new MCAP at 30× its clock by the test
recorder (`tests/watch/paced.py`: chunks of 32 KB flushed as they fill, irregular
pauses); ``aapd watch --json`` follows it in its own process. A monitor thread polls the
file (`aapd_tools.rosio.read.follow.Follow`, every 10 ms) and notes when the landed
chunks first reach each recording time; a reader thread notes when each event line
arrives. Latency of a detection = its line's arrival − the landing of the data up to
its time t. Prints each detection's latency, their median and maximum beside the bar
(ratio), whether ``--out`` equals ``aapd detect`` on the finished file, and the watch's
CPU while the file does not grow (10 s on a recording left open, no footer), as a share
of one core.

Run: ``python benchmarks/bench_watch.py [--seed 7] [--speed 30] [--duration 900]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "watch"))

from paced import paced_copy

from aapd_tools.model.timeline import read_timeline
from aapd_tools.rosio.read.follow import Follow
from aapd_tools.rosio.write import write_bag
from aapd_tools.sim import simulate

AAPD = str(Path(sys.executable).parent / "aapd")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--speed", type=float, default=30.0)
    ap.add_argument("--duration", type=float, default=900.0)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench-watch-"))
    run = simulate("single-degrading", seed=args.seed, duration_s=args.duration)[0]
    src = write_bag(run.telemetry, run.events, root / "rec.mcap", fmt="mcap",
                    meta=run.parquet_meta())  # fmt: skip
    ref = root / "ref.parquet"
    subprocess.run([AAPD, "detect", str(src), "--out", str(ref)], check=True,
                   capture_output=True)  # fmt: skip
    live, out = root / "live" / "rec.mcap", root / "live.parquet"
    live.parent.mkdir()
    proc = subprocess.Popen([AAPD, "watch", str(live), "--json", "--out", str(out),
                             "--idle", "20"], stdout=subprocess.PIPE, text=True)  # fmt: skip
    arrivals: list[tuple[float, dict]] = []
    landed: list[tuple[float, int]] = []
    done = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            arrivals.append((time.monotonic(), json.loads(line)))

    def monitor() -> None:
        f = Follow(live)
        while not done.is_set():
            if live.exists() and f.poll() and f.end_ns is not None:
                landed.append((time.monotonic(), f.end_ns))
            time.sleep(0.01)

    threads = [threading.Thread(target=read), threading.Thread(target=monitor)]
    for t in threads:
        t.start()
    t0 = time.monotonic()
    paced_copy(src, live, speed=args.speed)
    wrote = time.monotonic() - t0
    proc.wait(timeout=120)
    done.set()
    for t in threads:
        t.join()
    start_ns = min(ns for _, ns in landed) if landed else 0
    with src.open("rb") as fh:
        from mcap.reader import make_reader

        stats = make_reader(fh).get_summary().statistics  # type: ignore[union-attr]
        start_ns = stats.message_start_time
    lat = []
    for wall, ev in arrivals:
        if ev.get("event") != "detected":
            continue
        t_ns = start_ns + round(ev["t_s"] * 1e9)
        land = next((w for w, ns in landed if ns >= t_ns), None)
        if land is not None:
            lat.append(wall - land)
            print(f"  {ev['robot']} {ev['channel']} t = {ev['t_s']:.1f} s: {wall - land:.2f} s")
    same = read_timeline(out)[0].equals(read_timeline(ref)[0])
    print(f"copied {args.duration:.0f} s at {args.speed:g}x in {wrote:.1f} s wall; "
          f"{len(lat)} detections")
    if lat:
        med, worst = sorted(lat)[len(lat) // 2], max(lat)
        print(f"latency median {med:.2f} s, max {worst:.2f} s (bar 2 s: ratio {worst / 2:.2f})")
    print(f"--out equals aapd detect on the finished file: {same}")
    # idle: a recording left open (no footer), not growing
    stale = root / "stale" / "rec.mcap"
    stale.parent.mkdir()
    paced_copy(src, stale, speed=1e9, die_after=0.5)
    p = subprocess.Popen([AAPD, "watch", str(stale), "--idle", "60"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    time.sleep(8.0)  # the first passes are done by then
    c0, w0 = _cpu_s(p.pid), time.monotonic()
    time.sleep(10.0)
    idle = (_cpu_s(p.pid) - c0) / (time.monotonic() - w0)
    p.terminate()
    p.wait()
    print(f"CPU while idle: {100 * idle:.1f} % of one core")


if __name__ == "__main__":
    main()

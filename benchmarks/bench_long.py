"""Long recordings: `aapd detect` (and `aapd ingest`) time and peak RSS, 15 minutes vs 8 h.

The simulator writes one N = ``--robots`` single-degrading recording per duration (seed
``--seed``), as telemetry Parquet (``--format parquet``, the default) or as an MCAP bag
(``--format mcap``). Each ``aapd detect`` (order 0, both channels) runs in a fresh
process that first detects the shortest recording once (imports and the numba kernels'
load out of the way), then times the real one with `time.process_time` (CPU time: the
machine's 2 cores are shared by several jobs, wall time is printed beside it but is not
the figure). The peak RSS is the process's high-water mark (`resource.getrusage`
``ru_maxrss``, or ``VmHWM`` when smaller: ``ru_maxrss`` carries over from the parent
across exec). With ``--format mcap`` each bag's ``aapd ingest BAG --out T.parquet`` is
measured the same way (after a warm-up ingest of the shortest bag).

MCAP: the recording is ``aapd simulate --format mcap`` itself (the bag writer streams,
one time slice at a time: docs/decisions.md, "Bags written in time slices"); the
simulate process's CPU time and peak RSS are printed too.

Printed per duration: rows, detect CPU s, wall s, whole-process CPU s, peak RSS MB,
the CPU ratio to the 15-minute figure measured in this run (the baseline) beside the
duration ratio (linear time) and the deviation from it; the load average before and
after.

Bar (issue 15): 8 h at N = 20: peak RSS ≤ 1 GB, time within ±20 % of 32 × the
15-minute figure. Run: ``python benchmarks/bench_long.py [--durations 900,28800]
[--robots 20] [--seed 1] [--format mcap] [--workdir DIR] [--in-memory]``
(``--in-memory`` also runs each duration through the in-memory path, the old behaviour,
and checks the tables are equal; ``--workdir`` keeps the recordings for the next run).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = """
import contextlib, io, json, resource, sys, time
from aapd_tools.cli.main import main

def run(inp, out):
    sys.argv = ["aapd", "detect", inp, "--out", out, "--force", "--json"]
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            main()
    except SystemExit as e:
        if e.code:
            raise
    return json.loads(buf.getvalue())

def ingest(inp, out):
    sys.argv = ["aapd", "ingest", inp, "--out", out, "--force", "--json"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            main()
        except SystemExit as e:
            if e.code:
                raise
    return json.loads(buf.getvalue())

warm, inp, out, mode = sys.argv[1:5]
if mode == "memory":  # the in-memory path: every input read whole
    import aapd_tools.workflows.detect as wd
    whole = wd.detect_files
    wd.detect_files = lambda *a, **k: whole(*a, **{**k, "stream": False})
(ingest if mode == "ingest" else run)(warm, out)  # warm-up on the short recording
c0, w0 = time.process_time(), time.perf_counter()
info = ingest(inp, out) if mode == "ingest" else run(inp, out)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
ru = resource.getrusage(resource.RUSAGE_SELF)
# ru_maxrss survives exec on Linux (a child starts at its parent's high-water mark), so
# the process's own VmHWM is read as well and the smaller is the figure
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0]
rss = min(ru.ru_maxrss / 1024, int(hwm.split()[1]) / 1024)
print("BENCH", cpu, wall, ru.ru_utime + ru.ru_stime, rss, info["rows"], file=sys.stderr)
"""


_SIM_CHILD = """
import resource, sys, time
from aapd_tools.cli.main import main
sys.argv = ["aapd", *sys.argv[1:]]
c0, w0 = time.process_time(), time.perf_counter()
try:
    main()
except SystemExit as e:
    if e.code:
        raise
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0]
print("BENCH", cpu, wall, int(hwm.split()[1]) / 1024, file=sys.stderr)
"""


def _simulate(n: int, seed: int, duration: float, folder: Path, fmt: str) -> Path:
    out = folder / f"d{int(duration)}_{fmt}"
    done = sorted(out.glob(f"*-r0.{fmt}")) if out.is_dir() else []
    if done:  # --workdir: made by an earlier run
        print(f"  reusing {done[0]}", flush=True)
        return done[0]
    res = subprocess.run(
        [sys.executable, "-c", _SIM_CHILD, "simulate", "--scenario", "single-degrading",
         "--robots", str(n), "--seed", str(seed), "--duration", str(duration),
         "--format", fmt, "--out", str(out), "--force"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    line = [ln for ln in res.stderr.splitlines() if ln.startswith("BENCH")][-1]
    cpu, wall, rss = (float(x) for x in line.split()[1:])
    path = next(p for p in out.glob(f"*-r0.{fmt}"))
    print(f"  aapd simulate --format {fmt} {duration:.0f} s: CPU {cpu:.1f} s (wall {wall:.1f} s),"
          f" peak RSS {rss:.0f} MB, {path.stat().st_size / 2**20:.0f} MB", flush=True)  # fmt: skip
    return path


def _detect(
    warm: Path, inp: Path, out: Path, mode: str = "stream"
) -> tuple[float, float, float, float, int]:  # mode: stream, memory or ingest
    """(detect CPU s, wall s, process CPU s, peak RSS MB, rows) in a fresh process."""
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, str(warm), str(inp), str(out), mode],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    line = [ln for ln in res.stderr.splitlines() if ln.startswith("BENCH")][-1]
    cpu, wall, proc, rss, rows = line.split()[1:]
    return float(cpu), float(wall), float(proc), float(rss), int(rows)


def pq_equal(a: Path, b: Path) -> bool:
    """Whether two detections files hold the same table (as read back), checked in a
    child process (this one stays small: its children inherit its ``ru_maxrss``)."""
    code = (
        "import sys; from aapd_tools.model.timeline import read_timeline as r; "
        "print(r(sys.argv[1])[0].equals(r(sys.argv[2])[0]))"
    )
    res = subprocess.run(
        [sys.executable, "-c", code, str(a), str(b)], capture_output=True, text=True, check=True
    )
    return res.stdout.strip() == "True"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", default="900,28800", help="seconds; the first is the base")
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--format", choices=("parquet", "mcap"), default="parquet")
    ap.add_argument("--workdir", help="keep (and reuse) the recordings in this folder")
    ap.add_argument(
        "--in-memory", action="store_true", help="also run the in-memory path (the baseline)"
    )
    args = ap.parse_args()
    durations = [float(d) for d in args.durations.split(",")]
    print(f"single-degrading, N = {args.robots}, seed {args.seed}, order 0, both channels, "
          f"input {args.format}")  # fmt: skip
    print("machine: 2 cores shared by several jobs; the figure is CPU time (process_time)")
    print("load average (1, 5, 15 min) before: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.workdir or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        inputs = [_simulate(args.robots, args.seed, d, folder, args.format)
                  for d in durations]  # fmt: skip
        for d, inp in zip(durations, inputs, strict=True):
            cpu, wall, proc, rss, n = _detect(inputs[0], inp, folder / "det.parquet")
            rows.append((d, n, cpu, wall, proc, rss))
            print(f"  {d:.0f} s: detect CPU {cpu:.2f} s (wall {wall:.2f} s), process CPU "
                  f"{proc:.2f} s, peak RSS {rss:.0f} MB, {n} rows", flush=True)  # fmt: skip
            if args.format == "mcap":
                i = _detect(inputs[0], inp, folder / "tel.parquet", "ingest")
                print(f"  {d:.0f} s: ingest CPU {i[0]:.2f} s (wall {i[1]:.2f} s), peak RSS "
                      f"{i[3]:.0f} MB, {i[4]} rows", flush=True)  # fmt: skip
            if args.in_memory:
                m = _detect(inputs[0], inp, folder / "mem.parquet", "memory")
                same = pq_equal(folder / "det.parquet", folder / "mem.parquet")
                print(f"  {d:.0f} s in memory: detect CPU {m[0]:.2f} s (wall {m[1]:.2f} s), "
                      f"peak RSS {m[3]:.0f} MB, same table: {same}", flush=True)  # fmt: skip
    base = rows[0]
    print(f"\n| duration s | rows | detect CPU s | wall s | process CPU s | peak RSS MB "
          f"| CPU / {base[0]:.0f} s | linear | deviation |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for d, n, cpu, wall, proc, rss in rows:
        ratio, lin = cpu / base[2], d / base[0]
        print(f"| {d:.0f} | {n} | {cpu:.2f} | {wall:.2f} | {proc:.2f} | {rss:.0f} | "
              f"{ratio:.2f} | {lin:.0f} | {100 * (ratio / lin - 1):+.0f} % |")  # fmt: skip
    if len(rows) > 1 and rows[-1][0] > base[0]:
        # a fixed per-file part plus a part proportional to the duration, from the ends
        last = rows[-1]
        slope = (last[2] - base[2]) / (last[0] - base[0])
        fixed = base[2] - slope * base[0]
        print(f"\nfit through the first and last: CPU = {fixed:.2f} s + {slope * 900:.3f} s "
              f"per 15 min; rows between them off the line by: "
              + (", ".join(f"{100 * (r[2] / (fixed + slope * r[0]) - 1):+.1f} % ({r[0]:.0f} s)"
                           for r in rows[1:-1]) or "none"))  # fmt: skip
    print("load average (1, 5, 15 min) after: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()

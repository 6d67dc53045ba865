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

MCAP: ``aapd simulate --format mcap`` holds every encoded message of the recording in
memory before writing (about 3 GB per simulated hour at N = 20), so an 8-h bag cannot be
simulated on this 23 GB machine shared with other jobs. Recordings longer than
``--slice`` seconds are therefore simulated as Parquet (the same table: the bag writer
encodes the table row by row) and written as MCAP one slice at a time
(`aapd_tools.rosio.write.write_bag`, each slice a complete MCAP file), the slices joined
into one MCAP file chunk by chunk (`aapd_tools.rosio.write.copy_mcap`): the same topics,
messages, log times and ``aapd.*`` metadata as the simulator's own bag, one file.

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
import time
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


def _aapd(*args: str) -> None:
    subprocess.run([sys.executable, "-c", "from aapd_tools.cli.main import main; main()",
                    *args], check=True, capture_output=True)  # fmt: skip


def _simulate(n: int, seed: int, duration: float, folder: Path, fmt: str, slice_s: float) -> Path:
    out = folder / f"d{int(duration)}_{fmt}"
    direct = fmt == "parquet" or duration <= slice_s
    done = sorted(out.glob(f"*-r0.{fmt}")) if out.is_dir() else []
    if done:  # --workdir: made by an earlier run
        print(f"  reusing {done[0]}", flush=True)
        return done[0]
    t0 = time.perf_counter()
    _aapd("simulate", "--scenario", "single-degrading", "--robots", str(n), "--seed", str(seed),
          "--duration", str(duration), "--format", fmt if direct else "parquet",
          "--out", str(out), "--force")  # fmt: skip
    how = f"aapd simulate --format {fmt if direct else 'parquet'}"
    print(f"  simulated {duration:.0f} s ({how}) in {time.perf_counter() - t0:.1f} s wall",
          flush=True)  # fmt: skip
    if direct:
        return next(p for p in out.glob(f"*.{fmt}") if not p.name.endswith(".events.parquet"))
    t0 = time.perf_counter()
    bag = _sliced_mcap(next(out.glob("*-r0.parquet")), slice_s)
    print(f"  wrote {bag.name} in {slice_s:.0f}-s slices in {time.perf_counter() - t0:.1f} s"
          f" wall ({bag.stat().st_size / 2**20:.0f} MB)", flush=True)  # fmt: skip
    return bag


def _sliced_mcap(table_path: Path, slice_s: float) -> Path:
    """The telemetry file as one MCAP bag, written slice by slice (module docstring)."""
    from aapd_tools.rosio.write import copy_mcap, write_bag
    from aapd_tools.rosio.write.mcap_copy import Additions
    from aapd_tools.sim.output import events_path
    from aapd_tools.telemetry import read_events, read_table

    table, meta = read_table(table_path)
    events, _ = read_events(events_path(table_path))
    step = round(slice_s * 1e9)
    parts = []
    for k, lo in enumerate(range(0, int(table["t_ns"].max()) + 1, step)):
        rows = table[(table["t_ns"] >= lo) & (table["t_ns"] < lo + step)]
        evs = events[(events["t_ns"] >= lo) & (events["t_ns"] < lo + step)]
        part = table_path.with_name(f"part{k:03d}.mcap")
        write_bag(rows.reset_index(drop=True), evs.reset_index(drop=True), part, fmt="mcap",
                  meta=meta)  # fmt: skip
        parts.append(part)
    del table, events
    bag = table_path.with_suffix(".mcap")
    with bag.open("wb") as out:
        copy_mcap(parts, out, lambda start, metadata: Additions(channels=()))
    for part in parts:
        part.unlink()
    return bag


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
    ap.add_argument("--slice", type=float, default=3600.0,
                    help="MCAP recordings longer than this are written in slices (s)")  # fmt: skip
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
        inputs = [_simulate(args.robots, args.seed, d, folder, args.format, args.slice)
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

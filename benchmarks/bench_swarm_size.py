"""Growth of `aapd detect` with the swarm size N: time and peak RSS for N = 20 … 500.

For each N the simulator writes one 15-minute single-degrading recording as telemetry
Parquet (``aapd simulate --format parquet``, seed ``--seed``), then ``aapd detect`` runs
on it in a fresh process (order 0, both channels), ``--repeats`` times. Printed per N:
the best wall time, the CPU time of that process (steadier on shared cores), its peak
RSS (VmHWM), and the ratios to the N = 20 figure measured in this run (the baseline)
beside N²/20² (what an all-pairs suppression term alone would give). A swarm too large
for the paper's start lines (N > 231) starts on lines behind ``sim.swarm.fitting_start_y``
(``--set start_y=…``; docs/decisions.md, "Placing a 500-robot swarm"); the load average
is printed before and after.

``--baseline-src DIR`` also runs each detection with the package at DIR (e.g. a
checkout of main: ``git archive main | tar -x -C DIR``) alternately with this one,
prints the speed-up (the old code's CPU time over ours) on the same inputs and whether
the written detections are equal (``DataFrame.equals``).

Bar (issue 15, docs/design.md §8): N = 200 in ≤ 5 s. Run:
``python benchmarks/bench_swarm_size.py [--sizes 20,50,100,200,500] [--repeats 2]
[--baseline-src DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# ru_maxrss survives exec on Linux, so the child reads its own high-water mark (VmHWM)
_CHILD = """
import sys, time
from aapd_tools.cli.main import main
sys.argv = ["aapd", "detect", sys.argv[1], "--out", sys.argv[2], "--force", "--json"]
try:
    main()
except SystemExit as e:
    if e.code:
        raise
hwm = [ln for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0]
print("BENCH", time.process_time(), int(hwm.split()[1]) / 1024, file=sys.stderr)
"""


ROOT = Path(__file__).resolve().parents[1]  # this checkout's package root


def _detect(inp: Path, out: Path, src: str | None) -> tuple[float, float, float, dict]:
    """(wall s, CPU s, peak RSS MB, the --json summary) of one ``aapd detect`` process
    with the package at ``src`` (None: this checkout). The child runs in the input's
    folder: ``python -c`` puts its working directory first on sys.path, so a package
    root there would shadow PYTHONPATH."""
    env = dict(os.environ, PYTHONPATH=src or str(ROOT))
    t0 = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, str(inp), str(out)],
        capture_output=True, text=True, env=env, check=True, cwd=inp.parent,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    line = [ln for ln in res.stderr.splitlines() if ln.startswith("BENCH")][-1]
    _, cpu, rss = line.split()
    return wall, float(cpu), float(rss), json.loads(res.stdout)


def _start_y(n: int) -> float:
    """The paper's 2.0 m, or the first start_y whose lines hold ``n`` robots (this
    checkout's simulator)."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from aapd_tools.sim import make_arena
    from aapd_tools.sim.models import RobotModel
    from aapd_tools.sim.swarm import fitting_start_y

    return fitting_start_y(n, make_arena("empty"), RobotModel().radius_m)


def _simulate(n: int, seed: int, duration: float, folder: Path) -> Path:
    out = folder / f"n{n}"
    y = _start_y(n)
    extra = [] if y == 2.0 else ["--set", f"start_y={y:g}"]
    subprocess.run(
        [sys.executable, "-c", "from aapd_tools.cli.main import main; main()", "simulate",
         "--scenario",
         "single-degrading", "--robots", str(n), "--seed", str(seed), "--duration",
         str(duration), "--format", "parquet", "--out", str(out), *extra],
        check=True, capture_output=True, cwd=folder, env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )  # fmt: skip
    return next(out.glob("*[0-9].parquet"))


def _load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def _same(a: Path, b: Path) -> bool:
    import pandas as pd

    return bool(pd.read_parquet(a).equals(pd.read_parquet(b)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="20,50,100,200,500")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=900.0)
    ap.add_argument("--baseline-src", default=None, help="package root of the old code")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"single-degrading, {args.duration:.0f} s, seed {args.seed}, order 0, both channels")
    print(f"machine: {os.cpu_count()} cores, possibly shared; CPU time is the steadier figure;"
          f" {_load()}")  # fmt: skip
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in sizes:
            inp = _simulate(n, args.seed, args.duration, folder)
            if _start_y(n) != 2.0:
                print(f"  N = {n}: start_y = {_start_y(n):g} m (the paper's lines hold 231)")
            ours, old = [], []
            for _ in range(args.repeats):
                ours.append(_detect(inp, folder / "ours.parquet", None))
                if args.baseline_src:
                    old.append(_detect(inp, folder / "old.parquet", args.baseline_src))
            best = min(ours, key=lambda r: r[1])
            row = {"n": n, "wall": min(r[0] for r in ours), "cpu": best[1], "rss": best[2]}
            if old:
                row["old_cpu"] = min(r[1] for r in old)
                row["old_rss"] = min(r[2] for r in old)
                row["same"] = _same(folder / "old.parquet", folder / "ours.parquet")
            rows.append(row)
            print(f"  N = {n}: wall {row['wall']:.2f} s, CPU {row['cpu']:.2f} s, "
                  f"RSS {row['rss']:.0f} MB", flush=True)  # fmt: skip
    base = rows[0]
    print(f"\n{_load()}")
    print(f"\n| N | wall s | CPU s | peak RSS MB | CPU / N={base['n']} | RSS / N={base['n']} "
          f"| (N/{base['n']})² |" + (" old CPU s | speed-up | same detections |"
                                     if args.baseline_src else ""))  # fmt: skip
    print("|---|---|---|---|---|---|---|" + ("---|---|---|" if args.baseline_src else ""))
    for r in rows:
        line = (
            f"| {r['n']} | {r['wall']:.2f} | {r['cpu']:.2f} | {r['rss']:.0f} | "
            f"{r['cpu'] / base['cpu']:.2f} | {r['rss'] / base['rss']:.2f} | "
            f"{(r['n'] / base['n']) ** 2:.0f} |"
        )
        if "old_cpu" in r:
            line += f" {r['old_cpu']:.2f} | {r['old_cpu'] / r['cpu']:.2f} | {r['same']} |"
        print(line)


if __name__ == "__main__":
    main()

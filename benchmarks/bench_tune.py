"""Benchmark: `aapd tune --quick --trials 20` from an empty folder (bar ≤ 180 s on 2 cores).

Prints wall time, CPU time (this process and its workers), the ratio to the bar, the
CPU-bound estimate on two free cores (CPU / 2) and the load average at start and end:
the cores are shared, so a loaded machine inflates the wall figure. The quick set is 4
training replicates per channel (seed 1000) for the trials and 8 held-out (seed 9000)
for the winner and the paper.

Run: ``python benchmarks/bench_tune.py [--trials 20] [--workers 2]``
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from aapd_tools.tune.run import tune

BAR_S = 180.0


def _cpu_s() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        load0 = os.getloadavg()[0]
        c0, t0 = _cpu_s(), time.perf_counter()
        tune(Path(tmp) / "t", trials=args.trials, quick=True, workers=args.workers)
        wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    print(f"tune --quick --trials {args.trials}: wall {wall:.1f} s (bar {BAR_S:.0f} s, ratio "
          f"{wall / BAR_S:.2f}); CPU {cpu:.1f} s, CPU/2 {cpu / 2:.1f} s (ratio "
          f"{cpu / 2 / BAR_S:.2f}); load {load0:.1f} -> {os.getloadavg()[0]:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()

"""Benchmark: wall time of `aapd reproduce all --quick` and `all` (10 replicates).

Bars (docs/design.md §8): ``all --quick`` ≤ 180 s, ``all`` ≤ 900 s on 2 cores;
``--compare`` times ``reproduce compare`` alone (R = 10, issue 13's bar: ≤ 180 s).
Each run starts from an empty output folder (no cache). Prints each time, the ratio to
its bar, the number of replicate tasks and the machine's load average at start and end
(the cores are shared, so a loaded machine inflates the figure; the time per task and
the CPU time of the workers are printed too).

Run: ``python benchmarks/bench_reproduce.py [--skip-full] [--compare] [--workers 2]``
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from aapd_tools.reproduce.run import reproduce

BARS_S = {"quick": 180.0, "full": 900.0, "compare": 180.0}


def _cpu_s() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _one(label: str, *, quick: bool, workers: int, targets: tuple[str, ...] = ("all",)) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        load0 = os.getloadavg()[0]
        c0 = _cpu_s()
        t0 = time.perf_counter()
        res = reproduce(list(targets), out=Path(tmp) / "out", quick=quick, workers=workers,
                        command=f"bench {label}")  # fmt: skip
        wall = time.perf_counter() - t0
        cpu = _cpu_s() - c0
        load1 = os.getloadavg()[0]
    bar = BARS_S[label]
    what = " ".join(targets) + (" --quick" if quick else "")
    print(
        f"reproduce {what}: {wall:.1f} s wall, bar {bar:.0f} s, "
        f"ratio {wall / bar:.2f}; {res.tasks} tasks ({wall / max(res.tasks, 1):.2f} s/task); "
        f"CPU {cpu:.0f} s; load {load0:.1f} -> {load1:.1f} on {os.cpu_count()} cores"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-full", action="store_true", help="time only --quick")
    ap.add_argument("--compare", action="store_true", help="time only `reproduce compare`")
    args = ap.parse_args()
    if args.compare:
        _one("compare", quick=False, workers=args.workers, targets=("compare",))
        return
    _one("quick", quick=True, workers=args.workers)
    if not args.skip_full:
        _one("full", quick=False, workers=args.workers)


if __name__ == "__main__":
    main()

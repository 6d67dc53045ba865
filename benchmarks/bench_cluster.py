"""Benchmark: ``aapd reproduce all`` on a 2-worker Dask LocalCluster beside the process pool.

Bars (docs/design.md §8, Scale): ``all --quick`` on ``--executor dask`` gives the
process pool's REPRODUCTION numbers (every section's data in reproduction.json equal,
timings aside); a 2-worker LocalCluster run of the full ``all`` is no slower than the
process pool by more than 15 %.

Each run starts from an empty output folder (no result cache); the numba caches are warm
(a first tiny run warms the package's cache and the workers' slots). The two executors
run back to back, ``--order`` deciding which goes first, each timed by its wall time
and the CPU time of the driver and its workers (reaped children), with the load
average before and after (the 2 cores are shared with other jobs: a loaded machine
inflates both, and the ratio of CPU times says what the executor itself costs).

Run: ``python benchmarks/bench_cluster.py [--skip-full] [--workers 2] [--order dask-first]
[--replicates R] [--pairs 2]`` (``--replicates``: the full ``all`` with R replicates instead
of 10, the full grids and run lengths: a subset for a machine where two full runs do not
fit; ``--pairs``: that many full-run pairs, alternating which executor goes first, and the
ratio of the summed wall times: the 2 cores' speed drifts by up to 2× within minutes, so
one pair can read 0.84 or 1.22 for the same code, docs/decisions.md, "Dask tasks in
guided chunks").
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

from aapd_tools.execute import make_executor
from aapd_tools.reproduce.run import reproduce

BAR_SLOWER = 1.15


def _cpu_s() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _one(
    kind: str, *, quick: bool, workers: int, out: Path, replicates: int | None = None
) -> dict[str, Any]:
    load0 = os.getloadavg()[0]
    c0, t0 = _cpu_s(), time.perf_counter()
    ex = make_executor(workers, kind=kind)
    try:
        res = reproduce(["all"], out=out, quick=quick, replicates=replicates, executor=ex,
                        command=f"bench {kind}")  # fmt: skip
    finally:
        ex.close()  # the workers exit here, so their CPU time is counted
    wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    data = json.loads((out / "reproduction.json").read_text(encoding="utf-8"))["sections"]
    return {"wall": wall, "cpu": cpu, "tasks": res.tasks, "load": (load0, os.getloadavg()[0]),
            "data": {k: v["data"] for k, v in data.items()}}  # fmt: skip


#: Keys that hold a measured time (the comparison's detector CPU seconds), not a result.
_TIMINGS = ("cpu_s", "wall_s")


def _diff(a: Any, b: Any, where: str = "") -> list[str]:
    """Where two JSON values differ (NaN equals NaN; timing keys aside)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) if not str(k).endswith(_TIMINGS)
                for d in (_diff(a.get(k), b.get(k), f"{where}/{k}") if k in a and k in b
                          else [f"{where}/{k}: only in one"])]  # fmt: skip
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: lengths {len(a)} != {len(b)}"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _diff(x, y, f"{where}[{i}]")
        ]
    same = a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
    return [] if same else [f"{where}: {a!r} != {b!r}"]


def _pair(
    label: str, *, quick: bool, workers: int, order: list[str], replicates: int | None = None
) -> tuple[float, float]:
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind in order:
            runs[kind] = _one(kind, quick=quick, workers=workers, out=Path(tmp) / kind,
                              replicates=replicates)  # fmt: skip
    p, d = runs["process"], runs["dask"]
    diffs = _diff(p["data"], d["data"])
    for kind in order:
        r = runs[kind]
        print(f"reproduce all{' --quick' if quick else ''} on {kind} ({workers} workers): "
              f"{r['wall']:.1f} s wall, {r['cpu']:.0f} s CPU, {r['tasks']} tasks, load "
              f"{r['load'][0]:.1f} -> {r['load'][1]:.1f} on {os.cpu_count()} cores")  # fmt: skip
    print(
        f"{label}: dask / process pool = {d['wall'] / p['wall']:.3f} wall, "
        f"{d['cpu'] / p['cpu']:.3f} CPU (bar ≤ {BAR_SLOWER} wall); reproduction.json data "
        + ("identical" if not diffs else f"{len(diffs)} differences: {diffs[:5]}")
    )
    return p["wall"], d["wall"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip-full", action="store_true", help="only all --quick")
    ap.add_argument("--order", choices=["process-first", "dask-first"], default="process-first")
    ap.add_argument("--replicates", type=int, default=None, help="R of the full run (10)")
    ap.add_argument("--pairs", type=int, default=1,
                    help="full-run pairs, the order alternating (2: ABBA)")  # fmt: skip
    args = ap.parse_args()
    order = ["process", "dask"] if args.order == "process-first" else ["dask", "process"]
    with tempfile.TemporaryDirectory() as tmp:  # warm the package's cache and the slots
        for kind in order:
            ex = make_executor(args.workers, kind=kind)
            reproduce(["repertoires"], out=Path(tmp) / kind, quick=True, replicates=1,
                      duration_s=30.0, executor=ex, command="warm")  # fmt: skip
            ex.close()
    _pair("all --quick", quick=True, workers=args.workers, order=order)
    if not args.skip_full:
        label = "all" if args.replicates is None else f"all --replicates {args.replicates}"
        walls = []
        for k in range(max(1, args.pairs)):
            walls.append(_pair(label, quick=False, workers=args.workers, replicates=args.replicates,
                               order=order if k % 2 == 0 else order[::-1]))  # fmt: skip
        if len(walls) > 1:  # the cores' speed drifts: the order-balanced sum is the figure
            p, d = sum(w[0] for w in walls), sum(w[1] for w in walls)
            print(f"{label}, {len(walls)} pairs in alternating order: dask / process pool = "
                  f"{d / p:.3f} wall over the sums ({d:.1f} s / {p:.1f} s; "
                  f"bar ≤ {BAR_SLOWER})")  # fmt: skip


if __name__ == "__main__":
    main()

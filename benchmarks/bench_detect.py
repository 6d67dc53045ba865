"""Benchmark: an order-2 detection pass (both channels) over a 900 s, N = 20 recording.

Bar (DESIGN.md §8): ≤ 1 s. Prints the pass time (minimum over repeats), the first-call
time (numba compile or cache load), the repertoire sizes, and the scalar reference's
time on a small case beside the compiled kernels' on the same case (speed-up as a ratio
measured in this run).

Input: a simulated single-degrading recording (N = 20, every channel of R1 degrades),
with Y_1 built from 4 simulated training replicates at order 0 and Y_2 from 4 others at
order 1; a synthetic table (smoothed random walks) when the simulator is missing.

Run: ``/work/venv/bin/python benchmarks/bench_detect.py [--repeats 5]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from aapd_tools.model import kernels
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.matching import specificity
from aapd_tools.model.repertoire import build_repertoire


def _tables():
    """(kind, training tables for Y_1, training tables for Y_2, the test table)."""
    try:
        from aapd_tools.sim import simulate

        train = [r.telemetry for r in simulate("training", seed=7, replicates=8)]
        test = simulate("single-degrading", robots=20, seed=8, overrides={"channel": "all"})
        return "simulated", train[:4], train[4:], test[0].telemetry
    except ImportError:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "model"))
        from synth import synthetic_table

        tabs = [synthetic_table(20, 900.0, seed=s, fault_at_s=200.0) for s in range(5)]
        return "synthetic", tabs[:2], tabs[2:4], tabs[4]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    config = ModelConfig()
    t0 = time.perf_counter()
    kernels.warm_up()
    first = time.perf_counter() - t0
    kind, train1, train2, test = _tables()
    chans = ("motor", "sensor")
    dims = {"motor": ("v", "omega", "power"), "sensor": ("gamma",)}
    c1 = [c for i, t in enumerate(train1) for c in run_detection(t, run=f"a{i}").candidates]
    y1 = build_repertoire(c1, order=1, config=config, channels=chans, dims=dims)
    c2 = [
        c
        for i, t in enumerate(train2)
        for c in run_detection(t, repertoire=y1, run=f"b{i}").candidates
    ]
    y2 = build_repertoire(c2, order=2, config=config, channels=chans, dims=dims)
    t0 = time.perf_counter()
    run_detection(test)
    t_order0 = time.perf_counter() - t0
    times, cpu = [], []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        run_detection(test, repertoire=y2)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    best = min(times)
    print(f"input: {kind} single-degrading (all channels), N = 20, 900 s, both channels")
    print(f"Y_1 from {len(train1)} training runs at order 0, Y_2 from {len(train2)} at order 1")
    print(f"first kernel call (compile or cache load): {first:.2f} s")
    print(
        f"|Y_1| motor {y1.size('motor')} sensor {y1.size('sensor')}; "
        f"|Y_2| motor {y2.size('motor')} sensor {y2.size('sensor')}"
    )
    print(f"order-2 pass: {best:.3f} s wall, {min(cpu):.3f} s CPU (min of {args.repeats}; bar 1 s)")
    print(f"order-0 pass (one run): {t_order0:.3f} s")
    # scalar reference vs kernel on a small case: 20 paratopes x 20 windows (motor)
    rng = np.random.default_rng(0)
    p = 0.5 + 0.05 * rng.standard_normal((20, 3, 30))
    w = 0.5 + 0.05 * rng.standard_normal((20, 3, 300))
    cp, cw = kernels.prefix(p), kernels.prefix(w)
    t0 = time.perf_counter()
    ref = np.array([[specificity(a, b, s=4.0, g=5, k=0, joint=True) for b in w] for a in p])
    t_ref = time.perf_counter() - t0
    t_k = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        fast = np.array(
            [
                [
                    kernels.spec_one(b, a, cb, ca, 4.0, 5, 0, True, False)
                    for b, cb in zip(w, cw, strict=True)
                ]
                for a, ca in zip(p, cp, strict=True)
            ]
        )
        t_k.append(time.perf_counter() - t0)
    assert np.allclose(ref, fast)
    print(
        f"small case (400 paratope-window pairs): scalar reference {t_ref:.3f} s, "
        f"kernel {min(t_k) * 1e3:.2f} ms, speed-up x{t_ref / min(t_k):.0f}"
    )


if __name__ == "__main__":
    main()

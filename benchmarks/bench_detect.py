"""Benchmark: an order-2 detection pass (both channels) over a 900 s, N = 20 recording.

Bar (DESIGN.md §8): ≤ 1 s. Prints the pass time (minimum over repeats), the first-call
time (numba compile or cache load), the repertoire sizes, and the scalar reference's
time on a small case beside the compiled kernels' on the same case (speed-up as a ratio
measured in this run).

Input: a simulated single-degrading recording when `aapd_tools.sim.simulate` is
available (Y_1, Y_2 trained on separate simulated replicates), else a synthetic table
(smoothed random walks, one degrading robot).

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


def _tables(n_robots: int, seconds: float, seeds: list[int]):
    try:
        from aapd_tools.sim import simulate

        out = []
        for s in seeds:
            res = simulate(
                "single-degrading", robots=n_robots, duration=seconds, seed=s, replicates=1
            )
            out.append(res[0] if isinstance(res, list | tuple) else res)
        return "simulated single-degrading", [getattr(t, "telemetry", t) for t in out]
    except Exception:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "model"))
        from synth import synthetic_table

        return "synthetic", [
            synthetic_table(n_robots, seconds, seed=s, fault_at_s=200.0) for s in seeds
        ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    config = ModelConfig()
    t0 = time.perf_counter()
    kernels.warm_up()
    first = time.perf_counter() - t0
    kind, tables = _tables(20, 900.0, [101, 102, 103, 104, 105])
    train1, train2, test = tables[:2], tables[2:4], tables[4]
    chans = ("motor", "sensor")
    dims = {"motor": ("v", "omega", "power"), "sensor": ("gamma",)}
    c1 = [c for i, t in enumerate(train1) for c in run_detection(t, run=f"a{i}").candidates]
    y1 = build_repertoire(c1, order=1, config=config, channels=chans, dims=dims)
    c2 = [
        c
        for i, t in enumerate(train2)
        for c in run_detection(t, repertoire=y1, run=f"b{i}").candidates
    ]
    y2 = build_repertoire(c1 + c2, order=2, config=config, channels=chans, dims=dims)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        run_detection(test, repertoire=y2)
        times.append(time.perf_counter() - t0)
    best = min(times)
    print(f"input: {kind}, N = 20, 900 s, both channels, order 2")
    print(f"first kernel call (compile or cache load): {first:.2f} s")
    print(
        f"|Y_1| motor {y1.size('motor')} sensor {y1.size('sensor')}; "
        f"|Y_2| motor {y2.size('motor')} sensor {y2.size('sensor')}"
    )
    print(f"order-2 pass: {best:.3f} s (min of {args.repeats}; bar 1 s)")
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

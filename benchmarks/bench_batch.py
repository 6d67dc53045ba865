"""Benchmark: ``aapd detect`` over 40 bags, 2 workers beside one at a time; golden bars.

Bars (docs/design.md §8, Scale): ``aapd detect BAGS --out DET --workers 2`` takes
≤ 0.6 × the time of running the same bags one at a time in one process
(``--workers 1``); each worker's peak RSS ≤ 1.5 × the peak RSS of ``aapd detect
ONE.mcap --out X.parquet``. Also: ``--golden`` passes on an unchanged rerun and exits 1
when a model parameter moves (``--config`` with k3 = 1.1 on the motor channel).

Inputs: 40 replicates of ``single-degrading`` (N = 10, 900 s, seeds from 7; the paper's
swarm and run length) written as MCAP once into ``--bags`` (kept for reruns). Every
figure runs the real command in a subprocess; wall time, CPU time (the command and its
workers), and the load average are printed (the 2 cores are shared: on a loaded
machine the ratio is what to read, both sides measured back to back). Also printed:
the same bags with ``--executor dask`` and with today's one-file form (``--out
X.parquet``, the bags joined in one process).

Run: ``python benchmarks/bench_batch.py [--bags /tmp/aapd-bench-bags] [--n 40] [--repeats 2]``
(``--repeats``: pairs of runs back to back, the order alternating; the median ratio).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

AAPD = [str(Path(sys.executable).with_name("aapd"))]
BAR_RATIO = 0.6
BAR_RSS = 1.5


def _bags(folder: Path, n: int) -> list[Path]:
    have = sorted(folder.glob("single-degrading-r*.mcap"))
    if len(have) < n:
        subprocess.run([*AAPD, "simulate", "--scenario", "single-degrading", "--replicates",
                        str(n), "--seed", "7", "--format", "mcap", "--out", str(folder),
                        "--force"], check=True, stdout=subprocess.DEVNULL)  # fmt: skip
        have = sorted(folder.glob("single-degrading-r*.mcap"))
    return have[:n]


def _run(args: list[str]) -> tuple[float, float, int, str]:
    """(wall s, CPU s of the command and its reaped children, exit status, stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([*AAPD, *args], capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, p.returncode, p.stdout


def _single_rss_mb(bag: Path, tmp: Path) -> float:
    """Peak RSS of ``aapd detect ONE --out X.parquet`` (a fresh process)."""
    code = (
        "import resource, sys; from aapd_tools.cli.main import main\n"
        "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)"
    )
    out = tmp / "one.parquet"
    p = subprocess.run([sys.executable, "-c", code, "detect", str(bag), "--out", str(out),
                        "--json"], capture_output=True, text=True, check=True)  # fmt: skip
    return float(p.stdout.strip().splitlines()[-1])


def _workers(doc: dict) -> dict[int, list[float]]:
    """Per worker pid the peak RSS after each of its runs, in completion order."""
    out: dict[int, list[float]] = {}
    for r in doc["runs"]:
        out.setdefault(r["worker"], []).append(r["peak_rss_mb"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bags", type=Path, default=Path(tempfile.gettempdir()) / "aapd-bench-bags")
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--skip-dask", action="store_true")
    ap.add_argument("--repeats", type=int, default=1, help="pairs, the order alternating")
    args = ap.parse_args()
    args.bags.mkdir(parents=True, exist_ok=True)
    bags = _bags(args.bags, args.n)
    names = [str(b) for b in bags]
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        _run(["detect", names[0], "--out", str(tmp / "warm.parquet")])  # numba cache warm
        ratios, serial, par = [], None, None
        for k in range(args.repeats):  # pairs back to back, the order alternating
            load0 = os.getloadavg()[0]
            first_serial = k % 2 == 0
            for which in ("serial", "par") if first_serial else ("par", "serial"):
                if which == "serial":
                    serial = _run(["detect", *names, "--out", str(tmp / f"s{k}"), "--workers",
                                   "1", "--json"])  # fmt: skip
                else:
                    gold = ["--write-golden", str(tmp / "golden.json"), "--force"]
                    par = _run(["detect", *names, "--out", str(tmp / f"p{k}"), "--workers", "2",
                                "--json", *gold])  # fmt: skip
            assert serial is not None and par is not None
            load1 = os.getloadavg()[0]
            ratios.append(par[0] / serial[0])
            print(f"{len(bags)} bags (N = 10, 900 s): one at a time {serial[0]:.1f} s wall "
                  f"({serial[1]:.0f} s CPU); --workers 2 {par[0]:.1f} s wall ({par[1]:.0f} s "
                  f"CPU); ratio {ratios[-1]:.2f} (bar ≤ {BAR_RATIO}); "
                  f"{'serial' if first_serial else 'parallel'} first; load {load0:.1f} -> "
                  f"{load1:.1f} on {os.cpu_count()} cores; exit {serial[2]}/{par[2]}")  # fmt: skip
        if len(ratios) > 1:
            print(f"median ratio over {len(ratios)} pairs: {statistics.median(ratios):.2f}")
        assert par is not None
        one = _single_rss_mb(bags[0], tmp)
        workers = _workers(json.loads(par[3]))
        peak = max(max(v) for v in workers.values())
        for pid, v in sorted(workers.items()):
            print(f"  worker {pid}: {len(v)} runs, peak RSS after its first run {v[0]:.0f} MB, "
                  f"after its last {v[-1]:.0f} MB")  # fmt: skip
        print(
            f"peak RSS per worker {peak:.0f} MB; one bag alone (aapd detect ONE --out "
            f"X.parquet) {one:.0f} MB; ratio {peak / one:.2f} (bar ≤ {BAR_RSS})"
        )
        if not args.skip_dask:
            dask = _run(["detect", *names, "--out", str(tmp / "d"), "--workers", "2",
                         "--executor", "dask", "--json"])  # fmt: skip
            print(
                f"--executor dask --workers 2: {dask[0]:.1f} s wall ({dask[1]:.0f} s CPU), "
                f"ratio to one at a time {dask[0] / serial[0]:.2f}; exit {dask[2]}"
            )
        joined = _run(["detect", *names, "--out", str(tmp / "all.parquet"), "--json"])
        print(
            f"today's one-file form (--out X.parquet, joined, one process): "
            f"{joined[0]:.1f} s wall ({joined[1]:.0f} s CPU); exit {joined[2]}"
        )
        same = _run(["detect", *names, "--out", str(tmp / "g1"), "--workers", "2",
                     "--golden", str(tmp / "golden.json")])  # fmt: skip
        cfg = tmp / "k3.toml"
        cfg.write_text("[motor]\nk3 = 1.1\n", encoding="utf-8")
        gold = str(tmp / "golden.json")
        moved = _run(["detect", *names, "--out", str(tmp / "g2"), "--workers", "2",
                      "--golden", gold, "--config", str(cfg), "--json"])  # fmt: skip
        drift = json.loads(moved[3])["golden"]["drift"]
        print(
            f"--golden on an unchanged rerun: exit {same[2]} (want 0); with motor k3 = 1.1: "
            f"exit {moved[2]} (want 1), {len(drift)} differences in "
            f"{len({d['run'] for d in drift})} runs"
        )


if __name__ == "__main__":
    main()

"""Benchmark: report.html's size and load time for the two big inputs of issue 27.

Bar (issue 27): an N = 200, 15-minute run and an 8-hour N = 20 run each give a page of at
most 20 MB that opens in a few seconds. For each case this simulates the run
(`aapd simulate --scenario single-degrading --format parquet`), detects it (order 0,
both channels), writes the report, and prints the page's size, the report's wall time
and the time Chromium takes from navigation to the page's script having drawn the
table and the first timeline (``body[data-ready]``), the minimum over repeats, with the
network blocked (an attempted request fails the run).

Run: ``python benchmarks/bench_report_html.py [--repeats 3] [--chromium /usr/bin/chromium]``
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

AAPD = Path(sys.executable).parent / "aapd"  # the console script of this environment
CASES = {"N=200, 15 min": (200, 900, 11), "N=20, 8 h": (20, 28800, 12)}


def _aapd(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([str(AAPD), *args], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    return time.perf_counter() - t0


def _load_s(page_path: Path, chromium: str, repeats: int) -> float:
    from playwright.sync_api import sync_playwright

    best = float("inf")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        for _ in range(repeats):
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            asked: list[str] = []

            def route(r, asked=asked):
                if r.request.url.startswith("file:"):
                    r.continue_()
                else:
                    asked.append(r.request.url)
                    r.abort()

            page.route("**/*", route)
            t0 = time.perf_counter()
            page.goto(page_path.as_uri())
            page.wait_for_selector("body[data-ready='1']", timeout=60_000)
            best = min(best, time.perf_counter() - t0)
            if asked:
                raise SystemExit(f"the page asked for {asked[0]}")
            page.close()
        browser.close()
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for name, (robots, seconds, seed) in CASES.items():
            sim, rep = root / f"sim{robots}", root / f"r{robots}"
            det = root / f"det{robots}.parquet"
            _aapd("simulate", "--scenario", "single-degrading", "--robots", str(robots),
                  "--duration", str(seconds), "--seed", str(seed), "--format", "parquet",
                  "--out", str(sim))  # fmt: skip
            _aapd("detect", str(sim / "single-degrading-r0.parquet"), "--out", str(det))
            report_s = _aapd("report", str(det), "--out", str(rep))
            page = rep / "report.html"
            size = page.stat().st_size
            load = _load_s(page, args.chromium, args.repeats)
            print(f"{name}: report.html {size / 1e6:.2f} MB, aapd report {report_s:.1f} s, "
                  f"Chromium load {load:.2f} s (min of {args.repeats})")  # fmt: skip


if __name__ == "__main__":
    main()

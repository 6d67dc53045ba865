"""Start-up time of the command line: ``aapd --help`` and ``aapd <cmd> --help``.

The bar (docs/design.md §8, front door): each ≤ 0.3 s, the median of 5 runs. Each
command line runs as a fresh process (``python -c`` calling the console script's
``main``, exactly what the ``aapd`` script does); the same-run baseline is a bare
``python -c pass`` from the same interpreter, so the ratio says how much of the time is
ours. Also prints the modules a ``--help`` imports that it should not (the simulator,
the model, pandas, numpy, matplotlib, numba, rich).

    python benchmarks/bench_cli_startup.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

COMMANDS = ("", "simulate", "ingest", "detect", "train-repertoire", "report", "demo", "reproduce")
HEAVY = ("numpy", "pandas", "matplotlib", "numba", "pyarrow", "rich", "aapd_tools.sim",
         "aapd_tools.model", "aapd_tools.ingest")  # fmt: skip
BAR_S = 0.3


def _code(cmd: str) -> str:
    argv = [cmd, "--help"] if cmd else ["--help"]
    return (
        "import sys\n"
        "from aapd_tools.cli.main import main\n"
        f"sys.argv = ['aapd', *{argv!r}]\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
    )


def _time(code: str, repeats: int) -> float:
    """Median wall time (s) of ``python -c code`` over ``repeats`` fresh processes."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _heavy(cmd: str) -> list[str]:
    code = _code(cmd) + (
        "mods = sorted(sys.modules)\n"
        f"sys.stderr.write(' '.join(m for m in {HEAVY!r} if m in mods))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return out.stderr.split()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    base = _time("pass", args.repeats)
    print(f"baseline python -c pass: {base:.3f} s (median of {args.repeats})")
    worst = 0.0
    for cmd in COMMANDS:
        t = _time(_code(cmd), args.repeats)
        worst = max(worst, t)
        heavy = _heavy(cmd)
        name = f"aapd {cmd} --help" if cmd else "aapd --help"
        print(
            f"{name:30s} {t:.3f} s  ratio {t / base:4.1f}×  "
            f"{'ok' if t <= BAR_S else 'OVER'} (bar {BAR_S} s)"
            + (f"  heavy imports: {', '.join(heavy)}" if heavy else "")
        )
    print(f"slowest: {worst:.3f} s, {worst / base:.1f}× the bare interpreter")


if __name__ == "__main__":
    main()

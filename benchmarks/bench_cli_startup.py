"""Start-up time of the command line: ``aapd --help`` and ``aapd <cmd> --help``.

The bar (docs/design.md §8, front door): each ≤ 0.3 s, the median of 5 runs. Each
command line runs as a fresh process (``python -c`` calling the console script's
``main``, exactly what the ``aapd`` script does); the same-run baseline is a bare
``python -c pass`` from the same interpreter, so the ratio says how much of the time is
ours. Also prints the modules a ``--help`` imports that it should not (the simulator,
the model, pandas, numpy, matplotlib, numba, rich). The processes run in the temporary
folder, so the interpreter's installed ``aapd_tools`` is measured (run it with another
checkout's venv python to measure that checkout).

    python benchmarks/bench_cli_startup.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = ("", "simulate", "ingest", "detect", "train-repertoire", "report", "demo", "reproduce")
HEAVY = ("numpy", "pandas", "matplotlib", "numba", "pyarrow", "rich", "aapd_tools.sim",
         "aapd_tools.model", "aapd_tools.ingest")  # fmt: skip
BAR_S = 0.3
#: Run outside any checkout, so ``python -c`` imports the installed package, not ./aapd_tools.
_CWD = tempfile.gettempdir()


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


def _time(code: str, repeats: int) -> tuple[float, float]:
    """Median wall time and median CPU time (user + sys, s) of ``python -c code`` over
    ``repeats`` fresh processes (CPU time is what to read on a machine shared with other
    jobs: it does not count the time spent waiting for a core)."""
    wall, cpu = [], []
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, cwd=_CWD)
        wall.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
    return statistics.median(wall), statistics.median(cpu)


def _heavy(cmd: str) -> list[str]:
    code = _code(cmd) + (
        "mods = sorted(sys.modules)\n"
        f"sys.stderr.write(' '.join(m for m in {HEAVY!r} if m in mods))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=_CWD
    )
    return out.stderr.split()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    base, base_cpu = _time("pass", args.repeats)
    print(
        f"baseline python -c pass: {base:.3f} s wall, {base_cpu:.3f} s CPU "
        f"(medians of {args.repeats}; load average {os.getloadavg()[0]:.1f})"
    )
    worst = worst_cpu = 0.0
    for cmd in COMMANDS:
        t, c = _time(_code(cmd), args.repeats)
        worst, worst_cpu = max(worst, t), max(worst_cpu, c)
        heavy = _heavy(cmd)
        name = f"aapd {cmd} --help" if cmd else "aapd --help"
        print(
            f"{name:30s} {t:.3f} s wall ({t / base:4.1f}×)  {c:.3f} s CPU ({c / base_cpu:4.1f}×)"
            f"  {'ok' if t <= BAR_S else 'OVER'} (bar {BAR_S} s)"
            + (f"  heavy imports: {', '.join(heavy)}" if heavy else "")
        )
    print(
        f"slowest: {worst:.3f} s wall, {worst / base:.1f}× the bare interpreter; "
        f"{worst_cpu:.3f} s CPU, {worst_cpu / base_cpu:.1f}×"
    )


if __name__ == "__main__":
    main()

"""Local suppression scopes vs the paper's global sum: detection quality and CPU time.

For each swarm size N and seed the simulator writes one 15-minute ``multi-degrading``
recording (3 robots degrade on the motors, the rest static; telemetry Parquet), then
``aapd detect`` runs on it in a fresh process once per variant (order 0, both
channels, ``--config`` TOML): ``all`` (the paper's N − 1 others, the baseline),
``range`` (others within ``comm_range_m``) and ``nearest`` (the ``k_nearest`` closest),
at the config's defaults unless ``--range`` / ``--k`` say otherwise
(docs/decisions.md, "Local suppression scope"). Printed per N, seed and variant: the
motor channel's pooled Ψ_T, Ψ_F, δ (median over true-positive onsets), onset counts, and the
detect process's CPU time with its ratio to ``all`` on the same recording.

Run: ``python benchmarks/bench_suppression_scope.py [--sizes 50,100,200]
[--seeds 71,72] [--range 3.0] [--k 9] [--workdir DIR]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

_CHILD = """
import sys, time
from aapd_tools.cli.main import main
sys.argv = ["aapd", "detect", sys.argv[1], "--out", sys.argv[2], "--force", "--json",
            "--config", sys.argv[3]]
try:
    main()
except SystemExit as e:
    if e.code:
        raise
print("BENCH", time.process_time(), file=sys.stderr)
"""


def _simulate(n: int, seed: int, work: Path) -> Path:
    out = work / f"N{n}s{seed}"
    rec = out / "multi-degrading-r0.parquet"
    if not rec.exists():
        subprocess.run(
            [sys.executable, "-c", "from aapd_tools.cli.main import main; main()", "simulate",
             "--scenario",
             "multi-degrading", "--robots", str(n), "--seed", str(seed), "--duration",
             "900", "--format", "parquet", "--out", str(out), "--force", "--json"],
            check=True, capture_output=True,
        )  # fmt: skip
    return rec


def _detect(rec: Path, toml: Path, out: Path) -> tuple[float, dict]:
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, str(rec), str(out), str(toml)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    line = [ln for ln in res.stderr.splitlines() if ln.startswith("BENCH")][-1]
    return float(line.split()[1]), json.loads(res.stdout)["metrics"]["motor"]


def _fmt(v: float | None) -> str:
    return "   -  " if v is None else f"{v:6.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="50,100,200")
    ap.add_argument("--seeds", default="71,72")
    ap.add_argument("--range", type=float, default=None, help="comm_range_m (m)")
    ap.add_argument("--k", type=int, default=None, help="k_nearest")
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="aapd-scope-"))
    work.mkdir(parents=True, exist_ok=True)
    variants = {"all": 'suppression_scope = "all"\n', "range": 'suppression_scope = "range"\n',
                "nearest": 'suppression_scope = "nearest"\n'}  # fmt: skip
    if args.range is not None:
        variants["range"] += f"comm_range_m = {args.range}\n"
    if args.k is not None:
        variants["nearest"] += f"k_nearest = {args.k}\n"
    tomls = {}
    for name, text in variants.items():
        tomls[name] = work / f"{name}.toml"
        tomls[name].write_text(text)
    print(f"variants: {variants}")
    print("   N  seed  variant   psi_T  psi_F  delta  TP  FP   CPU s  ratio")
    for n in [int(s) for s in args.sizes.split(",")]:
        for seed in [int(s) for s in args.seeds.split(",")]:
            rec = _simulate(n, seed, work)
            base = None
            for name, toml in tomls.items():
                cpu, m = _detect(rec, toml, work / f"det-N{n}s{seed}-{name}.parquet")
                base = cpu if base is None else base
                print(
                    f"{n:4d}  {seed:4d}  {name:8s} {_fmt(m['psi_t'])} {_fmt(m['psi_f'])} "
                    f"{_fmt(m['delta_tp'])} {m['tp_onsets']:3d} {m['fp_onsets']:3d} "
                    f"{cpu:7.2f}  {cpu / base:5.2f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()

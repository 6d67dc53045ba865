"""Benchmark: `crm`'s decision settings side by side on every `compare` cell (reduced).

Fits `crm` with the authors' filter (`filter_before_vote = true`, the default) and with
the one-run block presentation (false), and optionally the detector as it stood at a
git revision (``--old REV``: its two modules are read from git into a temporary package),
on ``--train`` `training` runs (seed 50000, as `aapd reproduce compare`), then runs each
on ``--replicates`` replicates of every cell of `aapd_tools.reproduce.experiments.detectors`
(seed 0) and prints pooled Ψ_T / Ψ_F per cell, the detection CPU seconds and the FV
decisions' states (attack, tolerate, don't know). A reduced run, not the fidelity one
(docs/decisions.md, "CRM decision filter").

Run: ``.venv/bin/python benchmarks/bench_crm_variants.py [--replicates 5] [--train 10]
[--old fc44586] [--cells motor-0.75,H1-N10]``
"""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_limits

from aapd_tools import sim
from aapd_tools.model.detectors import CrmDetector, CrmParams, TrainingRun
from aapd_tools.model.metrics import compute_metrics
from aapd_tools.reproduce.experiments.detectors import CELLS


def _old_detector(rev: str, tmp: Path):
    pkg = tmp / "crm_at_rev"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    for name in ("crm", "crm_kernel"):
        src = subprocess.run(
            ["git", "show", f"{rev}:aapd_tools/model/detectors/{name}.py"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        src = src.replace("aapd_tools.model.detectors.crm_kernel", "crm_at_rev.crm_kernel")
        (pkg / f"{name}.py").write_text(src)
    sys.path.insert(0, str(tmp))
    return importlib.import_module("crm_at_rev.crm").CrmDetector()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicates", type=int, default=5)
    ap.add_argument("--train", type=int, default=10)
    ap.add_argument("--duration", default="900")
    ap.add_argument("--old", default=None, help="also the crm of this git revision")
    ap.add_argument("--cells", default=",".join(CELLS))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(1):
        dets = {}
        if args.old:
            dets[f"at {args.old}"] = _old_detector(args.old, Path(tmp))
        dets["blocks"] = CrmDetector(CrmParams(filter_before_vote=False))
        dets["filter"] = CrmDetector(CrmParams(filter_before_vote=True))
        tr = sim.simulate("training", seed=50_000, replicates=args.train,
                          overrides={"duration_s": args.duration})  # fmt: skip
        runs = [TrainingRun(f"train/r{k}", s.telemetry) for k, s in enumerate(tr)]
        for name, det in dets.items():
            det.fit(runs)
            print(name, "fitted, FV quantiles", det.quantile_, flush=True)
        cpu = dict.fromkeys(dets, 0.0)
        states: dict[str, dict[str, dict[str, int]]] = {n: {} for n in dets}
        for cell in args.cells.split(","):
            scenario, overrides, channels, _ = CELLS[cell]
            sims = sim.simulate(scenario, seed=0, replicates=args.replicates,
                                overrides={**overrides, "duration_s": args.duration})  # fmt: skip
            line = [cell]
            for name, det in dets.items():
                rows = []
                for k, s in enumerate(sims):
                    t0 = time.process_time()
                    tl = det.detect(s.telemetry, run=f"{cell}/r{k}")
                    cpu[name] += time.process_time() - t0
                    m = compute_metrics(tl).rows
                    rows.append(m[m["channel"].isin(channels)])
                    for ch, c in getattr(det, "fv_states_", {}).items():
                        acc = states[name].setdefault(ch, dict.fromkeys(c, 0))
                        for key, v in c.items():
                            acc[key] += v
                r = pd.concat(rows)
                psi_t = r["time_tp_s"].sum() / max(r["time_faulty_s"].sum(), 1e-9)
                psi_f = r["time_fp_s"].sum() / r["time_healthy_s"].sum()
                line.append(f"{name}: {psi_t:.2f} / {psi_f:.3f}")
            print(" | ".join(line), flush=True)
        print("detection CPU s", {n: round(c, 1) for n, c in cpu.items()})
        print("FV states", json.dumps(states))


if __name__ == "__main__":
    main()

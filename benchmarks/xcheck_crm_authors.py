"""Cross-check: `crm_kernel` against the authors' C++ CRM, on random FV distributions.

Reads the authors' CRM (``crminrobotagent_optimised.cpp`` and ``celldatacontainers.cpp``
with their headers, repository ``daneshtarapore/tarapore_2017_plosone``) from a local git
checkout at ``--commit`` (68844ba) into a temporary folder (nothing of theirs is stored
here), compiles it with g++ beside two stub headers and a driver of ours (the only
types the CRM needs; the ARGoS controller is not built), and feeds both it and our
kernel the same sequences of CRM runs, populations persisting within a sequence:
scattered FVs, a norm with deviants at random Hamming distances, a drifting norm, and
robots presented as 1/10-robot blocks. Prints how many FV decisions (attack, tolerate,
don't know) agree and the largest relative difference of E_w and R_w
(docs/decisions.md, "CRM readings").

``--old REV`` checks the kernel of our git revision REV instead (the first reading,
fc44586 and before: affinity 1 at HD ≤ 1, attack or tolerate only).

Run: ``.venv/bin/python benchmarks/xcheck_crm_authors.py --repo PATH/.git
[--commit 68844ba] [--sequences 500] [--seed 2] [--old fc44586]``
"""

from __future__ import annotations

import argparse
import importlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from aapd_tools.model.detectors import CrmParams
from aapd_tools.model.detectors.crm_kernel import ATTACK, DONT_KNOW, TOLERATE, affinity, crm_decide

_FILES = {
    "crm/crminrobotagent_optimised.cpp", "crm/crminrobotagent_optimised.h",
    "crm/celldatacontainers.cpp", "crm/celldatacontainers.h",
}  # fmt: skip
_STUB_FV = """#ifndef FEATUREVECTORSINROBOTAGENT_H_
#define FEATUREVECTORSINROBOTAGENT_H_
#include <list>
struct StructFVsSensed {
    unsigned int uFV; double fRobots; unsigned int uMostWantedState;
    StructFVsSensed(unsigned int fv, double n) : uFV(fv), fRobots(n), uMostWantedState(999) {}
};
typedef std::list<StructFVsSensed> t_listFVsSensed;
#endif
"""
_STUB_PROPRIO = """#ifndef PROPRIOFEATUREVECTOR_H_
#define PROPRIOFEATUREVECTOR_H_
struct CProprioceptiveFeatureVector { static unsigned int NUMBER_OF_FEATURES; };
#endif
"""
_DRIVER = r"""#include "crminrobotagent_optimised.h"
#include <cstdio>
unsigned int CProprioceptiveFeatureVector::NUMBER_OF_FEATURES = 6;
int main(int argc, char** argv) {
    FILE* out = fopen(argv[1], "w");
    int n_seq; if (scanf("%d", &n_seq) != 1) return 1;
    for (int s = 0; s < n_seq; ++s) {
        CRMinRobotAgentOptimised crm(0, 6);
        int n_runs; if (scanf("%d", &n_runs) != 1) return 1;
        for (int k = 0; k < n_runs; ++k) {
            int m; if (scanf("%d", &m) != 1) return 1;
            t_listFVsSensed fvs;
            for (int i = 0; i < m; ++i) {
                unsigned fv; double n; if (scanf("%u %lf", &fv, &n) != 2) return 1;
                fvs.push_back(StructFVsSensed(fv, n)); }
            crm.SimulationStepUpdatePosition(MODELSTARTTIME + 1 + k, &fvs);
            list<structAPC>::iterator a = crm.GetListAPCs()->begin();
            for (t_listFVsSensed::iterator it = fvs.begin(); it != fvs.end(); ++it, ++a)
                fprintf(out, "%d %d %u %u %.17g %.17g\n", s, k, it->uFV, it->uMostWantedState,
                        a->fE_weightedbyaffinity, a->fR_weightedbyaffinity);
        }
    }
    fclose(out);
    return 0;
}
"""


def _build(repo: str, commit: str, tmp: Path) -> Path:
    for f in _FILES:
        src = subprocess.run(
            ["git", f"--git-dir={repo}", "show",
             f"{commit}:controllers/fault_detection_model/{f}"],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        (tmp / Path(f).name).write_text(src)
    (tmp / "featurevectorsinrobotagent.h").write_text(_STUB_FV)
    (tmp / "propriofeaturevector.h").write_text(_STUB_PROPRIO)
    (tmp / "driver.cpp").write_text(_DRIVER)
    exe = tmp / "crm"
    subprocess.run(
        ["g++", "-O2", "-std=c++11", "-w", f"-I{tmp}", "-o", str(exe), str(tmp / "driver.cpp"),
         str(tmp / "crminrobotagent_optimised.cpp"), str(tmp / "celldatacontainers.cpp")],
        check=True,
    )  # fmt: skip
    return exe


def _sequences(rng: np.random.Generator, n_seq: int) -> list[list[list[tuple[int, float]]]]:
    seqs = []
    for _ in range(n_seq):
        runs = []
        norm = int(rng.integers(0, 64))
        kind = int(rng.integers(0, 4))  # scattered, norm + deviants, drifting norm, blocks
        for _ in range(int(rng.integers(1, 11))):
            dist: dict[int, float] = {}
            for _ in range(int(rng.integers(3, 21))):
                if kind == 0:
                    fv = int(rng.integers(0, 64))
                else:
                    hd = int(rng.choice(7, p=[0.5, 0.15, 0.1, 0.1, 0.05, 0.05, 0.05]))
                    fv = norm ^ int(sum(1 << int(b) for b in rng.choice(6, hd, replace=False)))
                w = float(rng.integers(1, 11)) / 10 if kind == 3 else 1.0
                dist[fv] = dist.get(fv, 0.0) + w
            if kind == 2 and rng.random() < 0.5:
                norm ^= 1 << int(rng.integers(0, 6))
            runs.append(sorted(dist.items()))
        seqs.append(runs)
    return seqs


def _old_decide(rev: str, tmp: Path):
    """(decide(e, r, apc) -> states, affinity) of our kernel at git revision ``rev``."""
    src = subprocess.run(["git", "show", f"{rev}:aapd_tools/model/detectors/crm_kernel.py"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    (tmp / "crm_kernel_at_rev.py").write_text(src)
    sys.path.insert(0, str(tmp))
    old = importlib.import_module("crm_kernel_at_rev")
    nbr = old.neighbours(6)
    aff = np.zeros((64, 64))
    aff[np.arange(64)[:, None], nbr] = 1.0
    p = np.array([3.0, 1e-3, 1e-6, 0.7e-3, 1e-6, 5e7, 1e-2, 5e5, 1e-6, 1e-7, 1e-3])

    def decide(e, r, apc):
        attack = old.crm_decide(e, r, apc, nbr, 10.0, p)[0]
        return np.where(apc[0] > 0, np.where(attack, ATTACK, TOLERATE), -1)

    return decide, aff


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repo", required=True, help="git dir of tarapore_2017_plosone")
    ap.add_argument("--commit", default="68844ba")
    ap.add_argument("--sequences", type=int, default=500)
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--old", default=None, help="our kernel at this git revision instead")
    args = ap.parse_args()
    seqs = _sequences(np.random.default_rng(args.seed), args.sequences)
    lines = [str(len(seqs))]
    for runs in seqs:
        lines.append(str(len(runs)))
        lines += [f"{len(d)} " + " ".join(f"{fv} {n!r}" for fv, n in d) for d in runs]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        exe = _build(args.repo, args.commit, tmp)
        subprocess.run([str(exe), str(tmp / "out.txt")], input="\n".join(lines), text=True,
                       check=True, stdout=subprocess.DEVNULL)  # fmt: skip
        theirs = {}
        for line in (tmp / "out.txt").read_text().splitlines():
            s, k, fv, st, ew, rw = line.split()
            theirs[int(s), int(k), int(fv)] = (int(st), float(ew), float(rw))
        p = CrmParams()
        if args.old:
            decide, aff = _old_decide(args.old, tmp)
        else:
            aff = affinity(6, p.cross_affinity)

            def decide(e, r, apc):
                return crm_decide(e, r, apc, aff, p.seed_cells, p.kernel())[0]

    code = {ATTACK: 1, TOLERATE: 2, DONT_KNOW: 0}  # the authors' states
    agree = total = 0
    worst = 0.0
    for s, runs in enumerate(seqs):
        e, r = np.zeros((1, 64)), np.zeros((1, 64))
        for k, dist in enumerate(runs):
            apc = np.zeros((1, 64))
            for fv, n in dist:
                apc[0, fv] = n * p.apc_scale
            states = decide(e, r, apc)
            ew, rw = aff @ e[0], aff @ r[0]
            for fv, _ in dist:
                st, tew, trw = theirs[s, k, fv]
                total += 1
                agree += code[int(states[fv])] == st
                worst = max(worst, abs(ew[fv] - tew) / max(abs(tew), 1e-12),
                            abs(rw[fv] - trw) / max(abs(trw), 1e-12))  # fmt: skip
    print(f"{agree} of {total} FV decisions agree; largest relative difference of E_w, "
          f"R_w {worst:.1e}")  # fmt: skip


if __name__ == "__main__":
    main()

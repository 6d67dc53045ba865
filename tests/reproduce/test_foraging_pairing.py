"""Table 3's comparison is paired: the oracle at d0* runs on AAPD's replicates and seeds."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from aapd_tools.execute.cache import Cache
from aapd_tools.execute.executor import SerialExecutor
from aapd_tools.reproduce.context import Context
from aapd_tools.reproduce.experiments import foraging as ex
from aapd_tools.reproduce.experiments.common import COMBOS, combo_name


def test_paired_ratios_numbers():
    of_medians, paired = ex.paired_ratios([50, 60, 90], [100, 100, 100])
    assert of_medians == pytest.approx(0.6)
    assert paired == pytest.approx(0.6)
    # the two differ when the oracle varies across replicates
    of_medians, paired = ex.paired_ratios([40, 90, 60], [80, 100, 120])
    assert of_medians == pytest.approx(60 / 100)
    assert paired == pytest.approx(0.5)  # median of 0.5, 0.9, 0.5
    # replicates where the oracle deposited nothing are skipped in the per-replicate ratio
    of_medians, paired = ex.paired_ratios([10, 20], [0, 40])
    assert of_medians == pytest.approx(15 / 20)
    assert paired == pytest.approx(0.5)
    assert math.isnan(ex.paired_ratios([1], [0])[0])


def test_paired_ratios_rejects_unpaired_lengths():
    with pytest.raises(ValueError, match="2 AAPD replicates vs 3 oracle"):
        ex.paired_ratios([1, 2], [1, 2, 3])


class _Y:
    """Stand-in repertoire (only its size is read when no task really runs)."""

    def size(self, channel: str) -> int:
        return 7


class _Ctx(Context):
    """A context whose tasks are recorded and answered with made-up swarm results."""

    def run(self, tasks):
        self.ran = [*getattr(self, "ran", []), *tasks]
        out = []
        for t in tasks:
            ov = dict(t.overrides)
            dep = 100 + t.replicate if "d0" in ov else 50 + 2 * t.replicate
            out.append(
                {
                    "swarm": {
                        "deposited": dep,
                        "lost_battery": 0,
                        "lost_immobile": 0,
                        "final": {"tb3_0": [0.5, 0.6]},
                    }
                }
            )
        return out


def test_oracle_runs_on_the_aapd_replicates(tmp_path: Path):
    ctx = _Ctx(SerialExecutor(), Cache(None), tmp_path, replicates=4)
    ctx.store["training"] = {"Y1": _Y(), "Y2": _Y()}
    d0s = [0.6, 0.75]
    grid = {d: [{"deposited": 90 + 20 * (d == 0.75)}] for d in d0s}
    ctx.store["fig12"] = {c: grid for c in COMBOS}
    ctx.store["fig12_meta"] = (d0s, 1)
    sec = ex.exp_foraging(ctx)
    oracle = [t for t in ctx.ran if "d0" in dict(t.overrides)]
    aapd = [t for t in ctx.ran if t.closed_loop is not None and not t.closed_loop.oracle]
    assert len(oracle) == len(aapd) == 4 * len(COMBOS)
    # the channel split: AAPD on one channel, the oracle at d0* on the other, same seeds
    split = [t for t in ctx.ran if t.closed_loop is not None and t.closed_loop.oracle]
    assert len(split) == 2 * 4 * len(ex.SPLIT_COMBOS)
    assert {t.closed_loop.oracle for t in split} == {(("sensor", 0.75),), (("motor", 0.75),)}
    assert "| who recalls |" in sec.body
    for c in COMBOS:
        name = combo_name(*c)
        o = [t for t in oracle if t.cell == f"d0-{name}-0.75"]  # the grid's cell: cached
        a = [t for t in aapd if t.cell == f"forage-{name}"]
        assert [(t.seed, t.replicate) for t in o] == [(t.seed, t.replicate) for t in a]
        assert [t.replicate for t in a] == [0, 1, 2, 3]
        d = sec.data[name]
        assert d["best_d0"] == 0.75
        assert d["oracle_grid"] == 110
        assert d["oracle"] == pytest.approx(101.5)  # median of 100..103, not the grid's
        assert d["aapd"] == pytest.approx(53.0)
        assert d["ratio"] == pytest.approx(53.0 / 101.5)
        assert d["ratio_grid"] == pytest.approx(53.0 / 110)
    assert "| oracle (grid) | oracle |" in sec.body

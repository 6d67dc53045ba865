"""`aapd reproduce beyond`: the section's structure, and its paper rows against the paper
experiments' own numbers on the same seeds (a different code path: one simulation per
replicate shared by every variant's pass, vs `Context.offline`'s one task per cell)."""

from __future__ import annotations

import math

import pytest

from aapd_tools.execute.cache import Cache
from aapd_tools.execute.executor import SerialExecutor
from aapd_tools.reproduce import variants
from aapd_tools.reproduce.context import Context, Section, summary_of
from aapd_tools.reproduce.experiments.beyond import exp_beyond
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, R1
from aapd_tools.reproduce.experiments.complete import FAULT_CHANNEL
from aapd_tools.reproduce.experiments.single import table2_cells
from aapd_tools.reproduce.run import resolve_targets
from aapd_tools.reproduce.writer import splice

#: A registry of one row of each kind: the paper, an order-1-only variant, a
#: closed-loop-only variant, the tuned profile.
_ROWS = ("paper", "signed Y", "severity first", "tuned")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("beyond")
    ctx = Context(SerialExecutor(), Cache(out / "cache"), out, replicates=2, quick=True,
                  duration_override_s=300.0)  # fmt: skip
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(variants, "VARIANTS", tuple(v for v in variants.VARIANTS if v.name in _ROWS))
        sec = exp_beyond(ctx)
    return ctx, sec


def _table_rows(body: str, heading: str) -> list[list[str]]:
    """The body rows of the first table after ``heading``."""
    lines = body.split(heading, 1)[1].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def test_section_has_every_scenario_with_a_row_per_variant(run):
    _, sec = run
    assert sec.name == "beyond" and sec.title == "Beyond the paper"
    for h in ("### Single degrading robot", "### Complete failures H1-H3", "### Sudden drop",
              "### Several degrading robots", "### Closed-loop foraging", "### Bars"):  # fmt: skip
        assert h in sec.body, h
    offline = ["paper", "signed Y", "tuned"]
    assert [r[0] for r in _table_rows(sec.body, "**motor**")] == offline
    assert [r[0] for r in _table_rows(sec.body, "### Complete failures")] == offline
    # signed Y admission cannot change order 0: said, not recomputed
    signed = _table_rows(sec.body, "**motor**")[1]
    assert set(signed[1:]) == {"= paper"}
    # the foraging table has every row (and the oracle's), the recall table the three rules
    forage = [r[0] for r in _table_rows(sec.body, "### Closed-loop foraging")]
    assert forage == ["oracle at d0* (resources)", *_ROWS]
    assert [r[0] for r in _table_rows(sec.body, "**What the recall order does**")] == [
        "paper", "severity first"]  # fmt: skip
    assert "base seed 0" in sec.body and "training seed 1000" in sec.body


def test_bars_sit_beside_the_tuned_cells(run):
    _, sec = run
    tuned = _table_rows(sec.body, "**motor**")[-1]
    assert "≥ 0.85" in tuned[1] and "≥ 0.65" in tuned[4] and "≤ 0.02" in tuned[3]
    paper = _table_rows(sec.body, "**motor**")[0]
    assert "≥ 0.85" not in paper[1]  # the Ψ_T bar is the tuned profile's
    names = [b for b, _ in sec.checks]
    assert "tuned, single degrading motor: δ_TP ≥ 0.65" in names
    assert "tuned H1 at N = 10 Ψ_T ≥ 0.95, Ψ_F ≤ 0.02" in names
    assert "tuned foraging ≥ 85 % of the best-d0 oracle, GPF/empty/N=10" in names
    for bar, ok in sec.checks:  # a missed bar reads **no** in the bar table
        assert f"| {bar} | {'yes' if ok else '**no**'} |" in sec.body


def test_paper_row_equals_the_paper_experiments_numbers(run):
    ctx, sec = run
    cells = table2_cells(ctx, ranges=(0.75,), max_order=0)  # Table 2's own protocol
    for ch in BOTH_CHANNELS:
        ours = sec.data["single"][f"{ch}|paper"]
        theirs = summary_of(cells[(ch, 0.75)].results[0], ch)
        for key in ("psi_t", "psi_f", "delta_tp", "latency_s"):
            a, b = ours[key], float(theirs[key])
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, abs=1e-12), (ch, key)
        assert ours["psi_f_pooled"] == pytest.approx(theirs["pooled"]["psi_f"], abs=1e-12)
    for h, ch in FAULT_CHANNEL.items():  # Fig. 10's cell at N = 10, order 0
        off = ctx.offline(f"cf-{h}-10", "complete-failure", {"fault": h, "robots": 10}, (ch,), 0,
                          reps=ctx.reps(minimum=2))  # fmt: skip
        ours = sec.data["complete"][f"paper|{h}"]
        assert ours["psi_t"] == pytest.approx(summary_of(off.results[0], ch, robot=R1)["psi_t"])
        assert ours["psi_f"] == pytest.approx(summary_of(off.results[0], ch)["psi_f"])


def test_tuned_row_differs_from_the_paper_row(run):
    _, sec = run  # (the passes really use each row's config)
    d = sec.data["single"]
    assert any(d[f"{ch}|paper"][k] != d[f"{ch}|tuned"][k] for ch in BOTH_CHANNELS
               for k in ("psi_t", "delta_tp", "latency_s"))  # fmt: skip


def test_all_leaves_beyond_out():
    assert "beyond" not in resolve_targets(["all"])
    assert resolve_targets(["beyond"]) == ["beyond"]


def _doc() -> str:
    return "\n".join(["# R", "", "## Contents", "", "- [A](#a)", "", '<a id="a"></a>', "",
                      "## A", "", "a body", "", '<a id="b"></a>', "", "## B", "", "b body",
                      ""])  # fmt: skip


def test_splice_appends_then_replaces_only_its_section():
    new = Section("beyond", "Beyond the paper", "first")
    once = splice(_doc(), new, "made by x")
    assert "- [A](#a)\n- [Beyond the paper](#beyond)" in once
    assert once.rstrip().endswith("first") and "> made by x" in once
    again = splice(once, Section("beyond", "Beyond the paper", "second"), "made by y")
    assert again == once.replace("first", "second").replace("made by x", "made by y")
    mid = splice(_doc(), Section("a", "A", "new a"))  # a section in the middle
    assert mid == _doc().replace("a body", "new a")


def test_into_needs_an_existing_report(tmp_path):
    from typer.testing import CliRunner

    from aapd_tools.cli.main import app

    args = ["reproduce", "beyond", "--quick", "--out", str(tmp_path / "o"), "--into",
            str(tmp_path / "none.md")]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2
    assert "error:" in res.output and "none.md" in res.output
    assert not (tmp_path / "o").exists()  # refused before any work

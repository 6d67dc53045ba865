"""Smoke test of `aapd reproduce all --quick`, with loose floors (~35 s on 2 cores).

Every experiment runs in quick mode (2 replicates, 450 s runs, coarse grids) once;
the cache and CLI tests then reuse that output. The time of the full runs is measured
by benchmarks/bench_reproduce.py.
"""

from __future__ import annotations

import itertools
import json

import pytest
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.reproduce.run import reproduce

runner = CliRunner()


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    res = reproduce(["all"], out=out, quick=True, workers=2, command="test")
    return out, res


def test_report_has_the_sections_and_paper_numbers(smoke):
    out, _ = smoke
    text = (out / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert "## Complete failures H1-H3 (Fig. 10)" in text
    assert "## Comparison with CRM-B / ML-B / ML-N" in text
    assert "| Y_M.C | 11 |" in text  # the paper's size beside ours
    assert (out / "figures" / "fig10_complete_failure.png").stat().st_size > 1000
    doc = json.loads((out / "reproduction.json").read_text(encoding="utf-8"))
    from aapd_tools.reproduce.experiments import EXPERIMENTS
    from aapd_tools.reproduce.run import ON_REQUEST

    assert set(doc["sections"]) == set(EXPERIMENTS) - ON_REQUEST


def test_quick_mode_says_it_is_a_smoke_test(smoke):
    out, res = smoke
    text = (out / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert "Quick mode: a smoke test, not the fidelity result" in text
    assert f"cache: `{out / 'cache'}`" in text
    assert "shared between the figures and experiments" in text
    # the quick grids run N ∈ {3, 10} and K ∈ {1, 5}: no note about N = 2, N = 5 or K ≥ 6
    notes = "\n".join(line for line in text.splitlines() if line.startswith("- "))
    for note in ("FPs at N = 2", "At N = 2, Ψ_F = 1", "from N = 5 they vanish", "K ≥ 6"):
        assert note not in notes, note
    assert res.cache_shared <= res.cache_hits


def test_earliness_section_has_the_frontier_and_the_candidates(smoke):
    out, res = smoke
    text = (out / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert "## How early was possible: Table 2 and the earliness limit" in text
    assert "| reading | channel | runs (R1) | frontier at δ 0.55 | paper pairs feasible |" in text
    assert "![earliness_frontier.png](figures/earliness_frontier.png)" in text
    assert (out / "figures" / "earliness_frontier.png").stat().st_size > 1000
    data = {s.name: s.data for s in res.sections}["earliness"]
    for ch in ("motor", "sensor"):
        printed, per_sample = data["frontier"][ch].values()
        assert all(a >= b - 1e-9 for a, b in itertools.pairwise(printed))
        # a clock six times faster leaves more of the faulty time below any δ
        assert per_sample[4] >= printed[4]


def test_loose_floors_on_complete_failures(smoke):
    _, res = smoke
    data = {s.name: s.data for s in res.sections}
    cf = data["complete-failure"]
    # both motors dead (H1) is caught most of the counted time at N = 10, order 0
    assert cf["H1-o0-10"]["psi_t"] >= 0.5
    assert cf["H2-o0-10"]["psi_t"] >= 0.5
    assert cf["H3-o0-10"]["psi_t"] >= 0.5
    for key, v in cf.items():
        if v["psi_f"] is not None and key.endswith("-10"):
            assert v["psi_f"] <= 0.2, key
    assert data["comparison"]["H1"] >= 0.4


def test_rerun_comes_from_the_cache(smoke):
    out, first = smoke
    again = reproduce(["complete-failure"], out=out, quick=True, force=True, command="test")
    assert again.tasks > 0 and again.cache_hits == again.tasks
    want = {s.name: s.data for s in first.sections}["complete-failure"]
    assert again.sections[0].data == want


def test_existing_report_needs_force(smoke):
    out, _ = smoke
    r = runner.invoke(app, ["reproduce", "comparison", "--quick", "--out", str(out)])
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and "exists" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["reproduce", "nope", "--out", "OUT"], "unknown experiment 'nope'"),
        (["reproduce", "all"], "Missing option '--out'"),
        (["reproduce", "all", "--workers", "0", "--out", "OUT"], "--workers must be"),
        (["reproduce", "all", "--replicates", "0", "--out", "OUT"], "replicates must be"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path, capsys, args, needle):
    from aapd_tools.cli.main import main

    args = [str(tmp_path / "o") if a == "OUT" else a for a in args]
    with pytest.raises(SystemExit) as exc:
        main(args)  # the console script: usage errors are one line too
    out, err = capsys.readouterr()
    assert exc.value.code == 2
    assert err.startswith("error: ") and needle in err
    assert len(err.strip().splitlines()) == 1
    assert out == ""


def test_cli_json_is_one_object_on_stdout(tmp_path):
    out = tmp_path / "o"
    args = ["reproduce", "repertoires", "--quick", "--replicates", "2", "--workers", "1",
            "--out", str(out), "--json"]  # fmt: skip
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["sections"] == ["repertoires"] and doc["tasks"] == 6
    assert (out / "REPRODUCTION.md").is_file()
    assert len(r.stdout.strip().splitlines()) == 1


def test_compare_quick_scores_every_detector(smoke):
    """`compare --quick` (inside `all`): every detector scored on the same H1 replicates."""
    out, res = smoke
    data = {s.name: s.data for s in res.sections}["compare"]
    from aapd_tools.model.detectors import DETECTORS
    from aapd_tools.reproduce.experiments.detectors import ROWS

    h1 = data["cells"]["H1-N10/motor"]
    assert set(h1) == {r[0] for r in ROWS} > set(DETECTORS)  # + AAPD with the tuned profile
    for name in ("zscore", "iforest"):  # a baseline that cannot see a dead robot is a bug
        assert h1[name]["psi_t"] >= 0.5, name
    assert data["readme_table"].startswith("| scenario group | aapd |")
    assert (out / "figures" / "compare_detectors.png").stat().st_size > 1000

"""Smoke test of `aapd reproduce all --quick`, with loose floors (~35 s on 2 cores).

Every experiment runs in quick mode (2 replicates, 450 s runs, coarse grids) once;
the cache and CLI tests then reuse that output. The time of the full runs is measured
by benchmarks/bench_reproduce.py.
"""

from __future__ import annotations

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

    assert set(doc["sections"]) == set(EXPERIMENTS)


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
        (["reproduce", "all"], "--out DIR is required"),
        (["reproduce", "all", "--workers", "0", "--out", "OUT"], "--workers must be"),
        (["reproduce", "all", "--replicates", "0", "--out", "OUT"], "replicates must be"),
    ],
)
def test_bad_input_is_one_error_line(tmp_path, args, needle):
    args = [str(tmp_path / "o") if a == "OUT" else a for a in args]
    r = runner.invoke(app, args)
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ") and needle in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert r.stdout == ""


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

    h1 = data["cells"]["H1-N10/motor"]
    assert set(h1) == set(DETECTORS)
    for name in ("zscore", "iforest"):  # a baseline that cannot see a dead robot is a bug
        assert h1[name]["psi_t"] >= 0.5, name
    assert data["readme_table"].startswith("| scenario group | aapd |")
    assert (out / "figures" / "compare_detectors.png").stat().st_size > 1000

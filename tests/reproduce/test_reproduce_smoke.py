"""Smoke test of `aapd reproduce --quick` on a subset, with loose floors (≤ 40 s budget).

The full ``all --quick`` run is timed by benchmarks/bench_reproduce.py; here two
experiments run with 2 replicates of shortened runs, once computed and once from the
cache, through the library and the CLI.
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
    res = reproduce(
        ["complete-failure", "comparison"],
        out=out,
        quick=True,
        replicates=2,
        workers=1,
        duration_s=200.0,
        command="test",
    )
    return out, res


def test_report_has_the_sections_and_paper_numbers(smoke):
    out, _ = smoke
    text = (out / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert "## Complete failures H1-H3 (Fig. 10)" in text
    assert "## Comparison with CRM-B / ML-B / ML-N" in text
    assert "Runs shortened to 200 s." in text
    assert "| Y_M.C | 11 |" in text  # the paper's size beside ours
    assert (out / "figures" / "fig10_complete_failure.png").stat().st_size > 1000
    doc = json.loads((out / "reproduction.json").read_text(encoding="utf-8"))
    assert set(doc["sections"]) == {"complete-failure", "comparison"}


def test_loose_floors_on_complete_failures(smoke):
    _, res = smoke
    data = {s.name: s.data for s in res.sections}
    cf = data["complete-failure"]
    # both motors dead (H1) is caught most of the counted time at N = 10, order 0
    assert cf["H1-o0-10"]["psi_t"] >= 0.5
    assert cf["H2-o0-10"]["psi_t"] >= 0.5
    for key, v in cf.items():
        if v["psi_f"] is not None and key.endswith("-10"):
            assert v["psi_f"] <= 0.2, key
    assert data["comparison"]["H1"] >= 0.4


def test_rerun_comes_from_the_cache(smoke):
    out, first = smoke
    again = reproduce(
        ["complete-failure"],
        out=out,
        quick=True,
        replicates=2,
        workers=1,
        duration_s=200.0,
        force=True,
        command="test",
    )
    assert again.tasks > 0 and again.cache_hits == again.tasks
    assert again.sections[0].data == first.sections[0].data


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

"""Golden files for a lab's CI: the comparison rules, and the two lines a CI job runs."""

from __future__ import annotations

import inspect
import json
import math
from pathlib import Path

from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.workflows import golden as g

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"
BAG = str(FIXTURES / "motor.mcap")
runner = CliRunner()


def test_compare_is_exact_for_ints_and_tight_for_floats():
    base = {"n": 3, "t_ns": [10, 20], "x": 1.0, "none": None, "s": "a"}
    assert g.compare_values(base, base) == []
    assert g.compare_values({**base, "n": 4}, base) == [("n", 3, 4)]
    assert g.compare_values({**base, "t_ns": [10, 21]}, base)
    assert g.compare_values({**base, "t_ns": [10]}, base)
    assert g.compare_values({**base, "x": 1.0 + 1e-12}, base) == []
    assert g.compare_values({**base, "x": 1.0 + 1e-6}, base)
    assert g.compare_values({**base, "x": 1.0 + 1e-6}, base, tolerance=1e-5) == []
    assert g.compare_values({**base, "x": None}, base)
    assert g.compare_values({**base, "n": 3.0}, base)  # an int is not a float
    assert g.compare_values({**base, "s": "b"}, base)
    assert g.compare_values({k: v for k, v in base.items() if k != "s"}, base)
    assert math.isclose(g.DEFAULT_TOLERANCE, 1e-9)
    from aapd_tools.cli.detect import detect

    assert inspect.signature(detect).parameters["golden_tolerance"].default == g.DEFAULT_TOLERANCE


def _onset(t_ns: int, x: float = 2.0) -> dict:
    return {"robot": "tb3_0", "channel": "motor", "t_ns": t_ns, "population_id": 0, "x": x,
            "d_true": 0.5, "diagnosis": "left"}  # fmt: skip


#: Onset times on the 6 Hz grid (samples 809, 810, 811): the drift names them in seconds.
T10, T20, T30 = (k * 1_000_000_000 // 6 for k in (809, 810, 811))


def test_compare_runs_names_what_moved():
    want = {"a": {"onsets": [_onset(T10), _onset(T20)], "metrics": {"motor": {"tp_onsets": 2}}},
            "b": {"onsets": []}, "c": {"onsets": []}}  # fmt: skip
    got = {"a": {"onsets": [_onset(T20, 2.5), _onset(T30)], "metrics": {"motor": {"tp_onsets": 2}}},
           "c": {"onsets": []}, "d": {"onsets": []}}  # fmt: skip
    drift = g.compare_runs(got, want, failed={"b": "b.mcap: not a bag"})
    got_rows = {(d.run, d.what, str(d.golden), str(d.now)) for d in drift}
    assert got_rows == {
        ("a", "onset tb3_0 motor at 134.83 s", "onset", "gone"),
        ("a", "onset tb3_0 motor at 135.00 s x", "2.0", "2.5"),
        ("a", "onset tb3_0 motor at 135.17 s", "none", "new onset"),
        ("b", "run", "present", "missing (b.mcap: not a bag)"),
        ("d", "run", "missing", "new run"),
    }
    assert g.compare_runs(want, want) == []


def test_the_ci_lines_pass_unchanged_and_fail_when_a_parameter_moves(tmp_path):
    gold = tmp_path / "golden.json"
    r = runner.invoke(app, ["detect", BAG, "--out", str(tmp_path / "a.parquet"),
                            "--write-golden", str(gold)])  # fmt: skip
    assert r.exit_code == 0, r.output
    doc = json.loads(gold.read_text(encoding="utf-8"))
    assert doc["format"] == g.FORMAT and list(doc["runs"]) == ["motor"]
    assert doc["runs"]["motor"]["onsets"] and doc["settings"]["order"] == 0
    # the many-input form reads a golden file the one-file form wrote
    r = runner.invoke(app, ["detect", BAG, "--out", str(tmp_path / "d1"), "--golden", str(gold),
                            "--workers", "1"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "no drift" in r.stdout  # a result: stdout
    cfg = tmp_path / "k3.toml"
    cfg.write_text("[motor]\nk3 = 1.1\n", encoding="utf-8")
    moved = ["detect", BAG, "--out", str(tmp_path / "d2"), "--golden", str(gold), "--config",
             str(cfg), "--workers", "1"]  # fmt: skip
    r = runner.invoke(app, [*moved, "--json"])
    assert r.exit_code == 1
    part = json.loads(r.stdout)["golden"]
    assert not part["passed"] and {d["what"].split()[-1] for d in part["drift"]} == {"x"}
    assert any("config_hash" in n for n in part["notes"])
    r = runner.invoke(app, ["detect", BAG, "--out", str(tmp_path / "d3.parquet"), "--golden",
                            str(gold), "--config", str(cfg)])  # fmt: skip
    assert r.exit_code == 1 and "golden drift" in r.stdout and "differences in 1 runs" in r.stdout
    # x moved by a few per cent only; counts and times did not
    r = runner.invoke(app, [*moved[:-4], "--out", str(tmp_path / "d4"), "--config", str(cfg),
                            "--golden-tolerance", "0.5"])  # fmt: skip
    assert r.exit_code == 0, r.output


def test_bad_golden_options_are_usage_errors_before_any_work(tmp_path):
    notgolden = tmp_path / "x.json"
    notgolden.write_text('{"runs": {}}', encoding="utf-8")
    for args, needle in (
        (["--golden", str(tmp_path / "missing.json")], "no such golden file"),
        (["--golden", str(notgolden)], "not a golden file"),
        (["--write-golden", str(notgolden)], "exists already"),
    ):
        out = tmp_path / "det"
        r = runner.invoke(app, ["detect", BAG, "--out", str(out), *args])
        assert r.exit_code == 2, r.output
        assert r.stderr.startswith("error: ") and needle in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
        assert not out.exists()  # refused before any work


def test_our_fixture_golden_file_is_a_golden_file():
    gold = g.load_golden(FIXTURES / "golden.json")
    assert set(gold.runs) == {"motor", "sensor-rosbag2", "complete-h1-ros1"}
    assert gold.doc["order1"]["format"] == g.FORMAT

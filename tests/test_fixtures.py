"""CI regression: every fixture bag re-ingested and re-detected matches golden.json.

The detections go through the path a lab's CI uses (``aapd detect BAGS --out DIR
--golden golden.json``: `aapd_tools.workflows.batch.detect_many`, records by
`aapd_tools.workflows.golden.run_record`, compared by `compare_runs`).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from aapd_tools.workflows import golden as g

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "fixtures"


def _regen():
    spec = importlib.util.spec_from_file_location("fixtures_regenerate", FIXTURES / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


REGEN = _regen()
DOC = json.loads((FIXTURES / "golden.json").read_text(encoding="utf-8"))
GOLDEN = g.load_golden(FIXTURES / "golden.json")
ORDER1 = DOC["order1"]
RUNS = {name: REGEN.run_name(name) for name in REGEN.FIXTURES}


@pytest.fixture(scope="module")
def now():
    """(order-0 records, order-1 records) of the bags, through ``aapd detect``'s path."""
    return REGEN.golden_runs(REGEN.bag_paths())[0], REGEN.golden_runs(REGEN.bag_paths(), REGEN.Y1)[
        0
    ]


def test_golden_covers_every_fixture_and_formats():
    assert set(DOC["fixtures"]) == set(REGEN.FIXTURES)
    assert set(GOLDEN.runs) == set(RUNS.values()) == set(ORDER1["runs"])
    formats = {spec["format"] for spec in REGEN.FIXTURES.values()}
    assert formats == {"mcap", "rosbag2", "rosbag1"}
    assert any(s["scenario"] == "complete-failure" for s in REGEN.FIXTURES.values())


def test_bags_are_small():
    paths = REGEN.bag_paths().values()
    size = sum(f.stat().st_size for p in paths for f in ([p] if p.is_file() else p.iterdir()))
    assert size < 2_000_000


def test_golden_detections_are_non_trivial():
    runs = GOLDEN.runs.values()
    with_tp = [r for r in runs if any(m["tp_onsets"] > 0 for m in r["metrics"].values())]
    assert len(with_tp) >= len(GOLDEN.runs) - 1
    for r in runs:
        assert all(o["robot"] == "tb3_0" for o in r["onsets"])  # the degrading robot only


@pytest.mark.parametrize("name", sorted(REGEN.FIXTURES))
def test_fixture_matches_golden(name, now):
    run = RUNS[name]
    drift = g.compare_runs({run: now[0][run]}, {run: GOLDEN.runs[run]})
    assert not drift, "drift from golden.json (regenerate only if intended):\n" + "\n".join(
        map(str, drift[:20])
    )
    facts = {k: v for k, v in DOC["fixtures"][name].items() if k not in ("spec", "run")}
    assert REGEN.ingest_facts(FIXTURES / name) == facts
    assert DOC["fixtures"][name]["spec"] == REGEN.FIXTURES[name]


def test_order1_golden_matches(now):
    drift = g.compare_runs(now[1], ORDER1["runs"])
    assert not drift, "drift from golden.json (regenerate only if intended):\n" + "\n".join(
        map(str, drift[:20])
    )


def test_order1_golden_is_not_order0_again():
    """The committed Y_1 must move the numbers: stimulation and diagnosis show in them."""
    assert ORDER1["y_sizes"]["motor"] > 0
    for run, r1 in ORDER1["runs"].items():
        x0 = [o["x"] for o in GOLDEN.runs[run]["onsets"]]
        x1 = [o["x"] for o in r1["onsets"]]
        assert x1 != x0, run
        assert {o["diagnosis"] for o in r1["onsets"]} - {"undiagnosed"}, run

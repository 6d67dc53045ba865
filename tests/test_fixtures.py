"""CI regression: every fixture bag re-ingested and re-detected matches golden.json."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

FIXTURES = Path(__file__).resolve().parents[1] / "data" / "fixtures"


def _regen():
    spec = importlib.util.spec_from_file_location("fixtures_regenerate", FIXTURES / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


REGEN = _regen()
DOC = json.loads((FIXTURES / "golden.json").read_text(encoding="utf-8"))
GOLDEN = DOC["fixtures"]
GOLDEN_O1 = DOC["order1"]


def test_golden_covers_every_fixture_and_formats():
    assert set(GOLDEN) == set(REGEN.FIXTURES)
    formats = {spec["format"] for spec in REGEN.FIXTURES.values()}
    assert formats == {"mcap", "rosbag2", "rosbag1"}
    assert any(s["scenario"] == "complete-failure" for s in REGEN.FIXTURES.values())


def test_bags_are_small():
    paths = REGEN.bag_paths().values()
    size = sum(f.stat().st_size for p in paths for f in ([p] if p.is_file() else p.iterdir()))
    assert size < 2_000_000


def test_golden_detections_are_non_trivial():
    with_tp = [
        n for n, g in GOLDEN.items() if any(m["tp_onsets"] > 0 for m in g["metrics"].values())
    ]
    assert len(with_tp) >= len(GOLDEN) - 1
    for g in GOLDEN.values():
        assert all(o["robot"] == "tb3_0" for o in g["onsets"])  # the degrading robot only


@pytest.mark.parametrize("name", sorted(REGEN.FIXTURES))
def test_fixture_matches_golden(name):
    got = json.loads(json.dumps({"spec": REGEN.FIXTURES[name], **REGEN.golden(FIXTURES / name)}))
    diffs = REGEN.compare(got, GOLDEN[name], name)
    assert not diffs, "drift from golden.json (regenerate only if intended):\n" + "\n".join(
        diffs[:20]
    )


def test_order1_golden_matches():
    got = json.loads(json.dumps(REGEN.golden_order1(REGEN.bag_paths())))
    diffs = REGEN.compare(got, GOLDEN_O1, "order1")
    assert not diffs, "drift from golden.json (regenerate only if intended):\n" + "\n".join(
        diffs[:20]
    )


def test_order1_golden_is_not_order0_again():
    """The committed Y_1 must move the numbers: stimulation and diagnosis show in them."""
    assert set(GOLDEN_O1) == set(GOLDEN)
    assert all(g["y_sizes"]["motor"] > 0 for g in GOLDEN_O1.values())
    for name, g in GOLDEN_O1.items():
        x0 = [o["x"] for o in GOLDEN[name]["onsets"]]
        x1 = [o["x"] for o in g["onsets"]]
        assert x1 != x0, name
        assert {o["diagnosis"] for o in g["onsets"]} - {"undiagnosed"}, name


def test_compare_is_exact_for_ints_and_tight_for_floats():
    base = {"n": 3, "t_ns": [10, 20], "x": 1.0, "none": None, "s": "a"}
    assert REGEN.compare(base, base) == []
    assert REGEN.compare({**base, "n": 4}, base)
    assert REGEN.compare({**base, "t_ns": [10, 21]}, base)
    assert REGEN.compare({**base, "t_ns": [10]}, base)
    assert REGEN.compare({**base, "x": 1.0 + 1e-12}, base) == []
    assert REGEN.compare({**base, "x": 1.0 + 1e-6}, base)
    assert REGEN.compare({**base, "x": None}, base)
    assert REGEN.compare({**base, "s": "b"}, base)
    assert REGEN.compare({k: v for k, v in base.items() if k != "s"}, base)
    assert math.isclose(REGEN.REL_TOL, 1e-9)

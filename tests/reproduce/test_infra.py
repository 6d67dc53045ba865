"""Cache, executors, targets, the paper's numbers."""

from __future__ import annotations

import json
import math

import pytest

from aapd_tools.errors import ConfigError
from aapd_tools.execute.cache import Cache, digest, to_json
from aapd_tools.execute.executor import (
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
    run_tasks,
)
from aapd_tools.reproduce import paper
from aapd_tools.reproduce.run import resolve_targets


def _square(x: int) -> dict:
    return {"x": x, "y": x * x, "nan": float("nan")}


def test_cache_round_trip_and_missing(tmp_path):
    c = Cache(tmp_path / "cache")
    assert c.get("e", "k") is None
    c.put("e", "k", {"a": [1, 2.5], "b": float("nan")})
    assert c.get("e", "k") == {"a": [1, 2.5], "b": None}
    assert c.hits == 1 and c.misses == 1
    assert not list((tmp_path / "cache" / "e").glob(".*tmp"))  # no temp file left


def test_corrupt_cache_entry_is_recomputed(tmp_path):
    c = Cache(tmp_path)
    p = c.path("e", "k")
    p.parent.mkdir(parents=True)
    p.write_text("{half", encoding="utf-8")
    assert c.get("e", "k") is None


def test_digest_is_stable_and_distinguishes():
    assert digest({"a": 1, "b": [1, 2]}) == digest({"b": [1, 2], "a": 1})
    assert digest({"a": 1}) != digest({"a": 2})
    assert digest(b"x") != digest(b"y")
    assert to_json({"t": (1, float("inf"))}) == {"t": [1, None]}


@pytest.mark.parametrize("executor", [SerialExecutor(), ProcessExecutor(2)])
def test_run_tasks_uses_the_cache_on_the_second_call(tmp_path, executor: Executor):
    cache = Cache(tmp_path)
    keys = [f"k{i}" for i in range(5)]
    done = []
    try:
        first = run_tasks(
            _square,
            list(range(5)),
            executor=executor,
            cache=cache,
            experiment="t",
            keys=keys,
            advance=done.append,
        )
        assert [r["y"] for r in first] == [0, 1, 4, 9, 16]
        assert first[0]["nan"] is None  # same values as a cache hit gives
        assert sum(done) == 5
        again = run_tasks(
            math.factorial,
            list(range(5)),
            executor=executor,
            cache=cache,
            experiment="t",
            keys=keys,
        )
        assert again == first  # factorial never ran: every task was a hit
    finally:
        executor.close()


def test_make_executor():
    assert isinstance(make_executor(1), SerialExecutor)
    ex = make_executor(2)
    assert isinstance(ex, ProcessExecutor) and ex.workers == 2
    ex.close()


def test_targets():
    assert resolve_targets(["all"])[0] == "repertoires"
    assert resolve_targets([]) == resolve_targets(["all"])
    assert resolve_targets(["sudden", "d0-sweep"]) == ["d0-sweep", "sudden"]
    with pytest.raises(ConfigError, match="unknown experiment 'nope'"):
        resolve_targets(["nope"])


def test_paper_numbers_are_complete_and_in_range():
    assert len(paper.TABLE2) == 18
    for (ch, lo, order), vals in paper.TABLE2.items():
        assert ch in ("motor", "sensor") and lo in (0.75, 0.85, 0.95) and order in (0, 1, 2)
        assert all(0.0 <= v <= 1.0 for v in vals)
    assert len(paper.TABLE3) == 8 and min(paper.TABLE3.values()) == 0.70
    assert {k: v.value for k, v in paper.Y_SIZES.items()} == {
        "Y_M.1": 99,
        "Y_S.1": 93,
        "Y_M.2": 101,
        "Y_S.2": 109,
        "Y_M.C": 11,
        "Y_S.C": 14,
    }
    assert paper.DIAGNOSIS["accuracy_without_fp"].value == 0.87
    json.dumps(to_json({str(k): v for k, v in paper.TABLE2.items()}))


def test_task_keys_depend_on_the_code_and_the_inputs():
    from aapd_tools.reproduce.cache import code_fingerprint
    from aapd_tools.reproduce.tasks import Task

    a = Task("c", "training", (("duration_s", 100.0),), replicate=0)
    b = Task("c", "training", (("duration_s", 100.0),), replicate=1)
    assert a.key() == Task("c", "training", (("duration_s", 100.0),), replicate=0).key()
    assert a.key() != b.key() and a.sim_key() != b.sim_key()
    assert len(code_fingerprint()) == 16

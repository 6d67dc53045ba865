"""The process pool and serial executors, the cache's atomic writes, worker preparation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from exec_tasks import always_die, die_once, fail, square

from aapd_tools.errors import ConfigError, ExecutorError, OutputError
from aapd_tools.execute import (
    ALLOWED_FAILURES,
    Cache,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
    run_tasks,
)
from aapd_tools.execute import worker as wk


@pytest.fixture(scope="module")
def pool():
    ex = ProcessExecutor(2, warm=())
    yield ex
    ex.close()


def test_a_pool_worker_that_dies_mid_task_has_its_task_rerun(pool, tmp_path):
    jobs = [(str(tmp_path / "m"), x) for x in range(3)]
    got = dict(sorted(pool.map_unordered(die_once, jobs)))
    assert sorted(got) == [0, 1, 2]
    for i, res in got.items():
        assert res["x"] == i
        assert res["pid"] != res["first"]  # the rerun ran in another (fresh) process
    assert sorted(r["x"] for _, r in pool.map_unordered(square, [5, 6])) == [5, 6]


def test_a_task_that_keeps_killing_workers_is_given_up(tmp_path):
    ex = ProcessExecutor(1, warm=())
    try:
        with pytest.raises(ExecutorError, match="workers that died"):
            list(ex.map_unordered(always_die, [0]))
    finally:
        ex.close()
    assert ALLOWED_FAILURES == 3


def test_an_exception_in_a_task_reaches_the_caller(pool):
    with pytest.raises(ValueError, match="task 1 failed on purpose"):
        list(pool.map_unordered(fail, [1]))


def test_a_crash_mid_write_leaves_no_cache_entry(tmp_path, monkeypatch):
    cache = Cache(tmp_path)
    cache.put("e", "good", {"a": 1})

    def half(self, text, encoding=None):  # a crash half-way through the write
        with open(self, "w", encoding=encoding) as f:
            f.write(text[: len(text) // 2])
        raise OSError("disk gone")

    monkeypatch.setattr(Path, "write_text", half)
    with pytest.raises(OutputError, match=r"bad\.json not written"):  # atomic_file names it
        cache.put("e", "bad", {"a": list(range(100))})
    monkeypatch.undo()
    assert sorted(p.name for p in (tmp_path / "e").iterdir()) == ["good.json"]  # no temp
    assert cache.get("e", "bad") is None and cache.get("e", "good") == {"a": 1}


def test_a_task_that_fails_stores_nothing_and_the_finished_ones_stay(tmp_path):
    cache = Cache(tmp_path)
    keys = ["k0", "k1", "k2"]
    with pytest.raises(ValueError):
        run_tasks(_square_or_fail, [0, 1, 2], executor=SerialExecutor(), cache=cache,
                  experiment="t", keys=keys)  # fmt: skip
    assert sorted(p.stem for p in (tmp_path / "t").iterdir()) == ["k0", "k1"]
    again = run_tasks(square, [0, 1, 2], executor=SerialExecutor(), cache=cache,
                      experiment="t", keys=keys)  # fmt: skip
    assert [r["y"] for r in again] == [0, 1, 4] and cache.hits == 2


def _square_or_fail(x: int) -> dict:
    if x == 2:
        raise ValueError("no")
    return square(x)


def test_make_executor_choices():
    assert isinstance(make_executor(1), SerialExecutor)
    assert isinstance(make_executor(1, kind="process"), SerialExecutor)
    ex = make_executor(2, kind="process")
    assert isinstance(ex, ProcessExecutor) and ex.workers == 2
    with pytest.raises(ConfigError, match="executor must be one of"):
        make_executor(2, kind="threads")
    with pytest.raises(ConfigError, match="--scheduler needs the dask executor"):
        make_executor(2, kind="process", scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ConfigError, match="workers must be"):
        make_executor(0)


def test_cache_slots_are_exclusive_between_live_processes(tmp_path):
    mine = wk.cache_slot(tmp_path)
    assert wk.cache_slot(tmp_path) == mine  # the same process keeps its slot
    code = (
        "import sys; from pathlib import Path; from aapd_tools.execute.worker import cache_slot;"
        f"print(cache_slot(Path({str(tmp_path)!r})))"
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()  # fmt: skip
    assert Path(other) != mine and Path(other).parent == tmp_path
    again = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()  # fmt: skip
    assert again == other  # released when that process ended, reused by the next


def test_every_package_folder_with_cached_kernels_is_seeded(tmp_path, monkeypatch):
    """Folders are found by their numba index files, sub-packages (the CRM kernel) too."""
    pkg = tmp_path / "aapd_tools"
    for sub, name in (("model", "kernels.update-1.py311.nbi"),
                      ("model/detectors", "crm_kernel.crm_decide-1.py311.nbi"),
                      ("sim", "step_numba._kernel-1.py311.nbi"),
                      ("report", "format.cpython-311.pyc")):  # fmt: skip
        (pkg / sub / "__pycache__").mkdir(parents=True)
        (pkg / sub / "__pycache__" / name).write_bytes(b"")
    monkeypatch.setattr(wk, "__file__", str(pkg / "execute" / "worker.py"))
    assert wk._package_dirs() == [pkg / "model", pkg / "model" / "detectors", pkg / "sim"]


def test_a_seeded_slot_holds_the_package_cache(tmp_path):
    from aapd_tools.model.kernels import warm_up

    warm_up()  # the in-tree cache exists
    n = wk.seed_slot(tmp_path / "slot")
    files = sorted(p.name for p in (tmp_path / "slot").rglob("kernels.*.nbi"))
    assert n > 0 and any(f.startswith("kernels.update-") for f in files)
    assert wk.seed_slot(tmp_path / "slot") == 0  # nothing newer to copy
    env = {**os.environ, "AAPD_NUMBA_CACHE": str(tmp_path / "root")}
    code = (
        "import json, os; from aapd_tools.execute.worker import prepare;"
        "slot = prepare(());"
        "print(json.dumps([str(slot), os.environ['NUMBA_CACHE_DIR'],"
        " os.environ['NUMBA_NUM_THREADS']]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True).stdout  # fmt: skip
    slot, cache_dir, threads = json.loads(out)
    assert slot == cache_dir and Path(slot).parent == tmp_path / "root" and threads == "1"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--executor", "threads"], "threads"),
        (["--executor", "process", "--scheduler", "tcp://127.0.0.1:9"], "needs the dask executor"),
    ],
)
def test_executor_options_are_checked_before_any_work(tmp_path, capsys, args, needle):
    from aapd_tools.cli.main import main

    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_:
        main(["reproduce", "repertoires", "--quick", "--out", str(out), *args])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.startswith("error: ") and needle in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()

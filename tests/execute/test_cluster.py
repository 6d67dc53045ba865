"""The Dask executor on a LocalCluster of 2 workers: same numbers, cache, progress, deaths.

One cluster serves the module (starting one costs a few seconds). The reproduction
subset is the offline protocol of Table 2 (`Context.offline`: order-0 tasks, the
leave-one-out Y_1 built on the executor, order-1 tasks) on three 120 s replicates of a
fast-wearing 4-robot swarm, so that it detects and learns something in about a second.
"""

from __future__ import annotations

import contextlib
import socket
import warnings
from pathlib import Path

import numpy as np
import pytest
from exec_tasks import die_once, die_once_or_echo, fail, payload, square, worker_env
from hypothesis import given
from hypothesis import strategies as st

from aapd_tools.errors import ExecutorError
from aapd_tools.execute import Cache, ProcessExecutor, SerialExecutor, run_tasks
from aapd_tools.execute import cluster as cl
from aapd_tools.reproduce.context import Context
from aapd_tools.reproduce.tasks import repertoire_digest

FAST = {"robots": 4, "degradation_prob": "0.3,0.5", "degrading_range": "0.5,0.6"}


@pytest.fixture(scope="module")
def dask_ex():
    # port 8787 taken, as by any other cluster on the machine: no warning (an error here)
    with socket.socket() as held:
        with contextlib.suppress(OSError):  # taken already: the same case
            held.bind(("127.0.0.1", 8787))
            held.listen()
        ex = cl.DaskExecutor(2)
        ex._get()
    yield ex
    ex.close()


def _subset(executor, out: Path) -> tuple[dict, dict]:
    """(every task's cached result by key, Y_1 digests by run) of the offline subset."""
    ctx = Context(executor, Cache(out / "cache"), out, replicates=3, quick=True,
                  duration_override_s=120.0)  # fmt: skip
    off = ctx.offline("fast", "single-degrading", FAST, ("motor", "sensor"), 1, reps=3)
    tasks = {p.stem: p.read_text(encoding="utf-8") for p in (out / "cache" / "tasks").iterdir()}
    ys = {run: repertoire_digest(y) for run, y in off.loo[1].items()}
    assert sum(len(r["onsets"]) for r in off.results[0]) > 0  # it detects something
    assert all(y.size("motor") > 0 for y in off.loo[1].values())  # and learns a Y_1
    return tasks, ys


def test_serial_process_pool_and_local_cluster_give_the_same_bytes(dask_ex, tmp_path):
    serial = _subset(SerialExecutor(), tmp_path / "serial")
    pool = ProcessExecutor(2)
    try:
        pooled = _subset(pool, tmp_path / "pool")
    finally:
        pool.close()
    dask = _subset(dask_ex, tmp_path / "dask")
    assert len(serial[0]) == 6
    assert pooled == serial
    assert dask == serial


def test_workers_are_prepared(dask_ex):
    envs = [res for _, res in dask_ex.map_unordered(worker_env, [0, 1, 2, 3])]
    assert {e["threads"] for e in envs} == {"1"}
    by_pid = {e["pid"]: e["cache"] for e in envs}
    caches = {c for c in by_pid.values()}
    assert all(c and Path(c).name.startswith("slot-") for c in caches)
    assert len(caches) == len(by_pid)  # one cache slot per worker process


def test_local_cluster_workers_run_without_dask_overheads(dask_ex):
    # glibc's own malloc tuning, no profiler, slow ticks (cluster.LOCAL_CONFIG)
    envs = [res for _, res in dask_ex.map_unordered(worker_env, [0, 1, 2, 3])]
    assert {(e["malloc_trim"], e["profile"], e["tick"]) for e in envs} == {(None, False, "1s")}


def test_cache_and_progress_work_the_same_on_dask(dask_ex, tmp_path):
    cache = Cache(tmp_path)
    done: list[int] = []
    keys = [f"k{i}" for i in range(5)]
    first = run_tasks(square, list(range(5)), executor=dask_ex, cache=cache, experiment="t",
                      keys=keys, advance=done.append)  # fmt: skip
    assert [r["y"] for r in first] == [0, 1, 4, 9, 16] and first[0]["nan"] is None
    assert sum(done) == 5
    again = run_tasks(fail, list(range(5)), executor=dask_ex, cache=cache, experiment="t",
                      keys=keys)  # fmt: skip
    assert again == first and cache.hits == 5  # nothing was submitted


def test_a_worker_killed_mid_task_has_its_task_rerun(dask_ex, tmp_path):
    got = dict(dask_ex.map_unordered(die_once, [(str(tmp_path / "m"), 7)]))
    assert got[0]["x"] == 7 and got[0]["pid"] != got[0]["first"]
    assert sorted(r["x"] for _, r in dask_ex.map_unordered(square, [1, 2, 3])) == [1, 2, 3]
    dask_ex._get().wait_for_workers(2, timeout=120)  # the nanny's replacement
    envs = [e for _, e in dask_ex.map_unordered(worker_env, range(8))]
    assert {e["threads"] for e in envs} == {"1"} and all(e["cache"] for e in envs)  # set up too
    assert {(e["malloc_trim"], e["profile"]) for e in envs} == {(None, False)}


@given(st.integers(0, 5000), st.integers(1, 64))
def test_guided_chunks_cover_the_items_and_end_single(n, threads):
    sizes, left = [], n
    while left:
        sizes.append(cl.chunk_size(left, threads))
        left -= sizes[-1]
    assert sum(sizes) == n and all(1 <= k <= cl.MAX_CHUNK for k in sizes)
    assert sizes == sorted(sizes, reverse=True)  # they only shrink
    tail = min(n, 4 * threads - 1)  # at the end, items go singly
    assert sizes[len(sizes) - tail :] == [1] * tail


def test_many_large_items_arrive_whole_in_order_without_a_large_graph(dask_ex):
    # 48 items of 1 MiB: one graph of all of them was 48 MiB and Dask warned on stderr
    items = [(i, np.full(1 << 17, float(i))) for i in range(48)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = dict(dask_ex.map_unordered(payload, items))
    assert sorted(got) == list(range(48))
    assert all(got[i]["i"] == i and got[i]["sum"] == i * (1 << 17) for i in got)
    assert len({r["pid"] for r in got.values()}) == 2  # both workers took chunks


def test_a_worker_killed_mid_chunk_has_the_chunk_rerun(dask_ex, tmp_path):
    # 40 items come in chunks of several; the kill loses a whole chunk, which reruns
    jobs = [(str(tmp_path / "m"), x) for x in range(40)]
    jobs[3] = (str(tmp_path / "once"), 3)
    marker = tmp_path / "once-3"
    got = dict(dask_ex.map_unordered(die_once_or_echo, jobs))
    assert sorted(got) == list(range(40)) and all(got[i]["x"] == i for i in got)
    assert marker.exists() and got[3]["pid"] != int(marker.read_text(encoding="utf-8"))
    dask_ex._get().wait_for_workers(2, timeout=120)


def test_an_exception_in_a_task_reaches_the_caller(dask_ex):
    with pytest.raises(ValueError, match="task 3 failed on purpose"):
        list(dask_ex.map_unordered(fail, [3]))


def test_no_scheduler_at_the_address_is_one_error(monkeypatch):
    monkeypatch.setattr(cl, "CONNECT_TIMEOUT_S", 1)
    with pytest.raises(ExecutorError, match=r"cannot reach the Dask scheduler at tcp://127\.0"):
        cl.DaskExecutor(1, scheduler="tcp://127.0.0.1:9")

"""Executors: run independent tasks in series, in a local process pool, or on Dask.

`Executor` is the protocol every engine implements: ``map_unordered(fn, items)`` yields
``(index, result)`` pairs as tasks finish. `run_tasks` adds the result cache (hits are
not submitted; misses are stored by this process, atomically, as they come back) and
one progress callback per finished task, so the cache and progress bars behave the same
on every executor. `make_executor` picks one from the command-line options:

- `SerialExecutor`: this process, in order (``--workers 1``);
- `ProcessExecutor`: a `concurrent.futures.ProcessPoolExecutor` (the default);
- `aapd_tools.execute.cluster.DaskExecutor`: Dask distributed (``--executor dask``: a
  LocalCluster on this machine; ``--scheduler tcp://HOST:8786``: an existing cluster).

A task's result depends only on its item (seeded), never on where or when it ran, so
every executor gives the same results bit for bit (tests/execute/test_cluster.py).
A worker that dies mid-task (killed, out of memory) has its tasks rerun on a fresh
worker; a task that was running on `ALLOWED_FAILURES` + 1 dying workers is given up
(`ExecutorError`), as Dask's scheduler does (``distributed.scheduler.allowed-failures``).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, runtime_checkable

from aapd_tools import interrupt
from aapd_tools.errors import ConfigError, ExecutorError
from aapd_tools.execute.cache import Cache, to_json
from aapd_tools.execute.worker import WARMERS, prepare, warm
from aapd_tools.vocab import ExecutorKind, parse

__all__ = [
    "ALLOWED_FAILURES",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "make_executor",
    "map_in_order",
    "run_tasks",
]

#: Dying workers a task may be on before it is given up (Dask's default, too).
ALLOWED_FAILURES = 3


@runtime_checkable
class Executor(Protocol):
    """Runs ``fn(item)`` for each item, yielding ``(index, result)`` as they finish."""

    workers: int

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Results in completion order, each with the index of its item."""
        ...

    def close(self) -> None:
        """Release the workers."""
        ...


class SerialExecutor:
    """Everything in this process, in order (``--workers 1``; tests)."""

    kind = "serial"
    workers = 1

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Run the items one after another."""
        for i, item in enumerate(items):
            yield i, fn(item)

    def close(self) -> None:
        """Nothing to release."""


def _prepare_pool_worker(names: tuple[str, ...], own_cache: bool) -> None:
    """A pool worker's initializer: SIGINT ignored (the driver decides, and stops the
    workers: docs/decisions.md, "Interrupts"), SIGTERM the default (a forked worker
    would inherit the console script's handler), then
    `aapd_tools.execute.worker.prepare`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    prepare(names, own_cache=own_cache)


def _given_up(index: int, failures: int) -> ExecutorError:
    msg = (
        f"task {index} was running on {failures} workers that died (killed or out of "
        "memory); giving up on it"
    )
    return ExecutorError(msg)


class ProcessExecutor:
    """A `concurrent.futures.ProcessPoolExecutor` kept open across calls.

    Tasks are submitted with at most ``2 × workers`` in flight, so a long queue does not
    pickle every task up front. The kernels ``warm`` names are warmed in this process
    before the pool starts: forked workers inherit them compiled (and so never write
    numba's cache); spawned workers load them in `aapd_tools.execute.worker.prepare`.
    A worker that dies breaks the whole pool (every task in flight is lost with it):
    the pool is replaced and the lost tasks are resubmitted first. On an interrupt the
    workers ignore SIGINT and the pool is stopped without waiting for its tasks
    (`stop`).

    Args:
        workers: processes (≥ 1).
        warm: kernels to warm (`aapd_tools.execute.worker.WARMERS`).
    """

    kind = "process"

    def __init__(self, workers: int, *, warm: Sequence[str] = WARMERS) -> None:
        self.workers = max(1, int(workers))
        self.warm = tuple(warm)
        self._pool: ProcessPoolExecutor | None = None

    def _get(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context()
            forked = ctx.get_start_method() == "fork"
            warm(self.warm)
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=ctx,
                initializer=_prepare_pool_worker,
                # a forked worker holds the driver's compiled kernels: no cache slot
                initargs=(self.warm, not forked),
            )
        return self._pool

    def _discard(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def stop(self) -> None:
        """Stop the pool now: queued tasks cancelled, running ones abandoned, every worker
        terminated (killed after `aapd_tools.interrupt.GRACE_S`)."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        interrupt.stop_processes(procs)

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Submit the items, yield results as they complete (lost tasks rerun)."""
        todo = deque(range(len(items)))
        failures = [0] * len(items)
        running: dict[Future, int] = {}
        try:
            while todo or running:
                pool = self._get()
                while todo and len(running) < 2 * self.workers:
                    i = todo.popleft()
                    running[pool.submit(fn, items[i])] = i
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                lost = []
                for fut in done:
                    i = running.pop(fut)
                    try:
                        res = fut.result()
                    except BrokenProcessPool:
                        lost.append(i)
                        continue
                    yield i, res
                if lost:  # the pool is gone, and every task in flight with it
                    lost += running.values()
                    running.clear()
                    self._discard()
                    for i in sorted(lost, reverse=True):
                        failures[i] += 1
                        if failures[i] > ALLOWED_FAILURES:
                            raise _given_up(i, failures[i])
                        todo.appendleft(i)
        except KeyboardInterrupt:
            self.stop()
            raise
        finally:
            for fut in running:
                fut.cancel()

    def close(self) -> None:
        """Shut the pool down (`stop` it while interrupted: no task is waited for)."""
        if interrupt.interrupted():
            self.stop()
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


def make_executor(
    workers: int | None = None,
    *,
    kind: str | None = None,
    scheduler: str | None = None,
    warm: Sequence[str] = WARMERS,
) -> Executor:
    """The executor the command-line options ask for.

    Args:
        workers: worker processes (default: one per core); for a process pool, 1 runs
            serially in this process; ignored with ``scheduler`` (the cluster has its
            own workers).
        kind: `ExecutorKind` (default: ``dask`` with a scheduler, else ``process``).
        scheduler: address of a running Dask scheduler (``tcp://HOST:8786``).
        warm: kernels the workers warm before their first task.

    Raises:
        ConfigError: an unknown kind, ``process`` with a scheduler, or workers < 1.
    """
    name = parse(ExecutorKind, kind, "executor") if kind is not None else None
    if scheduler is not None and name is ExecutorKind.process:
        msg = "--scheduler needs the dask executor (--executor dask)"
        raise ConfigError(msg)
    if workers is not None and workers < 1:
        msg = f"workers must be ≥ 1, got {workers}"
        raise ConfigError(msg)
    n = workers if workers is not None else (os.cpu_count() or 1)
    if scheduler is not None or name is ExecutorKind.dask:
        from aapd_tools.execute.cluster import DaskExecutor

        return DaskExecutor(n, scheduler=scheduler, warm=warm)
    if n <= 1:
        return SerialExecutor()
    return ProcessExecutor(n, warm=warm)


def map_in_order(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    warm: Sequence[str] = WARMERS,
    progress: Callable[[Any, int], Any] | None = None,
) -> list[Any]:
    """``fn(item)`` for every item, in item order, run on ``executor`` (or on a new one
    from `make_executor`, ``workers`` and ``warm``, closed when done).

    ``progress(iterable, total)`` wraps the stream of finished items (a progress bar).
    """
    out: list[Any] = [None] * len(items)
    own = executor is None
    ex = executor or make_executor(workers, warm=warm)
    try:
        done: Any = ex.map_unordered(fn, items)
        if progress is not None:
            done = progress(done, len(items))
        for i, res in done:
            out[i] = res
    finally:
        if own:
            ex.close()
    return out


def run_tasks(
    fn: Callable[[Any], dict[str, Any]],
    tasks: Sequence[Any],
    *,
    executor: Executor,
    cache: Cache,
    experiment: str,
    keys: Sequence[str],
    advance: Callable[[int], None] | None = None,
) -> list[dict[str, Any]]:
    """Results of ``fn(task)`` for every task, from the cache where present.

    Args:
        fn: a picklable top-level function returning a JSON-able dict.
        tasks: the task descriptions.
        executor: where to run the misses.
        cache: the result cache.
        experiment: cache folder.
        keys: one cache key per task.
        advance: called with 1 per finished (or cached) task.

    Returns:
        Results in task order.
    """
    out: list[dict[str, Any] | None] = [None] * len(tasks)
    miss = []
    for i, key in enumerate(keys):
        hit = cache.get(experiment, key)
        if hit is not None:
            out[i] = hit
            if advance:
                advance(1)
        else:
            miss.append(i)
    for j, res in executor.map_unordered(fn, [tasks[i] for i in miss]):
        i = miss[j]
        res = to_json(res)  # the same values a cache hit would give
        cache.put(experiment, keys[i], res)
        out[i] = res
        if advance:
            advance(1)
    return [o for o in out if o is not None]

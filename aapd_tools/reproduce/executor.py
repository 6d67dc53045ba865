"""Executors: run independent replicate tasks, locally in a process pool or in series.

`Executor` is the protocol a cluster engine would implement: ``map_unordered(fn,
items)`` yields ``(index, result)`` pairs as tasks finish. `run_tasks` adds the cache
(hits are not submitted) and one progress callback per finished task.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol, runtime_checkable

from aapd_tools.reproduce.cache import Cache, to_json

__all__ = ["Executor", "ProcessExecutor", "SerialExecutor", "make_executor", "run_tasks"]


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

    workers = 1

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Run the items one after another."""
        for i, item in enumerate(items):
            yield i, fn(item)

    def close(self) -> None:
        """Nothing to release."""


class ProcessExecutor:
    """A `concurrent.futures.ProcessPoolExecutor` kept open across experiments.

    Tasks are submitted with at most ``2 × workers`` in flight, so a long queue does not
    pickle every task's repertoire up front.

    Args:
        workers: processes (≥ 1).
    """

    def __init__(self, workers: int) -> None:
        self.workers = max(1, int(workers))
        self._pool: ProcessPoolExecutor | None = None

    def _get(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        return self._pool

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Submit the items, yield results as they complete."""
        pool = self._get()
        todo = list(enumerate(items))[::-1]
        running: dict[Future, int] = {}
        while todo or running:
            while todo and len(running) < 2 * self.workers:
                i, item = todo.pop()
                running[pool.submit(fn, item)] = i
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                i = running.pop(fut)
                yield i, fut.result()

    def close(self) -> None:
        """Shut the pool down."""
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None


def make_executor(workers: int | None) -> Executor:
    """A `ProcessExecutor` (default: one worker per core), `SerialExecutor` for 1."""
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n <= 1:
        return SerialExecutor()
    return ProcessExecutor(n)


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

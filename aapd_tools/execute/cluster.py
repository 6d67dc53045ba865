"""The Dask distributed executor: a LocalCluster on this machine, or an existing cluster.

`DaskExecutor` implements `aapd_tools.execute.Executor` on a `distributed.Client`:

- without a scheduler address it starts a `distributed.LocalCluster` of ``workers``
  worker processes with one thread each (a task is single-threaded numpy/numba work:
  threads in one process would share the GIL), no dashboard, listening on 127.0.0.1
  only, with `LOCAL_CONFIG` set while it lives (Dask's defaults cost a third more CPU
  per task here: docs/decisions.md, "Dask LocalCluster overhead"); the cluster lives
  until `close`. The kernels are warmed in this
  process first, so the package's numba cache is complete and every worker's slot is seeded from it
  (one compilation per machine, not one per worker);
- with ``scheduler="tcp://HOST:8786"`` it joins a running cluster (``dask scheduler`` /
  ``dask worker``, or dask-jobqueue on SLURM/PBS) and leaves it running on `close`.

Each worker, present or joining later, runs `WorkerSetup` (a `distributed.WorkerPlugin`)
before it takes a task: `aapd_tools.execute.worker.prepare` (one numba thread, a
worker-local numba cache slot, warm kernels). The setup runs in a thread so the
worker's event loop keeps answering the scheduler while kernels load or compile.

Tasks are submitted at once (`distributed.Client.map`, with keys of our own, so equal
items are still separate tasks) and collected with `distributed.as_completed`; each
result is released on the cluster as soon as it is read. A worker that dies mid-task
has its task rescheduled by the scheduler; after ``distributed.scheduler.
allowed-failures`` (3) deaths the scheduler gives the task up (`KilledWorker`), which
is raised here as `aapd_tools.errors.ExecutorError`. An exception inside a task is
raised here with the task's own traceback, as with the process pool
(docs/decisions.md, "Executors: Dask beside the pool").
"""

from __future__ import annotations

import asyncio
import logging
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import dask
from distributed import Client, LocalCluster, WorkerPlugin, as_completed
from distributed.scheduler import KilledWorker

from aapd_tools.errors import ExecutorError
from aapd_tools.execute.worker import THREAD_ENV, WARMERS, prepare, warm

__all__ = ["CONNECT_TIMEOUT_S", "LOCAL_CONFIG", "DaskExecutor", "WorkerSetup"]

#: How long to wait for a scheduler given by address.
CONNECT_TIMEOUT_S = 20

#: Dask settings of a LocalCluster this executor starts, set while it lives (a nanny
#: reads them again to restart a worker): glibc's own malloc tuning instead of Dask's
#: ``MALLOC_TRIM_THRESHOLD_`` (which turns off the dynamic mmap threshold, so every numpy
#: temporary is mapped, zeroed and unmapped afresh), no statistical profiler (it stops
#: the task's thread 100 times a second for the dashboard we do not start), and the
#: event loops' monitors ticking about once a second instead of 10-50 times
#: (docs/decisions.md, "Dask LocalCluster overhead").
LOCAL_CONFIG: dict[str, Any] = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}


class WorkerSetup(WorkerPlugin):
    """Runs `aapd_tools.execute.worker.prepare` on every worker before its first task.

    Args:
        warm: the kernels to warm (`aapd_tools.execute.worker.WARMERS`).
    """

    idempotent = True  # a second client on the same cluster does not set workers up again

    def __init__(self, warm: Sequence[str] = WARMERS) -> None:
        self.warm = tuple(warm)
        self.name = "aapd-worker-setup-" + "+".join(self.warm)

    async def setup(self, worker: Any) -> None:
        """Prepare the worker's process (in a thread: the event loop stays responsive)."""
        await asyncio.to_thread(prepare, self.warm)


class DaskExecutor:
    """`aapd_tools.execute.Executor` on Dask distributed (module docstring).

    Args:
        workers: worker processes of the LocalCluster (ignored with ``scheduler``).
        scheduler: address of a running scheduler; None starts a LocalCluster.
        warm: kernels every worker warms first.

    Raises:
        ExecutorError: no scheduler answers at ``scheduler``.
    """

    kind = "dask"

    def __init__(
        self, workers: int, *, scheduler: str | None = None, warm: Sequence[str] = WARMERS
    ) -> None:
        self.scheduler = scheduler
        self.warm = tuple(warm)
        self.workers = max(1, int(workers))
        self._client: Client | None = None
        self._cluster: LocalCluster | None = None
        self._config: Any = None  # the dask.config.set of LOCAL_CONFIG while a cluster lives
        if scheduler is not None:  # fail now, before any work, on a bad address
            client = self._get()
            self.workers = max(1, sum(client.nthreads().values()))

    def _get(self) -> Client:
        if self._client is not None:
            return self._client
        if self.scheduler is not None:
            try:
                client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as err:
                msg = f"cannot reach the Dask scheduler at {self.scheduler}: {err}"
                raise ExecutorError(msg) from err
        else:
            warm(self.warm)  # compiled once here, the workers' slots are seeded from it
            # set while the cluster lives: a nanny restarting a dead worker reads it again
            self._config = dask.config.set(LOCAL_CONFIG)
            self._cluster = self._local_cluster()
            client = Client(self._cluster)
        client.register_plugin(WorkerSetup(self.warm))
        self._client = client
        return client

    def _local_cluster(self) -> LocalCluster:
        """The LocalCluster of the module docstring (inside ``LOCAL_CONFIG``)."""
        return LocalCluster(
            n_workers=self.workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # the scheduler's HTTP server (health, metrics) still starts: on a free
            # port, not 8787 (taken by any other cluster on the machine: a warning)
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.ERROR,
            env=dict(THREAD_ENV),
        )

    def map_unordered(
        self, fn: Callable[[Any], Any], items: Sequence[Any]
    ) -> Iterator[tuple[int, Any]]:
        """Submit every item, yield results as they complete."""
        if len(items) == 0:
            return
        client = self._get()
        token = uuid.uuid4().hex[:12]
        name = getattr(fn, "__name__", "task")
        keys = [f"aapd-{name}-{token}-{i}" for i in range(len(items))]
        futures = client.map(fn, list(items), key=keys)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                i = index[fut.key]
                try:
                    res = fut.result()
                except KilledWorker as err:
                    msg = (
                        f"task {i} was running on more than {_allowed_failures()} workers "
                        "that died (killed or out of memory); giving up on it"
                    )
                    raise ExecutorError(msg) from err
                fut.release()
                yield i, res
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)

    def close(self) -> None:
        """Disconnect; stop the LocalCluster if this executor started it."""
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None


def _allowed_failures() -> int:
    import dask

    return int(dask.config.get("distributed.scheduler.allowed-failures"))

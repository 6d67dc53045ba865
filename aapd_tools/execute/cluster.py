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

Items go to the cluster in guided chunks (`chunk_size`: a few items per Dask task at
first, single items at the end), two chunks per worker thread in flight, each a
`distributed.Client.submit` of `run_chunk` under a key of our own with ``pure=False``
(equal items are still separate work, and Dask hashes no item), the chunk's items and
results pickled by us into one ``bytes`` each, collected with
`distributed.as_completed`; a chunk's results are released on the cluster as soon as
they are read, and the next chunk is submitted. A Dask task costs ~10 ms of CPU around
its work, and submitting everything at once sent one graph of every item (12 MB for
reproduce's leave-one-out builds, with Dask's "Sending large graph" warning on the
user's terminal): docs/decisions.md, "Dask tasks in guided chunks".

A worker that dies mid-task has its chunk rescheduled by the scheduler; after
``distributed.scheduler.allowed-failures`` (3) deaths the scheduler gives the chunk up
(`KilledWorker`), which is raised here as `aapd_tools.errors.ExecutorError`. An
exception inside a task is raised here with the task's own traceback, as with the
process pool (docs/decisions.md, "Executors: Dask beside the pool").
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import pickle
import signal
import threading
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import dask
from distributed import Client, LocalCluster, WorkerPlugin, as_completed
from distributed.core import Status
from distributed.scheduler import KilledWorker

from aapd_tools import interrupt
from aapd_tools.errors import ExecutorError
from aapd_tools.execute.worker import THREAD_ENV, WARMERS, prepare, warm

__all__ = [
    "CONNECT_TIMEOUT_S",
    "LOCAL_CONFIG",
    "MAX_CHUNK",
    "DaskExecutor",
    "WorkerSetup",
    "chunk_size",
    "run_chunk",
]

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
        """Prepare the worker's process (in a thread: the event loop stays responsive);
        SIGINT is ignored there (the driver decides: docs/decisions.md, "Interrupts")."""
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            await asyncio.to_thread(prepare, self.warm)
        except asyncio.CancelledError:  # the worker closes (an interrupted driver): fine
            return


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
            with interrupt.deferred():  # a cluster cut while starting can be neither used
                self._cluster = self._local_cluster()  # nor closed: a signal waits for it
                client = Client(self._cluster)
        self._client = client
        try:
            client.register_plugin(WorkerSetup(self.warm))
        except BaseException:
            self.close()
            raise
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
        """Submit the items in guided chunks, yield results as they complete."""
        if len(items) == 0:
            return
        client = self._get()
        token = uuid.uuid4().hex[:12]
        name = getattr(fn, "__name__", "task")
        threads = max(1, sum(client.nthreads().values()))
        done = as_completed(loop=client.loop)
        live: dict[Any, tuple[int, int, Any]] = {}  # key -> (first, stop, future), until read
        submitted = 0

        def submit() -> None:
            nonlocal submitted
            stop = submitted + chunk_size(len(items) - submitted, threads)
            key = f"aapd-{name}-{token}-{submitted}"
            # pure=False: the key names the task, so Dask hashes no item for a token
            blob = pickle.dumps(list(items[submitted:stop]), protocol=pickle.HIGHEST_PROTOCOL)
            fut = client.submit(run_chunk, fn, blob, key=key, pure=False)
            live[key] = (submitted, stop, fut)
            done.add(fut)
            submitted = stop

        while submitted < len(items) and len(live) < 2 * threads:
            submit()
        try:
            for fut in done:
                first, stop, _ = live.pop(fut.key)
                try:
                    res = fut.result()
                except KilledWorker as err:
                    msg = (
                        f"{_tasks(first, stop)} was running on more than "
                        f"{_allowed_failures()} workers that died (killed or out of memory); "
                        "giving up on it"
                    )
                    raise ExecutorError(msg) from err
                fut.release()
                if submitted < len(items):
                    submit()
                yield from enumerate(pickle.loads(res), start=first)
        finally:
            pending = [f for _, _, f in live.values() if not f.done()]
            if pending:
                client.cancel(pending)

    def close(self) -> None:
        """Disconnect; stop the LocalCluster if this executor started it (quickly while
        interrupted: `stop`)."""
        if interrupt.interrupted():
            self.stop()
            return
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None

    def stop(self) -> None:
        """Stop now (an interrupt): tasks cancelled, the LocalCluster closed with a short
        timeout, any of its worker processes still there terminated, then killed."""
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        procs = interrupt.children() if cluster is not None else []
        # the worker processes go first: a worker whose scheduler closed under it logs
        # its failed heartbeat with a traceback on the shared stderr (the main process's
        # logging is off after an interrupt, the workers' is not)
        interrupt.stop_processes(p for p in procs if p.is_running())
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=STOP_TIMEOUT_S)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=STOP_TIMEOUT_S)
            if cluster.status != Status.closed:  # nothing left to close at exit either
                cluster.status = Status.closed
            interrupt.stop_processes(p for p in procs if p.is_running())
        if self._config is not None:
            self._config.__exit__(None, None, None)
            self._config = None


#: Seconds the client and the LocalCluster get to close on an interrupt (`DaskExecutor.stop`).
STOP_TIMEOUT_S = 2.0

#: Most items in one Dask task (`chunk_size`).
MAX_CHUNK = 8


def chunk_size(remaining: int, threads: int) -> int:
    """Items in the next Dask task: guided, ⌈remaining / (4 · threads)⌉, 1 to `MAX_CHUNK`.

    Every Dask task costs ~10 ms of CPU in the scheduler, the client and the worker's
    event loop besides its own work (docs/decisions.md, "Dask tasks in guided chunks"),
    so items travel in chunks; the chunks shrink as the items run out, so the last ones
    are single items and no worker waits long on another's chunk at the end.
    """
    return max(1, min(MAX_CHUNK, -(-remaining // (4 * threads)), remaining))


def run_chunk(fn: Callable[[Any], Any], blob: bytes) -> bytes:
    """``fn(item)`` for each item of one pickled chunk, in order (a Dask task).

    Items and results travel pickled in one piece: left to Dask, every numpy array in
    them is a frame of its own (a leave-one-out build's candidates are ~1700 small
    arrays), and the frames, not the bytes, are what cost (docs/decisions.md, "Dask
    tasks in guided chunks").
    """
    items = pickle.loads(blob)
    return pickle.dumps([fn(item) for item in items], protocol=pickle.HIGHEST_PROTOCOL)


def _tasks(first: int, stop: int) -> str:
    """ "task 3", or "the chunk of tasks 3-7"."""
    return f"task {first}" if stop - first == 1 else f"the chunk of tasks {first}-{stop - 1}"


def _allowed_failures() -> int:
    import dask

    return int(dask.config.get("distributed.scheduler.allowed-failures"))

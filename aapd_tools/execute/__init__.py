"""Where parallel work runs: executors (serial, process pool, Dask) and the result cache.

Every parallel part of the package (``aapd reproduce``, many-input ``aapd detect`` and
``aapd ingest``, parameter search) hands independent tasks to one `Executor`
(`make_executor` builds it from ``--workers``, ``--executor`` and ``--scheduler``) and
keeps finished results in a `Cache`; `run_tasks` joins the two. Workers are prepared by
`aapd_tools.execute.worker` (one numba thread, a worker-local numba cache, warm
kernels). The Dask executor (`aapd_tools.execute.cluster`) is imported only when asked
for, so the other commands never load `distributed`.
"""

from aapd_tools.execute.cache import Cache, digest, to_json
from aapd_tools.execute.executor import (
    ALLOWED_FAILURES,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
    map_in_order,
    run_tasks,
)

__all__ = [
    "ALLOWED_FAILURES",
    "Cache",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "digest",
    "make_executor",
    "map_in_order",
    "run_tasks",
    "to_json",
]

"""Task functions the executor tests send to workers (importable by spawned workers)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path


def square(x: int) -> dict:
    """A JSON-able result with a NaN in it."""
    return {"x": x, "y": x * x, "nan": float("nan")}


def die_once(job: tuple[str, int]) -> dict:
    """Kill this worker process mid-task the first time ``job`` runs, succeed after.

    The marker file records the first attempt, so the rerun (on a fresh worker) finds it.
    """
    marker, x = job
    path = Path(f"{marker}-{x}")
    if not path.exists():
        path.write_text(str(os.getpid()), encoding="utf-8")
        time.sleep(0.2)  # mid-task
        os.kill(os.getpid(), signal.SIGKILL)
    return {"x": x, "pid": os.getpid(), "first": int(path.read_text(encoding="utf-8"))}


def always_die(_: int) -> dict:
    """Kill the worker every time."""
    os.kill(os.getpid(), signal.SIGKILL)
    return {}


def fail(x: int) -> dict:
    """Raise inside the task."""
    msg = f"task {x} failed on purpose"
    raise ValueError(msg)


def worker_env(_: int) -> dict:
    """What a prepared worker runs with (the Dask settings: None outside Dask)."""
    import sys

    dask = sys.modules.get("dask")
    return {
        "threads": os.environ.get("NUMBA_NUM_THREADS"),
        "cache": os.environ.get("NUMBA_CACHE_DIR"),
        "pid": os.getpid(),
        "malloc_trim": os.environ.get("MALLOC_TRIM_THRESHOLD_"),
        "profile": dask.config.get("distributed.worker.profile.enabled") if dask else None,
        "tick": dask.config.get("distributed.admin.tick.interval") if dask else None,
    }


def payload(job: tuple[int, object]) -> dict:
    """Echo an item that carries a large array (its index and the array's sum)."""
    i, arr = job
    return {"i": i, "sum": float(arr.sum()), "pid": os.getpid()}  # type: ignore[attr-defined]


def die_once_or_echo(job: tuple[str, int]) -> dict:
    """`die_once` for a job whose marker is named "once"; the others only echo."""
    marker, x = job
    if Path(marker).name == "once":
        return die_once(job)
    return {"x": x, "pid": os.getpid()}

"""Getting a worker process ready: one numba thread, its own numba cache, warm kernels.

Every executor's workers run `prepare` before their first task:

- ``NUMBA_NUM_THREADS=1`` (and one BLAS/OpenMP thread): a worker is one core's worth of
  work, the executor supplies the parallelism; a multi-threaded kernel inside a worker
  would oversubscribe the machine and could sum in another order.
- a worker-local numba cache (`cache_slot`): numba's on-disk cache is not safe for
  several processes compiling into the same directory at once, so each worker of a
  cluster holds an exclusive lock on one slot directory ``ROOT/slot-<k>`` for its life
  and points ``NUMBA_CACHE_DIR`` there. Slots outlive the worker (the next worker that
  takes the slot finds the machine code compiled), and an empty slot is seeded with the
  machine code the package's own ``__pycache__`` already holds (`seed_slot`), so a new
  worker loads instead of compiling (~2 s instead of ~60 s of CPU).
- warm kernels (`warm`): the model's kernels and the simulator's step are compiled (or
  loaded) before the worker takes a task, so the first task is not slower than the
  others and no two tasks compile at once.

The cache directory must be chosen before numba builds its dispatchers (at the import
of the kernel modules), so nothing here imports numba or a kernel module at module
level, and `prepare` sets the environment before it warms. ``AAPD_NUMBA_CACHE`` names
the slot root (default ``$XDG_CACHE_HOME/aapd-tools/numba``, i.e. ``~/.cache/...``);
on a cluster point it at node-local disk (docs/decisions.md, "Worker numba cache slots").
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["THREAD_ENV", "WARMERS", "cache_root", "cache_slot", "prepare", "seed_slot", "warm"]

#: Environment every worker runs with: one thread for numba, BLAS and OpenMP.
THREAD_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}

#: What `warm` can warm: the model's kernels, the simulator's step.
WARMERS = ("model", "sim")

#: Slot locks held by this process (kept open: the lock lasts as long as the process).
_HELD: dict[str, tuple[int, Path]] = {}


def cache_root() -> Path:
    """Where the worker cache slots live (``AAPD_NUMBA_CACHE`` or the user cache)."""
    env = os.environ.get("AAPD_NUMBA_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "aapd-tools" / "numba"


def cache_slot(root: Path) -> Path:
    """A slot directory under ``root`` no other live process holds, locked for this one.

    The lock is an ``flock`` on ``slot-<k>.lock``, released by the kernel when the
    process ends (however it ends). Without ``fcntl`` (Windows) each process gets a
    slot of its own named by its pid.
    """
    key = str(root)
    if key in _HELD:
        return _HELD[key][1]
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError:  # an unwritable home: the temporary folder instead
        root = Path(tempfile.gettempdir()) / f"aapd-tools-numba-{getattr(os, 'getuid', int)()}"
        root.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        slot = root / f"pid-{os.getpid()}"
        _HELD[key] = (-1, slot)
        return slot
    k = 0
    while True:
        fd = os.open(root / f"slot-{k}.lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            k += 1
            continue
        slot = root / f"slot-{k}"
        _HELD[key] = (fd, slot)
        return slot


def _package_dirs() -> list[Path]:
    """The package folders whose modules hold cached (``cache=True``) numba kernels.

    Every folder whose ``__pycache__`` holds numba index files (model, model/detectors
    for the CRM kernel, sim, and any added later): a folder left out here is compiled
    from nothing by every new worker of a cluster (docs/decisions.md, "Dask LocalCluster
    overhead").
    """
    pkg = Path(__file__).resolve().parent.parent
    return sorted({f.parent.parent for f in pkg.rglob("__pycache__/*.nbi")})


def seed_slot(slot: Path) -> int:
    """Copy the package's in-tree numba cache into ``slot`` where the slot lacks it.

    Uses numba's own mapping from a source folder to its place under NUMBA_CACHE_DIR;
    if that internal is missing (another numba), nothing is copied and the worker
    compiles into its slot instead: slower, never wrong (numba checks every cache
    entry against its source file's time stamp and size before using it).

    Returns:
        The number of files copied.
    """
    try:
        from numba.core.caching import _CacheLocator

        subpath = _CacheLocator.get_suitable_cache_subpath
    except (ImportError, AttributeError):  # pragma: no cover - another numba
        return 0
    copied = 0
    for folder in _package_dirs():
        src = folder / "__pycache__"
        if not src.is_dir():
            continue
        dst = slot / subpath(str(folder / "__init__.py"))
        for f in sorted(src.iterdir()):
            if f.suffix not in (".nbi", ".nbc"):
                continue
            target = dst / f.name
            if target.exists() and target.stat().st_mtime >= f.stat().st_mtime:
                continue
            dst.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{f.name}.{os.getpid()}.tmp")
            shutil.copy2(f, tmp)
            os.replace(tmp, target)
            copied += 1
    return copied


def _set_threads() -> None:
    """One thread for numba, BLAS and OpenMP (numba rereads its config if loaded)."""
    os.environ.update(THREAD_ENV)
    if "numba" in sys.modules:
        from numba.core import config

        try:
            config.reload_config()
        except RuntimeError:  # pragma: no cover - threads already launched
            pass


def warm(names: Sequence[str] = WARMERS) -> None:
    """Compile (or load from the cache) the kernels ``names`` (`WARMERS`) needs."""
    if "model" in names:
        from aapd_tools.model.kernels import warm_up

        warm_up()
    if "sim" in names:
        from aapd_tools.sim import simulate

        simulate("training", seed=0, replicates=1, robots=2, duration_s=2.0)


def prepare(names: Sequence[str] = WARMERS, *, own_cache: bool = True) -> Path | None:
    """Make this process a worker: one thread, its own numba cache slot, warm kernels.

    Args:
        names: what to warm (`WARMERS`).
        own_cache: take a cache slot (`cache_slot`, seeded by `seed_slot`) and point
            NUMBA_CACHE_DIR at it. Only effective before the kernel modules are
            imported in this process: a worker forked from a driver that had warmed
            already holds the compiled kernels and writes no cache.

    Returns:
        The slot in use (None without ``own_cache``).
    """
    _set_threads()
    slot = None
    if own_cache:
        slot = cache_slot(cache_root())
        seed_slot(slot)
        os.environ["NUMBA_CACHE_DIR"] = str(slot)
        if "numba" in sys.modules:
            from numba.core import config

            config.reload_config()
    warm(names)
    return slot

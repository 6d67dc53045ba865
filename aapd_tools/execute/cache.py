"""On-disk cache of task results, so an interrupted run resumes where it stopped.

One JSON file per task under ``ROOT/<experiment>/<key>.json``. Only the process that
drives an `aapd_tools.execute.Executor` writes it (`run_tasks`: a worker returns its
result, the driver stores it), and every write is atomic
(`aapd_tools.atomic.atomic_file`: temp file + rename), so a worker or driver that dies
mid-task leaves either no entry or a complete one, never a half-written file; an
unreadable entry is treated as missing and recomputed. The key is the caller's: it must
hash everything that fixes the result (`aapd_tools.reproduce.tasks.Task.key` hashes the
task, its configuration and the source of the code it runs).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools.atomic import atomic_file

__all__ = ["Cache", "digest", "to_json"]


def to_json(obj: Any) -> Any:
    """Plain JSON values from numpy scalars/arrays, tuples and NaN (NaN/inf -> None)."""
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json(obj.tolist())
    if isinstance(obj, np.bool_ | bool):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating | float):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def digest(obj: Any) -> str:
    """First 16 hex digits of SHA-256 over canonical JSON of ``obj`` (bytes: raw)."""
    h = hashlib.sha256()
    if isinstance(obj, bytes):
        h.update(obj)
    else:
        h.update(json.dumps(to_json(obj), sort_keys=True).encode())
    return h.hexdigest()[:16]


class Cache:
    """Results by key under a directory (None directory: no cache, in memory only).

    Args:
        root: the cache folder (created on first write), e.g. ``OUT/cache``; or None.
    """

    def __init__(self, root: Path | None) -> None:
        self.root = Path(root) if root is not None else None
        self.hits = 0
        self.misses = 0
        #: hits on results this process stored (a task several experiments share)
        self.shared = 0
        self._stored: set[tuple[str, str]] = set()

    def path(self, experiment: str, key: str, suffix: str = ".json") -> Path | None:
        """Where a key's file lives (None without a root)."""
        if self.root is None:
            return None
        return self.root / experiment / f"{key}{suffix}"

    def get(self, experiment: str, key: str) -> dict[str, Any] | None:
        """The stored result, or None (missing or unreadable: recomputed)."""
        p = self.path(experiment, key)
        if p is None or not p.is_file():
            self.misses += 1
            return None
        try:
            out = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            self.misses += 1
            return None
        self.hits += 1
        if (experiment, key) in self._stored:
            self.shared += 1
        return out

    def put(self, experiment: str, key: str, value: dict[str, Any]) -> None:
        """Store a JSON-able result atomically."""
        p = self.path(experiment, key)
        if p is None:
            return
        p.parent.mkdir(parents=True, exist_ok=True)
        self._stored.add((experiment, key))
        text = json.dumps(to_json(value), sort_keys=True)
        with atomic_file(p, force=True) as tmp:
            tmp.write_text(text, encoding="utf-8")

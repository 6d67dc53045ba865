"""On-disk cache of per-replicate results, so an interrupted reproduction resumes.

One JSON file per task under ``OUT/cache/<experiment>/<key>.json``, written atomically
(`aapd_tools.atomic.atomic_file`). The key hashes everything that fixes the result: the
experiment, the task's cell, replicate, seed, the hash of its configuration (model
config, scenario overrides, repertoire contents) and `code_fingerprint` (the source of
the simulator, the model and the task code), so results of older code are not reused.
Telemetry that later stages re-read (orders 1-2 offline) is kept beside it as Parquet.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools.atomic import atomic_file

__all__ = ["Cache", "code_fingerprint", "digest", "to_json"]

#: Source that fixes a task's result (relative to the aapd_tools package).
_CODE = ("sim", "model", "telemetry.py", "reproduce/tasks.py", "reproduce/closed_loop.py")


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


@functools.cache
def code_fingerprint() -> str:
    """Hash of the source files a task's result depends on (computed once per process)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for part in _CODE:
        p = root / part
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


class Cache:
    """Results by key under a directory (None directory: no cache, in memory only).

    Args:
        root: ``OUT/cache`` (created on first write), or None.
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

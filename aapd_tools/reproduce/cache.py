"""The reproduction's result cache: `aapd_tools.execute.cache` keyed by task and code.

The store itself (one atomic JSON file per task under ``OUT/cache``) is
`aapd_tools.execute.cache.Cache`, shared with every other executor user. What is
particular to a reproduction is the key: `aapd_tools.reproduce.tasks.Task.key` hashes
the experiment cell, replicate, seed, the hash of its configuration (model config,
scenario overrides, repertoire contents) and `code_fingerprint` (the source of the
simulator, the model and the task code), so results of older code are not reused.
Telemetry that later stages re-read (orders 1-2 offline) is kept beside it as Parquet.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from aapd_tools.execute.cache import Cache, digest, to_json

__all__ = ["Cache", "code_fingerprint", "digest", "to_json"]

#: Source that fixes a task's result (relative to the aapd_tools package).
_CODE = (
    "sim",
    "model",
    "telemetry.py",
    "reproduce/tasks.py",
    "reproduce/closed_loop.py",
    "reproduce/recall_queue.py",
    "reproduce/beyond_tasks.py",
)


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

"""``aapd watch --exec CMD``: a command run on each event (`ExecHook`).

The command is an argument list (``shlex`` split, no shell), run with the event in its
environment (``AAPD_EVENT``, ``AAPD_ROBOT``, ``AAPD_CHANNEL``, ``AAPD_RUN``,
``AAPD_T_S``), in a small thread pool so a slow command never holds the watch back, and
stopped after `EXEC_TIMEOUT_S`; a command that fails, cannot start or runs too long is a
warning, never the end of the watch.
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Callable
from typing import Any

__all__ = ["EXEC_TIMEOUT_S", "ExecHook"]

#: Seconds an --exec command may run before it is stopped (a warning, not the end).
EXEC_TIMEOUT_S = 10.0


class ExecHook:
    """Run ``cmd`` on each event (module docstring); ``warn`` prints a warning line."""

    def __init__(self, cmd: str | None, log: Any, warn: Callable[[str], None]) -> None:
        self.argv = shlex.split(cmd) if cmd else []
        self.log = log
        self.warn = warn
        from concurrent.futures import ThreadPoolExecutor  # (aapd --help stays light)

        self.pool = ThreadPoolExecutor(max_workers=4) if self.argv else None

    def __call__(self, ev: Any) -> None:
        if self.pool is None:
            return
        env = {**os.environ, "AAPD_EVENT": ev.kind, "AAPD_ROBOT": ev.robot,
               "AAPD_CHANNEL": ev.channel, "AAPD_RUN": ev.run,
               "AAPD_T_S": "" if ev.t_s is None else f"{ev.t_s:.3f}"}  # fmt: skip
        self.pool.submit(self._run, env, f"{ev.kind} {ev.robot}")

    def _run(self, env: dict[str, str], what: str) -> None:
        import subprocess

        name = self.argv[0]
        try:
            done = subprocess.run(self.argv, env=env, timeout=EXEC_TIMEOUT_S, check=False,
                                  stdin=subprocess.DEVNULL, capture_output=True)
        except subprocess.TimeoutExpired:
            self._warn(f"--exec {name} ({what}) ran longer than {EXEC_TIMEOUT_S:g} s: stopped")
            return
        except OSError as err:
            self._warn(f"--exec {name} ({what}) could not run: {err.strerror or err}")
            return
        if done.returncode != 0:
            said = done.stderr.decode("utf-8", "replace").strip().splitlines()
            self._warn(f"--exec {name} ({what}) exited {done.returncode}"
                       + (f": {said[-1]}" if said else ""))  # fmt: skip

    def _warn(self, text: str) -> None:
        self.log.add(text)
        self.warn(text)

    def close(self) -> None:
        """Wait for the commands still running (each at most `EXEC_TIMEOUT_S`)."""
        if self.pool is not None:
            self.pool.shutdown(wait=True)

"""Interrupts: SIGINT and SIGTERM end a command within seconds, cleanly, leaving no process.

The console script (`aapd_tools.cli.main.main`) calls `install`. The first SIGINT or
SIGTERM (to the process, or to its whole process group) raises `Interrupted` (a
`KeyboardInterrupt`, so library code and Optuna treat it as one) in the main thread; the
command's ``finally`` blocks run and its executor stops its workers without waiting for
their tasks (`aapd_tools.execute`: `stopping` tells it so); the command prints one line
``error: interrupted`` and exits 128 + the signal (130, 143). From then on a further
signal, or a clean path that has not ended after `DEADLINE_S`, ends the process at
once: every process below this one is killed, the line is printed if it was not yet,
and the process exits with the same code. Nothing of this prints a traceback
(docs/decisions.md, "Interrupts"). Only the standard library is imported here
(``aapd --help`` loads this file); psutil (a dependency of distributed) only to kill.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any

__all__ = [
    "CALLBACKS",
    "DEADLINE_S",
    "GRACE_S",
    "RETRY_S",
    "Interrupted",
    "children",
    "code_of",
    "deferred",
    "ending",
    "install",
    "interrupted",
    "kill_children",
    "say",
    "stop_processes",
    "stopping",
]

#: Seconds the clean path may take after the first signal before the process is ended.
DEADLINE_S = 5.0
#: Seconds a worker process has to end after SIGTERM before it is killed.
GRACE_S = 1.0
#: Where Python code runs as a callback from C (numba compiling: llvmlite's object cache
#: hooks): an exception raised there is printed ("Exception ignored on calling ctypes
#: callback function") and dropped, so a signal there is taken again `RETRY_S` later.
CALLBACKS = (os.path.join("llvmlite", "binding", ""),)
RETRY_S = 0.05

_STATE: dict[str, Any] = {"signum": None, "said": False, "on": False, "defer": 0}
_LOCK = threading.Lock()


class Interrupted(KeyboardInterrupt):
    """The first SIGINT or SIGTERM of the console script (`install`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def code_of(err: BaseException | None = None) -> int:
    """The exit status of an interrupt: 128 + the signal (130 for a plain Ctrl-C)."""
    signum = getattr(err, "signum", None) or _STATE["signum"] or signal.SIGINT
    return 128 + int(signum)


def stopping() -> bool:
    """Whether this process has been interrupted (workers are stopped, not waited for)."""
    return _STATE["signum"] is not None


def interrupted() -> bool:
    """Whether the process is being interrupted: a signal (`stopping`), or a
    `KeyboardInterrupt` on its way up (an executor's ``close`` called from a ``finally``:
    its workers are stopped, not waited for)."""
    return stopping() or isinstance(sys.exc_info()[1], KeyboardInterrupt)


def say() -> None:
    """Print ``error: interrupted`` on stderr, once per process."""
    with _LOCK:
        if _STATE["said"]:
            return
        _STATE["said"] = True
    with contextlib.suppress(OSError):
        sys.stderr.flush()
    with contextlib.suppress(OSError):
        os.write(2, b"error: interrupted\n")


def install() -> None:
    """Turn SIGINT and SIGTERM into the clean path (module docstring); main thread only.

    A SIGINT the parent set to be ignored (a background job of a script) stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    _STATE.update(signum=None, said=False, on=True)
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _first)
    signal.signal(signal.SIGTERM, _first)


def ending() -> None:
    """The command is over (the process exits). After an interrupt, further signals are
    ignored (the exit status is decided; the watchdog still ends a stuck exit); else a
    signal now ends the process at once (no `Interrupted` inside an exit handler)."""
    if _STATE["on"] and threading.current_thread() is threading.main_thread():
        then = signal.SIG_IGN if stopping() else _again
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, then)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A step a signal must not cut in two (a Dask cluster starting: cut, it is neither
    up nor closable): a signal inside is acted on when the step ends, and the step's own
    failure then (its workers killed by the same signal) is the interrupt."""
    _STATE["defer"] += 1
    try:
        yield
    except Exception:
        if _STATE["signum"] is None:
            raise
    finally:
        _STATE["defer"] -= 1
    if _STATE["signum"] is not None and not _STATE["defer"]:
        _raise()


def _first(signum: int, frame: Any) -> None:
    _STATE["signum"] = signum
    # the libraries' notes on workers that die with us (Dask's nanny, asyncio, Optuna's
    # "Trial failed") are not the user's concern: one line says what happened
    import logging

    logging.disable(logging.CRITICAL)
    if not _STATE["defer"] and _in_callback(frame):  # raised there, it would be dropped
        import _thread

        retry = threading.Timer(RETRY_S, _thread.interrupt_main, (signum,))
        retry.daemon = True
        retry.start()
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _again)
    if not _STATE["defer"]:
        _raise()


def _in_callback(frame: Any) -> bool:
    """Whether the main thread is in Python code that C calls back (`CALLBACKS`)."""
    while frame is not None:
        if any(part in frame.f_code.co_filename for part in CALLBACKS):
            return True
        frame = frame.f_back
    return False


def _raise() -> None:
    threading.Thread(target=_watchdog, name="aapd-interrupt", daemon=True).start()
    raise Interrupted(int(_STATE["signum"]))


def _again(signum: int, frame: Any) -> None:
    _end_now()


def _watchdog() -> None:
    time.sleep(DEADLINE_S)
    _end_now()


def _end_now() -> None:
    """Kill every process below this one, say the line, exit (no cleanup, no traceback)."""
    with contextlib.suppress(Exception):
        kill_children(grace=0.0)
    say()
    os._exit(code_of())


def children() -> list[Any]:
    """Every process below this one (`psutil.Process`), but multiprocessing's resource
    tracker: it ignores signals, ends with this process and then unlinks what is left."""
    try:
        import psutil

        procs = psutil.Process().children(recursive=True)
        return [p for p in procs if "resource_tracker" not in " ".join(_cmdline(p))]
    except Exception:  # no psutil, or the process table changed under us
        return []


def _cmdline(p: Any) -> list[str]:
    try:
        return list(p.cmdline())
    except Exception:
        return []


def stop_processes(procs: Iterable[Any], grace: float = GRACE_S) -> None:
    """SIGTERM each process (``multiprocessing.Process`` or ``psutil.Process``), wait up to
    ``grace`` seconds in all, then SIGKILL the ones still there and reap them."""
    procs = list(procs)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    end = time.monotonic() + grace
    for p in procs:
        with contextlib.suppress(Exception):
            _join(p, max(0.0, end - time.monotonic()))
    for p in procs:
        with contextlib.suppress(Exception):
            if _alive(p):
                p.kill()
                _join(p, 1.0)


def _alive(p: Any) -> bool:
    if hasattr(p, "is_alive"):
        return bool(p.is_alive())
    return bool(p.is_running())


def _join(p: Any, timeout: float) -> None:
    if hasattr(p, "join"):
        p.join(timeout)
    else:
        p.wait(timeout)


def kill_children(grace: float = GRACE_S) -> None:
    """Stop every process below this one (`stop_processes`): what an executor left."""
    stop_processes(children(), grace)

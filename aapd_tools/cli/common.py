"""What every command shares: error reporting, the two streams, progress, JSON output.

One stream rule for every command: results on stdout (the tables, what was written, or
with ``--json`` the one JSON object and nothing else), progress and warnings on stderr.
User errors (`AapdError`) print one line ``error: ...`` on stderr and exit 2, and
nothing else; the warnings a command collects (`new_log`) print as ``warning: ...`` lines
on stderr when it succeeds and are the ``warnings`` list of every ``--json`` object;
progress bars vanish when stderr is not a terminal (docs/decisions.md, "Streams and
output folders"). Only cheap modules are imported here (rich only when a console is
first used): ``aapd --help`` loads this file.
"""

from __future__ import annotations

import functools
import gc
import json
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, TypeVar

import typer

from aapd_tools import interrupt
from aapd_tools.errors import AapdError

if TYPE_CHECKING:
    from rich.console import Console

    from aapd_tools.warnlog import WarningLog

__all__ = [
    "RUNNING",
    "bar",
    "err_console",
    "fail",
    "handle_errors",
    "new_log",
    "out_console",
    "print_json",
    "print_refusal",
    "print_warning",
    "print_warnings",
    "progress",
    "real_console",
    "settle",
]

F = TypeVar("F", bound=Callable[..., Any])

#: Width of tables when the stream is not a terminal (rich would use 80 and truncate).
PIPE_WIDTH = 160


class _LazyConsole:
    """A rich `Console` made on first use (rich stays unloaded for ``--help``)."""

    def __init__(self, stderr: bool) -> None:
        self._stderr = stderr
        self._console: Console | None = None

    def _get(self) -> Console:
        if self._console is None:
            from rich.console import Console

            stream = sys.stderr if self._stderr else sys.stdout
            width = None if stream.isatty() else PIPE_WIDTH
            # markup off: topic names, paths and notes with [...] print as they are
            self._console = Console(stderr=self._stderr, width=width, markup=False)
        return self._console

    def __getattr__(self, name: str) -> Any:
        return getattr(self._get(), name)

    def __enter__(self) -> Console:
        return self._get().__enter__()

    def __exit__(self, *exc: Any) -> None:
        self._get().__exit__(*exc)


def real_console(console: Any) -> Console:
    """The rich `Console` behind one of the two lazy proxies (rich's `Progress` and
    `Live` use it as a context manager and compare it by identity, so they are handed
    the console itself, never the proxy)."""
    return console._get() if isinstance(console, _LazyConsole) else console


#: Progress and warnings (stderr).
err_console: Any = _LazyConsole(stderr=True)
#: Results (stdout).
out_console: Any = _LazyConsole(stderr=False)


#: True once `aapd_tools.cli.main.main` runs as the console script (the process ends
#: with the command).
CONSOLE_SCRIPT = {"on": False}


def settle() -> None:
    """A command's modules are loaded: in the console script's process, every object so
    far (modules, numba's and pandas' machinery) leaves the cyclic collector's passes;
    they live until exit anyway (docs/decisions.md, "A 200-robot detect in seconds")."""
    if CONSOLE_SCRIPT["on"]:
        gc.freeze()


#: The running command: whether it was given ``--json``, and its warning log (a
#: refusal under ``--json`` is one JSON object on stdout too, with the warnings so far).
RUNNING: dict[str, Any] = {"json": False, "log": None}


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on stderr (and, under ``--json``, the object
    ``{"error", "exit", "warnings"}`` on stdout); return the `typer.Exit` to raise."""
    first = " ".join(str(message).split("\n")[0].split())
    sys.stderr.write(f"error: {first}\n")
    sys.stderr.flush()
    if RUNNING["json"]:
        print_refusal(first, code)
    return typer.Exit(code=code)


def print_refusal(text: str, code: int) -> None:
    """A refusal as the one JSON object on stdout: ``{"error", "exit", "warnings"}`` (the
    running command's warnings so far)."""
    log = RUNNING["log"]
    print_json({"error": text, "exit": code, "warnings": list(log.lines) if log else []})


def handle_errors(func: F) -> F:
    """Decorate a command: turn `AapdError` (and running out of memory, e.g. ``aapd
    simulate --duration 1e12``) into one ``error:`` line, exit 2; an interrupt into
    ``error: interrupted``, exit 128 + the signal."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        RUNNING["json"] = bool(kwargs.get("json_out") or kwargs.get("as_json"))
        RUNNING["log"] = None
        try:
            return func(*args, **kwargs)
        except AapdError as err:
            raise fail(str(err), code=getattr(err, "exit_code", 2)) from None
        except MemoryError as err:  # an input too big for this machine, not a bug
            raise fail(f"not enough memory: {err or 'allocation failed'}") from None
        except KeyboardInterrupt as err:  # SIGINT, SIGTERM: 130, 143 (aapd_tools.interrupt)
            interrupt.say()
            code = interrupt.code_of(err)
            if RUNNING["json"]:  # a script still reads one JSON object
                print_refusal("interrupted", code)
            raise typer.Exit(code=code) from None

    return wrapper  # type: ignore[return-value]


def print_warning(text: str) -> None:
    """Print ``warning: text`` on stderr (a library's warning, for the user)."""
    sys.stderr.write(f"warning: {' '.join(str(text).split())}\n")
    sys.stderr.flush()


def new_log() -> WarningLog:
    """The command's warning log (printed by `print_warnings` once the command succeeds:
    a refused command prints its one ``error:`` line and nothing else)."""
    from aapd_tools.warnlog import WarningLog

    log = WarningLog()
    RUNNING["log"] = log
    return log


def print_warnings(lines: Iterable[str]) -> None:
    """Print each warning as a ``warning: ...`` line on stderr."""
    for line in lines:
        print_warning(line)


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout (for ``--json``)."""
    sys.stdout.write(json.dumps(obj, sort_keys=True, default=_json_default) + "\n")
    sys.stdout.flush()


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


T = TypeVar("T")


def progress(items: Iterable[T], *, total: int | None = None, label: str = "") -> Iterator[T]:
    """Iterate ``items`` with a rich progress bar on stderr (hidden when not a terminal)."""
    if not sys.stderr.isatty():
        yield from items
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=real_console(err_console),
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=total)
        for item in items:
            yield item
            bar.advance(task)


def bar(label: str) -> Callable[[Iterable[Any], int], Iterable[Any]]:
    """A ``progress`` argument for the workflows: `progress` with this label."""

    def wrap(items: Iterable[Any], total: int) -> Iterable[Any]:
        return progress(items, total=total, label=label)

    return wrap

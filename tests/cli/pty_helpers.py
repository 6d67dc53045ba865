"""Commands as a person types them: stdin, stdout and stderr on a pseudo-terminal.

`run_pty` runs a command with its three streams on the slave side of a fresh pty of a
given size (``isatty()`` is true on each, as at a real terminal) and reads everything it
draws; `strip_ansi` removes the escape sequences progress bars and colours leave.
(README.md's blocks: `helpers.readme_block`.)
"""

from __future__ import annotations

import fcntl
import os
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

BIN = Path(sys.executable).parent

_ANSI = re.compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]|\x1b\][^\x07]*\x07|\x1b[()][0-9A-B]|\r")


class PtyRun(NamedTuple):
    """A finished command: exit status and what it drew (escape sequences kept)."""

    code: int
    raw: str
    seconds: float

    @property
    def text(self) -> str:
        """What it drew, without escape sequences."""
        return strip_ansi(self.raw)


def strip_ansi(text: str) -> str:
    """``text`` without ANSI escape sequences and carriage returns."""
    return _ANSI.sub("", text)


def env_for(extra: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of a user's shell: this interpreter's bin folder first on PATH,
    a colour terminal, no pytest variables."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST", "COLUMNS"))}
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.setdefault("TERM", "xterm-256color")
    env.pop("NO_COLOR", None)
    env.pop("CI", None)  # rich draws no live bars when CI is set
    env.update(extra or {})
    return env


def run_pty(
    argv: Sequence[str], *, cwd: Path, env: Mapping[str, str] | None = None,
    cols: int = 100, rows: int = 40, timeout: float = 600.0,
    stderr_to: Path | None = None,
) -> PtyRun:  # fmt: skip
    """Run ``argv`` at a pseudo-terminal of ``cols`` × ``rows``.

    Args:
        stderr_to: send stderr to this file instead of the terminal (stdin and stdout
            stay on it).

    Raises:
        TimeoutError: the command ran longer than ``timeout`` (its group is killed).
    """
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
    err_file = stderr_to.open("wb") if stderr_to is not None else None
    t0 = time.monotonic()
    try:
        proc = subprocess.Popen(
            list(argv), cwd=cwd, env=dict(env if env is not None else env_for()),
            stdin=slave, stdout=slave, stderr=err_file if err_file is not None else slave,
            start_new_session=True, close_fds=True,
        )  # fmt: skip
    finally:
        os.close(slave)
    chunks: list[bytes] = []
    try:
        while True:
            if time.monotonic() - t0 > timeout:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                msg = f"{argv!r} ran longer than {timeout} s"
                raise TimeoutError(msg)
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: every writer closed the terminal
                    data = b""
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                # drain what is left, then stop
                while select.select([master], [], [], 0.05)[0]:
                    try:
                        data = os.read(master, 65536)
                    except OSError:
                        data = b""
                    if not data:
                        break
                    chunks.append(data)
                break
        code = proc.wait(timeout=max(1.0, timeout - (time.monotonic() - t0)))
    finally:
        os.close(master)
        if err_file is not None:
            err_file.close()
    raw = b"".join(chunks).decode("utf-8", "replace")
    return PtyRun(code, raw, time.monotonic() - t0)


def venv_link(folder: Path) -> None:
    """``folder/.venv``: the README's commands run ``. .venv/bin/activate``; here it
    puts this interpreter's environment first (a link to it when it is a venv)."""
    venv = Path(sys.prefix)
    target = folder / ".venv"
    if (venv / "bin" / "activate").is_file():
        target.symlink_to(venv)
        return
    (target / "bin").mkdir(parents=True)
    (target / "bin" / "activate").write_text(f'export PATH="{BIN}:$PATH"\n')

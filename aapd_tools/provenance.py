"""The command line that made an output, for its metadata (``aapd.command``).

``aapd`` (the console script) records its own command line in the environment when it
starts (`set_command`), so the processes it starts for ``--workers`` inherit it and every
file a run writes names the same command; library calls record none ("").
"""

from __future__ import annotations

import os
import shlex
from collections.abc import Sequence

__all__ = ["ENV", "command", "set_command"]

#: The environment variable holding the command line of the running ``aapd``.
ENV = "AAPD_COMMAND"


def set_command(args: Sequence[str]) -> None:
    """Record ``aapd ARGS...`` as the running command (shell-quoted)."""
    os.environ[ENV] = shlex.join(["aapd", *args])


def command() -> str:
    """The running ``aapd`` command line ("" when not run from the console script)."""
    return os.environ.get(ENV, "")

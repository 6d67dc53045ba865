"""Atomic outputs: write to a temporary sibling, then rename over the target.

A crash leaves no half file: the target either does not exist or is complete. An
existing target is refused unless ``force`` is set; the refusal happens before any
work, so nothing the user gave is lost.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from aapd_tools.errors import OutputError

__all__ = ["atomic_dir", "atomic_file", "check_writable"]


def check_writable(path: Path, *, force: bool = False) -> Path:
    """Check that ``path`` may be written, before any work is done.

    Args:
        path: the output file or directory.
        force: allow replacing an existing output.

    Returns:
        The path as given (as a `Path`).

    Raises:
        OutputError: the output exists (and not ``force``), or its folder is missing or
            not writable.
    """
    path = Path(path)
    if path.exists() and not force:
        msg = f"{path} exists already, not overwriting (use --force)"
        raise OutputError(msg)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.exists():
        msg = f"{parent} does not exist"
        raise OutputError(msg)
    if not parent.is_dir():
        msg = f"{parent} is not a folder"
        raise OutputError(msg)
    if not os.access(parent, os.W_OK | os.X_OK):
        msg = f"{parent} is not writable"
        raise OutputError(msg)
    return path


def _umask_mode(base: int) -> int:
    """``base`` (0o666 files, 0o777 folders) less the process umask, as open() would give."""
    mask = os.umask(0)
    os.umask(mask)
    return base & ~mask


def _replace(tmp: Path, path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        old = path.with_name(f".{path.name}.old-{os.getpid()}")
        path.rename(old)
        tmp.rename(path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


@contextlib.contextmanager
def atomic_file(path: Path | str, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched.
    """
    path = check_writable(Path(path), force=force)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        if tmp.exists():  # mkstemp makes 0600; give the output the mode open() would
            tmp.chmod(_umask_mode(0o777 if tmp.is_dir() else 0o666))
        _replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


@contextlib.contextmanager
def atomic_dir(path: Path | str, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory beside ``path``; on success rename it onto ``path``.

    Used for outputs that are folders (a rosbag2 bag, a simulate or report folder).
    """
    path = check_writable(Path(path), force=force)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    try:
        yield tmp
        tmp.chmod(_umask_mode(0o777))  # mkdtemp makes 0700
        _replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise

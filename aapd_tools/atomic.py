"""Atomic outputs: write to a temporary sibling, then rename over the target.

A crash leaves no half file: the target either does not exist or is complete. Every
output of a command is checked together before any work (`check_outputs`: exists
without ``force``, the same path named twice, an output that is one of the inputs, a
parent folder that is missing or where no file can be made), so a refusal leaves the
disk as it was. An OS error while writing (a full disk, a folder such as ``/proc`` where
no temporary file can be made, a permission) becomes an `OutputError` naming the output,
and the temporary file is removed (docs/decisions.md, "Outputs checked first").
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from aapd_tools.errors import OutputError

__all__ = [
    "atomic_dir",
    "atomic_file",
    "check_outputs",
    "check_writable",
    "os_error_text",
    "sweep_leftovers",
]


def os_error_text(err: OSError) -> str:
    """An OS error in words: its reason and, when known, the file it concerns."""
    why = err.strerror or type(err).__name__
    return f"{why} ({err.filename})" if err.filename else why


def _probe(parent: Path) -> None:
    """Make and remove a file in ``parent``: the one sure test that outputs can go there
    (``os.access`` says yes to root in ``/proc``)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".aapd-probe-", suffix=".tmp", dir=parent)
    except OSError as err:
        msg = f"{parent} is not writable (making a file there failed: {os_error_text(err)})"
        raise OutputError(msg) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)


def check_writable(path: Path | str, *, force: bool = False, folder: bool = False) -> Path:
    """Check that ``path`` may be written, before any work is done.

    Args:
        path: the output file or directory.
        force: allow replacing an existing output.
        folder: the output is a folder (a file output never replaces a folder, even
            with ``force``: a folder is never deleted to make room for a file).

    Returns:
        The path as given (as a `Path`).

    Raises:
        OutputError: the output exists (and not ``force``), is a folder where a file is
            to go, or its parent folder is missing or not writable.
    """
    path = Path(path)
    if path.is_dir() and not folder and not path.is_symlink():
        msg = f"{path} is a folder; give a file name"
        raise OutputError(msg)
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
    _probe(parent)
    return path


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def check_outputs(
    outputs: Mapping[str, Path | str | None],
    *,
    inputs: Iterable[Path | str | None] = (),
    force: bool = False,
    folders: Iterable[str] = (),
) -> None:
    """Check every output of a command together, before any work.

    Args:
        outputs: option name (``--out``, ``--annotate``) -> path; None entries skipped.
        inputs: the paths the command reads (an output may not be one of them).
        force: allow replacing existing outputs.
        folders: the option names whose output is a folder.

    Raises:
        OutputError: two options name the same path, an output is an input, or
            `check_writable` refuses one of them.
    """
    named = [(opt, Path(p)) for opt, p in outputs.items() if p is not None]
    ins = [Path(p) for p in inputs if p is not None]
    dirs = set(folders)
    for i, (opt, path) in enumerate(named):
        for other, prev in named[:i]:
            if _same(path, prev):
                msg = f"{other} and {opt} name the same path {path}; give each its own"
                raise OutputError(msg)
        for src in ins:
            if _same(path, src):
                msg = f"{opt} {path} is an input of this command; it would be overwritten"
                raise OutputError(msg)
    for opt, path in named:
        check_writable(path, force=force, folder=opt in dirs)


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


def _failed(path: Path, err: OSError) -> OutputError:
    return OutputError(f"{path} not written: {os_error_text(err)}")


@contextlib.contextmanager
def atomic_file(path: Path | str, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched; an
    `OSError` (making the temporary file, writing it, renaming it) is raised as an
    `OutputError` naming ``path``.
    """
    path = check_writable(Path(path), force=force)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise _failed(path, err) from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        if tmp.exists():  # mkstemp makes 0600; give the output the mode open() would
            tmp.chmod(_umask_mode(0o777 if tmp.is_dir() else 0o666))
        _replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            if tmp.is_dir() and not tmp.is_symlink():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink()
        if isinstance(err, OSError):
            raise _failed(path, err) from None
        raise


@contextlib.contextmanager
def atomic_dir(path: Path | str, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory beside ``path``; on success rename it onto ``path``.

    Used for outputs that are folders (a rosbag2 bag, a simulate or report folder). An
    `OSError` is raised as an `OutputError`, the temporary folder removed.
    """
    path = check_writable(Path(path), force=force, folder=True)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as err:
        raise _failed(path, err) from None
    try:
        yield tmp
        tmp.chmod(_umask_mode(0o777))  # mkdtemp makes 0700
        _replace(tmp, path)
    except BaseException as err:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(err, OSError):
            raise _failed(path, err) from None
        raise


#: What `atomic_file` / `atomic_dir` leave beside an output when their process is killed
#: mid-write: the temporary (``.NAME.XXXXXXXX.tmp``) or the old folder being replaced
#: (``.NAME.old-PID``).
_LEFTOVER = re.compile(r"^\..+(\.tmp|\.old-\d+)$")


def sweep_leftovers(folder: Path | str) -> list[str]:
    """Remove the leftovers of killed atomic writes (`_LEFTOVER`) directly in ``folder``
    (a folder a command writes into again, e.g. a batch's after an interrupt whose
    workers were killed mid-write: docs/decisions.md, "Interrupts"). Returns their names.
    """
    gone: list[str] = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return gone
    for p in entries:
        if not _LEFTOVER.match(p.name):
            continue
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            gone.append(p.name)
    return sorted(gone)

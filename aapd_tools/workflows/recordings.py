"""Many recordings from a command line: folders and glob patterns expanded into runs.

`expand_recordings` turns ``DIR_OR_GLOB...`` arguments into the recordings they name,
in order, each once:

- a file is one recording (a bag, an MCAP, a ``.db3``, a telemetry ``.parquet``);
- a rosbag2 folder (it holds ``metadata.yaml``, or, without one, the split files of one
  recording as a crashed or still-running recorder leaves them:
  `aapd_tools.rosio.read.parts`) is one recording;
- any other folder stands for the recordings directly inside it (files with a
  recording suffix, rosbag2 sub-folders), sorted by name; names starting with ``.`` or
  ``_`` are skipped (temporary files, our own ``_summary.json``), and so are the
  simulator's ``*.events.parquet`` tables beside its telemetry. Sub-folders that are
  not bags are not searched: pass ``'DIR/**/*.mcap'`` to reach deeper;
- an argument with ``*``, ``?`` or ``[`` is a glob pattern (``**`` crosses folders),
  expanded here so a quoted pattern works in any shell; its matches are sorted.

Each recording is a run named by its file stem (folder name for a rosbag2 folder), as in
`aapd_tools.workflows.inputs.run_names`: two recordings with the same name are refused,
naming both, rather than one silently renamed.
"""

from __future__ import annotations

import glob
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

from aapd_tools.errors import IngestError, ModelError
from aapd_tools.rosio.read.parts import recordings_beside, separate_reason, storage_files

__all__ = [
    "BAG_SUFFIXES",
    "RECORDING_SUFFIXES",
    "Recording",
    "expand_recordings",
    "split_folders",
]

#: File suffixes of bags (what ``aapd ingest`` reads).
BAG_SUFFIXES = (".mcap", ".bag", ".db3")
#: File suffixes of anything the model reads (bags and telemetry Parquet).
RECORDING_SUFFIXES = (*BAG_SUFFIXES, ".parquet")

_GLOB = set("*?[")


class Recording(NamedTuple):
    """One recording: its path and the run it becomes."""

    path: Path
    run: str


def _separate(p: Path) -> bool | None:
    """For a folder without ``metadata.yaml``: whether it holds separate recordings
    (True), the split files of one (False), or neither kind of folder (None: fewer than
    two storage files and nothing else, or a file that cannot be read)."""
    if (p / "metadata.yaml").is_file():
        return None
    files = storage_files(p)
    others = [q for q in recordings_beside(p, (".bag", ".parquet")) if not _hidden(q)]
    if files and others:
        return True
    if len(files) < 2:
        return None
    try:
        return separate_reason(files) is not None
    except IngestError:
        return None


def _is_bag_dir(p: Path) -> bool:
    return (p / "metadata.yaml").is_file() or _separate(p) is False


#: The simulator's events tables, written beside its telemetry: not recordings.
EVENTS_SUFFIX = ".events.parquet"


def _hidden(p: Path) -> bool:
    return p.name.startswith((".", "_")) or p.name.endswith(EVENTS_SUFFIX)


def _in_folder(folder: Path, suffixes: Sequence[str]) -> list[Path]:
    found = []
    for p in sorted(folder.iterdir()):
        if _hidden(p):
            continue
        if p.is_dir() and _is_bag_dir(p):
            found.append(p)
        elif p.is_file() and p.suffix.lower() in suffixes:
            found.append(p)
    return found


def _one(arg: str, suffixes: Sequence[str]) -> list[Path]:
    if _GLOB & set(arg):
        hits = [Path(h) for h in sorted(glob.glob(arg, recursive=True))]
        hits = [h for h in hits if (h.is_dir() and _is_bag_dir(h)) or h.is_file()]
        hits = [h for h in hits if not h.name.endswith(EVENTS_SUFFIX)]
        if not hits:
            msg = f"{arg}: no recordings match"
            raise ModelError(msg)
        return hits
    p = Path(arg)
    if not p.exists():
        msg = f"{p}: no such file or folder"
        raise ModelError(msg)
    if p.is_file() or _is_bag_dir(p):
        return [p]
    found = _in_folder(p, suffixes)
    if not found:
        kinds = ", ".join(suffixes)
        msg = f"{p}: folder holds no recordings ({kinds} files or rosbag2 folders)"
        raise ModelError(msg)
    return found


def expand_recordings(
    args: Iterable[Path | str], *, suffixes: Sequence[str] = RECORDING_SUFFIXES
) -> list[Recording]:
    """The recordings the arguments name (module docstring), in order, each once.

    Args:
        args: files, folders and glob patterns.
        suffixes: file suffixes a folder's recordings have.

    Raises:
        ModelError: an argument names nothing, or two recordings share a run name.
    """
    seen: dict[Path, Path] = {}  # resolved -> as given
    for arg in args:
        for p in _one(str(arg), suffixes):
            seen.setdefault(p.resolve(), p)
    paths = list(seen.values())
    if not paths:
        msg = "no recordings given"
        raise ModelError(msg)
    out = [Recording(p, p.name if p.is_dir() else p.stem) for p in paths]
    by_run: dict[str, Path] = {}
    for rec in out:
        if rec.run in by_run:
            msg = (
                f"two recordings are both named {rec.run!r} ({by_run[rec.run]} and "
                f"{rec.path}): the file name names the run; rename one"
            )
            raise ModelError(msg)
        by_run[rec.run] = rec.path
    return out


def split_folders(inputs: Sequence[Path]) -> list[Path]:
    """The inputs with each folder of separate recordings replaced by its recordings.

    The one-output forms (``aapd detect ... --out FILE.parquet``, ``train-repertoire``,
    ``fit``) run each input as its own run: a folder without ``metadata.yaml`` whose
    storage files are not the split files of one recording (``aapd simulate
    --replicates 3``'s folder) becomes one run per recording (`_in_folder`), never one
    mashed-up recording. Rosbag2 folders and files stay as they are.
    """
    out: list[Path] = []
    for p in inputs:
        if p.is_dir() and _separate(p):
            out.extend(_in_folder(p, RECORDING_SUFFIXES))
        else:
            out.append(p)
    return out

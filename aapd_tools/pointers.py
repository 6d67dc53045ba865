"""Files that stand for a recording kept elsewhere: Git LFS and git-annex pointers.

A repository that keeps its bags in Git LFS checks out a small text file in their place
until ``git lfs pull`` fetches them; git-annex leaves a link or a pointer line naming
``.git/annex/objects``. Such a file is not a damaged bag: `pointer_message` says what it
is and how to get the real file, for every reader (bags and telemetry Parquet alike).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["parquet_error", "pointer_message"]

#: The first line of every Git LFS pointer file (https://git-lfs.com, spec v1).
LFS_HEAD = b"version https://git-lfs.github.com/spec/"


def pointer_message(path: Path, head: bytes) -> str | None:
    """The one line for ``path`` when ``head`` (its first bytes) is a pointer, else None."""
    if head.startswith(LFS_HEAD):
        size = ""
        for line in head.decode("utf-8", "replace").splitlines():
            if line.startswith("size "):
                size = f" of {line.split()[1]} bytes"
        return (
            f"{path}: a Git LFS pointer, not the recording itself: fetch the real file"
            f"{size} with `git lfs pull` (or `git lfs pull --include {path.name}`)"
        )
    if b"/annex/objects/" in head[:256] and len(head) < 512:
        return (
            f"{path}: a git-annex pointer, not the recording itself: fetch it with "
            f"`git annex get {path.name}`"
        )
    return None


def parquet_error(path: Path | str, err: Exception) -> str:
    """The one line for a Parquet file that cannot be read: a pointer said as one."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            said = pointer_message(path, f.read(512))
    except OSError:
        said = None
    return said or f"{path}: not a readable Parquet file ({err})"

"""What an input path is, and its storage files as `Source` s (`open_input`).

Inputs (docs/design.md §4): an MCAP file (`aapd_tools.rosio.read.mcap_scan`); a bare
rosbag2 ``.db3`` file (`aapd_tools.rosio.read.db3`); a ROS 1 ``.bag``
(`aapd_tools.rosio.read.rosbag1`); or a rosbag2 directory: ``metadata.yaml`` names the
storage files and the expected message count; without it (the input of ``ros2 bag
reindex``, or a recorder that crashed) or when it names files that are missing, the
``.mcap``/``.db3`` files found in the folder are read in natural name order, once they
are known to be the split files of one recording (`aapd_tools.rosio.read.parts`): a
folder of separate recordings is refused, never merged. The storage files are always read
directly, never through rosbags' rosbag2 reader, which returns no messages from some
valid bags (docs/decisions.md, "Reading rosbag2 storage directly"); the caller compares
the count read with the expected one.
"""

from __future__ import annotations

from pathlib import Path

from ruamel.yaml import YAML, YAMLError

from aapd_tools.errors import IngestError
from aapd_tools.pointers import pointer_message
from aapd_tools.rosio.read.db3 import Db3Source
from aapd_tools.rosio.read.mcap_scan import McapScan
from aapd_tools.rosio.read.parts import recordings_beside, separate_reason, storage_files
from aapd_tools.rosio.read.raw import Source
from aapd_tools.rosio.read.rosbag1 import Bag1Source
from aapd_tools.rosio.signatures import MCAP_MAGIC, ROSBAG1_MAGIC, SQLITE_MAGIC

__all__ = ["open_input", "separate_message"]


def separate_message(folder: Path, files: list[Path], why: str) -> str:
    """The one line refusing to read a folder of separate recordings as one."""
    names = ", ".join(f.name for f in files[:3]) + (" ..." if len(files) > 3 else "")
    return (
        f"{folder}: holds {len(files)} separate recordings ({names}; {why}), not the split "
        f"files of one rosbag2 recording: name one file ({files[0]}), or give the folder "
        "with --out FOLDER for one output per recording"
    )


def _file_source(path: Path) -> Source:
    try:
        with path.open("rb") as f:
            head = f.read(512)
    except OSError as err:
        msg = f"{path}: cannot open ({err.strerror})"
        raise IngestError(msg) from err
    if not head:
        msg = f"{path}: file is empty"
        raise IngestError(msg)
    if head.startswith(MCAP_MAGIC[:5]):
        return McapScan(path)
    if head.startswith(SQLITE_MAGIC):
        return Db3Source(path)
    if head.startswith(ROSBAG1_MAGIC.rstrip(b"\n")):
        return Bag1Source(path)
    if head.startswith(b"#ROSBAG"):
        msg = f"{path}: unsupported ROS bag version {head[:12].decode('ascii', 'replace')!r}"
        raise IngestError(msg)
    msg = pointer_message(path, head) or (
        f"{path}: not a bag (expected MCAP, rosbag2 .db3 or ROS 1 .bag)"
    )
    raise IngestError(msg)


def _rosbag2_dir(path: Path) -> tuple[list[Source], int | None, list[str]]:
    meta_file = path / "metadata.yaml"
    warnings: list[str] = []
    names: list[str] = []
    expected: int | None = None
    if meta_file.is_file():
        try:
            doc = YAML(typ="safe", pure=True).load(meta_file.read_text())
            info = doc["rosbag2_bagfile_information"]
            names = [str(n) for n in info.get("relative_file_paths") or []]
            expected = int(info.get("message_count", 0)) or None
            formats = {
                str(t["topic_metadata"].get("serialization_format", "cdr"))
                for t in info.get("topics_with_message_count") or []
            }
        except (YAMLError, KeyError, TypeError, ValueError, AttributeError) as err:
            warnings.append(f"{meta_file}: unreadable metadata ({err}); reading the files found")
            names, formats = [], set()
        bad = formats - {"cdr"}
        if bad:
            msg = f"{path}: serialization format {sorted(bad)[0]!r} is not supported (only cdr)"
            raise IngestError(msg)
    files = [path / n for n in names]
    missing = [f for f in files if not f.is_file()]
    if missing or not files:
        if missing:
            warnings.append(
                f"{path}: metadata.yaml names missing {missing[0].name}; reading files found"
            )
        files = storage_files(path)
        if not missing and not meta_file.is_file() and files:
            others = [q.name for q in recordings_beside(path)]
            why = (f"beside them: {', '.join(others[:3])}" if others
                   else separate_reason(files))  # fmt: skip
            if why is not None:
                raise IngestError(separate_message(path, files, why))
            warnings.append(
                f"{path}: no metadata.yaml; reading its {len(files)} storage file(s) as the "
                "split files of one recording"
            )
    if not files:
        msg = f"{path}: folder holds no metadata.yaml, .mcap or .db3 storage file"
        raise IngestError(msg)
    return [_file_source(f) for f in files], expected, warnings


def open_input(path: Path | str) -> tuple[list[Source], int | None, list[str]]:
    """The storage files of one input path.

    Returns:
        (sources in reading order, expected message count or None, warnings).

    Raises:
        IngestError: the path is missing, empty, or not a bag.
    """
    path = Path(path)
    if path.is_dir():
        return _rosbag2_dir(path)
    if not path.exists():
        msg = f"{path}: no such file or folder"
        raise IngestError(msg)
    return [_file_source(path)], None, []

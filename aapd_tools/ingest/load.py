"""One input for the model: a telemetry Parquet file or any bag (`load_input`).

The one reader every command that reads recordings goes through, with the same input
options (a topic map for bags); the warnings of reading come back in the metadata
(`aapd_tools.warnlog.META_KEY`), for a bag from ingest's report, for a telemetry Parquet
file as stored by ``aapd ingest``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from aapd_tools.channels import ChannelSpec
from aapd_tools.errors import IngestError
from aapd_tools.ingest.core import ingest
from aapd_tools.ingest.topic_map import TopicMap
from aapd_tools.telemetry import read_table
from aapd_tools.warnlog import LEGACY_KEYS, META_KEY

__all__ = ["is_telemetry_file", "load_input"]

PARQUET_MAGIC = b"PAR1"


def is_telemetry_file(path: Path | str) -> bool:
    """Whether `load_input` reads ``path`` as telemetry Parquet (not as a bag): a file
    starting with the Parquet magic or named ``*.parquet``.

    Raises:
        IngestError: the file cannot be opened.
    """
    path = Path(path)
    if not path.is_file():
        return False
    try:
        with path.open("rb") as f:
            head = f.read(4)
    except OSError as err:
        msg = f"{path}: cannot open ({err.strerror})"
        raise IngestError(msg) from err
    return head == PARQUET_MAGIC or path.suffix == ".parquet"


def load_input(
    path: Path | str, *, topic_map: TopicMap | None = None,
    channels: Sequence[ChannelSpec] = (),
) -> tuple[pd.DataFrame, dict[str, str]]:  # fmt: skip
    """Read a telemetry table from a Parquet file or a bag.

    A file starting with the Parquet magic (or named ``*.parquet``) is read with
    `aapd_tools.telemetry.read_table` (a topic map is not used there: the table is
    already mapped); anything else goes through `ingest`, its warnings stored in
    ``meta[aapd_tools.warnlog.META_KEY]`` (read them with `aapd_tools.warnlog.from_meta`).

    Returns:
        (telemetry table, ``aapd.*`` metadata).

    Raises:
        IngestError: the bag cannot be read; TelemetryError: a bad Parquet table.
    """
    path = Path(path)
    if is_telemetry_file(path):
        return read_table(path)
    result = ingest([path], topic_map=topic_map, channels=channels)
    meta = {k: v for k, v in result.meta.items() if k not in (META_KEY, *LEGACY_KEYS)}
    meta[META_KEY] = json.dumps(result.report.warnings)
    return result.telemetry, meta

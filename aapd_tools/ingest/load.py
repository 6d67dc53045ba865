"""One input for the model: a telemetry Parquet file or any bag (`load_input`)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from aapd_tools.errors import IngestError
from aapd_tools.ingest.core import ingest
from aapd_tools.ingest.topic_map import TopicMap
from aapd_tools.telemetry import read_table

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
    path: Path | str, *, topic_map: TopicMap | None = None
) -> tuple[pd.DataFrame, dict[str, str]]:
    """Read a telemetry table from a Parquet file or a bag.

    A file starting with the Parquet magic (or named ``*.parquet``) is read with
    `aapd_tools.telemetry.read_table`; anything else goes through `ingest` (its
    warnings are in ``meta["aapd.ingest_warnings"]`` as JSON text when there are any).

    Returns:
        (telemetry table, ``aapd.*`` metadata).

    Raises:
        IngestError: the bag cannot be read; TelemetryError: a bad Parquet table.
    """
    path = Path(path)
    if is_telemetry_file(path):
        return read_table(path)
    result = ingest([path], topic_map=topic_map)
    meta = dict(result.meta)
    if result.report.warnings:
        import json

        meta["aapd.ingest_warnings"] = json.dumps(result.report.warnings)
    return result.telemetry, meta

"""A telemetry Parquet file written one robot at a time (`telemetry_writer`).

`aapd_tools.telemetry.write_table` writes a whole table; ``aapd ingest`` of a long
recording hands the file one robot's rows at a time (`aapd_tools.ingest.core.IngestRun`),
each piece validated and written as its own row groups, so the file never has to be
held whole. The rows of a file are sorted by (robot, t_ns), so the pieces must come in
robot order. What is known only at the end (the report's per-robot ``moving`` sources,
every warning) joins the footer's metadata, also inside the Arrow schema stored there
(``ARROW:schema``, which pyarrow's readers take the metadata from), as the detections
writer does (`aapd_tools.model.timeline.timeline_writer`). Read back, the file is the
table `write_table` writes (its categories are rebuilt from the values on reading).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from aapd_tools.telemetry import COLUMNS, extra_column, pieces_writer, validate

__all__ = ["telemetry_writer"]


@contextmanager
def telemetry_writer(
    path: Path | str,
    *,
    meta: dict[str, Any] | None = None,
    force: bool = False,
    late_meta: Callable[[], Mapping[str, Any]] | None = None,
    extra: tuple[str, ...] = (),
) -> Iterator[Callable[[pd.DataFrame], None]]:
    """Write a telemetry table piece by piece; the file appears atomically when the
    block ends without error (module docstring).

    Yields a function taking one piece (a telemetry table of whole robots, in robot
    order after the previous piece's). ``late_meta`` is called when the block ends; its
    keys join ``meta`` in the footer. ``extra``: a channel file's columns
    (`aapd_tools.channels.table_columns`), in every piece.
    """
    columns = COLUMNS + tuple(extra_column(c) for c in extra)
    with pieces_writer(path, columns, validate, meta=meta, force=force,
                       late_meta=late_meta) as put:  # fmt: skip
        yield put

"""``aapd detect`` over recordings, streaming: memory bounded by the swarm.

`stream_files` is the streamed form of `aapd_tools.workflows.detect.detect_files` (which
calls it for the paper's model without ``--annotate``). Each input is read in time
chunks (`aapd_tools.telemetry_chunks`: a telemetry Parquet file as it is, a bag ingested
one robot at a time, `aapd_tools.ingest.core.IngestRun`, straight into the chunks:
docs/decisions.md, "Streaming bags"), detected chunk by chunk
(`aapd_tools.model.stream`) and written in pieces of whole robots (up to `FLUSH_ROWS`
rows), the per-robot summary and the metrics' rows, onsets and earliness profile
gathered per piece and pooled at the end (`aapd_tools.model.metrics.summarise` works on
any concatenation). The file, its metadata (the run's warnings included, stored once the
last piece is written: `aapd_tools.model.timeline.timeline_writer`), the summary and the
metrics are those of the in-memory pass (tests/model/test_stream.py), and memory does not
grow with the duration (docs/decisions.md, "Streaming long recordings").

What the command's own pieces decide (the channels a repertoire serves, the summary rows,
the judgement lines) comes in from `aapd_tools.workflows.detect` as functions, so this
module does not import it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from aapd_tools import telemetry_chunks
from aapd_tools.errors import ModelError, TelemetryError
from aapd_tools.ingest.core import IngestRun, table_of
from aapd_tools.ingest.load import is_telemetry_file
from aapd_tools.ingest.topic_map import TopicMap
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import concat_timelines
from aapd_tools.model.metrics import MetricsConfig, compute_metrics, has_ground_truth, summarise
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.stream import stream_detection
from aapd_tools.model.timeline import timeline_writer
from aapd_tools.pointers import parquet_error
from aapd_tools.telemetry import read_meta
from aapd_tools.telemetry_chunks import TelemetryChunks
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S
from aapd_tools.vocab import Scope
from aapd_tools.warnlog import LEGACY_KEYS, META_KEY, WarningLog, from_meta
from aapd_tools.workflows.inputs import Progress, load_config, run_names

__all__ = ["FLUSH_ROWS", "Hooks", "Streamed", "read_input_meta", "stream_files"]

#: Streamed timeline rows gathered (whole robots) before they are written and summarised:
#: fewer, larger pieces cost less per row (~30 MB in memory; an 8-h robot is 345,600).
FLUSH_ROWS = 300_000


class Hooks(NamedTuple):
    """The command's pieces `stream_files` calls (`aapd_tools.workflows.detect`).

    Attributes:
        describe: the detections file's metadata from the inputs' and the first config
            (`detections_meta`).
        channels: the channels to run (called per input, its warnings logged there).
        summary: `summary_rows` of a piece of the timeline.
        judge: the "too little to judge" lines of the summary rows, given the config and
            per run the seconds the recording spans.
    """

    describe: Callable[[list[dict[str, str]], ModelConfig], dict[str, str]]
    channels: Callable[[], tuple[str, ...]]
    summary: Callable[[pd.DataFrame], list[dict[str, Any]]]
    judge: Callable[[list[dict[str, Any]], ModelConfig, dict[str, float]], list[str]]


class Streamed(NamedTuple):
    """What `stream_files` wrote: the first input's config, the file's metadata (without
    the warnings), the summary rows, the pooled metrics (None without ground truth), the
    rows written."""

    config: ModelConfig
    meta: dict[str, str]
    robots: list[dict[str, Any]]
    summary: dict[str, dict[str, Any]] | None
    n_rows: int


def read_input_meta(path: Path) -> dict[str, str]:
    """The ``aapd.*`` metadata of a telemetry Parquet input.

    Raises:
        TelemetryError: not a readable Parquet file.
    """
    try:
        return read_meta(path)
    except (OSError, ValueError) as err:  # pyarrow's errors are both
        msg = parquet_error(path, err)
        raise TelemetryError(msg) from err


class _Input(NamedTuple):
    """One input, opened: its path, metadata, and for a bag its ingest (read)."""

    path: Path
    meta: dict[str, str]
    run: IngestRun | None


def _open(path: Path, topic_map: TopicMap | None, stack: ExitStack) -> _Input:
    """A telemetry Parquet file's metadata, or a bag read once (its decoded columns
    spilled until its robots are built; `stack` removes them)."""
    if not path.exists():
        msg = f"{path}: no such file or folder"
        raise ModelError(msg)
    if is_telemetry_file(path):
        return _Input(path, read_input_meta(path), None)
    run = stack.enter_context(IngestRun([path], topic_map, spill=True))
    meta = {k: v for k, v in run.read().items() if k not in (META_KEY, *LEGACY_KEYS)}
    return _Input(path, meta, run)


@contextmanager
def _chunks(item: _Input, positions: bool) -> Iterator[tuple[TelemetryChunks, list[str]]]:
    """The input in time chunks and its stored (ingest) warnings."""
    size = telemetry_chunks.CHUNK_SAMPLES
    if item.run is None:
        with TelemetryChunks.open(item.path, chunk_samples=size, positions=positions) as src:
            yield src, from_meta(item.meta)
        return
    pieces = (table_of([f]) for f in item.run.frames())
    with TelemetryChunks.from_tables(
        pieces, item.path, item.meta, chunk_samples=size, positions=positions
    ) as src:
        report = item.run.finish()[1]
        item.run.close()  # the decoded columns are spilled into the chunks now
        yield src, from_meta({META_KEY: json.dumps(report.warnings)})


def stream_files(
    inputs: Sequence[Path], out: Path, config: Path | None, rep: Repertoire | None,
    log: WarningLog, hooks: Hooks, *, force: bool = False, progress: Progress | None = None,
    topic_map: TopicMap | None = None,
) -> Streamed:  # fmt: skip
    """Detect ``inputs`` into ``out``, streaming (module docstring).

    Args:
        inputs: telemetry Parquet files or bags (each one recording); each file's stem
            names its run. Every bag is read once before the first detection (its
            metadata joins the detections file's); its columns wait on disk.
        out: the detections Parquet file.
        config: model parameters (TOML).
        rep: the learned repertoire (None: order 0).
        log: collects the inputs' stored warnings, the model's and the judgement lines
            (with several inputs each input's lines start with its run name); they
            join the file's metadata once everything is written.
        hooks: the command's pieces (`Hooks`).
        force: replace an existing ``out``.
        progress: wraps the iteration over the inputs.
        topic_map: the topic map for bags.

    Raises:
        AapdError: an input cannot be read or run (a model error names its run).
    """
    with ExitStack() as stack:
        names = run_names(inputs)
        opened = [_open(p, topic_map, stack) for p in inputs]
        return _stream(opened, names, out, config, rep, log, hooks, force, progress)


def _stream(
    opened: list[_Input], names: list[str], out: Path, config: Path | None,
    rep: Repertoire | None, log: WarningLog, hooks: Hooks, force: bool,
    progress: Progress | None,
) -> Streamed:  # fmt: skip
    inputs = [o.path for o in opened]
    pairs = list(zip(opened, names, strict=True))
    metas = [o.meta for o in opened]
    configs = [load_config(config, m) for m in metas]
    meta = hooks.describe(metas, configs[0])
    tally = _Tally(hooks.summary)
    spans: dict[str, float] = {}
    many = len(inputs) > 1
    items: Any = list(zip(pairs, metas, configs, strict=True))
    if progress is not None:
        items = progress(items, len(inputs))

    def late() -> dict[str, str]:
        log.extend(hooks.judge(tally.sorted_robots(), configs[0], spans))
        return log.meta()

    with timeline_writer(out, meta=meta, force=force, late_meta=late) as put:
        for (item, run), _m, cfg in items:
            prefix = run if many else ""
            positions = cfg.suppression_scope != Scope.all
            with _chunks(item, positions) as (src, stored):
                log.extend(stored, prefix=prefix)
                with log.capture(prefix=prefix):
                    chans = hooks.channels()
                    write = _Pieces(put, tally)
                    try:
                        stream_detection(src, write, cfg, rep, chans, run,
                                         rows_per_write=FLUSH_ROWS)  # fmt: skip
                    except ModelError as err:
                        raise ModelError(f"{run}: {err}") from None
                    write.flush()
                    spans[run] = (
                        (src.t_last - src.t_first) / NS_PER_S + SAMPLE_PERIOD_S
                        if src.n_rows
                        else 0.0
                    )
    return Streamed(configs[0], meta, tally.sorted_robots(), tally.summary(), tally.n_rows)


class _Pieces:
    """``write`` for `stream_detection`: robots gathered up to `FLUSH_ROWS` rows, then
    written and tallied."""

    def __init__(self, put: Callable[[pd.DataFrame], None], tally: _Tally) -> None:
        self.put, self.tally = put, tally
        self.pieces: list[pd.DataFrame] = []
        self.n = 0

    def __call__(self, df: pd.DataFrame) -> None:
        self.pieces.append(df)
        self.n += len(df)
        if self.n >= FLUSH_ROWS:
            self.flush()

    def flush(self) -> None:
        if self.pieces:
            df = concat_timelines(self.pieces)
            self.pieces, self.n = [], 0
            self.put(df)
            self.tally.add(df)


class _Tally:
    """`summary_rows` and the pooled metrics of a timeline seen one piece at a time."""

    def __init__(self, summary: Callable[[pd.DataFrame], list[dict[str, Any]]]) -> None:
        self._summary = summary
        self.robots: list[dict[str, Any]] = []
        self.rows: list[pd.DataFrame] = []
        self.onsets: list[pd.DataFrame] = []
        self.limits: list[pd.DataFrame] = []
        self.truth = False
        self.n_rows = 0
        self.config: MetricsConfig | None = None

    def add(self, df: pd.DataFrame) -> None:
        self.n_rows += len(df)
        self.robots.extend(self._summary(df))
        self.truth = self.truth or has_ground_truth(df)
        m = compute_metrics(df, summary=False)  # summarised once, pooled (`summary`)
        self.rows.append(m.rows)
        self.onsets.append(m.onsets)
        self.limits.append(m.limit)
        self.config = m.config

    def sorted_robots(self) -> list[dict[str, Any]]:
        """The summary rows in the whole timeline's order (run, robot, channel)."""
        return sorted(self.robots, key=lambda r: (r["run"], r["robot"], r["channel"]))

    def summary(self) -> dict[str, dict[str, Any]] | None:
        """`summarise` of the pooled pieces, the earliness limit included (None without
        ground truth)."""
        if not self.truth or self.config is None:
            return None
        rows = pd.concat(self.rows, ignore_index=True)
        onsets = pd.concat(self.onsets, ignore_index=True)
        limits = [p for p in self.limits if len(p)]
        limit = pd.concat(limits, ignore_index=True) if limits else self.limits[0]
        return summarise(rows, onsets, self.config, limit)

"""A command's recordings: read bags or telemetry Parquet, name the runs, pick the config.

Every input is read through `aapd_tools.ingest.load.load_input` (a telemetry Parquet
file, or a bag ingested on the fly with the command's topic map: every command that
reads recordings takes the same input options, `aapd_tools.cli.options`), and its
warnings come with it (`InputRun.warnings`). The file stem names the run, so the inputs of one
command must have different stems. The model config comes from ``--config`` (or the
defaults); a recording whose ``aapd.scenario`` says ``"algorithm": "LPF"`` runs with the
LPF moving-robots rule unless the config file sets ``lpf`` itself.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import pandas as pd

from aapd_tools.channels import ChannelSpec
from aapd_tools.errors import ModelError
from aapd_tools.ingest.load import load_input
from aapd_tools.model.config import ModelConfig
from aapd_tools.vocab import Algorithm
from aapd_tools.warnlog import from_meta

if TYPE_CHECKING:
    from aapd_tools.ingest import TopicMap

__all__ = [
    "InputRun",
    "Progress",
    "is_lpf",
    "iter_runs",
    "load_config",
    "read_input",
    "read_run",
    "run_names",
]

#: Wraps the iteration over inputs (e.g. a progress bar): ``(items, total) -> items``.
Progress = Callable[[Iterable[Any], int], Iterable[Any]]


class InputRun(NamedTuple):
    """One input, read: its run name, telemetry table, model config, metadata, warnings."""

    run: str
    table: pd.DataFrame
    config: ModelConfig
    meta: dict[str, str]
    warnings: list[str]


def read_input(
    path: Path, topic_map: TopicMap | None = None, channels: Sequence[ChannelSpec] = ()
) -> tuple[pd.DataFrame, dict[str, str]]:
    """A telemetry table from a bag (through ingest, with ``topic_map``) or a telemetry
    Parquet file.

    Raises:
        ModelError: ``path`` does not exist.
        IngestError, TelemetryError: it cannot be read.
    """
    if not path.exists():
        msg = f"{path}: no such file or folder"
        raise ModelError(msg)
    return load_input(path, topic_map=topic_map, channels=channels)


def load_config(path: Path | None, meta: dict[str, str] | None = None) -> ModelConfig:
    """The model config from ``path`` (or defaults); LPF mode from the input's scenario."""
    config = ModelConfig.from_toml(path) if path is not None else ModelConfig()
    explicit = False
    if path is not None:
        explicit = "lpf" in tomllib.loads(path.read_text(encoding="utf-8"))
    if not explicit and meta and is_lpf(meta):
        config = ModelConfig.from_dict({**config.to_dict(), "lpf": True})
    return config


def is_lpf(meta: dict[str, str]) -> bool:
    """Whether a recording's ``aapd.scenario`` metadata names the LPF algorithm."""
    try:
        sc = json.loads(meta.get("aapd.scenario", "") or "{}")
    except json.JSONDecodeError:
        return False
    params = sc.get("params", sc) if isinstance(sc, dict) else {}
    algorithm = str(params.get("algorithm", "")).upper() if isinstance(params, dict) else ""
    return algorithm == Algorithm.LPF


def run_names(inputs: Sequence[Path]) -> list[str]:
    """The run name of each input: a file's stem, a folder's name.

    Raises:
        ModelError: two inputs share a name.
    """
    runs = [p.stem if p.is_file() else p.name for p in inputs]
    if len(set(runs)) != len(runs):
        msg = "inputs must have different names (the file stem names the run)"
        raise ModelError(msg)
    return runs


def iter_runs(
    inputs: Sequence[Path],
    config_path: Path | None,
    *,
    topic_map: TopicMap | None = None,
    progress: Progress | None = None,
    channels: Sequence[ChannelSpec] = (),
) -> Iterator[InputRun]:
    """Read the inputs one at a time, each just before the caller runs it.

    A folder of separate recordings is one run per recording
    (`aapd_tools.workflows.recordings.split_folders`). The run names are checked
    (`run_names`) before the first input is read.
    """
    from aapd_tools.workflows.recordings import split_folders

    inputs = split_folders(inputs)
    pairs: Iterable[Any] = zip(inputs, run_names(inputs), strict=True)
    if progress is not None:
        pairs = progress(pairs, len(inputs))
    for path, run in pairs:
        yield read_run(path, run, config_path, topic_map, channels)


def read_run(
    path: Path, run: str, config_path: Path | None, topic_map: TopicMap | None = None,
    channels: Sequence[ChannelSpec] = (),
) -> InputRun:  # fmt: skip
    """One input read as the run ``run`` (`iter_runs`' step; a many-input worker's read);
    a channel file's ``channels`` join the table and the config."""
    table, meta = read_input(path, topic_map, channels)
    config = load_config(config_path, meta)
    if channels:
        config = dataclasses.replace(config, channels=tuple(channels))
    return InputRun(run, table, config, meta, from_meta(meta))

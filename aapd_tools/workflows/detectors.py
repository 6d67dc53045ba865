"""Choosing, fitting and describing a detector for ``aapd detect`` and ``aapd fit``.

`resolve_detector` turns the command's options into a ready detector: a model file
(``--model``, `aapd_tools.model.detectors.store`), or ``--detector NAME`` fitted on
``--train`` recordings (each a bag, a telemetry Parquet file or a folder of them), or
an unfitted detector that needs no training (`zscore`, AAPD at order 0; AAPD with
``--repertoire`` as before). A detector that needs training and gets none is refused
in one line. Training recordings are read as every input is (the command's topic map,
their warnings into the command's `aapd_tools.warnlog.WarningLog`). `fit_files` is
``aapd fit``: every output checked first, fit on recordings, write a model file.
`detector_meta` is what every detections file records: the detector, its parameters
and its training inputs with their fingerprint. `parse_settings` reads ``--set
KEY=VALUE`` items into the params mapping `make_detector` validates.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from aapd_tools.atomic import check_outputs
from aapd_tools.channels import ChannelSpec, load_channels
from aapd_tools.errors import ConfigError, ModelError
from aapd_tools.ingest import load_topic_map
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detectors import AapdDetector, TrainingRun, make_detector
from aapd_tools.model.detectors.store import load_detector, save_detector
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.vocab import DetectorName
from aapd_tools.warnlog import WarningLog
from aapd_tools.workflows.inputs import Progress, iter_runs, load_config
from aapd_tools.workflows.recordings import expand_recordings

if TYPE_CHECKING:
    from aapd_tools.ingest import TopicMap

__all__ = [
    "FitResult",
    "detector_meta",
    "expand_inputs",
    "fit_files",
    "parse_settings",
    "resolve_detector",
    "training_runs",
]


def expand_inputs(paths: Sequence[Path]) -> list[Path]:
    """Recordings named by ``paths`` (files, folders, glob patterns), as every
    many-input command expands them (`aapd_tools.workflows.recordings.expand_recordings`).

    Raises:
        ModelError: a path names nothing, a folder holds no recording, or two recordings
            share a run name.
    """
    return [r.path for r in expand_recordings(paths)]


def training_runs(
    paths: Sequence[Path], config: Path | None, *, topic_map: TopicMap | None = None,
    log: WarningLog | None = None, progress: Progress | None = None,
    channels: Sequence[ChannelSpec] = (),
) -> list[TrainingRun]:  # fmt: skip
    """Read training recordings (names must differ, as for any command's inputs); their
    reading warnings, each naming its run, go into ``log``; ``channels`` (a channel
    file's) add their columns to the tables."""
    out = []
    for r in iter_runs(paths, config, topic_map=topic_map, progress=progress,
                       channels=channels):  # fmt: skip
        if log is not None:
            log.extend(r.warnings, prefix=r.run)
        out.append(TrainingRun(r.run, r.table))
    return out


def _value(text: str) -> Any:
    """A ``--set`` value: JSON (number, true/false, list) if it parses, else the string;
    a comma-separated list (``0.9,0.99``) is a list of such values."""
    try:
        return json.loads(text)
    except ValueError:
        if "," in text:
            return [_value(t.strip()) for t in text.split(",")]
        return text


def parse_settings(items: Sequence[str]) -> dict[str, Any]:
    """``KEY=VALUE`` items (``--set``, repeatable) -> a params mapping for `make_detector`,
    which refuses unknown keys and bad values.

    Raises:
        ConfigError: an item is not KEY=VALUE, or a key is given twice.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key or not text.strip():
            msg = f"--set {item!r}: expected KEY=VALUE (e.g. --set max_iter=50)"
            raise ConfigError(msg)
        if key in out:
            msg = f"--set {key} given twice"
            raise ConfigError(msg)
        out[key] = _value(text.strip())
    return out


def _config_of(config: Path | None) -> ModelConfig:
    return load_config(config)


def resolve_detector(
    detector: str = DetectorName.aapd.value,
    *,
    train: Sequence[Path] = (),
    model: Path | None = None,
    repertoire: Repertoire | None = None,
    config: Path | None = None,
    params: dict[str, Any] | None = None,
    topic_map: TopicMap | None = None,
    log: WarningLog | None = None,
    progress: Progress | None = None,
    channels: Sequence[ChannelSpec] = (),
) -> tuple[Any, list[str]]:
    """The detector the options ask for, fitted when they say so (module docstring).

    ``topic_map`` reads the training bags; ``log`` collects the training's warnings
    (reading and fitting); ``channels`` (a channel file's) join AAPD's config, so its Y
    is built for them too (the peers read motor and sensor only).

    Returns:
        The detector and the training inputs it was fitted on (paths as strings).

    Raises:
        ModelError, ConfigError: conflicting options, a detector that needs training
            without any, an unreadable model file or training input.
    """
    if model is not None:
        if train:
            msg = "give --model or --train, not both"
            raise ModelError(msg)
        if params:
            msg = "--set sets the parameters of a detector to fit; a --model file is fitted"
            raise ModelError(msg)
        det = load_detector(model)
        if detector not in (DetectorName.aapd.value, det.name):
            msg = f"--detector {detector} does not match the model file's ({det.name})"
            raise ModelError(msg)
        return det, list(det.training_.get("inputs", []))
    det = make_detector(detector, params, _config_of(config))
    if channels and isinstance(det, AapdDetector):
        det.config = dataclasses.replace(det.config, channels=tuple(channels))
    if repertoire is not None:
        if not isinstance(det, AapdDetector):
            msg = "--repertoire is AAPD's learned Y; it goes with --detector aapd"
            raise ModelError(msg)
        if train:
            msg = "give --repertoire or --train, not both"
            raise ModelError(msg)
        det.repertoire_ = repertoire
        return det, []
    if not train:
        explicit = "threshold" in (params or {})
        if det.needs_training or (not isinstance(det, AapdDetector) and not explicit):
            # an untrained peer's threshold is set at no false-positive budget (zscore's
            # 3.5 flags every robot 10-12 % of the time): only a threshold given by hand
            msg = f"the {detector} detector needs training: give --train TRAIN or --model MODEL"
            if not det.needs_training:
                msg += " (or its threshold, --set threshold=X)"
            raise ModelError(msg)
        if not isinstance(det, AapdDetector):
            det.threshold_given = explicit
        return det, []
    paths = expand_inputs(train)
    log = log if log is not None else WarningLog()
    with log.capture():
        det.fit(training_runs(paths, config, topic_map=topic_map, log=log, progress=progress,
                              channels=channels))  # fmt: skip
    inputs = [str(p) for p in paths]
    det.training_ = {**det.training_, "inputs": inputs}
    return det, inputs


def detector_meta(det: Any) -> dict[str, str]:
    """Detections metadata naming the detector, its parameters and its training."""
    desc = det.describe()
    return {
        "aapd.detector": det.name,
        "aapd.detector_params": json.dumps(desc, sort_keys=True, default=str),
        "aapd.training": json.dumps(det.training_, sort_keys=True) if det.training_ else "",
    }


class FitResult(NamedTuple):
    """What `fit_files` wrote: the model file, the detector, its description, warnings."""

    out: Path
    detector: Any
    describe: dict[str, Any]
    runs: int
    warnings: list[str]


def fit_files(
    inputs: Sequence[Path],
    out: Path,
    *,
    detector: str,
    config: Path | None = None,
    params: dict[str, Any] | None = None,
    topic_map: Path | None = None,
    force: bool = False,
    log: WarningLog | None = None,
    progress: Progress | None = None,
    channels: Path | None = None,
) -> FitResult:
    """``aapd fit``: fit a detector on recordings and write its model file.

    The output is checked before any work (`aapd_tools.atomic.check_outputs`: it may
    not be an input); ``topic_map`` reads the training bags; ``log`` collects every
    warning (a new one when None).

    Raises:
        AapdError: the output is refused, an input cannot be read, the fit fails.
    """
    check_outputs({"--out": out}, inputs=[*inputs, config, topic_map, channels], force=force)
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    specs = load_channels(channels) if channels is not None else ()
    log = log if log is not None else WarningLog()
    det, paths = resolve_detector(detector, train=list(inputs), config=config, params=params,
                                  topic_map=tmap, log=log, progress=progress,
                                  channels=specs)  # fmt: skip
    save_detector(det, out, inputs=paths, force=force)
    return FitResult(out, det, det.describe(), len(paths), log.lines)

"""aapd-tools: find degrading robots in swarm logs with the AAPD model.

The data flows one way: ``sim`` -> bag -> ``ingest`` -> telemetry table -> ``model``
-> detections -> metrics -> report. docs/design.md describes the contracts between stages.

The library surface (`__all__`, README "Library use"), one way to do each thing:

- `load_recording`: a bag (MCAP, rosbag2, ROS 1) or a telemetry Parquet file -> table;
- `simulate`: replicates of a named scenario of the kinematic simulator -> tables;
- `make_detector`: AAPD or a peer by name; every detector is ``fit(runs)`` (when it
  needs training) then ``detect(table)`` -> detections table;
- `train_repertoire`: the learned repertoire Y_(n+1) from order-n runs over tables;
- `evaluate`: Ψ_T, Ψ_F, δ, onsets and F_β of a detections table against ground truth.

Each is a thin function that imports its stage when called, so ``import aapd_tools``
(and ``aapd --help``) loads none of numpy, pandas or numba.
"""

from __future__ import annotations

import sys as _sys

from aapd_tools.version import __version__

if "--multiprocessing-fork" in _sys.orig_argv:
    # a worker process spawned by multiprocessing (a Dask nanny's, for `aapd --executor
    # dask`) imports its parent's main module, the console script, first: from here on it
    # ignores SIGINT, the driver decides (docs/decisions.md, "Interrupts")
    import signal as _signal

    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing (mypy reads it alike)

if TYPE_CHECKING:
    from collections.abc import Iterable, Mapping
    from pathlib import Path

    import pandas as pd

    from aapd_tools.ingest.topic_map import TopicMap
    from aapd_tools.model.config import ModelConfig
    from aapd_tools.model.detectors.base import Detector
    from aapd_tools.model.metrics import Metrics
    from aapd_tools.model.repertoire import Repertoire
    from aapd_tools.sim.result import SimResult


__all__ = [
    "__version__",
    "evaluate",
    "load_recording",
    "make_detector",
    "simulate",
    "train_repertoire",
]


def load_recording(
    path: Path | str, *, topic_map: TopicMap | None = None
) -> tuple[pd.DataFrame, dict[str, str]]:
    """Read one recording: a bag through ingest, or a telemetry Parquet file.

    Args:
        path: an MCAP file, a rosbag2 folder (mcap or db3), a ``.db3`` or ROS 1
            ``.bag`` file, or a telemetry Parquet file written by ``aapd ingest``.
        topic_map: other topic names, fields or robot ids (`aapd_tools.ingest.TopicMap`,
            read with `aapd_tools.ingest.load_topic_map`); bags only.

    Returns:
        (telemetry table on the 6 Hz grid (docs/design.md §3), its ``aapd.*``
        metadata; the warnings of reading are in ``aapd.warnings``).

    Raises:
        IngestError: the bag cannot be read; TelemetryError: a bad Parquet table.

    Examples:
        >>> import pathlib, tempfile
        >>> import aapd_tools
        >>> from aapd_tools.sim import get_writer
        >>> run = aapd_tools.simulate("single-degrading", seed=7, robots=4, duration_s=60)[0]
        >>> bag = get_writer("mcap")(run, pathlib.Path(tempfile.mkdtemp()) / "run.mcap")
        >>> table, meta = aapd_tools.load_recording(bag)
        >>> len(table), sorted(table["robot"].unique())
        (1440, ['tb3_0', 'tb3_1', 'tb3_2', 'tb3_3'])
    """
    from aapd_tools.ingest.load import load_input

    return load_input(path, topic_map=topic_map)


def simulate(
    scenario: str,
    *,
    seed: int = 0,
    replicates: int = 1,
    robots: int | None = None,
    duration_s: float | None = None,
    overrides: Mapping[str, object] | None = None,
) -> list[SimResult]:
    """Simulate replicates of a named scenario (the paper's TurtleBot3 foraging swarm).

    Args:
        scenario: a name of `aapd_tools.vocab.ScenarioName` (``"single-degrading"``,
            ``"training"``, ...; ``aapd simulate --help`` lists them).
        seed: run seed; replicate k draws from ``SeedSequence(seed, spawn_key=(k,))``.
        replicates: number of replicates R ≥ 1.
        robots: swarm size N (default: the scenario's, 10 for most).
        duration_s: simulated seconds (default: the scenario's).
        overrides: scenario fields to set, as ``aapd simulate --set`` takes them.

    Returns:
        One `aapd_tools.sim.SimResult` per replicate: ``.telemetry`` is the telemetry
        table (with ground truth ``d_true``), ``.events`` the event log; write one as
        a bag with `aapd_tools.sim.write_replicate`.

    Raises:
        ScenarioError: unknown scenario or key, invalid values.

    Examples:
        >>> import aapd_tools
        >>> run = aapd_tools.simulate("single-degrading", seed=7, robots=4, duration_s=60)[0]
        >>> run.telemetry["robot"].nunique(), len(run.telemetry)  # 60 s at 6 Hz, 4 robots
        (4, 1440)
    """
    from aapd_tools.sim.runner import simulate as run

    return run(
        scenario,
        seed=seed,
        replicates=replicates,
        robots=robots,
        duration_s=duration_s,
        overrides=overrides,
    )


def make_detector(
    name: str = "aapd",
    params: Mapping[str, object] | None = None,
    *,
    config: ModelConfig | None = None,
    repertoire: Repertoire | Path | str | None = None,
) -> Detector:
    """A detector by name: AAPD (the default) or a peer, all behind one protocol.

    Every detector is used alike: ``fit(runs)`` on training recordings (a list of
    ``(run name, telemetry table)`` pairs; needed when ``needs_training`` is true, and
    for AAPD it learns Y_1), then ``detect(table, run=...)`` -> the detections table
    (`aapd_tools.model.timeline.DETECTION_COLUMNS`), which `evaluate` reads.

    Args:
        name: ``aapd``, ``zscore``, ``iforest``, ``crm`` or ``gbm``
            (`aapd_tools.vocab.DetectorName`).
        params: the detector's parameters (its frozen params dataclass validates them).
        config: the AAPD model's parameters (default: the paper's,
            `aapd_tools.model.config.ModelConfig`).
        repertoire: AAPD only: a learned Y (a `Repertoire`, or the path of one saved by
            ``aapd train-repertoire`` or ``Repertoire.save``): AAPD detects at Y's order.

    Returns:
        The detector, unfitted (or holding ``repertoire``).

    Raises:
        ConfigError: unknown detector, unknown parameter or a bad value, or a repertoire
            given to a detector other than AAPD.

    Examples:
        >>> import aapd_tools
        >>> run = aapd_tools.simulate("single-degrading", seed=7, robots=4, duration_s=120)[0]
        >>> detector = aapd_tools.make_detector("aapd")
        >>> detections = detector.detect(run.telemetry, run="r0")
        >>> sorted(detections["channel"].unique())
        ['motor', 'sensor']
    """
    from aapd_tools.errors import ConfigError
    from aapd_tools.model.detectors import AapdDetector
    from aapd_tools.model.detectors import make_detector as build
    from aapd_tools.model.repertoire import Repertoire

    detector: Detector = build(name, params, config)
    if repertoire is None:
        return detector
    if not isinstance(detector, AapdDetector):
        msg = f"{name}: only the aapd detector takes a repertoire"
        raise ConfigError(msg)
    if not isinstance(repertoire, Repertoire):
        repertoire = Repertoire.load(repertoire)
    return AapdDetector(detector.params, detector.config, repertoire)


def train_repertoire(
    runs: Iterable[tuple[str, pd.DataFrame]],
    *,
    repertoire: Repertoire | None = None,
    config: ModelConfig | None = None,
    d0: float = 0.75,
) -> Repertoire:
    """The learned repertoire Y_(n+1) from order-n runs over training tables.

    The order-n model (with Y_n, or none for order 0) runs over each table and every
    population above F is offered to Y_(n+1), labelled from the ground truth at ``d0``
    (`aapd_tools.model.training`; ``aapd train-repertoire`` on files).

    Args:
        runs: ``(run name, telemetry table)`` pairs, with ground truth ``d_true``.
        repertoire: Y_n for order n ≥ 1 (None: order 0, which learns Y_1).
        config: the model's parameters (default: the paper's).
        d0: a candidate is faulty when its robot's d_true ≤ d0 (paper: 0.75).

    Returns:
        Y_(n+1); ``make_detector("aapd", repertoire=Y)`` detects with it, ``Y.save(path)``
        writes it.

    Raises:
        ModelError: no runs, or no channel runs on them.

    Examples:
        >>> import aapd_tools
        >>> train = aapd_tools.simulate("training", seed=100, robots=4, duration_s=300)
        >>> y1 = aapd_tools.train_repertoire([("t0", train[0].telemetry)])
        >>> y1.order
        1
    """
    from aapd_tools.model.config import ModelConfig
    from aapd_tools.model.training import train_repertoire as train

    cfg = config or ModelConfig()
    return train(((run, table, cfg) for run, table in runs), repertoire=repertoire, d0=d0)


def evaluate(detections: pd.DataFrame, *, d0: float = 0.75, beta: float = 1.0) -> Metrics:
    """Ψ_T, Ψ_F, δ, onset counts, F_β and diagnosis accuracy of a detections table.

    Args:
        detections: what a detector's ``detect`` returned (several runs concatenated
            are pooled).
        d0: a sample is faulty when d_true ≤ d0 (paper: 0.75).
        beta: β of F_β.

    Returns:
        The `aapd_tools.model.metrics.Metrics`: ``rows`` (one per run, robot and
        channel), ``onsets``, ``summary`` (per channel: medians, pooled values, counts);
        ``to_json()`` is ``metrics.json``.

    Raises:
        TelemetryError: not a detections table; ConfigError: bad ``d0`` or ``beta``.

    Examples:
        >>> import aapd_tools
        >>> run = aapd_tools.simulate("single-degrading", seed=7, robots=4, duration_s=120)[0]
        >>> detections = aapd_tools.make_detector().detect(run.telemetry, run="r0")
        >>> metrics = aapd_tools.evaluate(detections)
        >>> sorted(metrics.summary)
        ['motor', 'sensor']
    """
    from aapd_tools.model.metrics import compute_metrics

    return compute_metrics(detections, d0=d0, beta=beta)

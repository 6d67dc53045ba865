"""Training a learned repertoire: order-n passes over telemetry tables -> Y_(n+1).

`gather_candidates` runs the order-n model (with Y_n, or none for order 0) over each
table in turn and keeps every candidate (`aapd_tools.model.detect.run_detection`); the
tables must agree on each channel's paratope dimensions. `TrainingSet.build` admits the
candidates into Y_(n+1) (`aapd_tools.model.repertoire.build_repertoire`);
`train_repertoire` does both. `learn_normal` learns a normal-behaviour repertoire Y_N
instead (`aapd_tools.model.normal`). Reading files is the caller's (`aapd_tools.workflows`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import pandas as pd

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.normal import build_normal, healthy_robots
from aapd_tools.model.repertoire import Candidate, Repertoire, build_repertoire
from aapd_tools.vocab import Channel

__all__ = [
    "TrainingSet",
    "gather_candidates",
    "learn_normal",
    "normal_candidates",
    "train_repertoire",
]

#: The default channels, motor first.
_BOTH = (Channel.motor.value, Channel.sensor.value)


@dataclass(frozen=True)
class TrainingSet:
    """The candidates of order-n runs, ready to build Y_(n+1).

    Attributes:
        candidates: in run order, then time, then robot (the order they are offered).
        channels: the requested channels that ran on the inputs, in requested order.
        dims: per channel that ran, the telemetry columns of its paratope dimensions.
        config: the model config of the first run (its u test builds Y).
        order: n + 1, the order of the Y it builds.
        runs: how many runs were gathered.
    """

    candidates: list[Candidate]
    channels: tuple[str, ...]
    dims: dict[str, tuple[str, ...]]
    config: ModelConfig
    order: int
    runs: int

    def build(
        self,
        *,
        d0: float = 0.75,
        labeller: Callable[[Candidate], str] | None = None,
        exclude_runs: Iterable[str] = (),
    ) -> Repertoire:
        """Y_(n+1) from the candidates (`build_repertoire`; labels from ground truth at
        ``d0`` unless ``labeller`` names them)."""
        return build_repertoire(
            self.candidates,
            order=self.order,
            config=self.config,
            channels=self.channels,
            dims=self.dims,
            d0=d0,
            exclude_runs=exclude_runs,
            labeller=labeller,
        )


def gather_candidates(
    runs: Iterable[tuple[str, pd.DataFrame, ModelConfig]],
    *,
    repertoire: Repertoire | None = None,
    channels: Sequence[str] = _BOTH,
) -> TrainingSet:
    """Run the order-n model over each ``(run, table, config)`` and keep its candidates.

    Args:
        runs: the training runs, consumed one at a time (a generator may read each table
            just before it runs).
        repertoire: Y_n for order n ≥ 1 (None: order 0).
        channels: channels to run.

    Returns:
        The `TrainingSet` (order n + 1).

    Raises:
        ModelError: no runs, a channel's dimensions differ between runs, or what
            `run_detection` refuses.
    """
    channels = tuple(str(c) for c in channels)
    cands: list[Candidate] = []
    configs: list[ModelConfig] = []
    dims: dict[str, tuple[str, ...]] = {}
    for run, table, cfg in runs:
        res = run_detection(table, cfg, repertoire, channels, run)
        for ch, d in res.plan.dims.items():
            if dims.setdefault(ch, d) != d:
                msg = f"{run}: {ch} dimensions {d} differ from the other inputs' {dims[ch]}"
                raise ModelError(msg)
        configs.append(cfg)
        cands.extend(res.candidates)
    if not configs:
        msg = "no training runs"
        raise ModelError(msg)
    order = (repertoire.order if repertoire is not None else 0) + 1
    built = tuple(c for c in channels if c in dims)
    return TrainingSet(cands, built, dims, configs[0], order, len(configs))


def train_repertoire(
    runs: Iterable[tuple[str, pd.DataFrame, ModelConfig]],
    *,
    repertoire: Repertoire | None = None,
    channels: Sequence[str] = _BOTH,
    d0: float = 0.75,
    labeller: Callable[[Candidate], str] | None = None,
) -> Repertoire:
    """Y_(n+1) from order-n runs over tables: `gather_candidates`, then `TrainingSet.build`."""
    found = gather_candidates(runs, repertoire=repertoire, channels=channels)
    return found.build(d0=d0, labeller=labeller)


def normal_candidates(
    runs: Iterable[tuple[str, pd.DataFrame, ModelConfig]],
    *,
    channels: Sequence[str] = _BOTH,
    d0: float = 0.75,
) -> tuple[list[Candidate], dict[str, tuple[str, ...]], ModelConfig, int]:
    """Run each ``(run, table, config)`` at order 0 with F = ``normal_f``; keep the
    candidates of robots healthy throughout (module docstring).

    Returns:
        The candidates (run order, then time, then robot), per channel that ran its
        dimensions, the first run's config, and the number of runs.

    Raises:
        ModelError: no runs, dimensions that differ between runs, or what
            `run_detection` refuses.
    """
    channels = tuple(str(c) for c in channels)
    out: list[Candidate] = []
    dims: dict[str, tuple[str, ...]] = {}
    first: ModelConfig | None = None
    n = 0
    for run, table, cfg in runs:
        first = first or cfg
        f = cfg.F if cfg.normal_f is None else cfg.normal_f  # Y_N learns above normal_f
        learn = dataclasses.replace(cfg, F=f, y_f=None, normal_repertoire="")
        res = run_detection(table, learn, None, channels, run)
        for ch, d in res.plan.dims.items():
            if dims.setdefault(ch, d) != d:
                msg = f"{run}: {ch} dimensions {d} differ from the other inputs' {dims[ch]}"
                raise ModelError(msg)
        healthy = {ch: healthy_robots(table, ch, d0) for ch in res.plan.channels}
        out.extend(c for c in res.candidates if c.robot in healthy.get(c.channel, ()))
        n += 1
    if first is None:
        msg = "no training runs"
        raise ModelError(msg)
    return out, dims, first, n


def learn_normal(
    runs: Iterable[tuple[str, pd.DataFrame, ModelConfig]],
    *,
    channels: Sequence[str] = _BOTH,
    d0: float = 0.75,
) -> Repertoire:
    """Y_N from training runs: `normal_candidates`, then `build_normal`."""
    cands, dims, cfg, _ = normal_candidates(runs, channels=channels, d0=d0)
    chans = tuple(c for c in (str(c) for c in channels) if c in dims)
    return build_normal(cands, config=cfg, channels=chans, dims=dims, d0=d0)

"""The baselines' clock and inputs: AAPD's computation times, 5 s blocks, the swarm at each time.

Every baseline decides when AAPD would compute (docs/design.md §5 "Detectors"): for each
robot and channel at its |W|-th, 2|W|-th, … sample (|W| = 300 samples, the first at
49.8 s), counting only the samples where the robot is present, as the monitor counts.
The decision reads that robot's latest W only, cut into its |W|/l = 10 blocks of l = 30
samples (5 s), the blocks AAPD makes paratopes of (non-overlapping, from the robot's
first sample): no look-ahead. Swarm-relative detectors compare a robot's block j with
the other robots' block j of their own latest W at that grid sample (the robots with a
full W then, as AAPD's suppression term counts them). The deferral of a computation
for want of other robots (`Monitor`'s ``min_others``) is not copied: a baseline without
enough others at a decision scores NaN there and stays clear.

`swarm_windows` does the gridding once per table and channel and yields one
`SwarmWindow` per grid sample where any robot decides; `block_samples` gives every
complete block of every robot (for fitting).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import ChannelPlan, dense_grid
from aapd_tools.model.paratopes import fill_hold, normalise

__all__ = [
    "BlockFeatures",
    "ChannelData",
    "SwarmWindow",
    "block_samples",
    "channel_data",
    "swarm_windows",
]

#: Block features: normalised samples [n_blocks, l, dims] -> [n_blocks, n_features].
BlockFeatures = Callable[[np.ndarray], np.ndarray]


class ChannelData(NamedTuple):
    """One channel of one table on the 6 Hz grid.

    Attributes:
        channel: "motor" or "sensor".
        dims: telemetry columns used (normalised, `aapd_tools.model.paratopes`).
        robots: robot ids (sorted), the column order of the arrays.
        times: [T] grid times (ns).
        present: [T, robot] the robot has a sample at that grid point.
        rows: [T, robot] row of the table there (-1 when absent).
        values: per robot [n_samples, dims] its normalised samples in time order
            (nulls held from the previous sample).
        sample_k: per robot [n_samples] grid index of each of its samples.
        excluded: robots left out of the channel (their columns are null throughout).
    """

    channel: str
    dims: tuple[str, ...]
    robots: tuple[str, ...]
    times: np.ndarray
    present: np.ndarray
    rows: np.ndarray
    values: tuple[np.ndarray, ...]
    sample_k: tuple[np.ndarray, ...]
    excluded: tuple[str, ...]


class SwarmWindow(NamedTuple):
    """The swarm at one grid sample where at least one robot decides.

    Attributes:
        k: grid index (into `ChannelData.times`).
        deciding: [robot] the robot decides here (its sample count is a multiple of |W|).
        full: [robot] the robot has a full W here (it enters swarm statistics).
        feats: [robot, |W|/l, n_features] block features of each robot's latest W
            (NaN where not full).
    """

    k: int
    deciding: np.ndarray
    full: np.ndarray
    feats: np.ndarray


def channel_data(
    table: pd.DataFrame, plan: ChannelPlan, channel: str, config: ModelConfig
) -> ChannelData:
    """Grid one channel of a validated telemetry table (`ChannelPlan` from `plan_channels`)."""
    robots = sorted(str(r) for r in table["robot"].cat.remove_unused_categories().cat.categories)
    times, present, rows = dense_grid(table, robots)
    dims = plan.dims[channel]
    raw = {c: table[c].to_numpy(dtype=np.float64, na_value=np.nan) for c in dims}
    values, sample_k = [], []
    for j in range(len(robots)):
        ks = np.flatnonzero(present[:, j])
        r = rows[ks, j]
        cols = [normalise(c, raw[c][r], config) for c in dims]
        values.append(fill_hold(np.stack(cols, axis=1)) if len(r) else np.zeros((0, len(dims))))
        sample_k.append(ks)
    excluded = plan.excluded.get(channel, ())
    return ChannelData(channel, dims, tuple(robots), times, present, rows, tuple(values),
                       tuple(sample_k), tuple(excluded))  # fmt: skip


def _blocks(values: np.ndarray, l: int) -> np.ndarray:
    """A robot's complete blocks [n_blocks, l, dims] (non-overlapping, from its first sample)."""
    nb = len(values) // l
    return values[: nb * l].reshape(nb, l, values.shape[1])


def block_samples(
    data: ChannelData, features: BlockFeatures, config: ModelConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every complete block of every robot: features [n, F], robot [n], row of its end [n].

    Robots left out of the channel contribute nothing.
    """
    l = config.l
    feats, who, last = [], [], []
    for j, robot in enumerate(data.robots):
        if robot in data.excluded:
            continue
        b = _blocks(data.values[j], l)
        if len(b) == 0:
            continue
        feats.append(features(b))
        who.append(np.full(len(b), j, dtype=np.int64))
        ends = data.sample_k[j][np.arange(1, len(b) + 1) * l - 1]
        last.append(data.rows[ends, j])
    if not feats:
        return np.zeros((0, 0)), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(feats), np.concatenate(who), np.concatenate(last)


def _all_blocks(
    data: ChannelData, features: BlockFeatures, l: int, active: np.ndarray
) -> list[np.ndarray | None]:
    """Per robot the features of its complete blocks, computed in one call for the swarm."""
    parts = [_blocks(v, l) if a else None for v, a in zip(data.values, active, strict=True)]
    have = [p for p in parts if p is not None and len(p)]
    if not have:
        return [None] * len(parts)
    feats = features(np.concatenate(have))
    out: list[np.ndarray | None] = []
    at = 0
    for p in parts:
        if p is None or len(p) == 0:
            out.append(None if p is None else feats[:0])
            continue
        out.append(feats[at : at + len(p)])
        at += len(p)
    return out


def swarm_windows(
    data: ChannelData, features: BlockFeatures, config: ModelConfig
) -> Iterator[SwarmWindow]:
    """One `SwarmWindow` per grid sample where some robot decides (module docstring)."""
    l, w = config.l, config.window_len
    per_w = w // l
    n_r = len(data.robots)
    active = np.array([r not in data.excluded for r in data.robots])
    blocks = _all_blocks(data, features, l, active)
    n_f = next((b.shape[1] for b in blocks if b is not None and b.ndim == 2 and len(b)), 0)
    count = np.cumsum(data.present, axis=0)  # [T, robot] samples so far (inclusive)
    decide = data.present & (count % w == 0) & (count > 0) & active[None, :]
    for k in np.flatnonzero(decide.any(axis=1)):
        n_done = count[k] // l  # complete blocks of each robot at k
        full = active & (count[k] >= w)
        feats = np.full((n_r, per_w, max(n_f, 1)), np.nan)
        for j in np.flatnonzero(full):
            feats[j] = blocks[j][n_done[j] - per_w : n_done[j]]  # type: ignore[index]
        yield SwarmWindow(int(k), decide[k].copy(), full, feats)


def check_dims(dims: Sequence[str], fitted: Sequence[str], channel: str) -> None:
    """Refuse a table whose channel dimensions differ from those a model was fitted on."""
    if tuple(dims) != tuple(fitted):
        msg = (
            f"{channel} channel: the model was fitted on {tuple(fitted)} but this input has "
            f"{tuple(dims)}"
        )
        raise ModelError(msg)


__all__ += ["check_dims"]

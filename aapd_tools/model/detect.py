"""The offline pass: a recorded telemetry table fed through the `Monitor` -> timeline.

`detect` returns the detections table of `aapd_tools.model.timeline` (one row per run,
robot, channel and sample; state held between computations; ground truth copied in).
`run_detection` also returns the candidates for the next order's repertoire (every
population above F, once, with the ground truth at that moment) and the channel plan.

The table is placed on the 6 Hz grid by `aapd_tools.telemetry.grid_index`; robots
missing at a grid sample are absent there (their counters do not advance). Which
channels run is decided from the whole table (`aapd_tools.model.paratopes`): a channel
whose required column is null throughout is skipped with a `ModelWarning` when other
channels can run, and is an error when it was the only one asked for.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import pandas as pd
from pandas.api.types import union_categoricals

from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.custom import (
    channel_columns,
    known,
    learn_scales,
    optional_columns,
    trailing_mean,
)
from aapd_tools.model.monitor import Computation, Monitor
from aapd_tools.model.paratopes import (
    CHANNEL_COLUMNS,
    INPUT_WORDS,
    fill_hold,
)
from aapd_tools.model.repertoire import Candidate, Repertoire
from aapd_tools.model.severity import severity_of
from aapd_tools.model.timeline import DETECTION_COLUMNS, empty_timeline
from aapd_tools.telemetry import SAMPLE_RATE_HZ, grid_index, grid_ns, validate
from aapd_tools.vocab import Channel, Diagnosis, Engine, Scope

__all__ = [
    "ChannelPlan",
    "DetectionResult",
    "concat_timelines",
    "dense_grid",
    "plan_channels",
    "run_detection",
    "timeline_of",
]


class ChannelPlan(NamedTuple):
    """Which channels run on a table, on which dimensions, and why not the others."""

    channels: tuple[str, ...]
    dims: dict[str, tuple[str, ...]]
    excluded: dict[str, tuple[str, ...]]  # channel -> robots left out (column null)
    notes: tuple[str, ...]


class DetectionResult(NamedTuple):
    """What an offline pass produces."""

    timeline: pd.DataFrame
    candidates: list[Candidate]
    plan: ChannelPlan
    computations: list[Computation]


def _col(table: pd.DataFrame, name: str) -> np.ndarray:
    return table[name].to_numpy(dtype=np.float64, na_value=np.nan)


def _words(columns: Sequence[str]) -> str:
    return " and ".join(INPUT_WORDS.get(c, c) for c in columns)


def plan_channels(
    table: pd.DataFrame, channels: Sequence[str], config: ModelConfig | None = None
) -> ChannelPlan:
    """Decide the channels and dimensions that can run on ``table`` (module docstring).

    Raises:
        ModelError: no requested channel can run, or an unknown channel.
    """
    robots = table["robot"].to_numpy(dtype=object)
    names = sorted({str(r) for r in robots})
    has: dict[str, np.ndarray] = {}
    config = config or ModelConfig()
    every = [*CHANNEL_COLUMNS.values(), *(c.columns for c in config.channels)]
    for cols in every:
        for col in cols:
            if col in table.columns:
                ok = pd.Series(np.isfinite(_col(table, col))).groupby(robots).any()
                has[col] = ok.reindex(names, fill_value=False).to_numpy(dtype=bool)
    return plan_from_data(names, has, channels, config)


def plan_from_data(
    robots: Sequence[str], has_data: Mapping[str, np.ndarray], channels: Sequence[str],
    config: ModelConfig | None = None,
) -> ChannelPlan:  # fmt: skip
    """`plan_channels` from per-robot facts: ``has_data[column][robot]`` (any finite value;
    a missing column has none). The streaming pass gathers them in its first read.

    Raises:
        ModelError: no requested channel can run, or an unknown channel.
    """
    config = config or ModelConfig()
    for c in channels:
        if not known(config, c):
            have = ", ".join([*CHANNEL_COLUMNS, *(s.name for s in config.channels)])
            msg = f"unknown channel {c!r} (one of {have})"
            raise ModelError(msg)
    channels = [str(c) for c in channels]  # plain words (a Channel member is one)
    names = np.asarray(robots, dtype=object)
    run, dims, excluded, notes, why = [], {}, {}, [], []
    for ch in channels:
        use, missing = [], []
        for col in channel_columns(config, ch):
            if col in has_data and np.asarray(has_data[col]).any():
                use.append(col)
            else:
                missing.append(col)
        required = [c for c in missing if c not in optional_columns(config, ch)]
        if not use and not required:  # a channel file's channel with no field at all
            required = missing
        if required:
            why.append(f"{ch} channel cannot run: the input has no {_words(required[:1])}")
            continue
        for col in missing:
            notes.append(
                f"{ch} channel runs on {_words(use)} only: the input has no {_words([col])}"
            )
        out: list[str] = []
        for col in use:
            out.extend(str(r) for r in names[~np.asarray(has_data[col], dtype=bool)])
        if out:
            out = sorted(set(out))
            notes.append(f"{ch} channel leaves out {', '.join(out)}: no {_words(use)} for them")
        run.append(ch)
        dims[ch] = tuple(use)
        excluded[ch] = tuple(out)
    if not run:
        msg = "; ".join(why) if why else "no channel to run"
        raise ModelError(msg)
    return ChannelPlan(tuple(run), dims, excluded, tuple(why + notes))


def _dense(table: pd.DataFrame, robots: list[str], k_range: tuple[int, int] | None = None):
    """Place the table on the grid: times [T], present [T, robot], row index [T, robot].

    Without ``k_range``, T counts the grid points where at least one robot has a row,
    not the span from the first to the last: a grid point where every robot is absent
    advances no counter and computes nothing, so leaving it out gives the same
    computations (tests hold both equal), and memory stays bounded by the rows whatever
    the clock (docs/decisions.md, "Clocks"). With ``k_range`` = [k_start, k_stop) (a
    streamed chunk, `aapd_tools.model.stream`) the grid is every point of that range.
    """
    cats = np.asarray(table["robot"].cat.categories, dtype=object)
    remap = np.array([robots.index(str(c)) if str(c) in robots else -1 for c in cats])
    codes = remap[table["robot"].cat.codes.to_numpy()]
    t = table["t_ns"].to_numpy()
    k = grid_index(t)
    if np.any(np.abs(grid_ns(k) - t) > 2_000_000):
        msg = "telemetry is not on the 6 Hz grid (resample it with aapd ingest)"
        raise ModelError(msg)
    # rows are sorted by (robot, t_ns): a repeat is two neighbours on one grid point
    if np.any((codes[1:] == codes[:-1]) & (k[1:] == k[:-1])):
        msg = "telemetry has two samples of one robot on one 6 Hz grid point"
        raise ModelError(msg)
    if k_range is None:
        ks, pos = np.unique(k, return_inverse=True)  # [T] grid points with a row; row -> point
    else:
        ks, pos = np.arange(k_range[0], k_range[1]), k - k_range[0]
    rowidx = np.full((ks.size, len(robots)), -1, dtype=np.int64)
    rowidx[pos.reshape(-1), codes] = np.arange(len(table))
    return grid_ns(ks), rowidx >= 0, rowidx


def dense_grid(table: pd.DataFrame, robots: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The table on the 6 Hz grid: times [T], present [T, robot], row index [T, robot] (-1).

    The same placement the monitor is fed from (AAPD's peers use it too).

    Raises:
        ModelError: the table is off the grid or has two samples of a robot on one point.
    """
    return _dense(table, robots)


def timeline_of(
    table: pd.DataFrame, comps: list[Computation], channels: Sequence[str], run: str
) -> pd.DataFrame:
    """The detections table of ``comps`` over ``table`` (state held between computations);
    ``d_est`` is null (the detectors' peers estimate no severity)."""
    return _timeline(table, comps, channels, run)


def _samples(
    table: pd.DataFrame,
    robots: list[str],
    k_range: tuple[int, int] | None = None,
    carry: dict[str, np.ndarray] | None = None,
    scope: str = Scope.all,
    config: ModelConfig | None = None,
):
    """The monitor's input for the table's grid: times, samples [T, robot], present.

    A missing value (or an absent sample) holds the robot's previous one, and before
    its first the first that comes (`fill_hold`). ``carry`` (column -> [robot]) streams
    that hold across chunks: it enters as the value before the chunk (the previous
    chunk's last, or the recording's first finite value) and is updated in place.
    A local ``scope`` (`ModelConfig.suppression_scope`) adds "x", "y", NaN where absent
    (the monitor holds them, across chunks too).
    """
    times, present, rowidx = _dense(table, robots, k_range)
    safe = np.where(present, rowidx, 0)
    samples = {}
    moving = table["moving"].to_numpy(dtype=bool)
    extra = {c: s for s in (config.channels if config else ()) for c in s.columns}
    for col in ("v", "omega", "power", "gamma", *extra):
        if col not in table:
            continue
        vals = _col(table, col)[safe] if len(table) else np.zeros(safe.shape)  # [T, robot]
        vals[~present] = np.nan
        if col in extra and extra[col].when == "moving":  # only moving samples count
            counted = moving[safe] & present
            counted[:, ~counted.any(axis=0)] = present[:, ~counted.any(axis=0)]  # never moves
            vals[~counted] = np.nan
        if col in extra and extra[col].window > 0:
            vals = trailing_mean(vals, round(extra[col].window * SAMPLE_RATE_HZ))
        if carry is None:
            samples[col] = fill_hold(vals)
        else:
            filled = fill_hold(np.concatenate([carry[col][None, :], vals]))
            carry[col] = filled[-1].copy()
            samples[col] = filled[1:]
    samples["moving"] = (moving[safe] if len(table) else safe > 0) & present
    if scope != Scope.all:  # a local scope needs the positions (the monitor holds them)
        for col in ("x", "y"):
            vals = _col(table, col)[safe] if len(table) else np.zeros(safe.shape)
            vals[~present] = np.nan
            samples[col] = vals
    return times, samples, present


def run_detection(
    table: pd.DataFrame,
    config: ModelConfig | None = None,
    repertoire: Repertoire | None = None,
    channels: Sequence[str] = (Channel.motor.value, Channel.sensor.value),
    run: str = "run",
    *,
    engine: str = Engine.numba,
    candidates: bool = True,
) -> DetectionResult:
    """Run the AAPD monitor over a recorded telemetry table.

    Args:
        table: a telemetry table (`aapd_tools.telemetry` contract).
        config: model parameters (default: the paper's).
        repertoire: learned Y for an order ≥ 1 run (None: order 0).
        channels: channels to run ("motor", "sensor").
        run: recording id written in the ``run`` column.
        engine: "numba" (default) or "numpy" (reference).
        candidates: also list the candidates (False: an empty list, for a caller that
            only wants the timeline).

    Returns:
        The timeline, the candidates for Y_(order+1), the channel plan and the raw
        computations.

    Raises:
        ModelError: fewer than 2 robots, no channel can run, a repertoire that does not fit.
        TelemetryError: the table breaks the telemetry contract.
    """
    config = config or ModelConfig()
    validate(table)
    if len(table) == 0:
        msg = "telemetry table is empty"
        raise ModelError(msg)
    plan = plan_channels(table, channels, config)
    for note in plan.notes:
        warnings.warn(note, ModelWarning, stacklevel=2)
    robots = sorted(str(r) for r in table["robot"].cat.remove_unused_categories().cat.categories)
    times, samples, present = _samples(table, robots, scope=config.suppression_scope,
                                       config=config)  # fmt: skip
    config, learnt = learn_scales(config, samples, present)
    for note in learnt:
        warnings.warn(note, ModelWarning, stacklevel=2)
    monitor = Monitor(
        robots, config=config, repertoire=repertoire, channels=plan.channels,
        dims=plan.dims, engine=engine,
    )  # fmt: skip
    for ch, out in plan.excluded.items():
        for r in out:
            monitor.exclude(r, ch)
    comps = monitor.feed(times, samples, present)
    d_est = severity_of(comps, monitor.robots, times, samples, present, config)
    timeline = _timeline(table, comps, plan.channels, run, d_est)
    cands = _candidates(table, comps, run) if candidates else []
    return DetectionResult(timeline, cands, plan, comps)


#: Diagnosis words in sorted order (the codes of the timeline's categories).
_DIAG_NAMES: tuple[str, ...] = tuple(sorted(d.value for d in Diagnosis))
_DIAG = {name: i for i, name in enumerate(_DIAG_NAMES)}


def _truth(table: pd.DataFrame) -> dict[str, np.ndarray]:
    return {c: _col(table, c) for c in ("d_l", "d_r", "d_s")}


def _candidates(table: pd.DataFrame, comps: list[Computation], run: str) -> list[Candidate]:
    robots = table["robot"].to_numpy(dtype=object)
    t = table["t_ns"].to_numpy()
    key = pd.MultiIndex.from_arrays([robots, t])
    where = pd.Series(np.arange(len(table)), index=key)
    truth = _truth(table)
    seen: set[tuple[str, str, int]] = set()
    out = []
    for comp in sorted(comps, key=lambda c: (c.t_ns, c.robot, c.channel)):
        row = int(where[(comp.robot, comp.t_ns)])
        for a in comp.above:
            ident = (comp.robot, comp.channel, a.population_id)
            if ident in seen:
                continue
            seen.add(ident)
            out.append(
                Candidate(
                    run,
                    comp.robot,
                    comp.channel,
                    comp.t_ns,
                    a.population_id,
                    a.x,
                    a.paratope,
                    truth["d_l"][row],
                    truth["d_r"][row],
                    truth["d_s"][row],
                )
            )
    return out


def _timeline(
    table: pd.DataFrame,
    comps: list[Computation],
    channels: Sequence[str],
    run: str,
    d_est: dict[tuple[str, str, int], float] | None = None,
) -> pd.DataFrame:
    """Expand computations to one row per robot, channel and sample (state held)."""
    names = sorted(str(r) for r in table["robot"].cat.remove_unused_categories().cat.categories)
    parts = timeline_parts(table, comps, channels, names, d_est=d_est)
    return assemble_timeline(parts, run, names, channels)


def timeline_parts(
    table: pd.DataFrame,
    comps: list[Computation],
    channels: Sequence[str],
    names: Sequence[str],
    held: dict[tuple[str, str], Computation] | None = None,
    d_est: dict[tuple[str, str, int], float] | None = None,
) -> dict[str, list[np.ndarray]]:
    """The timeline's columns for ``table``'s rows, per robot and channel (code arrays).

    ``held`` (robot, channel) -> the latest computation before the table (streaming:
    its state holds into the table's first rows); updated in place. ``d_est``
    (robot, channel, t_ns) -> the severity estimate of a detected computation
    (`aapd_tools.model.severity.severity_of`; the held one's too).
    """
    robots_col = table["robot"].to_numpy(dtype=object)
    t_all = table["t_ns"].to_numpy()
    truth = _truth(table)
    names = list(names)
    chan_cats = sorted(channels)
    bounds = np.flatnonzero(np.r_[True, robots_col[1:] != robots_col[:-1], True])
    by_key: dict[tuple[str, str], list[Computation]] = {}
    for comp in comps:
        by_key.setdefault((comp.robot, comp.channel), []).append(comp)
    parts: dict[str, list[np.ndarray]] = {c.name: [] for c in DETECTION_COLUMNS}
    parts["_diag"] = []
    for lo, hi in itertools.pairwise(bounds) if len(table) else ():
        robot = str(robots_col[lo])
        t = t_all[lo:hi]
        n = hi - lo
        for ch in channels:
            new = by_key.get((robot, ch), [])
            rows = np.searchsorted(t, np.array([c.t_ns for c in new], dtype=np.int64))
            prev = held.get((robot, ch)) if held is not None else None
            cs = new if prev is None else [prev, *new]
            at = rows if prev is None else np.r_[-1, rows]
            if held is not None and new:
                held[(robot, ch)] = new[-1]
            last = np.searchsorted(at, np.arange(n), side="right") - 1  # [n] comp idx
            has = last >= 0
            li = np.where(has, last, 0)

            def held_col(values, default, dtype, li=li, has=has, n=n):
                arr = np.asarray(values, dtype=dtype)
                if arr.size == 0:
                    return np.full(n, default, dtype=dtype)
                return np.where(has, arr[li], default).astype(dtype)

            computed = np.zeros(n, dtype=bool)
            computed[rows] = True
            onset = np.zeros(n, dtype=bool)
            onset[rows] = [c.onset for c in new]
            parts["computed"].append(computed)
            parts["onset"].append(onset)
            parts["detected"].append(held_col([c.detected for c in cs], False, bool))
            parts["n_populations"].append(held_col([c.n_populations for c in cs], 0, np.int64))
            parts["population_id"].append(held_col([c.population_id for c in cs], -1, np.int64))
            parts["x"].append(held_col([c.x for c in cs], np.nan, np.float64))
            est = [(d_est or {}).get((robot, ch, c.t_ns), np.nan) for c in cs]
            parts["d_est"].append(held_col(est, np.nan, np.float64))
            dg = np.array(
                [-1 if c.diagnosis is None else _DIAG.get(c.diagnosis, -1) for c in cs] + [-1],
                dtype=np.int32,
            )
            parts["_diag"].append(np.where(has, dg[li], -1))
            parts["t_ns"].append(t)
            parts["robot"].append(np.full(n, names.index(robot), dtype=np.int32))
            parts["channel"].append(np.full(n, chan_cats.index(ch), dtype=np.int32))
            dl, dr, ds = truth["d_l"][lo:hi], truth["d_r"][lo:hi], truth["d_s"][lo:hi]
            sev = np.fmin(dl, dr) if ch == Channel.motor else ds
            if ch == Channel.motor:
                sev = np.where(np.isnan(dl) | np.isnan(dr), np.nan, sev)
            if ch not in (Channel.motor, Channel.sensor):  # a channel file's: its truth
                gt = f"gt.{ch}"
                sev = _col(table, gt)[lo:hi] if gt in table else np.full(n, np.nan)
            parts["d_true"].append(sev)
            parts["d_l"].append(dl)
            parts["d_r"].append(dr)
            parts["d_s"].append(ds)
    return parts


def assemble_timeline(
    parts: dict[str, list[np.ndarray]], run: str, names: Sequence[str], channels: Sequence[str]
) -> pd.DataFrame:
    """The detections table of `timeline_parts` (sorted by robot, channel, t_ns)."""
    if not parts["t_ns"]:
        return empty_timeline()
    n_all = sum(len(a) for a in parts["t_ns"])
    chan_cats = sorted(channels)

    def cat(codes, cats):
        return pd.Categorical.from_codes(codes, categories=pd.Index(cats, dtype=object))

    robot = np.concatenate(parts["robot"])
    channel = np.concatenate(parts["channel"])
    t_ns = np.concatenate(parts["t_ns"]).astype(np.int64)
    # sorted by (robot, channel, t_ns), stably: the order sort_values(kind="stable") gives
    # on these codes, without building the table twice
    order = np.lexsort((t_ns, channel, robot))

    def col(name, dtype):
        return np.concatenate(parts[name])[order].astype(dtype)

    diag = np.concatenate(parts["_diag"])[order]
    used = sorted({int(c) for c in np.unique(diag) if c >= 0})
    remap = np.full(len(_DIAG_NAMES) + 1, -1, dtype=np.int32)
    remap[used] = np.arange(len(used))
    data = {
        "run": cat(np.zeros(n_all, dtype=np.int32), [run]),
        "robot": cat(robot[order], list(names)),
        "channel": cat(channel[order], chan_cats),
        "t_ns": t_ns[order],
    }
    for c in ("computed", "detected", "onset"):
        data[c] = col(c, bool)
    for c in ("n_populations", "population_id"):
        data[c] = col(c, np.int64)
    data["x"] = col("x", np.float64)
    data["d_est"] = col("d_est", np.float64)
    data["diagnosis"] = cat(remap[diag], [_DIAG_NAMES[i] for i in used])
    for c in ("d_true", "d_l", "d_r", "d_s"):
        data[c] = col(c, np.float64)
    return pd.DataFrame({c.name: data[c.name] for c in DETECTION_COLUMNS}, copy=False)


def concat_timelines(frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """Concatenate detections tables, keeping categorical columns categorical."""
    frames = [f for f in frames if len(f)]
    if not frames:
        return empty_timeline()
    data = {}
    for col in DETECTION_COLUMNS:
        if col.kind == "category":
            u = union_categoricals([f[col.name].array for f in frames], sort_categories=True)
            cats = pd.Index(np.asarray(u.categories, dtype=object), dtype=object)
            data[col.name] = pd.Categorical.from_codes(u.codes, categories=cats)
        else:  # a table without an optional column (another detector's) gives nulls
            data[col.name] = np.concatenate(
                [f[col.name].to_numpy() if col.name in f else np.full(len(f), np.nan)
                 for f in frames]
            )  # fmt: skip
    return pd.DataFrame(data, copy=False)

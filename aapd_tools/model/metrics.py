"""Detection quality metrics from a detections timeline: Ψ_T, Ψ_F, δ, onsets, F_β.

The definitions are docs/design.md §6's.

Everything is counted on the timeline's 6 Hz grid: one row is one sample of 1/6 s, so
"time" is a number of samples (reported in seconds, samples / 6). Per (run, robot,
channel) group of the timeline (`aapd_tools.model.timeline`):

- counted(t): from the group's first ``computed`` row on (the model sees nothing earlier;
  ``count_from=0`` counts every row of the run);
- faulty(t): ``d_true`` ≤ d0, where d_true is min(d_l, d_r) for the motor channel and
  d_s for the sensor channel (the paper's Ψ_T definition, "one or more d ≤ 0.75");
  healthy(t): ``d_true`` > d0. A sample whose d_true is null (no ground truth) is
  neither faulty nor healthy and enters no ratio (a choice: the paper always knows d);
- Ψ_T = time(detected ∧ faulty) / time(faulty);  Ψ_F = time(detected ∧ healthy) /
  time(healthy); undefined (NaN, ``None`` in JSON) when the denominator is 0;
- δ = d_true at each detection onset (``onset`` rows: rising edges of ``detected``);
  an onset is a true positive (TP) when faulty at that sample, a false positive (FP)
  when healthy; an onset without ground truth is neither (a choice);
- F_β = (1 + β²)PR / (β²P + R) from time-pooled TP = detected ∧ faulty, FP = detected ∧
  healthy, FN = ¬detected ∧ faulty, computed as the equivalent
  (1 + β²)TP / ((1 + β²)TP + β²FN + FP). So a detector that never fires on a robot that
  is faulty at some time scores F_β = 0 (as scikit-learn's ``zero_division=0``); F_β is
  undefined when TP + FP + FN = 0 (nothing faulty, nothing detected: nothing to score).

Too little to judge (docs/design.md §6): a row whose block has fewer than
``min_computations`` computations of Eq. (2) (`MetricsConfig`, default 3; a choice, the
paper's runs have 18) is *not judged*: ``judged`` is False, the report and ``aapd
detect`` say so instead of showing a clean result, and 0 computations means the model
never ran there (docs/decisions.md, "Too little to judge"). Its Ψ and δ are still
computed from what there is, so the medians do not move.

Diagnosis (§Diagnosis; docs/design.md §5) is judged on motor onsets only (the sensor channel
has no sub-classes; its "diagnosis" is innate): the true category at the onset sample
is "both" (d_l ≤ d0 and d_r ≤ d0), "left" (d_l ≤ d0 < d_r), "right" (d_r ≤ d0 < d_l) or
"false-positive" (both > d0); a detection is *diagnosed* when its ``diagnosis`` is one
of those four labels (not null, "undiagnosed" or "sensor"), and *correct* when the label
equals the true category. ``accuracy`` is correct / diagnosed over all diagnosed
onsets; ``accuracy_without_fp`` leaves out the diagnosed onsets whose true category is
"false-positive" (the paper's Fig. 9B: 79 % with, ~87 % without FP detections).

Summaries (`summarise`): medians and interquartile ranges over rows, as the paper's
boxplots: Ψ_T over the rows where it is defined (the robots that were faulty at some
time, i.e. the degrading robots: the paper's Table 2 reading); Ψ_F over all rows where
it is defined (every robot that was healthy at some time); ``psi_f_degrading`` is Ψ_F
over the rows where Ψ_T is defined too, for a like-for-like look at Table 2. δ medians
are over onsets (every onset one value, pooled over robots and runs). Pooled Ψ_T, Ψ_F and
F_β are time-pooled (sums of times over all rows, then the ratio); the quality floors use
those.

The earliness limit (``psi_t_limit``, ``psi_t_limit_curve``; `earliness_limit` for any
detector's table) is `aapd_tools.model.earliness`'s, over the rows of the Ψ_T median.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from aapd_tools.errors import ConfigError
from aapd_tools.model._numbers import DIAGNOSIS_CATEGORIES, jsonable, rows_json
from aapd_tools.model._numbers import diagnosis_summary as _diagnosis_summary
from aapd_tools.model._numbers import fbeta as _fbeta
from aapd_tools.model._numbers import ratio as _ratio
from aapd_tools.model._numbers import stats as _stats
from aapd_tools.model.diagnosis import true_category
from aapd_tools.model.earliness import LIMIT_KEYS, add_limit, empty_profile, limit_profile
from aapd_tools.model.latency import comparison_summary, floats, fp_per_robot_hour, latency_per_row
from aapd_tools.model.timeline import CHANNELS, validate_timeline
from aapd_tools.units import NS_PER_S, SAMPLE_RATE_HZ
from aapd_tools.vocab import Channel, CountFrom

__all__ = [
    "DIAGNOSIS_CATEGORIES",
    "FIRST_COMPUTATION",
    "MIN_COMPUTATIONS",
    "ONSET_COLUMNS",
    "ROW_COLUMNS",
    "Metrics",
    "MetricsConfig",
    "compute_metrics",
    "earliness_limit",
    "has_ground_truth",
    "jsonable",
    "rows_json",
    "summarise",
    "true_category",
]

#: Fewer computations than this per robot × channel: "not judged" (`MetricsConfig`).
MIN_COMPUTATIONS = 3

#: ``count_from`` value: count time from each robot/channel's first computation.
FIRST_COMPUTATION = CountFrom.first_computation.value

#: Columns of `Metrics.rows`, one row per (run, robot, channel).
ROW_COLUMNS = (
    "run",
    "robot",
    "channel",
    "time_s",  # counted time
    "time_faulty_s",
    "time_healthy_s",
    "time_tp_s",  # detected ∧ faulty
    "time_fp_s",  # detected ∧ healthy
    "time_fn_s",  # ¬detected ∧ faulty
    "psi_t",
    "psi_f",
    "fbeta",
    "onsets",
    "tp_onsets",
    "fp_onsets",
    "first_onset_s",  # time of the first counted onset since recording start
    "delta_first",  # d_true at the first onset
    "min_d_true",  # lowest d_true over the counted time
    "latency_s",  # first TP sample − first faulty sample (aapd_tools.model.latency)
    "fp_per_robot_hour",  # FP onsets per healthy robot-hour
    "diagnosed",
    "correct",
    "computations",  # computations of Eq. (2) in the block
    "judged",  # computations ≥ min_computations
)

#: Columns of `Metrics.onsets`, one row per counted detection onset.
ONSET_COLUMNS = (
    "run",
    "robot",
    "channel",
    "t_ns",
    "t_s",
    "delta",  # d_true at the onset
    "d_l",
    "d_r",
    "d_s",
    "tp",
    "fp",
    "x",
    "diagnosis",
    "true_category",
    "diagnosed",
    "correct",
)


@dataclass(frozen=True)
class MetricsConfig:
    """Parameters of the metrics (docs/design.md §6).

    Attributes:
        d0: degradation threshold: faulty when d_true ≤ d0 (paper: 0.75).
        beta: β of F_β (> 0; 1 weighs precision and recall equally).
        count_from: ``"first-computation"`` (count each robot/channel from its first
            computation, the default) or ``0`` (count the whole run).
        min_computations: a robot × channel with fewer computations of Eq. (2) is "not
            judged" (default 3, a choice: docs/decisions.md, "Too little to judge").
    """

    d0: float = 0.75
    beta: float = 1.0
    count_from: str | int = FIRST_COMPUTATION
    min_computations: int = MIN_COMPUTATIONS

    def __post_init__(self) -> None:
        n = self.min_computations
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            msg = f"min_computations must be an integer ≥ 1, got {n!r}"
            raise ConfigError(msg)
        if not isinstance(self.d0, int | float) or not (0.0 <= float(self.d0) <= 1.0):
            msg = f"d0 must be a number in [0, 1], got {self.d0!r}"
            raise ConfigError(msg)
        if not isinstance(self.beta, int | float) or not math.isfinite(self.beta) or self.beta <= 0:
            msg = f"beta must be a finite number > 0, got {self.beta!r}"
            raise ConfigError(msg)
        count_from = self.count_from
        if isinstance(count_from, str) and count_from.strip() == "0":
            count_from = 0
        if count_from not in (FIRST_COMPUTATION, 0) or isinstance(count_from, bool):
            msg = f"count_from must be {FIRST_COMPUTATION!r} or 0, got {self.count_from!r}"
            raise ConfigError(msg)
        object.__setattr__(self, "count_from", count_from)
        object.__setattr__(self, "d0", float(self.d0))
        object.__setattr__(self, "beta", float(self.beta))


@dataclass(frozen=True)
class Metrics:
    """What `compute_metrics` found.

    Attributes:
        rows: one row per (run, robot, channel), columns `ROW_COLUMNS`, sorted.
        onsets: one row per counted detection onset, columns `ONSET_COLUMNS`.
        config: the parameters used.
        ground_truth: whether any sample had ground truth (d_true not null).
        summary: per channel present in the timeline, the `summarise` dict.
        limit: the earliness-limit profile (`aapd_tools.model.earliness.PROFILE_COLUMNS`).
    """

    rows: pd.DataFrame
    onsets: pd.DataFrame
    config: MetricsConfig
    ground_truth: bool
    summary: dict[str, dict[str, Any]] = field(default_factory=dict)
    limit: pd.DataFrame = field(default_factory=empty_profile)

    def to_json(self) -> dict[str, Any]:
        """The metrics as a JSON-able dict (``metrics.json``, docs/design.md §9).

        Shape: ``{"d0", "beta", "count_from", "ground_truth", "summary": {<channel>:
        {...}}, "robots": [one dict per ROW_COLUMNS row]}``; NaN becomes ``None``.
        """
        return {
            "d0": self.config.d0,
            "beta": self.config.beta,
            "count_from": self.config.count_from,
            "min_computations": self.config.min_computations,
            "ground_truth": self.ground_truth,
            "summary": jsonable(self.summary),
            "robots": rows_json(self.rows),
        }


def has_ground_truth(timeline: pd.DataFrame) -> bool:
    """Whether any row of a detections timeline has a non-null ``d_true``."""
    return bool(timeline["d_true"].notna().any())


def _codes(s: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    cat = s.cat
    return cat.codes.to_numpy().astype(np.int64), np.asarray(cat.categories, dtype=object)


def compute_metrics(
    timeline: pd.DataFrame,
    *,
    d0: float = 0.75,
    beta: float = 1.0,
    count_from: str | int = FIRST_COMPUTATION,
    min_computations: int = MIN_COMPUTATIONS,
    summary: bool = True,
) -> Metrics:
    """Ψ_T, Ψ_F, δ, onset counts, F_β and diagnosis accuracy of a detections timeline.

    Vectorised: one pass of numpy reductions over contiguous (run, robot, channel) blocks
    (the table is sorted first if the blocks are not contiguous and time-ordered).

    Args:
        timeline: a detections table (`aapd_tools.model.timeline.DETECTION_COLUMNS`).
        d0: faulty when d_true ≤ d0.
        beta: β of F_β.
        count_from: ``"first-computation"`` or ``0`` (see `MetricsConfig`).
        min_computations: fewer computations per row: not judged (`MetricsConfig`).
        summary: False leaves ``summary`` empty (a caller pooling pieces of a timeline
            summarises the pooled rows itself).

    Returns:
        The `Metrics` (rows, onsets, summary per channel).

    Raises:
        TelemetryError: the table is not a detections timeline.
        ConfigError: a bad ``d0``, ``beta`` or ``count_from``.
    """
    cfg = MetricsConfig(d0=d0, beta=beta, count_from=count_from, min_computations=min_computations)
    validate_timeline(timeline)
    if len(timeline) == 0:
        rows = pd.DataFrame({c: [] for c in ROW_COLUMNS})
        onsets = pd.DataFrame({c: [] for c in ONSET_COLUMNS})
        return Metrics(rows, onsets, cfg, False, {})
    b = _Blocks.of(timeline)
    sev = b.col("d_true")
    faulty = sev <= cfg.d0  # NaN -> False
    healthy = sev > cfg.d0
    counted = _counted(b, cfg)
    idx = np.flatnonzero(b.col("onset", "bool") & counted)  # [k] counted onsets
    # (onsets only happen at computations, so by default every onset is counted)
    onsets = _onsets(b, idx, sev, faulty, healthy, cfg.d0)
    rows = _rows(b, counted, faulty, healthy, sev, onsets, idx, cfg)
    onsets = onsets.drop(columns=["_block"])
    onsets = onsets.sort_values(["run", "robot", "channel", "t_ns"], ignore_index=True)
    gt = bool(np.isfinite(sev).any())
    limit = _limit(b, counted, faulty, sev)
    pooled = summarise(rows, onsets, cfg, limit) if summary else {}
    return Metrics(rows, onsets, cfg, gt, pooled, limit)


def _limit(b: _Blocks, counted: np.ndarray, faulty: np.ndarray, sev: np.ndarray) -> pd.DataFrame:
    """The earliness-limit profile of the blocks (`aapd_tools.model.earliness`)."""
    s = b.starts
    names = (b.run_names[b.run_c[s]], b.rob_names[b.rob_c[s]], b.ch_names[b.ch_c[s]])
    return limit_profile(names, b.g, s, b.col("computed", "bool"), counted, faulty, sev)


class _Blocks(NamedTuple):
    """A timeline cut into contiguous, time-ordered (run, robot, channel) blocks."""

    timeline: pd.DataFrame
    order: np.ndarray | None  # row permutation that sorts the blocks, None when sorted
    t: np.ndarray  # [n] t_ns, in block order
    run_c: np.ndarray  # [n] codes, in block order
    rob_c: np.ndarray
    ch_c: np.ndarray
    run_names: np.ndarray  # category names of the codes
    rob_names: np.ndarray
    ch_names: np.ndarray
    starts: np.ndarray  # [g] first row of each block
    g: np.ndarray  # [n] block index of each row

    @classmethod
    def of(cls, timeline: pd.DataFrame) -> _Blocks:
        run_c, run_names = _codes(timeline["run"])
        rob_c, rob_names = _codes(timeline["robot"])
        ch_c, ch_names = _codes(timeline["channel"])
        t = timeline["t_ns"].to_numpy()
        # one int64 key per (run, robot, channel) block
        key = (run_c * len(rob_names) + rob_c) * len(ch_names) + ch_c  # [n]
        order = _block_order(key, t)
        if order is not None:
            key, t, run_c, rob_c, ch_c = (a[order] for a in (key, t, run_c, rob_c, ch_c))
        change = key[1:] != key[:-1]
        starts = np.flatnonzero(np.r_[True, change])  # [g]
        g = np.cumsum(np.r_[False, change])  # [n]
        return cls(timeline, order, t, run_c, rob_c, ch_c, run_names, rob_names, ch_names,
                   starts, g)  # fmt: skip

    def col(self, name: str, kind: str = "float") -> np.ndarray:
        """Column ``name`` in block order (float with NaN for nulls, or as stored)."""
        s = self.timeline[name]
        a = s.to_numpy(dtype=float, na_value=np.nan) if kind == "float" else s.to_numpy()
        return a if self.order is None else a[self.order]

    def per_block(self, mask: np.ndarray) -> np.ndarray:
        """Samples of each block where ``mask`` holds, as float [g]."""
        return np.add.reduceat(mask, self.starts, dtype=np.int64).astype(float)


def _counted(b: _Blocks, cfg: MetricsConfig) -> np.ndarray:
    """[n] bool: the rows that count (from each block's first computation, or all)."""
    if cfg.count_from == 0:
        return np.ones(len(b.t), dtype=bool)
    computed = b.col("computed", "bool")  # [n]
    c = np.cumsum(computed, dtype=np.int64)  # [n]
    base = c[b.starts] - computed[b.starts]  # [g] computations before each block
    return (c - base[b.g]) > 0


def _onsets(
    b: _Blocks,
    idx: np.ndarray,
    sev: np.ndarray,
    faulty: np.ndarray,
    healthy: np.ndarray,
    d0: float,
) -> pd.DataFrame:
    """The counted onsets (rows ``idx``), `ONSET_COLUMNS` plus their block (``_block``)."""
    og = b.g[idx]  # [k] block of each onset
    o_ch = b.ch_names[b.ch_c[idx]]
    is_motor = o_ch == Channel.motor.value
    d_l, d_r, d_s = (b.col(name)[idx] for name in ("d_l", "d_r", "d_s"))
    truth = true_category(d_l, d_r, d0)
    truth[~is_motor] = None
    diag = _labels(b.timeline["diagnosis"], idx, b.order)
    diagnosed = is_motor & np.isin(diag, DIAGNOSIS_CATEGORIES) & (truth != None)  # noqa: E711
    blk_run, blk_rob = b.run_c[b.starts], b.rob_c[b.starts]  # [g]
    return pd.DataFrame(
        {
            "run": b.run_names[blk_run[og]],
            "robot": b.rob_names[blk_rob[og]],
            "channel": o_ch,
            "t_ns": b.t[idx],
            "t_s": b.t[idx] / NS_PER_S,
            "delta": sev[idx],
            "d_l": d_l,
            "d_r": d_r,
            "d_s": d_s,
            "tp": faulty[idx],
            "fp": healthy[idx],
            "x": b.col("x")[idx],
            "diagnosis": diag,
            "true_category": truth,
            "diagnosed": diagnosed,
            "correct": diagnosed & (diag == truth),
            "_block": og,
        }
    )


def _rows(
    b: _Blocks,
    counted: np.ndarray,
    faulty: np.ndarray,
    healthy: np.ndarray,
    sev: np.ndarray,
    onsets: pd.DataFrame,
    idx: np.ndarray,
    cfg: MetricsConfig,
) -> pd.DataFrame:
    """One row per block, `ROW_COLUMNS`, sorted by (run, robot, channel)."""
    beta = cfg.beta
    comps = b.per_block(b.col("computed", "bool")).astype(np.int64)  # [g]
    detected = b.col("detected", "bool")
    n_faulty = b.per_block(counted & faulty)
    n_healthy = b.per_block(counted & healthy)
    n_tp = b.per_block(counted & detected & faulty)
    n_fp = b.per_block(counted & detected & healthy)
    n_fn = n_faulty - n_tp
    ng = len(b.starts)
    og = onsets["_block"].to_numpy()
    first_k = np.unique(og, return_index=True)[1] if len(og) else np.array([], dtype=int)
    first_onset_s = np.full(ng, np.nan)
    delta_first = np.full(ng, np.nan)
    first_onset_s[og[first_k]] = b.t[idx[first_k]] / NS_PER_S
    delta_first[og[first_k]] = sev[idx][first_k]

    def count(mask: np.ndarray) -> np.ndarray:
        return np.bincount(og[mask], minlength=ng).astype(np.int64)

    hz = float(SAMPLE_RATE_HZ)
    rows = pd.DataFrame(
        {
            "run": b.run_names[b.run_c[b.starts]],
            "robot": b.rob_names[b.rob_c[b.starts]],
            "channel": b.ch_names[b.ch_c[b.starts]],
            "time_s": b.per_block(counted) / hz,
            "time_faulty_s": n_faulty / hz,
            "time_healthy_s": n_healthy / hz,
            "time_tp_s": n_tp / hz,
            "time_fp_s": n_fp / hz,
            "time_fn_s": n_fn / hz,
            "psi_t": _ratio(n_tp, n_faulty),
            "psi_f": _ratio(n_fp, n_healthy),
            "fbeta": _fbeta(n_tp, n_fp, n_fn, beta),
            "onsets": np.bincount(og, minlength=ng).astype(np.int64),
            "tp_onsets": count(onsets["tp"].to_numpy()),
            "fp_onsets": count(onsets["fp"].to_numpy()),
            "first_onset_s": first_onset_s,
            "delta_first": delta_first,
            "min_d_true": np.fmin.reduceat(np.where(counted, sev, np.nan), b.starts),
            "latency_s": latency_per_row(
                b.t, b.starts, counted & faulty, counted & detected & faulty
            ),
            "fp_per_robot_hour": fp_per_robot_hour(count(onsets["fp"].to_numpy()), n_healthy / hz),
            "diagnosed": count(onsets["diagnosed"].to_numpy()),
            "correct": count(onsets["correct"].to_numpy()),
            "computations": comps,
            "judged": comps >= cfg.min_computations,
        }
    )
    return rows.sort_values(["run", "robot", "channel"], kind="stable", ignore_index=True)


def _block_order(key: np.ndarray, t: np.ndarray) -> np.ndarray | None:
    """None when blocks are contiguous and time-ordered, else the sorting permutation."""
    change = key[1:] != key[:-1]
    heads = key[np.r_[True, change]]
    if len(np.unique(heads)) == len(heads) and not np.any(~change & (t[1:] <= t[:-1])):
        return None
    return np.lexsort((t, key))


def _labels(s: pd.Series, idx: np.ndarray, order: np.ndarray | None) -> np.ndarray:
    codes, names = _codes(s)
    if order is not None:
        codes = codes[order]
    c = codes[idx]
    out = np.full(len(c), None, dtype=object)
    ok = c >= 0
    out[ok] = names[c[ok]]
    return out


def summarise(
    rows: pd.DataFrame,
    onsets: pd.DataFrame,
    config: MetricsConfig | None = None,
    limit: pd.DataFrame | None = None,
) -> dict[str, dict[str, Any]]:
    """Medians, IQRs, pooled values, counts and diagnosis accuracy per channel.

    Works on any subset or concatenation of `Metrics.rows` / `Metrics.onsets` (the
    report groups them by scenario and model order). Which rows enter each median is in
    the module docstring.

    Args:
        rows: rows with `ROW_COLUMNS`.
        onsets: onsets with `ONSET_COLUMNS`.
        config: for β (pooled F_β) and to echo d0; defaults to `MetricsConfig()`.
        limit: the earliness-limit profile of the same rows (`Metrics.limit`, tagged
            like ``rows``); None leaves ``psi_t_limit`` and its curve undefined.

    Returns:
        ``{channel: {...}}`` for each channel present in ``rows``, keys: ``psi_t``,
        ``psi_f``, ``psi_f_degrading``, ``delta_tp``, ``delta_all`` (medians), ``iqr``
        (``{name: [q25, q75]}``), ``n`` (``{name: values entering}``), ``tp_onsets``,
        ``fp_onsets``, ``onsets``, ``robots``/``runs`` (row and run counts),
        ``not_judged`` (rows with too few computations to judge),
        ``pooled`` (``psi_t``, ``psi_f``, ``fbeta``, ``precision``, ``recall`` and
        the times in s), ``fbeta`` (pooled) and ``fbeta_median`` (over rows),
        ``diagnosis`` (counts, ``accuracy``, ``accuracy_without_fp``, ``categories``),
        ``psi_t_limit`` and ``psi_t_limit_curve`` (`aapd_tools.model.earliness`).
    """
    cfg = config or MetricsConfig()
    out: dict[str, dict[str, Any]] = {}
    ch_rows = rows["channel"].astype(object).to_numpy()
    ch_ons = onsets["channel"].astype(object).to_numpy()
    others = sorted({str(c) for c in ch_rows} - set(CHANNELS))  # a channel file's
    for ch in (*CHANNELS, *others):
        r = rows[ch_rows == ch]
        if len(r) == 0:
            continue
        o = onsets[ch_ons == ch]
        psi_t = r["psi_t"].to_numpy(dtype=float)
        psi_f = r["psi_f"].to_numpy(dtype=float)
        stats = {
            "psi_t": _stats(psi_t),
            "psi_f": _stats(psi_f),
            "psi_f_degrading": _stats(psi_f[np.isfinite(psi_t)]),
            "delta_tp": _stats(o["delta"].to_numpy(dtype=float)[o["tp"].to_numpy(dtype=bool)]),
            "delta_all": _stats(o["delta"].to_numpy(dtype=float)),
            "fbeta": _stats(r["fbeta"].to_numpy(dtype=float)),
            "latency_s": _stats(floats(r, "latency_s")),
        }
        tp, fp, fn = (float(r[f"time_{k}_s"].sum()) for k in ("tp", "fp", "fn"))
        faulty = float(r["time_faulty_s"].sum())
        healthy = float(r["time_healthy_s"].sum())
        fbeta = float(_fbeta(np.array([tp]), np.array([fp]), np.array([fn]), cfg.beta)[0])
        summary: dict[str, Any] = {k: v[0] for k, v in stats.items() if k != "fbeta"}
        summary.update(
            {
                "iqr": {k: v[1] for k, v in stats.items()},
                "n": {k: v[2] for k, v in stats.items()},
                "tp_onsets": int(o["tp"].sum()),
                "fp_onsets": int(o["fp"].sum()),
                "onsets": len(o),
                "robots": len(r),
                "runs": int(r["run"].nunique()),
                "not_judged": int((~r["judged"].to_numpy(dtype=bool)).sum()),
                "fbeta": fbeta,
                "fbeta_median": stats["fbeta"][0],
                "pooled": {
                    "psi_t": tp / faulty if faulty > 0 else math.nan,
                    "psi_f": fp / healthy if healthy > 0 else math.nan,
                    "fbeta": fbeta,
                    "precision": tp / (tp + fp) if tp + fp > 0 else math.nan,
                    "recall": tp / (tp + fn) if tp + fn > 0 else math.nan,
                    "time_s": float(r["time_s"].sum()),
                    "time_faulty_s": faulty,
                    "time_healthy_s": healthy,
                    "time_tp_s": tp,
                    "time_fp_s": fp,
                    "time_fn_s": fn,
                },
                **comparison_summary(r, o),
                "diagnosis": _diagnosis_summary(o),
                "d0": cfg.d0,
                "beta": cfg.beta,
            }
        )
        add_limit(summary, r, None if limit is None else limit[limit["channel"] == ch])
        out[ch] = summary
    return out


def earliness_limit(detections: pd.DataFrame, config: MetricsConfig | None = None) -> dict:
    """Per channel of any detector's detections table: its median Ψ_T and δ_TP, the ideal
    detector's median Ψ_T at that δ_TP (``psi_t_limit``) and ``psi_t_limit_curve``
    (`aapd_tools.model.earliness`; NaN where undefined). Raises TelemetryError."""
    c = config or MetricsConfig()
    m = compute_metrics(detections, d0=c.d0, beta=c.beta, count_from=c.count_from)
    keys = ("psi_t", "delta_tp", *LIMIT_KEYS)
    return {ch: {k: s[k] for k in keys} for ch, s in m.summary.items()}

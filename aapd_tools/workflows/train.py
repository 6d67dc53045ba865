"""``aapd train-repertoire``'s job: recordings run at order n -> a Y_(n+1) file.

`train_files` refuses an existing output before any work, runs the inputs at the order
of ``start`` (Y_n; order 0 without one) and builds Y_(n+1) from every population that
exceeded F (`aapd_tools.model.training`). Labels come from the ground truth, or from a
maintenance log where there is none (`aapd_tools.model.diagnosis`). With ``normal`` it
writes a normal-behaviour repertoire Y_N instead (`aapd_tools.model.normal`: the
populations above ``normal_f`` on robots healthy through each run; ground truth needed).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from aapd_tools.atomic import check_outputs
from aapd_tools.channels import load_channels
from aapd_tools.errors import EmptyResultError, ModelError
from aapd_tools.ingest import load_topic_map
from aapd_tools.model.diagnosis import log_labeller, read_maintenance_log
from aapd_tools.model.normal import build_normal
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.training import gather_candidates, normal_candidates
from aapd_tools.units import SAMPLE_PERIOD_S
from aapd_tools.vocab import ChannelChoice, ChannelSelection
from aapd_tools.warnlog import WarningLog
from aapd_tools.workflows.detect import span_s
from aapd_tools.workflows.inputs import InputRun, Progress, iter_runs

__all__ = ["TrainResult", "train_files"]


class TrainResult(NamedTuple):
    """What `train_files` wrote.

    Attributes:
        out: the repertoire file.
        order: n + 1, the order of the Y written (0 for a Y_N).
        repertoire: that Y.
        channels: the channels it was built for (those that ran on the inputs).
        sizes: ŷ per channel.
        labels: per channel, how many ŷ carry each label.
        candidates: candidates offered to Y.
        runs: recordings read.
        warnings: every warning of the run (reading the inputs, the model), once each.
    """

    out: Path
    order: int
    repertoire: Repertoire
    channels: tuple[str, ...]
    sizes: dict[str, int]
    labels: dict[str, dict[str, int]]
    candidates: int
    runs: int
    warnings: list[str]


def train_files(
    inputs: Sequence[Path],
    out: Path,
    *,
    start: Path | None = None,
    channel: ChannelChoice = ChannelSelection.both,
    config: Path | None = None,
    d0: float = 0.75,
    maintenance_log: Path | None = None,
    topic_map: Path | None = None,
    force: bool = False,
    log: WarningLog | None = None,
    progress: Progress | None = None,
    normal: bool = False,
    channels: Path | None = None,
) -> TrainResult:
    """Build Y_(n+1) from recordings and write it (module docstring).

    Args:
        inputs: training recordings (bags or telemetry Parquet).
        out: the repertoire Parquet file.
        start: Y_n to run the inputs at order n (None: order 0).
        channel: channels to build Y for.
        config: model parameters (TOML).
        d0: ground-truth threshold of the labels.
        maintenance_log: CSV of repairs labelling ŷ where there is no ground truth.
        topic_map: the topic map (TOML) for bags with other topic names.
        force: replace an existing output.
        log: collects every warning; a new one when None.
        progress: wraps the iteration over the inputs.
        normal: learn a normal-behaviour repertoire Y_N (order 0 runs; no ``start`` or
            ``maintenance_log``: healthy robots are known from the ground truth).
        channels: a channel file (`aapd_tools.channels`): Y is built for its channels too
            (``channel`` both) or for those named. Their ŷ carry no motor/sensor label;
            give the file's ``scale`` so every run's paratopes share one axis (a learnt
            scale is each run's own).

    Raises:
        AapdError: the output exists, an input, ``start`` or the log cannot be used.
    """
    given = [*inputs, start, maintenance_log, config, topic_map, channels]
    check_outputs({"--out": out}, inputs=given, force=force)
    if normal and (start is not None or maintenance_log is not None):
        msg = "--normal learns at order 0 from the ground truth: no --from or --maintenance-log"
        raise ModelError(msg)
    tmap = load_topic_map(topic_map) if topic_map is not None else None
    prev = Repertoire.load(start) if start is not None else None
    repairs = read_maintenance_log(maintenance_log) if maintenance_log is not None else None
    specs = load_channels(channels) if channels is not None else ()
    names = tuple(str(c) for c in channel.channels)
    if channel is ChannelSelection.both:
        names = tuple(dict.fromkeys([*names, *(s.name for s in specs)]))
    if prev is not None:
        missing = [c for c in names if c not in prev.channels]
        if missing:
            msg = f"--from repertoire holds no {missing[0]} channel; use --channel"
            raise ModelError(msg)
    log = log if log is not None else WarningLog()
    many = len(inputs) > 1

    seen: list[_Facts] = []

    def runs(items: Iterator[InputRun]) -> Iterator[tuple[str, Any, Any]]:
        for r in items:
            log.extend(r.warnings, prefix=r.run if many else "")
            seen.append(_facts(r))
            yield r.run, r.table, r.config

    with log.capture():
        items = iter_runs(inputs, config, topic_map=tmap, progress=progress, channels=specs)
        if normal:
            cands, dims, cfg, _ = normal_candidates(runs(items), channels=names, d0=d0)
            built = tuple(c for c in names if c in dims)
            rep = build_normal(cands, config=cfg, channels=built, dims=dims, d0=d0)
            order, n_cands = 0, len(cands)
        else:
            found = gather_candidates(runs(items), repertoire=prev, channels=names)
            labeller = log_labeller(repairs) if repairs is not None else None
            rep, built = found.build(d0=d0, labeller=labeller), found.channels
            order, n_cands = found.order, len(found.candidates)
    sizes = {c: rep.size(c) for c in built}
    if not any(sizes.values()):
        raise EmptyResultError(_empty_reason(seen, d0, repairs is not None, normal))
    for c in built:
        if not sizes[c]:
            log.add(f"{c}: no paratopes (no {c} population exceeded "
                    f"{'normal_f' if normal else 'F'}): this channel of the repertoire is "
                    "empty, so detection at its order is order 0 there")  # fmt: skip
    rep.save(out, force=force)
    labels = {c: rep.info[c]["label"].value_counts().to_dict() for c in built}
    return TrainResult(
        out, order, rep, built, sizes, labels, n_cands, len(inputs), log.lines
    )  # fmt: skip


class _Facts(NamedTuple):
    """What a training run held, to say why it gave no paratope."""

    span_s: float
    window_s: float
    truth: bool
    min_d: float


def _facts(r: InputRun) -> _Facts:
    d = r.table[["d_l", "d_r", "d_s"]].to_numpy(dtype=np.float64)
    finite = d[np.isfinite(d)]
    return _Facts(span_s(r.table), r.config.window_len * SAMPLE_PERIOD_S, bool(finite.size),
                  float(finite.min()) if finite.size else float("nan"))  # fmt: skip


def _empty_reason(facts: Sequence[_Facts], d0: float, logged: bool, normal: bool) -> str:
    """Why the runs gave no paratope at all, in one line (nothing is written)."""
    n = len(facts)
    head = f"no paratopes learned from {n} run{'s' if n != 1 else ''}, nothing written: "
    longest = max((f.span_s for f in facts), default=0.0)
    window = facts[0].window_s if facts else 0.0
    if longest < window:
        return head + (
            f"every recording is too short (the longest spans {longest:.1f} s; the model's "
            f"first computation needs {window:.0f} s)"
        )
    if normal:
        return head + "no healthy robot's population exceeded normal_f"
    if logged:
        return head + (
            "no population exceeded F, so the maintenance log's repairs label nothing "
            "(the parts it names never degraded in these runs)"
        )
    if not any(f.truth for f in facts):
        return head + (
            "the recordings carry no ground truth (d_l, d_r, d_s) and no population "
            "exceeded F: give runs with a known degradation, or a --maintenance-log"
        )
    low = min(f.min_d for f in facts if f.truth)
    if low > d0:
        return head + (
            f"no robot degraded (the lowest true coefficient is {low:.2f}, above d0 = "
            f"{d0:g}) and no population exceeded F: give runs in which a robot degrades"
        )
    return head + (
        f"no population exceeded F, although a robot degraded to {low:.2f}: give more or "
        "longer runs"
    )

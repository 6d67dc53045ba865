"""Too little to judge: a verdict per robot × channel, and the warning that says so.

The model's first computation of Eq. (2) needs a full window W (|W| = 300 samples, 50 s)
and the next ones follow every |W|, so a short recording gives a robot few computations
or none. A robot × channel with fewer than ``min_computations`` computations
(`aapd_tools.model.metrics.MetricsConfig`, default 3) is *not judged*, and with 0 the
model *never ran* there: the tables, the JSON and the report say so, never "0
detections" as if it had been watched and found healthy (docs/decisions.md, "Too little
to judge").
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from enum import StrEnum
from typing import Any

__all__ = ["Verdict", "judgement_lines", "verdict"]


class Verdict(StrEnum):
    """What the model could say about one robot × channel."""

    detected = "detected"
    not_detected = "not detected"
    not_judged = "not judged"
    never_ran = "never ran"


def verdict(computations: int, detections: int, min_computations: int) -> Verdict:
    """The `Verdict` of a robot × channel with this many computations and onsets."""
    if computations <= 0:
        return Verdict.never_ran
    if computations < min_computations:
        return Verdict.not_judged
    return Verdict.detected if detections > 0 else Verdict.not_detected


def judgement_lines(
    rows: Iterable[Mapping[str, Any]],
    *,
    min_computations: int,
    window_s: float,
    span_s: Mapping[str, float] | None = None,
) -> list[str]:
    """One warning per run with robot × channel pairs not judged (none when all were).

    Args:
        rows: per run, robot and channel: ``run``, ``computations``.
        min_computations: the threshold of "not judged".
        window_s: the model's window |W| in seconds (the first computation's time).
        span_s: per run, the seconds the recording spans (said in the warning).
    """
    by_run: dict[str, list[int]] = {}
    for r in rows:
        by_run.setdefault(str(r["run"]), []).append(int(r["computations"]))
    out = []
    for run, comps in by_run.items():
        short = [c for c in comps if c < min_computations]
        if not short:
            continue
        span = (span_s or {}).get(run)
        held = f"; the recording spans {span:.1f} s" if span is not None else ""
        why = (
            f"the first computation needs a full {window_s:g} s window, then one comes every "
            f"{window_s:g} s{held}"
        )
        if max(comps) == 0:
            out.append(f"{run}: the model never ran: no robot got a computation ({why})")
            continue
        out.append(
            f"{run}: too little to judge {len(short)} of {len(comps)} robot × channel pairs "
            f"(fewer than {min_computations} computations, at most {max(short)}; {why}): "
            "they are reported as not judged, not as healthy"
        )
    return out

"""Golden results for a lab's CI: record each run's onsets and metrics, compare, list drift.

``aapd detect ... --write-golden GOLDEN.json`` records `run_record` of every run;
``aapd detect ... --golden GOLDEN.json`` recomputes them and `compare_runs` lists what
moved (exit status 1 on any drift). Our own fixture test (tests/test_fixtures.py) goes
through the same functions on ``data/fixtures/golden.json``.

A run's record: its robots, the computations and detected samples per channel, every
onset (robot, channel, t_ns, population id, x, d_true, diagnosis) and the metrics per
channel (Ψ_T, Ψ_F, δ_TP, δ_all, TP/FP/all onset counts, F_β; None without ground truth).

Comparison: counts, times (integer ns), ids, labels and None are exact; a float
matches when ``|now − golden| ≤ tolerance · max(|now|, |golden|)`` (relative,
`DEFAULT_TOLERANCE` = 1e-9 unless ``--golden-tolerance``: tight enough that any model
change shows, loose enough for the last-bit differences of another CPU's libm).
Onsets are matched by (robot, channel, t_ns), so a drift names the onset that appeared
or vanished rather than shifting every later one. A run in the golden file that is
missing now (failed, or not given) is drift, and so is a run the golden file lacks.
The model settings the file was written with (order, matching, config hash) are shown
when they differ but are not drift by themselves: a new option added with its default
changes the config hash without moving a single result (docs/decisions.md, "Golden
files").
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from aapd_tools.atomic import atomic_file
from aapd_tools.errors import ConfigError
from aapd_tools.model.metrics import Metrics, compute_metrics
from aapd_tools.units import NS_PER_S

__all__ = [
    "DEFAULT_TOLERANCE",
    "FORMAT",
    "Drift",
    "Golden",
    "compare_runs",
    "compare_values",
    "load_golden",
    "records",
    "run_record",
    "setting_notes",
    "write_golden",
]

FORMAT = "aapd-golden/1"
DEFAULT_TOLERANCE = 1e-9
_METRIC_KEYS = ("psi_t", "psi_f", "delta_tp", "delta_all", "tp_onsets", "fp_onsets",
                "onsets", "fbeta")  # fmt: skip
_SETTING_KEYS = ("order", "matching", "config_hash", "detector", "training_fingerprint")


class Drift(NamedTuple):
    """One thing that moved: the run, what (a path into its record), golden and now."""

    run: str
    what: str
    golden: Any
    now: Any


class Golden(NamedTuple):
    """A golden file read: its runs' records, the model settings, the whole document."""

    runs: dict[str, dict[str, Any]]
    settings: dict[str, Any]
    doc: dict[str, Any]


def _num(v: Any) -> Any:
    """A JSON number: NaN/inf -> None, numpy scalars -> Python."""
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _label(v: Any) -> str | None:
    return None if v is None or v != v else str(v)


def run_record(timeline: pd.DataFrame, metrics: Metrics | None = None) -> dict[str, Any]:
    """The golden record of one run's detections timeline (module docstring).

    Args:
        timeline: one run's detections.
        metrics: `compute_metrics` of it, if already computed.
    """
    tl = timeline
    on = tl[tl["onset"].to_numpy(dtype=bool)]
    onsets = [
        {"robot": str(r.robot), "channel": str(r.channel), "t_ns": int(r.t_ns),
         "population_id": int(r.population_id), "x": _num(float(r.x)),
         "d_true": _num(float(r.d_true)), "diagnosis": _label(r.diagnosis)}
        for r in on.itertuples(index=False)
    ]  # fmt: skip
    m = metrics if metrics is not None else compute_metrics(tl)
    computed = tl[tl["computed"].to_numpy(dtype=bool)]
    channel = tl["channel"].astype(object)
    return {
        "robots": sorted(str(r) for r in tl["robot"].astype(object).unique()),
        "computations": {
            str(ch): int(n) for ch, n in computed["channel"].astype(object).value_counts().items()
        },
        "detected_samples": {str(ch): int(g["detected"].sum()) for ch, g in tl.groupby(channel)},
        "onsets": onsets,
        "metrics": {ch: {k: _num(s[k]) for k in _METRIC_KEYS} for ch, s in m.summary.items()},
    }


def records(timeline: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """`run_record` of every run of a timeline, by run name."""
    out = {}
    for run, g in timeline.groupby(timeline["run"].astype(object), sort=True):
        out[str(run)] = run_record(g.reset_index(drop=True))
    return out


def write_golden(
    path: Path,
    runs: Mapping[str, Mapping[str, Any]],
    settings: Mapping[str, Any],
    *,
    force: bool = False,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write a golden file (atomically; refused if it exists unless ``force``).

    Args:
        path: the file.
        runs: record per run.
        settings: the model settings (order, matching, config hash, ...).
        force: replace an existing file.
        extra: more top-level keys (kept by readers, never compared).
    """
    doc = {"format": FORMAT, "settings": dict(settings),
           "runs": {k: runs[k] for k in sorted(runs)}, **(extra or {})}  # fmt: skip
    text = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    with atomic_file(path, force=force) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def load_golden(path: Path) -> Golden:
    """Read a golden file.

    Raises:
        ConfigError: missing, not JSON, or not a golden file.
    """
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        msg = f"{path}: no such golden file"
        raise ConfigError(msg) from err
    except (OSError, ValueError) as err:
        msg = f"{path}: not a readable golden file ({err})"
        raise ConfigError(msg) from err
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        msg = f'{path}: not a golden file (no "format": "{FORMAT}"; write one with --write-golden)'
        raise ConfigError(msg)
    runs = doc.get("runs")
    if not isinstance(runs, dict):
        msg = f"{path}: golden file without a runs object"
        raise ConfigError(msg)
    return Golden(runs, dict(doc.get("settings") or {}), doc)


def compare_values(
    got: Any, want: Any, where: str = "", tolerance: float = DEFAULT_TOLERANCE
) -> list[tuple[str, Any, Any]]:
    """Differences ``(where, golden, now)`` of two JSON values (module docstring)."""
    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        for k in sorted(set(want) | set(got)):
            sub = f"{where}.{k}" if where else str(k)
            if k not in got:
                out.append((sub, want[k], "missing"))
            elif k not in want:
                out.append((sub, "missing", got[k]))
            else:
                out += compare_values(got[k], want[k], sub, tolerance)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [(f"{where} (length)", len(want), len(got))]
        return [d for i, (g, w) in enumerate(zip(got, want, strict=True))
                for d in compare_values(g, w, f"{where}[{i}]", tolerance)]  # fmt: skip
    if isinstance(want, float) and isinstance(got, float):
        ok = got == want or math.isclose(got, want, rel_tol=tolerance, abs_tol=0.0)
        return [] if ok else [(where, want, got)]
    if type(got) is not type(want) or got != want:
        return [(where, want, got)]
    return []


def _onset_name(o: Mapping[str, Any]) -> str:
    """``onset tb3_0 motor at 134.83 s`` (the time in seconds of the recording; a 6 Hz
    sample is 1/6 s, so two decimals tell every sample apart)."""
    t = o.get("t_ns")
    when = f"at {t / NS_PER_S:.2f} s" if isinstance(t, int | float) else f"at {t}"
    return f"onset {o.get('robot')} {o.get('channel')} {when}"


def _compare_onsets(got: list, want: list, tolerance: float) -> list[tuple[str, Any, Any]]:
    key = lambda o: (o.get("robot"), o.get("channel"), o.get("t_ns"))  # noqa: E731
    now = {key(o): o for o in got}
    then = {key(o): o for o in want}
    out: list[tuple[str, Any, Any]] = []
    for k in sorted(set(now) | set(then), key=lambda t: tuple(str(v) for v in t)):
        if k not in now:
            out.append((_onset_name(then[k]), "onset", "gone"))
        elif k not in then:
            out.append((_onset_name(now[k]), "none", "new onset"))
        else:
            a, b = now[k], then[k]
            for f in sorted(set(a) | set(b)):
                name = f"{_onset_name(a)} {f}"
                out += compare_values(a.get(f, "missing"), b.get(f, "missing"), name, tolerance)
    return out


def compare_runs(
    got: Mapping[str, Mapping[str, Any]],
    want: Mapping[str, Mapping[str, Any]],
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    failed: Mapping[str, str] | None = None,
) -> list[Drift]:
    """What moved between the golden runs ``want`` and the runs of now, ``got``.

    Args:
        got: record per run, now.
        want: record per run, golden.
        tolerance: relative tolerance of floats.
        failed: runs that failed now, with the reason (named in their drift).
    """
    failed = failed or {}
    out: list[Drift] = []
    for run in sorted(set(got) | set(want)):
        if run not in got:
            why = f"missing ({failed[run]})" if run in failed else "missing"
            out.append(Drift(run, "run", "present", why))
            continue
        if run not in want:
            out.append(Drift(run, "run", "missing", "new run"))
            continue
        g, w = dict(got[run]), dict(want[run])
        diffs = _compare_onsets(list(g.pop("onsets", [])), list(w.pop("onsets", [])), tolerance)
        diffs += compare_values(g, w, "", tolerance)
        out += [Drift(run, what, a, b) for what, a, b in diffs]
    return out


def setting_notes(now: Mapping[str, Any], golden: Mapping[str, Any]) -> list[str]:
    """One line per model setting that differs from the golden file's (not drift)."""
    return [
        f"the golden file was written with {k} = {golden.get(k)!r}, now {now.get(k)!r}"
        for k in _SETTING_KEYS
        if k in golden and golden.get(k) != now.get(k)
    ]


def settings_of(meta: Mapping[str, str]) -> dict[str, Any]:
    """The model settings of a detections file's ``aapd.*`` metadata."""
    order = meta.get("aapd.order")
    return {
        "order": int(order) if order not in (None, "") else None,
        "matching": meta.get("aapd.matching"),
        "config_hash": meta.get("aapd.config_hash"),
        **detector_settings(meta),
    }


def detector_settings(meta: Mapping[str, str]) -> dict[str, Any]:
    """The detector's name and training fingerprint from ``aapd.detector`` and
    ``aapd.training`` (`aapd_tools.workflows.detectors.detector_meta`); a file from
    before peers: aapd, untrained. A golden file without them draws no note."""
    try:
        training = json.loads(meta.get("aapd.training") or "null")
    except ValueError:
        training = None
    fp = training.get("fingerprint") if isinstance(training, dict) else None
    return {"detector": meta.get("aapd.detector") or "aapd", "training_fingerprint": fp}


def drift_rows(drift: Iterable[Drift]) -> list[dict[str, Any]]:
    """JSON rows of a drift list."""
    return [d._asdict() for d in drift]


__all__ += ["detector_settings", "drift_rows", "settings_of"]

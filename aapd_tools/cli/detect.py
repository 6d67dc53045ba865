"""``aapd detect``: run the AAPD model over recordings and write the detections timeline.

Also holds what ``aapd train-repertoire`` shares with it: reading inputs (bags through
`aapd_tools.ingest.load_input`, or telemetry Parquet), the config, the channel option
and warnings printed as ``warning: ...`` lines on stderr.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pandas as pd
import typer
from rich.table import Table

from aapd_tools.atomic import check_writable
from aapd_tools.cli.common import err_console, handle_errors, out_console, print_json, progress
from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig, ModelWarning
from aapd_tools.model.detect import concat_timelines, run_detection
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.model.timeline import write_timeline

__all__ = [
    "ChannelChoice",
    "detect",
    "load_config",
    "printed_warnings",
    "read_input",
    "register",
    "resolve_inputs",
]


class ChannelChoice(StrEnum):
    """Which channels to run."""

    motor = "motor"
    sensor = "sensor"
    both = "both"

    @property
    def channels(self) -> tuple[str, ...]:
        return ("motor", "sensor") if self is ChannelChoice.both else (self.value,)


def read_input(path: Path) -> tuple[pd.DataFrame, dict[str, str]]:
    """A telemetry table from a bag (through ingest) or a telemetry Parquet file."""
    if not path.exists():
        msg = f"{path}: no such file or folder"
        raise ModelError(msg)
    try:
        from aapd_tools.ingest.load import load_input
    except ImportError:  # ingest not installed in this tree: Parquet only
        from aapd_tools.telemetry import read_table

        return read_table(path)
    return load_input(path)


def load_config(path: Path | None, meta: dict[str, str] | None = None) -> ModelConfig:
    """The model config from ``--config`` (or defaults); LPF mode from the input's scenario.

    A recording whose ``aapd.scenario`` says ``"algorithm": "LPF"`` runs with the LPF
    moving-robots rule (``lpf = true``) unless the config file sets ``lpf`` itself.
    """
    config = ModelConfig.from_toml(path) if path is not None else ModelConfig()
    explicit = False
    if path is not None:
        import tomllib

        explicit = "lpf" in tomllib.loads(path.read_text(encoding="utf-8"))
    if not explicit and meta and _is_lpf(meta):
        config = ModelConfig.from_dict({**config.to_dict(), "lpf": True})
    return config


def _is_lpf(meta: dict[str, str]) -> bool:
    try:
        sc = json.loads(meta.get("aapd.scenario", "") or "{}")
    except json.JSONDecodeError:
        return False
    params = sc.get("params", sc) if isinstance(sc, dict) else {}
    return isinstance(params, dict) and str(params.get("algorithm", "")).upper() == "LPF"


@contextmanager
def printed_warnings() -> Iterator[None]:
    """Print `ModelWarning`s as ``warning: ...`` lines on stderr (once each)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ModelWarning)
        yield
    seen = set()
    for w in caught:
        if issubclass(w.category, ModelWarning) and str(w.message) not in seen:
            seen.add(str(w.message))
            err_console.print(f"warning: {w.message}", markup=False, highlight=False)
        elif not issubclass(w.category, ModelWarning):
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)


def _summary(timeline: pd.DataFrame) -> list[dict[str, Any]]:
    """Per run, robot and channel: onsets, first onset, time detected, diagnosis."""
    rows: list[dict[str, Any]] = []
    if len(timeline) == 0:
        return rows
    for (run, robot, ch), g in timeline.groupby(["run", "robot", "channel"], observed=True):
        on = g[g["onset"]]
        diag = on["diagnosis"].astype(object).dropna()
        rows.append(
            {
                "run": str(run),
                "robot": str(robot),
                "channel": str(ch),
                "detections": len(on),
                "first_onset_s": float(on["t_ns"].iloc[0]) / 1e9 if len(on) else None,
                "time_detected_s": float(g["detected"].sum()) / 6.0,
                "diagnosis": str(diag.mode().iloc[0]) if len(diag) else None,
            }
        )
    return rows


def _metrics(timeline: pd.DataFrame) -> dict[str, Any] | None:
    """Pooled Ψ_T, Ψ_F and median δ per channel, when the timeline has ground truth."""
    try:
        from aapd_tools.model.metrics import compute_metrics, has_ground_truth
    except ImportError:
        return None
    if not has_ground_truth(timeline):
        return None
    m = compute_metrics(timeline)
    out = {}
    for ch, s in m.summary.items():
        pooled = s.get("pooled", {})
        out[ch] = {
            "psi_t": pooled.get("psi_t"),
            "psi_f": pooled.get("psi_f"),
            "psi_t_median": s.get("psi_t"),
            "psi_f_median": s.get("psi_f"),
            "delta_tp": s.get("delta_tp"),
            "delta_all": s.get("delta_all"),
            "tp_onsets": s.get("tp_onsets"),
            "fp_onsets": s.get("fp_onsets"),
        }
    from aapd_tools.model.metrics import jsonable

    return jsonable(out)


def _fmt(v: Any, spec: str = ".2f") -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, float) else str(v)


def _print_summary(rows: list[dict[str, Any]], metrics: dict[str, Any] | None) -> None:
    table = Table(title="detections")
    for col in ("run", "robot", "channel", "detections", "first onset (s)", "detected (s)",
                "diagnosis"):  # fmt: skip
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["run"], r["robot"], r["channel"], str(r["detections"]),
            _fmt(r["first_onset_s"], ".1f"), _fmt(r["time_detected_s"], ".1f"),
            r["diagnosis"] or "-",
        )  # fmt: skip
    out_console.print(table)
    if metrics:
        for ch, m in metrics.items():
            out_console.print(
                f"{ch}: Ψ_T {_fmt(m['psi_t'])}  Ψ_F {_fmt(m['psi_f'])}  "
                f"δ (TP onsets) {_fmt(m['delta_tp'])}  δ (all) {_fmt(m['delta_all'])}"
                "  (Ψ pooled over robots and runs, δ medians)"
            )


def resolve_inputs(
    inputs: list[Path],
    config_path: Path | None,
    each: Callable[[str, pd.DataFrame, ModelConfig], Any],
    metas: list[dict[str, str]] | None = None,
) -> list[Any]:
    """Read every input, then call ``each(run, table, config)``; run names must differ.

    The inputs' ``aapd.*`` metadata are appended to ``metas`` when given.
    """
    runs = [p.stem if p.is_file() else p.name for p in inputs]
    metas = metas if metas is not None else []
    if len(set(runs)) != len(runs):
        msg = "inputs must have different names (the file stem names the run)"
        raise ModelError(msg)
    out = []
    for path, run in progress(zip(inputs, runs, strict=True), total=len(inputs), label="detect"):
        table, meta = read_input(path)
        config = load_config(config_path, meta)
        out.append(each(run, table, config))
        metas.append(meta)
    return out


@handle_errors
def detect(
    inputs: Annotated[
        list[Path], typer.Argument(help="Bags (MCAP, rosbag2, ROS 1) or telemetry Parquet files.")
    ],
    out: Annotated[Path, typer.Option("--out", help="Detections Parquet file to write.")],
    order: Annotated[
        int | None,
        typer.Option("--order", min=0, max=2, help="Model order: 0 (no Y) or Y's order."),
    ] = None,
    repertoire: Annotated[
        Path | None,
        typer.Option("--repertoire", help="Learned repertoire Y_n (from train-repertoire)."),
    ] = None,
    channel: Annotated[
        ChannelChoice, typer.Option("--channel", help="Channels to run.")
    ] = ChannelChoice.both,
    config: Annotated[
        Path | None, typer.Option("--config", help="Model parameters (TOML).")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing output.")] = False,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print one JSON summary object on stdout.")
    ] = False,
    annotate: Annotated[
        Path | None,
        typer.Option(
            "--annotate",
            help="Also write OUT.mcap: the input's messages plus /<robot>/aapd/detection "
            "topics (for Foxglove; one input only).",
        ),
    ] = None,
) -> None:
    """Find degrading robots: write the detections timeline and print a per-robot summary.

    An order-n model uses a learned Y_n (``--repertoire``; Y_1 is built by
    train-repertoire from order-0 runs); order 0 uses none. With ground truth in the
    input it also prints Ψ_T, Ψ_F and δ.
    """
    check_writable(out, force=force)
    rep = Repertoire.load(repertoire) if repertoire is not None else None
    want = rep.order if rep is not None else 0
    if order is not None and order != want:
        msg = (
            f"--order {order} does not match the repertoire (a Y_{want} feeds order {want})"
            if rep is not None
            else f"--order {order} needs --repertoire (a learned Y_{order})"
        )
        raise ModelError(msg)
    channels = channel.channels
    configs: list[ModelConfig] = []

    def each(run: str, table: pd.DataFrame, cfg: ModelConfig) -> pd.DataFrame:
        configs.append(cfg)
        chans = channels if rep is None else tuple(c for c in channels if c in rep.channels)
        if rep is not None and not chans:
            have = ", ".join(rep.channels)
            msg = f"repertoire holds {have} paratopes only; it cannot be used for {channel.value}"
            raise ModelError(msg)
        if rep is not None and len(chans) < len(channels):
            missing = sorted(set(channels) - set(chans))
            warnings.warn(
                f"repertoire has no {', '.join(missing)} channel: running {', '.join(chans)}",
                ModelWarning,
                stacklevel=1,
            )
        return run_detection(table, cfg, rep, chans, run).timeline

    metas: list[dict[str, str]] = []
    with printed_warnings():
        timelines = resolve_inputs(inputs, config, each, metas)
    timeline = concat_timelines(timelines)
    cfg = configs[0]
    skip = {"aapd.schema_version", "aapd.sample_rate_hz"}
    meta = {  # input metadata the inputs agree on (scenario, seed, source, ...)
        k: v for k, v in metas[0].items() if k not in skip and all(m.get(k) == v for m in metas)
    }
    meta |= {
        "aapd.config": cfg.to_json(),
        "aapd.config_hash": cfg.config_hash(),
        "aapd.matching": cfg.matching,
        "aapd.order": str(want),
        "aapd.repertoire": json.dumps(rep.provenance(), sort_keys=True) if rep else "",
        "aapd.inputs": json.dumps([str(p) for p in inputs]),
    }
    write_timeline(timeline, out, meta=meta, force=force)
    if annotate is not None:  # aapd_tools.annotate (issue 5)
        from aapd_tools.annotate import annotate_detections

        annotate_detections(inputs, timeline, annotate, meta=meta, force=force)
    rows = _summary(timeline)
    metrics = _metrics(timeline)
    if json_out:
        print_json(
            {
                "out": str(out),
                "order": want,
                "matching": cfg.matching,
                "robots": rows,
                "metrics": metrics,
                "rows": len(timeline),
            }
        )
        return
    _print_summary(rows, metrics)
    err_console.print(f"wrote {out} ({len(timeline)} rows, order {want}, {cfg.matching} matching)")


def register(app: typer.Typer) -> None:
    """Add ``detect`` to the application."""
    app.command("detect")(detect)

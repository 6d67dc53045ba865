"""``aapd train-repertoire``: build a learned repertoire Y_(n+1) from order-n runs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import pandas as pd
import typer

from aapd_tools.atomic import check_writable
from aapd_tools.cli.common import err_console, handle_errors, print_json
from aapd_tools.cli.detect import ChannelChoice, printed_warnings, resolve_inputs
from aapd_tools.errors import ModelError
from aapd_tools.model.config import ModelConfig
from aapd_tools.model.detect import run_detection
from aapd_tools.model.diagnosis import label_from_log, read_maintenance_log
from aapd_tools.model.repertoire import Candidate, Repertoire, build_repertoire

__all__ = ["register", "train_repertoire"]


@handle_errors
def train_repertoire(
    inputs: Annotated[
        list[Path], typer.Argument(help="Training recordings (bags or telemetry Parquet).")
    ],
    out: Annotated[Path, typer.Option("--out", help="Repertoire Parquet file to write.")],
    from_: Annotated[
        Path | None,
        typer.Option("--from", help="Y_n to run the inputs at order n (default: order 0)."),
    ] = None,
    channel: Annotated[
        ChannelChoice, typer.Option("--channel", help="Channels to build Y for.")
    ] = ChannelChoice.both,
    config: Annotated[
        Path | None, typer.Option("--config", help="Model parameters (TOML).")
    ] = None,
    d0: Annotated[
        float, typer.Option("--d0", help="Ground-truth threshold of the ŷ labels.")
    ] = 0.75,
    maintenance_log: Annotated[
        Path | None,
        typer.Option(
            "--maintenance-log",
            help="CSV robot,time_s,part[,run] labelling ŷ where there is no ground truth.",
        ),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing output.")] = False,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print one JSON summary object on stdout.")
    ] = False,
) -> None:
    """Build Y_(n+1): run the inputs at order n (Y_n from --from, or none), keep the
    paratopes whose population exceeded F (unless Y already holds a similar one).
    """
    check_writable(out, force=force)
    prev = Repertoire.load(from_) if from_ is not None else None
    order = (prev.order if prev is not None else 0) + 1
    log = read_maintenance_log(maintenance_log) if maintenance_log is not None else None
    channels = channel.channels
    if prev is not None:
        missing = [c for c in channels if c not in prev.channels]
        if missing:
            msg = f"--from repertoire holds no {missing[0]} channel; use --channel"
            raise ModelError(msg)
    cands: list[Candidate] = []
    configs: list[ModelConfig] = []
    dims: dict[str, tuple[str, ...]] = {}

    def each(run: str, table: pd.DataFrame, cfg: ModelConfig) -> None:
        res = run_detection(table, cfg, prev, channels, run)
        for ch, d in res.plan.dims.items():
            if dims.setdefault(ch, d) != d:
                msg = f"{run}: {ch} dimensions {d} differ from the other inputs' {dims[ch]}"
                raise ModelError(msg)
        configs.append(cfg)
        cands.extend(res.candidates)

    with printed_warnings():
        resolve_inputs(inputs, config, each)
    cfg = configs[0]
    built = [c for c in channels if c in dims]
    labeller = None
    if log is not None:

        def labeller(c: Candidate) -> str:
            return label_from_log(c.channel, c.robot, c.t_ns / 1e9, log, run=c.run)

    rep = build_repertoire(
        cands, order=order, config=cfg, channels=built, dims=dims, d0=d0, labeller=labeller
    )
    rep.save(out, force=force)
    sizes = {c: rep.size(c) for c in built}
    labels = {c: rep.info[c]["label"].value_counts().to_dict() for c in built}
    if json_out:
        print_json(
            {
                "out": str(out),
                "order": order,
                "sizes": sizes,
                "labels": labels,
                "candidates": len(cands),
                "runs": len(inputs),
            }
        )
        return
    for c in built:
        lab = ", ".join(f"{k} {v}" for k, v in sorted(labels[c].items())) or "none"
        err_console.print(f"Y_{order} {c}: {sizes[c]} paratopes ({lab})", markup=False)
    err_console.print(f"wrote {out} (from {len(cands)} candidates in {len(inputs)} runs)")


def register(app: typer.Typer) -> None:
    """Add ``train-repertoire`` to the application."""
    app.command("train-repertoire")(train_repertoire)

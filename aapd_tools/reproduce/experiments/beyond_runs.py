"""The runs behind "Beyond the paper": every variant's config, its training Ys, its replicates.

Each scenario is run on the paper experiments' own evaluation replicates (the run's base
seed, replicates 0…R−1): offline, one `SharedRun` per replicate simulates once and runs
every variant's pass on that telemetry; closed loop, one task per variant and replicate
(the monitor changes the run). A variant whose config differs from the paper's trains
its own Y_1 / Y_2 on the paper's training protocol (`common.training`, same seeds).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from aapd_tools.model.config import ModelConfig
from aapd_tools.model.repertoire import Repertoire
from aapd_tools.reproduce import variants
from aapd_tools.reproduce.beyond_tasks import Pass, SharedRun, run_shared
from aapd_tools.reproduce.context import Context
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, Combo, combo_name, training
from aapd_tools.reproduce.experiments.foraging import forage_runs
from aapd_tools.reproduce.tasks import ClosedLoop
from aapd_tools.reproduce.variants import Variant, variant_config
from aapd_tools.vocab import Algorithm, Channel

__all__ = ["configs", "forage", "offline_rows", "online_rows", "slug", "trained"]


def slug(v: Variant) -> str:
    """A variant's name as a cell-label part (``ΔP ×2`` -> ``dp-x2``)."""
    keep = v.name.replace("ΔP", "dp").replace("×", "x").replace(",", "")
    return "-".join(keep.lower().split())


def configs(ctx: Context) -> dict[str, ModelConfig]:
    """Every variant's config (``prepare`` hooks run once per run)."""
    if "beyond_configs" not in ctx.store:
        out = {}
        for v in variants.VARIANTS:
            cfg = variant_config(v, ctx.config)
            out[v.name] = v.prepare(ctx, cfg) if v.prepare else cfg
        ctx.store["beyond_configs"] = out
    return ctx.store["beyond_configs"]


def trained(ctx: Context, v: Variant) -> dict[str, Repertoire]:
    """Y1, Y2 of a variant: the paper's training Ys, or its own on the same training runs."""
    cfg = configs(ctx)[v.name]
    if not v.trains or cfg.config_hash() == ctx.config.config_hash():
        return training(ctx)
    key = f"beyond_training_{cfg.config_hash()}"
    if key not in ctx.store:
        off = ctx.offline(f"training-{slug(v)}", "training", None, BOTH_CHANNELS, 2,
                          reps=ctx.reps(minimum=2), config=cfg)  # fmt: skip
        ctx.store[key] = {"Y1": off.full[1], "Y2": off.full[2], "offline": off}
    return ctx.store[key]


def offline_rows(
    ctx: Context,
    cell: str,
    scenario: str,
    overrides: dict[str, Any],
    channels: tuple[str, ...],
    reps: int,
    orders: tuple[int, ...] = (0,),
) -> dict[tuple[str, int], list[dict[str, Any]]]:
    """Per (variant name, order) the per-replicate results of its offline pass.

    Order 0: the variants that can act there (`Variant.order0`); order n ≥ 1: every
    offline variant with its own training Y_n (the paper's protocol of Fig. 11).
    """
    cfgs = configs(ctx)
    passes = []
    for order in orders:
        for v in variants.offline_variants():
            if order == 0 and not v.order0:
                continue
            y = None if order == 0 else trained(ctx, v)[f"Y{order}"]
            passes.append(Pass(f"{v.name}|{order}", cfgs[v.name], y))
    ov = {"duration_s": ctx.duration_s, **overrides}
    tasks = [
        SharedRun(cell, scenario, tuple(sorted(ov.items())), ctx.seed, k, channels, tuple(passes))
        for k in range(reps)
    ]
    res = ctx.run_with(run_shared, tasks, "beyond")
    out: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for p in passes:
        name, o = p.label.rsplit("|", 1)
        out[(name, int(o))] = [r["by"][p.label] for r in res]
    return out


def online_rows(
    ctx: Context, k_degrading: int, channel: Channel, reps: int
) -> dict[str, list[dict[str, Any]]]:
    """Fig. 8's closed loop (instant reset, order 0) per variant that acts at order 0.

    The paper's row is the `multi-degrading` experiment's own cell (same tasks).
    """
    cfgs = configs(ctx)
    out = {}
    loop = ClosedLoop({channel: None}, (channel,), instant=True)
    for v in variants.offline_variants():
        if not v.order0:
            continue
        paper = cfgs[v.name].config_hash() == ctx.config.config_hash()
        cell = f"multi-degrading-{channel}-{k_degrading}-o0"
        tasks = [
            ctx.task(
                cell if paper else f"b-{slug(v)}-{cell}",
                "multi-degrading",
                {"channel": channel, "n_degrading": k_degrading},
                replicate=k,
                closed_loop=loop,
                config=cfgs[v.name],
            )
            for k in range(reps)
        ]
        out[v.name] = ctx.run(tasks)
    return out


def forage(ctx: Context, combo: Combo, v: Variant, reps: int) -> list[dict]:
    """Closed-loop foraging replicates of one variant (Table 3's set-up: Y_M.2, Y_S.1).

    The paper's row is the `foraging` experiment's own cell (same tasks).
    """
    tr = trained(ctx, v)
    cfg = dataclasses.replace(configs(ctx)[v.name], lpf=combo[0] == Algorithm.LPF)
    loop = ClosedLoop({Channel.motor: tr["Y2"], Channel.sensor: tr["Y1"]}, BOTH_CHANNELS,
                      recall=v.recall)  # fmt: skip
    cell = f"forage-{combo_name(*combo)}"
    if v.name != variants.PAPER:
        cell = f"b-{slug(v)}-{cell}"
    return forage_runs(ctx, cell, combo, loop, cfg, reps)

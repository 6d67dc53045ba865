"""Beyond the paper: the paper's model, each variant alone and the tuned profile, side by side.

Issue 14's comparison on the paper experiments' own evaluation replicates: Table 2's
single degrading robot (healthy (0.75, 1), order 0), H1-H3 at N = 10 (Fig. 10, order 0),
sudden drops (Fig. 11, orders 0-1), several degrading robots (Fig. 8, closed loop with
instant reset, order 0) and closed-loop foraging (Table 3), one table per scenario with
a row per `aapd_tools.reproduce.variants.VARIANTS` entry and issue 14's bars beside the
cells they apply to. The offline and online runs are in `beyond_runs`, the foraging
table in `beyond_forage`.

Replicates (R = ``--replicates``, default 10): single degrading 3·R (≥ 30 at the default;
quick: R), H1-H3 and sudden R, several degrading R per K, foraging R per scenario (as
Table 3); the grids: sudden K ∈ {1, 5}, several degrading K ∈ {3, 6}, every Table 3
scenario (quick: K = 1, K = 3, GPF/empty/N=10 only). The choices and the figures of the
committed run: docs/decisions.md, "Beyond the paper: rows, seeds and replicates".
"""

from __future__ import annotations

import math
from typing import Any

from aapd_tools.model.config import ModelConfig
from aapd_tools.model.earliness import curve_key
from aapd_tools.model.profiles import profile_config
from aapd_tools.report.format import num
from aapd_tools.reproduce import paper, variants
from aapd_tools.reproduce.context import Context, Section
from aapd_tools.reproduce.experiments.beyond_forage import foraging_part
from aapd_tools.reproduce.experiments.beyond_runs import offline_rows, online_rows, trained
from aapd_tools.reproduce.experiments.beyond_view import SAME, Bar, cell, miss, offline_stats
from aapd_tools.reproduce.experiments.common import BOTH_CHANNELS, R1, notes, table
from aapd_tools.reproduce.experiments.complete import FAULT_CHANNEL
from aapd_tools.reproduce.experiments.swarm_size import recall_stats
from aapd_tools.vocab import Channel

__all__ = ["SINGLE_BARS", "exp_beyond", "single_reps"]

TUNED = "tuned"
#: Issue 14's bars for the tuned profile on one degrading robot, order 0, per channel.
SINGLE_BARS: dict[str, dict[str, Bar]] = {
    Channel.motor: {"delta_tp": Bar(0.65), "psi_t": Bar(0.85)},
    Channel.sensor: {"psi_t": Bar(0.85), "delta_tp": Bar(0.6)},
}
#: How a figure is named in the bar table.
_LABEL = {"psi_t": "Ψ_T", "delta_tp": "δ_TP"}
PSI_F_BAR = Bar(0.02, at_least=False)
COMPLETE_PSI_T_BAR = Bar(0.95)
RHO_BAR = Bar(0.6)

_SINGLE_HEADER = ("row", "Ψ_T (R1)", "Ψ_F median", "Ψ_F pooled", "δ_TP", "latency s",
                  "ideal Ψ_T at that δ_TP", "TP onsets", "ρ(d_est, d_true) (n)")  # fmt: skip


def single_reps(ctx: Context) -> int:
    """Replicates of the single-degrading cells: 3·R (≥ 30 at R = 10); quick: R."""
    return ctx.reps(1.0 if ctx.quick else 3.0, minimum=2)


def _single_row(name: str, s: dict[str, float], ch: str) -> list[str]:
    """One row of a single-degrading table, bars beside the tuned row's cells."""
    bars = SINGLE_BARS[ch] if name == TUNED else {}
    pf_bar = PSI_F_BAR if name == TUNED else None
    rho = f"{cell(s['rho'], RHO_BAR)} ({int(s['rho_n'])})"
    return [name, cell(s["psi_t"], bars.get("psi_t")), num(s["psi_f"], 3),
            cell(s["psi_f_pooled"], pf_bar, 3), cell(s["delta_tp"], bars.get("delta_tp")),
            num(s["latency_s"], 0), num(s["psi_t_limit"]), str(int(s["tp"])), rho]  # fmt: skip


def _single(ctx: Context) -> tuple[list[str], dict[str, Any], list[tuple[str, bool]]]:
    """Table 2's (0.75, 1) cell, order 0, both channels: tables, data, checks."""
    reps = single_reps(ctx)
    parts, data, checks = [], {}, []
    for ch in BOTH_CHANNELS:
        res = offline_rows(ctx, f"bt2-{ch}-0.75", "single-degrading",
                           {"channel": ch, "healthy_range": (0.75, 1.0)}, (ch,), reps)  # fmt: skip
        rows = []
        for v in variants.offline_variants():
            if not v.order0:
                rows.append([v.name, *[SAME] * (len(_SINGLE_HEADER) - 1)])
                continue
            s = offline_stats(res[(v.name, 0)], ch, robot=R1)
            data[f"{ch}|{v.name}"] = s
            rows.append(_single_row(v.name, s, ch))
            ok_rho = RHO_BAR.met(s["rho"])
            checks.append((f"ρ(d_est, d_true) ≥ 0.6, {ch}, {v.name}", ok_rho))
        t = data[f"{ch}|{TUNED}"]
        for key, bar in SINGLE_BARS[ch].items():
            checks.append((f"tuned, single degrading {ch}: {_LABEL[key]} {bar.text()}",
                           bar.met(t[key])))  # fmt: skip
        checks.append((f"tuned, single degrading {ch}: pooled Ψ_F ≤ 0.02",
                       PSI_F_BAR.met(t["psi_f_pooled"])))  # fmt: skip
        parts += [f"**{ch}**, healthy R2-R10 in (0.75, 1), {reps} replicates:",
                  table(_SINGLE_HEADER, rows)]  # fmt: skip
    return parts, data, checks


def _complete(ctx: Context) -> tuple[list[str], dict[str, Any], list[tuple[str, bool]]]:
    """H1-H3 of R1 at N = 10, order 0: one table, columns per failure."""
    reps = ctx.reps(minimum=2)
    stats: dict[str, dict[str, dict[str, float]]] = {}
    for h, ch in FAULT_CHANNEL.items():
        res = offline_rows(ctx, f"bcf-{h}-10", "complete-failure", {"fault": h, "robots": 10},
                           (ch,), reps)  # fmt: skip
        for v in variants.offline_variants():
            if v.order0:
                stats.setdefault(v.name, {})[h] = offline_stats(res[(v.name, 0)], ch, robot=R1)
    header = ["row"] + [f"{h} ({ch}) {k}" for h, ch in FAULT_CHANNEL.items()
                        for k in ("Ψ_T (R1)", "Ψ_F pooled")]  # fmt: skip
    rows, checks = [], []
    for v in variants.offline_variants():
        if not v.order0:
            rows.append([v.name, *[SAME] * (len(header) - 1)])
            continue
        tuned = v.name == TUNED
        line = [v.name]
        for h in FAULT_CHANNEL:
            s = stats[v.name][h]
            line += [cell(s["psi_t"], COMPLETE_PSI_T_BAR if tuned else None),
                     cell(s["psi_f_pooled"], PSI_F_BAR if tuned else None, 3)]  # fmt: skip
            if tuned:
                checks.append((f"tuned {h} at N = 10 Ψ_T ≥ 0.95, Ψ_F ≤ 0.02",
                               COMPLETE_PSI_T_BAR.met(s["psi_t"])
                               and PSI_F_BAR.met(s["psi_f_pooled"])))  # fmt: skip
        rows.append(line)
    parts = [f"R1 fails completely from t = 0, R2-R10 static in (0.75, 1), N = 10, order 0, "
             f"{reps} replicates per failure:", table(header, rows)]  # fmt: skip
    return parts, {f"{n}|{h}": s for n, d in stats.items() for h, s in d.items()}, checks


def _sudden(ctx: Context) -> tuple[list[str], dict[str, Any], list[tuple[str, bool]]]:
    """K robots drop to 2/3 at 5 min, orders 0 and 1 (each row's own training Y_1)."""
    reps = ctx.reps(minimum=1)
    ks = ctx.grid((1, 5), (1,))
    parts, data, checks = [], {}, []
    header = ["row", "order"] + [f"{ch} {k}" for ch in BOTH_CHANNELS
                                 for k in ("Ψ_T", "Ψ_F median", "Ψ_F pooled", "δ_TP")]  # fmt: skip
    for k_ in ks:
        res = offline_rows(ctx, f"bsudden-{k_}", "sudden", {"sudden_robots": k_}, BOTH_CHANNELS,
                           reps, orders=(0, 1))  # fmt: skip
        rows = []
        for order in (0, 1):
            for v in variants.offline_variants():
                if (v.name, order) not in res:
                    rows.append([v.name, order, *[SAME] * (len(header) - 2)])
                    continue
                line: list[Any] = [v.name, order]
                for ch in BOTH_CHANNELS:
                    s = offline_stats(res[(v.name, order)], ch)
                    data[f"{k_}|{v.name}|{order}|{ch}"] = s
                    pf = PSI_F_BAR if v.name == TUNED else None
                    if pf is not None:
                        checks.append((f"tuned, sudden K = {k_}, order {order}, {ch}: pooled Ψ_F "
                                       "≤ 0.02", pf.met(s["psi_f_pooled"])))  # fmt: skip
                    line += [num(s["psi_t"]), num(s["psi_f"], 3), cell(s["psi_f_pooled"], pf, 3),
                             num(s["delta_tp"])]  # fmt: skip
                rows.append(line)
        parts += [f"**K = {k_}** robots drop to 2/3 of their coefficients at 5 min (N = 10, "
                  f"static in (0.75, 1) before), {reps} replicates; order 1 with each row's own "
                  "training Y_1:", table(header, rows)]  # fmt: skip
    return parts, data, checks


def _ys(ctx: Context) -> list[str]:
    """The training Ys of every offline row, beside the paper's sizes."""
    names = ("Y_M.1", "Y_S.1", "Y_M.2", "Y_S.2")
    rows = [["the paper's (its Table 2)", *(num(paper.Y_SIZES[n].value, 0) for n in names)]]
    for v in variants.offline_variants():
        tr = trained(ctx, v)
        sizes = [tr[f"Y{n[-1]}"].size(Channel.motor if n[2] == "M" else Channel.sensor)
                 for n in names]  # fmt: skip
        rows.append([v.name, *(str(x) for x in sizes)])
    return ["Sizes of the training Ys each row's orders 1-2 use (sudden drops order 1, "
            "foraging):", table(["row", *names], rows)]  # fmt: skip


def _multi(ctx: Context) -> tuple[list[str], dict[str, Any]]:
    """K of N = 10 robots degrade, the monitor live with instant reset, order 0."""
    reps = ctx.per_point()
    ks = ctx.grid((3, 6), (3,))
    header = ["row"] + [f"{ch} {k}" for ch in BOTH_CHANNELS
                        for k in ("median δ at recall", "TP", "FP / replicate")]  # fmt: skip
    parts, data = [], {}
    for k_ in ks:
        per = {ch: online_rows(ctx, k_, ch, reps) for ch in BOTH_CHANNELS}
        rows = []
        for v in variants.offline_variants():
            if not v.order0:
                rows.append([v.name, *[SAME] * (len(header) - 1)])
                continue
            line: list[Any] = [v.name]
            for ch in BOTH_CHANNELS:
                d, tp, fp, n = recall_stats(per[ch][v.name], ch)
                data[f"{k_}|{v.name}|{ch}"] = {"delta": d, "tp": tp, "fp": fp, "reps": n}
                line += [num(d), tp, num(fp / max(n, 1), 1)]
            rows.append(line)
        parts += [f"**K = {k_}** of N = 10 robots degrade (the rest static in (0.75, 1)), closed "
                  f"loop with instant reset (Fig. 8's set-up), order 0, {reps} replicate(s); "
                  "δ = the channel's coefficient at each recall, TP when δ ≤ 0.75:",
                  table(header, rows)]  # fmt: skip
    return parts, data


def _needed_delta(curve: dict[str, float], psi_t: float) -> float:
    """The lowest δ of the earliness-limit curve at which the ideal Ψ_T still reaches ``psi_t``."""
    ok = [float(k) for k, v in curve.items() if math.isfinite(v) and v >= psi_t]
    return min(ok) if ok else math.nan


def _why_single(data: dict[str, Any]) -> list[str]:
    """Per channel, where the tuned row misses a bar: by how much and what the run shows."""
    out = []
    for ch in BOTH_CHANNELS:
        t, p = data.get(f"{ch}|{TUNED}"), data.get(f"{ch}|{variants.PAPER}")
        if not t or not p:
            continue
        bars = SINGLE_BARS[ch]
        missed = [f"{_LABEL[k]} {num(t[k])} vs {b.text()} (−{num(miss(t[k], b))})"
                  for k, b in bars.items() if not b.met(t[k])]  # fmt: skip
        if not missed:
            continue
        curve = t["psi_t_limit_curve"]
        need = max(_needed_delta(curve, bars["psi_t"].value), bars["delta_tp"].value)
        out.append(
            f"Tuned, {ch}: missed {'; '.join(missed)}. Against the paper's row it moves δ_TP "
            f"{num(t['delta_tp'] - p['delta_tp'], signed=True)} and Ψ_T "
            f"{num(t['psi_t'] - p['psi_t'], signed=True)} at pooled Ψ_F "
            f"{num(t['psi_f_pooled'], 3)}. What any detector could do on these replicates "
            '(the earliness limit, docs/decisions.md, "Table 2 pairs and the earliness '
            "limit\"): one that fires at R1's first sample at or below d and holds reaches "
            f"median Ψ_T {num(curve.get(curve_key(0.65)))} at d = 0.65 and "
            f"{num(curve.get(curve_key(0.7)))} at d = 0.70, so the bar pair needs detection at "
            f"d ≥ {num(need)}; the tuned row detects at a median {num(t['delta_tp'])}, "
            f"{num(need - t['delta_tp'])} lower; at that δ the ideal detector reaches Ψ_T "
            f"{num(t['psi_t_limit'])} and the tuned row {num(t['psi_t'])}: once it detects it "
            "holds, so the miss is lateness. Detecting at d ≈ 0.65-0.70 means telling R1 "
            "from the lowest healthy robot (≈ 0.775) within ~0.1 of coefficient, where its 5 s "
            "paratopes still look like the swarm's. The profile was tuned on training seeds, "
            'never on these (docs/decisions.md, "Tuned profile").'
        )
    return out


def _why_sudden(data: dict[str, Any]) -> list[str]:
    """Where the tuned row's pooled Ψ_F exceeds 0.02 after a sudden drop: the cells."""
    bad = [(k, float(v["psi_f_pooled"])) for k, v in data.items()
           if k.split("|")[1] == TUNED and not PSI_F_BAR.met(v["psi_f_pooled"])]  # fmt: skip
    if not bad:
        return []
    cells = "; ".join(
        f"K = {k.split('|')[0]}, order {k.split('|')[2]}, {k.split('|')[3]}: {num(f, 3)} "
        f"(−{num(f - PSI_F_BAR.value, 3)})"
        for k, f in bad
    )
    cfg, base = profile_config(TUNED), ModelConfig()
    k3 = ", ".join(f"{ch} {num(cfg.channel(ch).k3)}" for ch in BOTH_CHANNELS)
    if cfg.y_f is None:
        ys = ("every population above F joins Y, so a low F fills the tuned Ys (sizes "
              "above) with healthy robots' paratopes")  # fmt: skip
    else:
        ys = (f"Y learns only populations above y_f = {num(cfg.y_f)} (docs/decisions.md, "
              '"Y learning threshold"), yet its ŷ of dropped robots also match healthy '
              "robots' paratopes, and k1 amplifies those")  # fmt: skip
    return [
        f"Tuned, sudden drops: pooled Ψ_F above 0.02 in {cells}, where the paper's "
        "parameters keep it at or near 0. The reason we believe (not tested one parameter "
        f"at a time): the profile's decay k3 ({k3}, against the paper's "
        f"{num(base.motor.k3)}) and detection threshold F ({num(cfg.F)} against "
        f"{num(base.F)}) let populations live that the paper's decay removes; when several "
        "robots drop at once, the healthy ones' paratopes are as unlike the dropped robots' "
        "W as the reverse, so the healthy robots' populations survive too. At order 1 the "
        f"training Ys stimulate them further: {ys}. The bar was set for one degrading robot "
        "among healthy ones, the case the profile was tuned on (order 0)."
    ]


def exp_beyond(ctx: Context) -> Section:
    """Beyond the paper: every variant and the tuned profile on the paper's scenarios."""
    single, d_single, c_single = _single(ctx)
    complete, d_complete, c_complete = _complete(ctx)
    sudden, d_sudden, c_sudden = _sudden(ctx)
    multi, d_multi = _multi(ctx)
    forage, d_forage, c_forage, why_forage = foraging_part(ctx)
    checks = c_single + c_complete + c_sudden + c_forage
    rows_text = "; ".join(f"**{v.name}**: {v.what}" for v in variants.VARIANTS)
    body = "\n\n".join(
        [
            "Issue 14's variants, each alone, and the tuned profile, beside the paper's model "
            f"on the same evaluation replicates: base seed {ctx.seed}, replicates 0…n−1 of each "
            "cell (n below), the seeds every other section uses; no seed here was used for "
            "tuning (the tune: training seed 1000, held-out seed 9000), and the training Ys of "
            "orders 1-2 come from the paper's training runs (scenario `training`, the same "
            f"base seed {ctx.seed}, R = {ctx.reps(minimum=2)}), rebuilt with each row's own "
            "config. Rows: " + rows_text + ".",
            "Bars (issue 14, held-out medians): beside a cell where one applies, ✓ when met, "
            "else **the value** and by how much it is missed. Ψ_F is the median over every "
            "robot and the pooled rate (false-positive time over healthy time); the Ψ_F bar "
            "is judged on the pooled rate, the stricter. `= paper`: the variant cannot change "
            "that row (signed Y admission acts only on Y, orders 1-2; recall slots only in the "
            "return-to-base closed loop).",
            f"### Single degrading robot (Table 2, order 0; {single_reps(ctx)} replicates)",
            *single,
            "### Complete failures H1-H3 (Fig. 10, N = 10)",
            *complete,
            "### Sudden drop to 2/3 (Fig. 11)",
            *sudden,
            *_ys(ctx),
            "### Several degrading robots (Fig. 8, closed loop with instant reset)",
            *multi,
            "### Closed-loop foraging (Table 3)",
            *forage,
            "### Bars",
            table(["bar", "met"], [[b, "yes" if ok else "**no**"] for b, ok in checks]),
            notes(*_why_single(d_single), *_why_sudden(d_sudden), *why_forage),
        ]
    )
    data = {"single": d_single, "complete": d_complete, "sudden": d_sudden, "multi": d_multi,
            "foraging": d_forage, "seed": ctx.seed, "single_reps": single_reps(ctx)}  # fmt: skip
    return Section("beyond", "Beyond the paper", body, [], data, checks)

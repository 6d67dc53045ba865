"""Fig. 10: complete failures H1-H3 of R1 at N = 2…10, offline orders 0 and 1.

§Spontaneous Faults and Environmental Variations (arXiv 2412.19942): R1 has the
failure from t = 0 (H1 both motors, H2 the left motor, H3 the sensor); order 1 runs
with Y_{M.C} / Y_{S.C} built from R1's order-0 detections at the largest N. The
comparison experiment reads the same results.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from aapd_tools.model.paratopes import CHANNEL_COLUMNS
from aapd_tools.model.repertoire import Candidate, Repertoire, build_repertoire
from aapd_tools.report.format import num
from aapd_tools.reproduce import paper
from aapd_tools.reproduce.context import Context, Offline, Section, summary_of
from aapd_tools.reproduce.experiments import charts
from aapd_tools.reproduce.experiments.common import R1, notes, table
from aapd_tools.reproduce.tasks import candidates_from
from aapd_tools.vocab import Channel, Fault

__all__ = ["FAULT_CHANNEL", "complete_results", "exp_complete"]

#: The channel each complete failure shows on.
FAULT_CHANNEL = {Fault.H1: Channel.motor, Fault.H2: Channel.motor, Fault.H3: Channel.sensor}
#: The failures whose R1 paratopes make up each channel's Y_C.
_Y_FAULTS = {Channel.motor: (Fault.H1, Fault.H2), Channel.sensor: (Fault.H3,)}


def _zeroth(ctx: Context, ns: list[int], reps: int) -> dict[tuple[Fault, int], Offline]:
    """Order 0 offline for every failure and N (telemetry kept for order 1)."""
    out: dict[tuple[Fault, int], Offline] = {}
    for h, ch in FAULT_CHANNEL.items():
        for n in ns:
            out[(h, n)] = ctx.offline(
                f"cf-{h}-{n}",
                "complete-failure",
                {"fault": h, "robots": n},
                (ch,),
                0,
                reps=reps,
                cleanup=False,
            )
    return out


def _r1_candidates(zero: dict[tuple[Fault, int], Offline], ch: Channel, n: int) -> list[Candidate]:
    """R1's order-0 candidates at N = n of the failures that make up ``ch``'s Y_C."""
    return [
        c for h in _Y_FAULTS[ch] for c in candidates_from(zero[(h, n)].results[0]) if c.robot == R1
    ]


def _first(
    ctx: Context,
    zero: dict[tuple[Fault, int], Offline],
    ys: dict[Channel, Repertoire],
    n_ref: int,
) -> dict[tuple[Fault, int], list[dict[str, Any]]]:
    """Order 1 for every failure and N with Y_C; at N = n_ref each replicate's own left out."""
    first: dict[tuple[Fault, int], list[dict[str, Any]]] = {}
    for (h, n), off in zero.items():
        ch = FAULT_CHANNEL[h]
        ys_here = [ys[ch]] * len(off.base)
        if n == n_ref:  # leave each replicate's own paratopes out (built on the executor)
            ys_here = ctx.build_repertoires(
                _r1_candidates(zero, ch, n_ref),
                [(base.run,) for base in off.base],
                order=1,
                config=ctx.config,
                channels=(ch,),
                dims={ch: CHANNEL_COLUMNS[ch]},
            )
        tasks = [
            dataclasses.replace(base, order=1, repertoire=y)
            for base, y in zip(off.base, ys_here, strict=True)
        ]
        first[(h, n)] = ctx.run(tasks)
        ctx.cleanup(off)
    return first


def complete_results(ctx: Context) -> dict[str, Any]:
    """Offline orders 0-1 for H1-H3 at every N, Y_{M.C}/Y_{S.C} from R1's detections.

    Full: every N = 2…10 with R replicates per point (the paper's grid); quick: N ∈ {3, 10}.
    """
    if "complete" in ctx.store:
        return ctx.store["complete"]
    ns = ctx.grid(tuple(range(2, 11)), (3, 10))
    reps = ctx.reps(minimum=2)
    zero = _zeroth(ctx, ns, reps)
    n_ref = max(ns)
    ys = {
        ch: build_repertoire(
            _r1_candidates(zero, ch, n_ref),
            order=1,
            config=ctx.config,
            channels=(ch,),
            dims={ch: CHANNEL_COLUMNS[ch]},
        )
        for ch in _Y_FAULTS
    }
    first = _first(ctx, zero, ys, n_ref)
    ctx.store["complete"] = {"zero": zero, "first": first, "ys": ys, "ns": ns, "reps": reps}
    return ctx.store["complete"]


def _rows(cr: dict[str, Any]) -> tuple[list[list[Any]], dict[str, Any], dict, dict, list]:
    """Table rows, data, the Ψ_T and Ψ_F series per failure and order, the N = 10 checks."""
    rows, data = [], {}
    series: dict[str, list[float]] = {}
    series_f: dict[str, list[float]] = {}
    checks = []
    for h, ch in FAULT_CHANNEL.items():
        for order in (0, 1):
            line = []
            line_f = []
            for n in cr["ns"]:
                res = cr["zero"][(h, n)].results[0] if order == 0 else cr["first"][(h, n)]
                s1 = summary_of(res, ch, robot=R1)
                s = summary_of(res, ch)
                pt, pf = s1.get("psi_t", math.nan), s.get("psi_f", math.nan)
                rows.append([h, order, n, num(pt), num(pf), num(s.get("fbeta"))])
                data[f"{h}-o{order}-{n}"] = {"psi_t": pt, "psi_f": pf}
                line.append(pt)
                line_f.append(pf)
                if order == 0 and n == max(cr["ns"]):
                    ok = (
                        math.isfinite(pt) and pt >= 0.9 and (pf if math.isfinite(pf) else 0) <= 0.05
                    )
                    checks.append((f"{h} at N = 10: Ψ_T ≈ 1, Ψ_F ≈ 0 (order 0)", ok))
            series[f"{h} Y{order}"] = line
            series_f[f"{h} Y{order}"] = line_f
    return rows, data, series, series_f, checks


def exp_complete(ctx: Context) -> Section:
    """Fig. 10: complete failures H1-H3 of R1 at N = 2…10, orders 0 and 1."""
    cr = complete_results(ctx)
    rows, data, series, series_f, checks = _rows(cr)
    fig = charts.panels(
        ctx.figures / "fig10_complete_failure.png",
        cr["ns"],
        {"median Ψ_T (R1)": series, "median Ψ_F (every robot)": series_f},
        xlabel="N",
        title="Fig. 10: complete failures H1-H3, orders 0 and 1",
    )
    ysz = [
        [name, num(paper.Y_SIZES[name].value, 0), cr["ys"][ch].size(ch), paper.Y_SIZES[name].source]
        for name, ch in (("Y_M.C", Channel.motor), ("Y_S.C", Channel.sensor))
    ]
    where = paper.PaperSection.spontaneous
    body = "\n\n".join(
        [
            f"R1 has the complete failure from t = 0 (H1: d_l = d_r = 0; H2: d_l = 0; H3: "
            f"d_S = 0), R2-RN static in (0.75, 1); offline, {cr['reps']} replicates per point. "
            "Ψ_T is R1's (median), Ψ_F over every robot, F_β (β = 1) time-pooled. Paper: order "
            "0 detects H1/H2 with Ψ_T = 1 for every N, H3 consistently only at N = 10; Ψ_F ≈ 0 "
            f"for N ≥ 3 (order 0) / N ≥ 5 (order 1) ({where}, Fig. 10).",
            table(["fault", "order", "N", "Ψ_T (R1)", "Ψ_F", "F_β"], rows),
            "Repertoires of complete failures (R1's order-0 detections at the largest N, "
            "leave-one-out for that N):",
            table(["repertoire", "paper", "ours", "source"], ysz),
            notes(
                "Our Y_C are larger than the paper's: every population above F is offered "
                "once, and the u test (G averaged over 11 offsets, u = 1.2) rejects only "
                "near-identical paratopes; an H2 robot circles, so its 5 s paratopes differ "
                "in turn phase and noise and most pass. The paper's 11/14 suggest a stricter "
                "test (see the max-offset variant in `calibration`).",
                "At N = 2, Ψ_F = 1: the healthy robot's only reference is the failed one, so "
                "both are outliers (the paper reports FPs at small N for the same reason)."
                if 2 in cr["ns"]
                else "",
                "Where Ψ_T of H3 is below 1 at small N, the reason is the paper's own: R1 is "
                "rarely within another robot's range, so γ = r_max most of the time "
                f"({where}, Fig. 10C).",
            ),
        ]
    )
    return Section(
        "complete-failure", "Complete failures H1-H3 (Fig. 10)", body, [fig], data, checks
    )

"""The tables commands print on a terminal (rich), every number through `report.format.num`."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from rich import box
from rich.table import Table

from aapd_tools.report.format import MISSING, num

__all__ = [
    "demo_robots_table",
    "demo_summary_table",
    "detections_table",
    "drift_table",
    "event_line",
    "ingest_table",
    "metrics_lines",
    "never_ran_lines",
    "print_detect",
    "print_runs",
    "runs_table",
    "trial_printer",
]


def ingest_table(out: Any, rows: int, robots: Mapping[str, Mapping[str, Any]]) -> Table:
    """``aapd ingest``'s per robot table: rows, time span, what was mapped."""
    table = Table(title=f"{out}: {rows} rows", title_justify="left")
    for col in ("robot", "rows", "from s", "to s", "pose", "moving", "power"):
        table.add_column(col)
    for robot, info in robots.items():
        table.add_row(
            robot, str(info["rows"]), num(info["first_s"]), num(info["last_s"]),
            info["sources"].get("x", ""), info.get("moving", ""), info.get("power", ""),
        )  # fmt: skip
    return table


#: The footer of ``aapd detect``'s table: what its words mean.
DETECT_FOOTER = (
    "computations: times the model weighed the robot's latest 50 s window (one per 50 s, "
    "or per stride where a config sets one; the first once 50 s are recorded); verdict "
    "'not judged': fewer than {min} computations, "
    "'never ran': none, so the robot was not watched, not found healthy. "
    "detections: onsets (the robot became detected); detected (s): total time the robot "
    "was flagged (held from one computation to the next; '–' where the model never "
    "ran); diagnosis: the sub-class of the matching learned paratope (left, right, both "
    "motors), 'undiagnosed' when the "
    f"repertoire has none that matches, '{MISSING}' without detections or at order 0; "
    "lowest d_est: the model's lowest estimate of how much of the motor or sensor is left "
    f"(1 = healthy) while detected, '{MISSING}' when never detected."
)


def detections_table(rows: Iterable[Mapping[str, Any]], min_computations: int = 3) -> Table:
    """``aapd detect``'s per run, robot and channel summary, with its footer."""
    table = Table(title="detections", caption=DETECT_FOOTER.format(min=min_computations),
                  caption_justify="left")  # fmt: skip
    for col in ("run", "robot", "channel", "computations", "verdict", "detections",
                "first onset (s)", "detected (s)", "diagnosis", "lowest d_est"):  # fmt: skip
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["run"], r["robot"], r["channel"], str(r["computations"]), r["verdict"],
            str(r["detections"]), num(r["first_onset_s"], 1),
            num(r["time_detected_s"] if r["computations"] else None, 1),  # never ran: –
            r["diagnosis"] or MISSING, num(r.get("d_est"), 2),
        )  # fmt: skip
    return table


def print_detect(res: Any, *, written: bool = True) -> None:
    """``aapd detect``'s result on stdout: the table, the metrics, what was not judged,
    what was written (the detections file and the ``--annotate`` MCAP)."""
    from aapd_tools.cli.common import out_console
    from aapd_tools.model.metrics import MIN_COMPUTATIONS

    def say(text: str) -> None:
        out_console.print(text, markup=False, highlight=False)

    out_console.print(detections_table(res.robots, MIN_COMPUTATIONS))
    for line in metrics_lines(res.metrics or {}):
        say(line)
    for line in never_ran_lines(res.warnings):
        say(line)
    judged = [r for r in res.robots if r["judged"]]
    if not judged:
        say(f"Nothing could be judged: no robot × channel got {MIN_COMPUTATIONS} computations "
            "of the model (the first needs a full 50 s window).")  # fmt: skip
        say("This is not a clean bill of health; give a longer recording.")
    elif len(judged) < len(res.robots):
        say(f"{len(res.robots) - len(judged)} of {len(res.robots)} robot × channel pairs "
            "were not judged (too few computations).")  # fmt: skip
    how = (f"order {res.order}, {res.matching} matching" if res.detector == "aapd"
           else f"detector {res.detector}")  # fmt: skip
    if written:
        say(f"wrote {res.out} ({res.rows} rows, {how})")
    if res.annotated is not None:
        a = res.annotated
        topics = len(a.to_dict()["detection_topics"])
        say(f"wrote {a.out}: the input's {a.input_messages} messages plus "
            f"{a.detection_messages} detection messages on {topics} topics (open it in "
            "Foxglove)")  # fmt: skip
    if res.warnings:
        say(f"{len(res.warnings)} warnings (on stderr)")


def metrics_lines(metrics: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """``aapd detect``'s pooled Ψ and median δ, one line per channel, and the earliness
    limit (the ideal detector's median Ψ_T at the median δ_TP beside the median Ψ_T)."""
    return [
        f"{ch}: Ψ_T {num(m['psi_t'])}  Ψ_F {num(m['psi_f'])}  "
        f"δ (TP onsets) {num(m['delta_tp'])}  δ (all) {num(m['delta_all'])}"
        "  (Ψ pooled over robots and runs, δ medians); earliness limit at δ_TP "
        f"{num(m.get('psi_t_limit'))} (median Ψ_T {num(m.get('psi_t_median'))})"
        + (f"; ρ(d_est, d_true) {num(m['d_est_rho'])}" if m.get("d_est_rho") is not None else "")
        + f"; latency {_latency(m)}; FP onsets per healthy robot-hour "
        f"{num(m.get('fp_per_robot_hour'), 2)}"
        for ch, m in metrics.items()
    ]


def _latency(m: Mapping[str, Any]) -> str:
    """Median latency (s: first detected faulty sample − first faulty sample) and how
    many faulty robots were never detected."""
    missed = m.get("latency_missed")
    tail = f" ({missed} faulty robot rows missed)" if missed else ""
    value = m.get("latency_s")
    return (f"{num(value, 1)} s" if value is not None else MISSING) + tail


def never_ran_lines(warnings: Iterable[str]) -> list[str]:
    """``sensor: never ran (the input has no ...)`` for each channel the model could not
    run on the input (its warning says why), so it reads as not watched, never as a
    blank or a clean row."""
    out: list[str] = []
    for w in warnings:
        head, sep, why = str(w).partition(" channel cannot run: ")
        ch = head.rsplit(" ", 1)[-1].rsplit(":", 1)[-1]
        if sep and ch and not any(line.startswith(f"{ch}: never ran") for line in out):
            out.append(f"{ch}: never ran ({why}); not watched, not found healthy")
    return out


def demo_robots_table(robots: Iterable[Mapping[str, Any]]) -> Table:
    """``aapd demo``'s per robot table, orders 0 and 1 side by side."""
    table = Table(
        title="Per robot: Ψ_T, Ψ_F and first onset (s) with Y_0 (order 0) and Y_1 (order 1)",
        box=box.SIMPLE_HEAD, pad_edge=False, caption_justify="left",
        caption="min d: the lowest true coefficient (d_true) of the run; onset: time of the "
        "first detection (s); diag Y1: the sub-class of the matching learned paratope at the "
        "first order-1 detection, 'undiagnosed' when none matches.",
    )  # fmt: skip
    for name in ("robot", "ch", "min d", "ΨT Y0", "ΨF Y0", "onset Y0", "ΨT Y1", "ΨF Y1",
                 "onset Y1", "diag Y1"):  # fmt: skip
        table.add_column(name, justify="left" if name in ("robot", "ch") else "right",
                         no_wrap=True)  # fmt: skip
    for r in robots:
        table.add_row(
            r["robot"], r["channel"], num(r["min_d_true"]),
            num(r["psi_t_0"]), num(r["psi_f_0"]), num(r["first_onset_s_0"], 0),
            num(r["psi_t_1"]), num(r["psi_f_1"]), num(r["first_onset_s_1"], 0),
            r["diagnosis_1"] or MISSING,
        )  # fmt: skip
    return table


def demo_summary_table(summary: Mapping[int, Mapping[str, Mapping[str, Any]]]) -> Table:
    """``aapd demo``'s medians per model order and channel."""
    table = Table(
        title="Summary (medians over robots; δ over onsets)", box=box.SIMPLE_HEAD, pad_edge=False
    )
    for name in ("order", "channel", "Ψ_T", "Ψ_F", "δ TP", "δ all", "TP onsets", "FP onsets"):
        table.add_column(name, justify="left" if name in ("order", "channel") else "right")
    for order, chans in sorted(summary.items()):
        for ch, s in chans.items():
            table.add_row(
                f"Y_{order}", ch, num(s["psi_t"]), num(s["psi_f"]), num(s["delta_tp"]),
                num(s["delta_all"]), str(s["tp_onsets"]), str(s["fp_onsets"]),
            )  # fmt: skip
    return table


def runs_table(runs: Iterable[Mapping[str, Any]], robots: Iterable[Mapping[str, Any]]) -> Table:
    """Many-input ``aapd detect``'s per run summary: status, robot × channel pairs not
    judged, robots detected, first onset."""
    by_run: dict[str, list[Mapping[str, Any]]] = {}
    for r in robots:
        by_run.setdefault(r["run"], []).append(r)
    table = Table(title="runs")
    for col in ("run", "status", "not judged", "robots detected", "detections",
                "first onset (s)", "note"):  # fmt: skip
        table.add_column(col)
    for run in runs:
        rows = by_run.get(run["run"], [])
        hit = sorted({f"{r['robot']} ({r['channel']})" for r in rows if r["detections"]})
        firsts = [r["first_onset_s"] for r in rows if r["first_onset_s"] is not None]
        short = sum(not r["judged"] for r in rows)
        table.add_row(
            run["run"], run["status"], f"{short} of {len(rows)}" if rows else MISSING,
            ", ".join(hit) or MISSING, str(sum(r["detections"] for r in rows)),
            num(min(firsts), 1) if firsts else MISSING, run.get("error") or "",
        )  # fmt: skip
    return table


def print_runs(res: Any) -> None:
    """Many-input ``aapd detect``'s result on stdout: the runs, the metrics, what was not
    judged, what was written."""
    from aapd_tools.cli.common import out_console
    from aapd_tools.model.metrics import MIN_COMPUTATIONS

    def say(text: str) -> None:
        out_console.print(text, markup=False, highlight=False)

    out_console.print(runs_table(res.runs, res.robots))
    for line in metrics_lines(res.metrics or {}):
        say(line)
    short = [r for r in res.robots if not r["judged"]]
    if short:
        say(f"{len(short)} of {len(res.robots)} robot × channel pairs were not judged (fewer "
            f"than {MIN_COMPUTATIONS} computations; per robot: {res.out}/_robots.csv)")  # fmt: skip
    det = res.settings.get("detector") or "aapd"
    say(f"wrote {res.out} ({len(res.runs) - len(res.failed)} of {len(res.runs)} runs, "
        f"{len(res.failed)} failed, detector {det})")  # fmt: skip
    if res.warnings or res.failed:
        say(f"{len(res.warnings) + len(res.failed)} warnings (on stderr)")


def drift_table(drift: Iterable[Any], limit: int = 60) -> Table:
    """``--golden``: what moved, one row per difference (the first ``limit``)."""
    rows = list(drift)
    title = "golden drift" + (f" (first {limit} of {len(rows)})" if len(rows) > limit else "")
    table = Table(title=title)
    for col in ("run", "what", "golden", "now"):
        table.add_column(col)
    for d in rows[:limit]:
        table.add_row(d.run, d.what, _cell(d.golden), _cell(d.now))
    return table


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return MISSING if v is None else str(v)


def trial_printer(
    objective: str, channels: tuple[str, ...], min_psi_t: float, sudden: int
) -> Callable[[int, float, bool], None]:
    """``aapd tune``'s progress on stderr: what the trial values mean (once, before the
    first), then each trial's value, whether it is feasible, and the best feasible so far."""
    from aapd_tools.cli.common import err_console
    from aapd_tools.tune.search import describe_objective

    best: list[float] = []  # the feasible values so far
    said: list[bool] = []  # the legend was printed

    def tick(number: int, value: float, feasible: bool) -> None:
        if not said:
            said.append(True)
            err_console.print(describe_objective(objective, channels, min_psi_t, sudden))
        if feasible:
            best.append(value)
        so_far = f"best feasible {max(best):.3f}" if best else "none feasible yet"
        err_console.print(f"trial {number}: {value:.3f} "
                          f"({'feasible' if feasible else 'infeasible'}; {so_far})")  # fmt: skip

    return tick


def event_line(ev: Any) -> str:
    """``aapd watch``'s line of an event: wall time, what, robot and channel, when."""
    from datetime import datetime

    at = "" if ev.t_s is None else f" at t = {ev.t_s:.1f} s"
    more = []
    if ev.kind == "detected":
        if ev.x is not None:
            more.append(f"x {ev.x:.2f}")
        if ev.d_est is not None:
            more.append(f"d_est {ev.d_est:.2f}")
        if ev.diagnosis:
            more.append(f"diagnosis {ev.diagnosis}")
    tail = f" ({', '.join(more)})" if more else ""
    return f"{datetime.now():%H:%M:%S} {ev.kind}: {ev.robot} {ev.channel}{at}{tail}"

"""Write a report folder: ``report.md``, ``report.html``, ``metrics.json`` and the PNG
figures, atomically.

`write_report` is what ``aapd report`` calls: read the detections files, compute the
metrics per (scenario, order, channel), draw the figures and the page
(`aapd_tools.report.page`: one self-contained HTML file) into a temporary sibling of the
output folder and rename it into place (`aapd_tools.atomic.atomic_dir`), so a failure
leaves no half report. An existing folder is refused before any work unless ``force``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, NamedTuple

from aapd_tools import __version__
from aapd_tools.atomic import atomic_dir, check_outputs
from aapd_tools.model.metrics import FIRST_COMPUTATION, MIN_COMPUTATIONS, MetricsConfig, jsonable
from aapd_tools.report import figures, frontier, page, tables
from aapd_tools.report.collect import ReportData, collect, metrics_document
from aapd_tools.report.inputs import DetectionsInput, load_detections
from aapd_tools.report.severity import severity_lines

__all__ = [
    "CAPTIONS",
    "MAX_TIMELINES",
    "ReportResult",
    "figure_lines",
    "html_sections",
    "render_markdown",
    "summary_json",
    "write_report",
]

#: Timeline figures drawn at most (one per run); the report says how many were left out.
MAX_TIMELINES = 12


class ReportResult(NamedTuple):
    """What `write_report` wrote.

    Attributes:
        out: the report folder.
        files: names of the files in it.
        summary: ``metrics.json``'s ``summary`` (per channel, all inputs).
        groups: ``metrics.json``'s ``groups``.
        ground_truth: whether metrics could be computed.
        warnings: every warning of the inputs and of the report (report.md lists them).
    """

    out: Path
    files: list[str]
    summary: dict[str, Any]
    groups: list[dict[str, Any]]
    ground_truth: bool
    warnings: list[str]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def _draw_all(data: ReportData, tmp: Path, max_timelines: int) -> tuple[list[str], str]:
    """Draw every figure into ``tmp``; return (file names, notes on figures left out)."""
    names: list[str] = []
    notes: list[str] = []
    for fn, name in (
        (figures.draw_orders, "orders.png"),
        (figures.draw_groups, "groups.png"),
        (figures.draw_diagnosis, "diagnosis.png"),
        (frontier.draw_frontier, "frontier.png"),
    ):
        if fn(data, tmp / name) is not None:
            names.append(name)
    if data.ground_truth and (why := figures.orders_left_out(data)):
        notes.append(f"No orders.png (Ψ and δ per model order, Fig. 6): {why}.")
    why = figures.groups_left_out(data)
    if why and data.ground_truth and len(data.onsets):
        notes.append(f"No groups.png (δ and onset counts against N, Figs. 7-8): {why}.")
    runs = [(i, r) for i in data.inputs for r in i.runs]
    cut = runs[:max_timelines]
    for inp, run in cut:
        rows = data.rows[(data.rows["file"] == inp.name) & (data.rows["run"] == run)]
        name = f"timeline-{_slug(inp.name)}-{_slug(run)}.png"
        figures.draw_timeline(inp, run, rows, tmp / name, d0=data.config.d0)
        names.append(name)
    if len(runs) > len(cut):
        notes.append(
            f"Timelines drawn for the first {len(cut)} of {len(runs)} runs "
            f"(raise --max-timelines for more)."
        )
    return names, "\n\n".join(notes)


#: Captions of the report's figures (a timeline's is made from its name).
CAPTIONS = {
    "orders.png": "Ψ_T/Ψ_F (row i) and δ (row ii) per model order (paper Fig. 6).",
    "groups.png": "δ and TP/FP onset counts against the grouping variable (Figs. 7-8).",
    "diagnosis.png": "True categories and diagnoses of motor detections (Fig. 9).",
    "frontier.png": "The earliness limit: median Ψ_T of the ideal detector against δ "
    "(lines), each group's detector at (δ_TP, Ψ_T) (points) and the limit at its δ_TP "
    "(dashes).",
}


def figure_lines(name: str) -> list[str]:
    """A figure's Markdown: the image and its caption."""
    cap = CAPTIONS.get(name, f"Run timeline: {name[len('timeline-') : -4]}.")
    return [f"![{name}]({name})", "", cap, ""]


def render_markdown(data: ReportData, figure_names: Sequence[str], timeline_note: str) -> str:
    """The ``report.md`` text: the head, what was read, the metrics (with ground truth),
    the robots, the onsets and the figures."""
    lines = _head_lines(data)
    if len(data.rows) == 0:
        lines += ["**The detections files have no rows**: nothing to measure or draw.", ""]
    elif not data.ground_truth:
        lines += [
            "**Metrics need ground truth** (d_l, d_r, d_s in the telemetry, as the "
            "simulator writes); these detections have none (real bags?), so Ψ_T, Ψ_F, δ "
            "and diagnosis accuracy are not computed. The detections and per-robot "
            "timelines follow.",
            "",
        ]
    else:
        lines += _metrics_lines(data)
    lines += _robot_lines(data)
    for name in figure_names:
        lines += figure_lines(name)
    if timeline_note:
        lines += [timeline_note, ""]
    return "\n".join(lines)


def _head_lines(data: ReportData) -> list[str]:
    """Title and settings, the warnings, what was read, the peers side by side."""
    cfg = data.config
    count = (
        "from each robot's first computation"
        if cfg.count_from == FIRST_COMPUTATION
        else "over the whole run"
    )
    matching = sorted({_matching(i.meta.get("aapd.config", "")) for i in data.inputs} - {""})
    lines = [
        "# AAPD detection report",
        "",
        f"aapd-tools {__version__}. d0 = {cfg.d0:g}, β = {cfg.beta:g}, time counted {count}"
        + (f", matching reading: {', '.join(matching)}" if matching else "")
        + ".",
        "",
    ]
    if data.warnings:
        lines += ["## Warnings", "", "What the inputs' stages reported (reading the bags, "
                  "the model, too little to judge):", ""]  # fmt: skip
        lines += [f"- {w}" for w in data.warnings] + [""]
    lines += ["## What was read", "", tables.inputs_table(data), ""]
    if peers := page.peers_table(data):
        lines += [
            "## Detectors side by side",
            "",
            "The inputs hold several detectors (AAPD and its peers): each one's medians "
            "over its own files, its latency (first faulty sample to the first detected "
            "while faulty) and its false-positive onsets per healthy robot-hour.",
            "",
            peers,
            "",
        ]
    return lines


def _metrics_lines(data: ReportData) -> list[str]:
    """With ground truth: Table 2's layout, every group, the earliness limit, diagnosis."""
    cfg = data.config
    lines = [
        "## Medians (layout of the paper's Table 2)",
        "",
        "Medians over robots and runs, as the paper's boxplots: Ψ_T over the rows "
        "(run × robot) where it is defined, i.e. robots that were faulty "
        f"(d_true ≤ {cfg.d0:g}) at some time; Ψ_F over every row where it is "
        "defined (robots healthy at some time); δ over detection onsets. The paper's "
        "Table 2 takes its medians over the degrading robot's per-run values.",
        "",
        tables.table2(data),
        "",
        "## Every group: medians [IQR], pooled values",
        "",
        "Pooled values are time-pooled over all rows of the group (the quality floors "
        "use these); F_β from pooled TP/FP/FN time; FP/robot-h: false-positive onsets "
        "per healthy robot-hour (the alarms an operator counts), pooled.",
        "",
        tables.groups_table(data.groups),
        "",
        "## How early was possible (the earliness limit)",
        "",
        "An ideal detector that fires at the first computation where the true "
        "coefficient is ≤ δ and stays on, counted like Ψ_T over the same rows: "
        "'Ψ_T possible at δ_TP' is its median Ψ_T at the group's median δ_TP, the gap "
        "is that minus the detector's median Ψ_T (frontier.png draws each group's "
        "curve with its detector as a point).",
        "",
        *(f"- {line}" for line in frontier.frontier_lines(data)),
        "",
        frontier.frontier_table(data),
        "",
    ]
    diag = tables.diagnosis_table(data.groups)
    if diag:
        lines += [
            "## Diagnosis (motor sub-class)",
            "",
            "True category at each onset from d_l/d_r (both, left, right, "
            "false-positive); accuracy over diagnosed onsets, with and without the "
            "onsets whose true category is false-positive.",
            "",
            diag,
            "",
        ]
    return lines


def _robot_lines(data: ReportData) -> list[str]:
    """Per robot, severity, the onsets, and the figures' heading."""
    cfg = data.config
    return [
        "## Per robot",
        "",
        f"computations: how often the model weighed the robot's window (Eq. (2), one per "
        f"|W|); verdict 'not judged': fewer than {cfg.min_computations}, 'never ran': none "
        "(too little recording to say anything, not a clean bill of health).",
        "",
        tables.robots_table(data),
        "",
        *severity_lines(data.inputs, cfg.d0),
        "## Detections (onsets)",
        "",
        tables.onsets_table(data),
        "",
        "## Figures",
        "",
    ]


#: report.md sections report.html leaves out: it shows them its own way (the verdict,
#: warnings and provenance at the top, the robot table and timelines interactive).
_HTML_SKIPS = ("Warnings", "What was read", "Per robot", "Figures")


def html_sections(markdown: str, figure_names: Sequence[str]) -> list[tuple[str, str]]:
    """(heading, body) of the report.md sections report.html shows below its own parts,
    and the figures other than the run timelines and the frontier (which the page draws
    interactively)."""
    out: list[tuple[str, str]] = []
    for block in ("\n" + markdown).split("\n## ")[1:]:
        head, _, body = block.partition("\n")
        if head.strip() not in _HTML_SKIPS:
            out.append((head.strip(), body))
    figs = [n for n in figure_names if not n.startswith("timeline-") and n != "frontier.png"]
    if figs:
        out.append(("Figures", "\n".join(line for n in figs for line in figure_lines(n))))
    return out


def _matching(config_json: str) -> str:
    try:
        doc = json.loads(config_json)
    except (json.JSONDecodeError, TypeError):
        return ""
    if isinstance(doc, dict):
        value = doc.get("matching", "")
        return value if isinstance(value, str) else ""
    return ""


def _shown(item: DetectionsInput, out: Path) -> DetectionsInput:
    """Name an input relative to the report folder's parent when it lies inside it.

    So a report written beside its detections (``aapd demo``, ``aapd report d.parquet
    --out r``) names them by their place next to the report, not by the (possibly
    temporary) path they were read from; other paths are shown as given.
    """
    try:
        rel = item.path.resolve().relative_to(out.resolve().parent)
    except ValueError:
        return item
    return replace(item, shown=str(rel))


def write_report(
    paths: Sequence[Path | str],
    out: Path | str,
    *,
    d0: float = 0.75,
    beta: float = 1.0,
    count_from: str | int = FIRST_COMPUTATION,
    force: bool = False,
    max_timelines: int = MAX_TIMELINES,
    min_computations: int = MIN_COMPUTATIONS,
) -> ReportResult:
    """Read detections files and write ``out/`` with report.md, report.html, metrics.json
    and PNGs.

    Args:
        paths: detections Parquet files (`aapd_tools.model.timeline`).
        out: the report folder (must not exist unless ``force``).
        d0: faulty when d_true ≤ d0.
        beta: β of F_β.
        count_from: ``"first-computation"`` or ``0``.
        force: replace an existing folder.
        max_timelines: at most this many per-run timeline figures.
        min_computations: fewer computations per robot × channel: "not judged".

    Raises:
        ReportError, TelemetryError: an input is missing or not a detections file.
        OutputError: ``out`` exists (without ``force``) or cannot be written.
        ConfigError: bad d0 / beta / count_from.
    """
    cfg = MetricsConfig(d0=d0, beta=beta, count_from=count_from, min_computations=min_computations)
    out = Path(out)
    check_outputs({"--out": out}, inputs=paths, force=force, folders=["--out"])
    data = collect([_shown(i, out) for i in load_detections(paths)], cfg)
    doc = metrics_document(data)
    with atomic_dir(out, force=force) as tmp:
        names, note = _draw_all(data, tmp, max(0, int(max_timelines)))
        (tmp / "metrics.json").write_text(
            json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"
        )
        text = render_markdown(data, names, note)
        (tmp / "report.md").write_text(text)
        (tmp / "report.html").write_text(
            page.page_html(data, html_sections(text, names), lambda n: page.png_uri(tmp / n)),
            encoding="utf-8",
        )
    files = sorted(["report.md", "report.html", "metrics.json", *names])
    return ReportResult(out, files, doc["summary"], doc["groups"], data.ground_truth, data.warnings)


def summary_json(result: ReportResult) -> dict[str, Any]:
    """The ``--json`` object of ``aapd report``: where, what, and the summaries."""
    return jsonable(
        {
            "out": str(result.out),
            "files": result.files,
            "ground_truth": result.ground_truth,
            "warnings": result.warnings,
            "summary": result.summary,
            "groups": [
                {k: g[k] for k in ("scenario", "order", "order_name", "channel", "summary")}
                for g in result.groups
            ],
        }
    )

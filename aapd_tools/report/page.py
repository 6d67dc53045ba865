"""``report.html``: the report as one self-contained page (no request ever leaves it).

`render_page` writes one HTML file with its styles, its script
(``aapd_tools/data/report.js``, vanilla JavaScript drawing inline SVG: docs/decisions.md,
"HTML report") and its data inline: a JSON document in a ``<script
type="application/json">`` tag (every ``<``, ``>`` and ``&`` written as a ``\\u`` escape,
so no text in it can close the tag). A Content-Security-Policy allows only that script
(by its hash), inline styles and ``data:`` images: the browser itself refuses any other
request. Text that comes from the inputs (robot, run and file names, warnings, commands)
is escaped here or set with ``textContent`` by the script, never parsed as markup.

What the page embeds is what the eye can use (docs/decisions.md, "HTML report"): per
file, run, robot and channel the samples where the model computed (one point per
computation, Eq. (2) once per |W| or stride) plus each block's first and last sample, the
ground truth and ``d_est`` there, the strongest population ``x`` above F, and the
detection spans as intervals and onsets as times, not every 6 Hz sample; so an N = 200,
15-minute run and an 8-hour N = 20 run stay well under 20 MB.

`page_document` is the data; `page_html` the page from the data and the Markdown
sections the report also writes (converted by `aapd_tools.report.markdown`);
`sections_page` is the plain variant for REPRODUCTION.html.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aapd_tools import __version__
from aapd_tools.errors import AapdError
from aapd_tools.model.judged import Verdict, verdict
from aapd_tools.model.metrics import jsonable, summarise
from aapd_tools.model.timeline import CHANNELS
from aapd_tools.report import frontier
from aapd_tools.report.collect import ReportData
from aapd_tools.report.figures import natural_key
from aapd_tools.report.format import num
from aapd_tools.report.inputs import DetectionsInput, order_name
from aapd_tools.report.markdown import to_html
from aapd_tools.report.tables import md_table
from aapd_tools.units import NS_PER_S, SAMPLE_PERIOD_S

__all__ = [
    "MAX_POINTS",
    "embed_json",
    "page_document",
    "page_html",
    "peers_table",
    "png_uri",
    "sections_page",
]

#: A series longer than this (points per robot × channel) keeps every k-th computation
#: (onsets, first and last samples always kept): 8 h at a computation every 5 s is 5760.
MAX_POINTS = 6000


def _asset(name: str) -> str:
    path = Path(__file__).resolve().parents[1] / "data" / name  # package data
    return path.read_text(encoding="utf-8")


def embed_json(doc: Any) -> str:
    """JSON safe inside a ``<script>`` element (``<``, ``>``, ``&`` as ``\\u`` escapes)."""
    text = json.dumps(jsonable(doc), separators=(",", ":"), allow_nan=False, sort_keys=True)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def png_uri(path: Path) -> str | None:
    """A PNG file as a ``data:`` URI (None when it is not there)."""
    try:
        raw = path.read_bytes()
    except OSError:
        return None
    return "data:image/png;base64," + base64.b64encode(raw).decode("ascii")


def _r(values: np.ndarray, digits: int = 4) -> list[float | None]:
    """Rounded floats with None for NaN (JSON null)."""
    v = np.round(np.asarray(values, dtype=float), digits)
    return [None if not math.isfinite(x) else float(x) for x in v.tolist()]


def _threshold(meta: dict[str, str]) -> float | None:
    """The detection threshold F from the detections' ``aapd.config`` (None for a peer's
    detections: they have no populations)."""
    if (meta.get("aapd.detector") or "aapd") != "aapd":
        return None
    try:
        doc = json.loads(meta.get("aapd.config", "") or "{}")
    except ValueError:
        return None
    f = doc.get("F") if isinstance(doc, dict) else None
    return float(f) if isinstance(f, int | float) else None


def _series(inp: DetectionsInput, thin: int = MAX_POINTS) -> list[dict[str, Any]]:
    """Per run, robot and channel block of ``inp``: the points and spans the page draws."""
    tl = inp.timeline
    if len(tl) == 0:
        return []
    keys = ("run", "robot", "channel")
    codes = np.stack([tl[c].cat.codes.to_numpy().astype(np.int64) for c in keys])  # [3, n]
    names = {c: [str(x) for x in tl[c].cat.categories] for c in keys}
    n = len(tl)
    new = np.ones(n, dtype=bool)
    new[1:] = (codes[:, 1:] != codes[:, :-1]).any(axis=0)
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], n)  # exclusive
    t = tl["t_ns"].to_numpy() / NS_PER_S
    computed = tl["computed"].to_numpy(dtype=bool)
    detected = tl["detected"].to_numpy(dtype=bool)
    onset = tl["onset"].to_numpy(dtype=bool)
    col = {c: tl[c].to_numpy(dtype=float, na_value=np.nan) for c in
           ("d_l", "d_r", "d_s", "d_true", "d_est", "x")}  # fmt: skip
    diag = tl["diagnosis"].astype(object).to_numpy()
    # detection spans: rising and falling edges of `detected` within each block
    d = detected.astype(np.int8)
    rise = d.copy()
    rise[1:] -= d[:-1]
    rise[starts] = d[starts]
    fall = d.copy()
    fall[:-1] -= d[1:]
    fall[ends - 1] = d[ends - 1]
    span_a, span_b = np.flatnonzero(rise == 1), np.flatnonzero(fall == 1)
    out = []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        keep = np.flatnonzero(computed[a:b]) + a
        if len(keep) > thin:
            keep = keep[:: math.ceil(len(keep) / thin)]
        keep = np.unique(np.concatenate([[a, b - 1], keep, np.flatnonzero(onset[a:b]) + a]))
        run, robot, ch = (names[c][int(codes[k, a])] for k, c in enumerate(keys))
        sa = span_a[(span_a >= a) & (span_a < b)]
        sb = span_b[(span_b >= a) & (span_b < b)]
        curves = ("d_l", "d_r") if ch == "motor" else ("d_s",)
        s: dict[str, Any] = {
            "file": inp.name, "run": run, "robot": robot, "channel": ch,
            "t": _r(t[keep], 2),
            "computed": computed[keep].astype(int).tolist(),
            "d_true": _r(col["d_true"][keep]),
            "d_est": _r(col["d_est"][keep]),
            "x": _r(col["x"][keep]),
            "curves": {c: _r(col[c][keep]) for c in curves if np.isfinite(col[c][a:b]).any()},
            "spans": [[round(float(t[i]), 2), round(float(t[j]) + SAMPLE_PERIOD_S, 2)]
                      for i, j in zip(sa.tolist(), sb.tolist(), strict=True)],
            "onsets": [[round(float(t[i]), 2), diag[i] if isinstance(diag[i], str) else None]
                       for i in (np.flatnonzero(onset[a:b]) + a).tolist()],
            "t0": round(float(t[a]), 2),
            "t1": round(float(t[b - 1]) + SAMPLE_PERIOD_S, 2),
            "detected_s": round(float(detected[a:b].sum()) * SAMPLE_PERIOD_S, 2),
        }  # fmt: skip
        out.append(s)
    return out


def _key(file: str, run: str, robot: str, channel: str) -> str:
    return "\x1f".join((file, run, robot, channel))


def _profile_names() -> dict[str, str]:
    """Config hash → profile name of the committed profiles (`aapd_tools.model.profiles`)."""
    from aapd_tools.model.profiles import PROFILES, profile_config

    out: dict[str, str] = {}
    for name in PROFILES:
        try:
            out.setdefault(profile_config(name).config_hash(), name)
        except (AapdError, OSError):  # a profile that does not load names nothing
            continue
    return out


def _provenance(data: ReportData) -> list[dict[str, Any]]:
    profiles = _profile_names() if any("aapd.config_hash" in i.meta for i in data.inputs) else {}
    out = []
    for i in data.inputs:
        m = i.meta
        h = m.get("aapd.config_hash", "")
        detector = m.get("aapd.detector") or "aapd"
        try:
            inputs = json.loads(m.get("aapd.inputs", "") or "[]")
        except ValueError:
            inputs = [m["aapd.inputs"]]
        out.append({
            "file": i.shown or str(i.path),
            "command": m.get("aapd.command", ""),
            "inputs": [str(x) for x in inputs] if isinstance(inputs, list) else [str(inputs)],
            "detector": detector,
            "order": order_name(i.order),
            "profile": (f"{profiles[h]} (config {h})" if h in profiles
                        else f"custom config {h}" if h else ""),
            "scenario": i.title or i.label,
            "source": m.get("aapd.source", ""),
            "seed": m.get("aapd.seed", ""),
            "version": m.get("aapd.detect_version", "") or m.get("aapd.version", ""),
            "runs": len(i.runs),
        })  # fmt: skip
    return out


def _verdict_line(data: ReportData, rows: list[dict[str, Any]]) -> str:
    """The page's first line: how many robot × channel rows were detected, judged, ..."""
    counts = {v.value: 0 for v in Verdict}
    for r in rows:
        counts[r["verdict"]] += 1
    det = [r for r in rows if r["verdict"] == Verdict.detected]
    if not rows:
        return "No robot in the detections: nothing to judge."
    names = sorted({r["robot"] for r in det})
    head = (f"{len(names)} robot{'s' if len(names) != 1 else ''} detected "
            f"({', '.join(names[:6])}{', …' if len(names) > 6 else ''})" if names
            else "No robot detected")  # fmt: skip
    rest = [f"{counts[v]} {v}" for v in ("not detected", "not judged", "never ran") if counts[v]]
    line = f"{head}: {counts['detected']} of {len(rows)} robot × channel rows detected"
    line += f", {', '.join(rest)}" if rest else ""
    if data.ground_truth:
        parts = []
        for ch, s in data.summary.items():
            parts.append(f"{ch} Ψ_T {num(s['psi_t'])}, Ψ_F {num(s['psi_f'])}, "
                         f"δ_TP {num(s['delta_tp'])}")  # fmt: skip
        line += "; medians: " + "; ".join(parts)
    else:
        line += "; no ground truth: Ψ_T, Ψ_F and δ not computed"
    return line + "."


def _rows(data: ReportData, series: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The robot × channel table: one entry per metrics row, with its series key, in
    file, run, robot (natural order: tb3_2 before tb3_10) and channel order."""
    o = data.onsets
    diag: dict[str, list[str]] = {}
    for x in o.itertuples(index=False):
        if isinstance(x.diagnosis, str):
            diag.setdefault(_key(x.file, str(x.run), str(x.robot), str(x.channel)), []).append(
                x.diagnosis)
    out = []
    n_min = data.config.min_computations
    for x in data.rows.itertuples(index=False):
        key = _key(x.file, str(x.run), str(x.robot), str(x.channel))
        s = series.get(key, {})
        est = [v for v in s.get("d_est", []) if v is not None]
        labels = diag.get(key, [])
        out.append({
            "key": key, "file": x.file, "run": str(x.run), "robot": str(x.robot),
            "channel": str(x.channel),
            "verdict": verdict(int(x.computations), int(x.onsets), n_min).value,
            "computations": int(x.computations), "onsets": int(x.onsets),
            "first_onset_s": x.first_onset_s, "detected_s": s.get("detected_s"),
            "d_est": min(est) if est else None,
            "diagnosis": max(set(labels), key=labels.count) if labels else "",
            "psi_t": x.psi_t, "psi_f": x.psi_f, "delta": x.delta_first,
            "latency_s": getattr(x, "latency_s", None),
            "fp_onsets": int(x.fp_onsets),
        })  # fmt: skip
    files = {i.name: k for k, i in enumerate(data.inputs)}
    out.sort(key=lambda r: (files.get(r["file"], 0), natural_key(r["run"]),
                            natural_key(r["robot"]), _channel_order(r["channel"])))  # fmt: skip
    return out


def _channel_order(ch: str) -> tuple[int, str]:
    """Motor, sensor, then a channel file's channels by name."""
    return (CHANNELS.index(ch), "") if ch in CHANNELS else (len(CHANNELS), ch)


def _frontier(data: ReportData) -> list[dict[str, Any]]:
    out = []
    titles = {i.label: i.title or i.label for i in data.inputs}
    for g in frontier.frontier_groups(data):
        curve = g.summary.get("psi_t_limit_curve") or {}
        out.append({
            "label": f"{titles.get(g.label, g.label)} · {order_name(g.order)}",
            "channel": g.channel,
            "curve": sorted([float(k), v] for k, v in curve.items()),
            "point": [g.summary.get("delta_tp"), g.summary.get("psi_t")],
            "limit": g.summary.get("psi_t_limit"),
        })  # fmt: skip
    return out


def peers_table(data: ReportData) -> str | None:
    """Markdown: AAPD and its peers side by side, per detector and channel (None when
    the inputs hold one detector). Ψ_T, Ψ_F and δ_TP medians as the paper's; latency
    (median s, rows missed) and FP onsets per healthy robot-hour
    (`aapd_tools.model.latency`); F_β pooled."""
    det = {i.name: (i.meta.get("aapd.detector") or "aapd") for i in data.inputs}
    if len(set(det.values())) < 2 or len(data.rows) == 0:
        return None
    rows_det = data.rows["file"].map(det)
    ons_det = data.onsets["file"].map(det)
    header = ["detector", "channel", "robot rows", "Ψ_T", "Ψ_F", "δ TP", "latency s (median)",
              "faulty rows missed", "FP onsets / robot-hour", "F_β (pooled)"]  # fmt: skip
    out = []
    for name in dict.fromkeys(det.values()):
        summ = summarise(data.rows[(rows_det == name).to_numpy()],
                         data.onsets[(ons_det == name).to_numpy()], data.config)  # fmt: skip
        for ch in CHANNELS:
            s = summ.get(ch)
            if s is None:
                continue
            out.append([name, ch, s["robots"], s["psi_t"], s["psi_f"], s["delta_tp"],
                        s["latency_s"], f"{s['latency_missed']} of {s['latency_faulty_rows']}",
                        s["fp_per_robot_hour"], s["fbeta"]])  # fmt: skip
    return md_table(header, out)


def page_document(data: ReportData) -> dict[str, Any]:
    """The JSON the page's script reads (module docstring)."""
    series: dict[str, dict[str, Any]] = {}
    for inp in data.inputs:
        f = _threshold(inp.meta)
        for s in _series(inp):
            s["F"] = f
            series[_key(s["file"], s["run"], s["robot"], s["channel"])] = s
    rows = _rows(data, series)
    for s in series.values():
        s.pop("detected_s", None)
    return {
        "version": __version__,
        "d0": data.config.d0,
        "ground_truth": data.ground_truth,
        "verdict": _verdict_line(data, rows),
        "files": len(data.inputs),
        "runs": len(data.runs) if len(data.runs) else 0,
        "rows": rows,
        "series": series,
        "frontier": _frontier(data),
    }


_CSP = ("default-src 'none'; script-src '{script}'; style-src 'unsafe-inline'; "
        "img-src data:; base-uri 'none'; form-action 'none'")  # fmt: skip


def _page(title: str, body: str, script: str = "") -> str:
    """A whole page: the CSP, the styles, the body and (optionally) the script."""
    digest = base64.b64encode(hashlib.sha256(script.encode("utf-8")).digest()).decode("ascii")
    csp = _CSP.format(script=f"sha256-{digest}" if script else "none")
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f'<meta http-equiv="Content-Security-Policy" content="{html.escape(csp)}">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_asset('report.css')}</style>",
        "</head><body>",
        body,
        f"<script>{script}</script>" if script else "",
        "</body></html>",
        "",
    ])  # fmt: skip


def _esc(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _provenance_html(prov: list[dict[str, Any]]) -> str:
    head = ["file", "runs", "detector", "order", "profile / config", "scenario", "source",
            "seed", "version", "inputs", "command"]  # fmt: skip
    keys = ["file", "runs", "detector", "order", "profile", "scenario", "source", "seed",
            "version", "inputs", "command"]  # fmt: skip
    rows = []
    for p in prov:
        cells = []
        for k in keys:
            v = p[k]
            if k == "inputs":
                shown = ", ".join(v[:5]) + (f" … ({len(v)} in all)" if len(v) > 5 else "")
                cells.append(f"<td>{_esc(shown or '–')}</td>")
            elif k == "command":
                cells.append(f"<td><code>{_esc(v)}</code></td>" if v else "<td>–</td>")
            else:
                cells.append(f"<td>{_esc(v if v != '' else '–')}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return ('<div class="table-wrap"><table class="md"><thead><tr>'
            + "".join(f"<th>{_esc(h)}</th>" for h in head) + "</tr></thead><tbody>"
            + "".join(rows) + "</tbody></table></div>")  # fmt: skip


def page_html(
    data: ReportData,
    sections: Sequence[tuple[str, str]],
    image: Callable[[str], str | None],
) -> str:
    """``report.html``: verdict, warnings, provenance, the robot table, the timeline, the
    frontier, then the report's Markdown sections (tables and figures) as HTML.

    Args:
        data: the report's data.
        sections: (heading, Markdown body) of the report.md sections to show below.
        image: figure file name → ``data:`` URI (or None: left out).
    """
    doc = page_document(data)
    warn = "".join(f"<li>{_esc(w)}</li>" for w in data.warnings)
    parts = [
        '<header><h1>AAPD detection report</h1>',
        f'<p id="verdict" class="verdict">{_esc(doc["verdict"])}</p></header>',
        '<nav id="toc"><a href="#at-a-glance">At a glance</a> · <a href="#robots">Robots</a>'
        ' · <a href="#timeline">Timeline</a>'
        + (' · <a href="#frontier">Earliness frontier</a>' if doc["frontier"] else "")
        + "".join(f' · <a href="#sec-{k}">{_esc(h)}</a>' for k, (h, _) in enumerate(sections))
        + "</nav>",
    ]
    if data.warnings:
        parts += ['<section id="warnings"><h2>Warnings</h2>',
                  "<p>What the recording lacked and what was not judged (the inputs' "
                  "stages and the report):</p>",
                  f'<ul class="warnings">{warn}</ul></section>']  # fmt: skip
    parts += [
        '<section id="provenance"><h2>Provenance</h2>',
        f"<p>aapd-tools {_esc(__version__)}; d0 = {data.config.d0:g}, β = "
        f"{data.config.beta:g}, verdict 'not judged' below {data.config.min_computations} "
        "computations.</p>",
        _provenance_html(_provenance(data)),
        "</section>",
        '<section id="at-a-glance"><h2>Detections at a glance</h2>',
        '<p class="hint">Per run, each robot × channel with a detection, earliest first: '
        "its detection spans (motor red, sensor blue). Click a row for its timeline.</p>",
        '<div id="glance"></div></section>',
        '<section id="robots"><h2>Robots × channels</h2>',
        '<div class="controls"><label>verdict <select id="verdict-filter">'
        '<option value="">all</option>'
        + "".join(f'<option value="{v.value}">{v.value}</option>' for v in Verdict)
        + '</select></label> <label>robot <input id="name-filter" type="search" '
        'placeholder="filter by name"></label> <span id="row-count"></span></div>',
        '<div class="table-wrap tall"><table id="robot-table" class="data"><thead></thead>'
        "<tbody></tbody></table></div>",
        "<p class=\"hint\">Click a column to sort, a row to open its timeline.</p></section>",
        '<section id="timeline"><h2>Timeline <span id="timeline-title"></span></h2>',
        '<div class="controls"><span>channel <span id="channel-switch"></span></span> '
        '<button id="zoom-in" type="button">zoom in</button> '
        '<button id="zoom-out" type="button">zoom out</button> '
        '<button id="zoom-reset" type="button">reset</button> '
        '<span class="hint">wheel: zoom, drag: pan, double-click: reset</span></div>',
        '<div class="chart-wrap"><div id="chart" class="chart"></div>'
        '<div id="tooltip" class="tooltip" hidden></div></div>',
        '<p id="legend" class="hint"></p></section>',
    ]
    if doc["frontier"]:
        parts += ['<section id="frontier"><h2>Earliness frontier</h2>',
                  "<p>The ideal detector's median Ψ_T against δ (lines; it fires at the first "
                  "computation where the true coefficient is ≤ δ and stays on) and each "
                  "group's detector at (δ_TP, Ψ_T) (points).</p>",
                  '<div id="frontier-chart" class="chart"></div></section>']  # fmt: skip
    for k, (head, body) in enumerate(sections):
        parts += [f'<section id="sec-{k}" class="md"><h2>{_esc(head)}</h2>',
                  to_html(body, image), "</section>"]  # fmt: skip
    parts.append(f'<script id="report-data" type="application/json">{embed_json(doc)}</script>')
    return _page("AAPD detection report", "\n".join(parts), _asset("report.js"))


def sections_page(title: str, markdown: str, image: Callable[[str], str | None]) -> str:
    """A Markdown document (REPRODUCTION.md) as one page: no script, figures inline."""
    return _page(title, f'<main class="md">{to_html(markdown, image)}</main>')

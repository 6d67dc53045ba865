// aapd report.html: the robot table, the per robot × channel timeline and the earliness
// frontier, drawn as inline SVG from the JSON in #report-data. No library, no request.
// Text from the data is only ever set with textContent (never parsed as markup).
"use strict";
(function () {
  const doc = JSON.parse(document.getElementById("report-data").textContent);
  const SVG = "http://www.w3.org/2000/svg";
  const COLORS = { d_l: "#1f77b4", d_r: "#ff7f0e", d_s: "#2ca02c", d_true: "#555555",
    d_est: "#8e44ad", x: "#2c3e50", span: "rgba(192,57,43,0.13)", onset: "#c0392b" };
  const GROUP_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22"];

  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  function sv(tag, attrs, text) {
    const e = document.createElementNS(SVG, tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  function fmt(v, d) {
    if (v === null || v === undefined || (typeof v === "number" && !isFinite(v))) return "–";
    if (typeof v === "number") return d === undefined ? String(v) : v.toFixed(d);
    return String(v);
  }
  function clock(t, hours) {
    const s = Math.max(0, Math.round(t));
    const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
    const withH = hours || h > 0;
    const mm = String(m).padStart(withH ? 2 : 1, "0"), rr = String(r).padStart(2, "0");
    return withH ? h + ":" + mm + ":" + rr : mm + ":" + rr;
  }
  function tickLabel(t, span, hours) {
    if (span >= 600) return clock(t, hours);
    return (Math.abs(t) >= 100 ? t.toFixed(0) : t.toFixed(span < 5 ? 1 : 0)) + " s";
  }
  function niceTicks(a, b, n) {
    const span = b - a;
    if (!(span > 0)) return [a];
    const raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw)));
    let step = p;
    for (const m of [1, 2, 5, 10]) { if (raw <= m * p) { step = m * p; break; } }
    if (span >= 600) { // clock ticks: whole minutes / hours
      for (const c of [60, 120, 300, 600, 900, 1800, 3600, 7200, 10800, 21600]) {
        if (span / c <= n) { step = c; break; }
      }
    }
    const out = [];
    for (let t = Math.ceil(a / step) * step; t <= b + 1e-9; t += step) out.push(t);
    return out;
  }

  // ---- the robot × channel table --------------------------------------------------
  const runs = new Set(doc.rows.map(r => r.file + "\u001f" + r.run));
  const COLS = [
    { k: "file", h: "file", show: doc.files > 1 },
    { k: "run", h: "run", show: runs.size > 1 },
    { k: "robot", h: "robot" },
    { k: "channel", h: "channel" },
    { k: "verdict", h: "verdict" },
    { k: "computations", h: "computations", n: 0 },
    { k: "first_onset_s", h: "first detection (s)", n: 1 },
    { k: "detected_s", h: "time detected (s)", n: 1 },
    { k: "d_est", h: "lowest d_est", n: 2 },
    { k: "diagnosis", h: "diagnosis" },
    { k: "psi_t", h: "Ψ_T", n: 2, gt: true },
    { k: "psi_f", h: "Ψ_F", n: 2, gt: true },
    { k: "delta", h: "δ (first onset)", n: 2, gt: true },
    { k: "latency_s", h: "latency (s)", n: 1, gt: true },
  ].filter(c => c.show !== false && (!c.gt || doc.ground_truth));
  const table = document.getElementById("robot-table");
  const tbody = table.querySelector("tbody");
  const state = { sort: null, dir: 1, selected: null };
  const rowEls = new Map();
  doc.rows.forEach((r, i) => { r._i = i; });

  const headRow = el("tr");
  COLS.forEach(c => {
    const th = el("th", { "data-col": c.k, tabindex: "0", "aria-sort": "none" }, c.h);
    if (c.n !== undefined) th.className = "num";
    const sort = () => {
      state.dir = state.sort === c.k ? -state.dir : 1;
      state.sort = c.k;
      headRow.querySelectorAll("th").forEach(h => h.setAttribute("aria-sort", "none"));
      th.setAttribute("aria-sort", state.dir > 0 ? "ascending" : "descending");
      renderTable();
    };
    th.addEventListener("click", sort);
    th.addEventListener("keydown", e => { if (e.key === "Enter") sort(); });
    headRow.appendChild(th);
  });
  table.querySelector("thead").appendChild(headRow);

  doc.rows.forEach(r => {
    const tr = el("tr", { tabindex: "0", "data-key": r.key, "data-robot": r.robot,
      "data-verdict": r.verdict });
    COLS.forEach(c => {
      const td = el("td", {}, fmt(r[c.k], c.n));
      if (c.n !== undefined) td.className = "num";
      if (c.k === "verdict") td.className = "verdict-" + r.verdict.replace(/ /g, "-");
      tr.appendChild(td);
    });
    tr.addEventListener("click", () => select(r.key, true));
    tr.addEventListener("keydown", e => { if (e.key === "Enter") select(r.key, true); });
    rowEls.set(r.key, tr);
  });

  const collator = new Intl.Collator(undefined, { numeric: true, sensitivity: "base" });
  function compare(a, b) {
    const k = state.sort;
    const va = a[k], vb = b[k];
    const na = va === null || va === undefined || va === "", nb = vb === null || vb === undefined || vb === "";
    if (na || nb) return na && nb ? a._i - b._i : na ? 1 : -1; // missing values last
    const c = typeof va === "number" ? va - vb : collator.compare(String(va), String(vb));
    return c !== 0 ? state.dir * c : a._i - b._i;
  }
  function renderTable() {
    const verdict = document.getElementById("verdict-filter").value;
    const name = document.getElementById("name-filter").value.trim().toLowerCase();
    let rows = doc.rows.filter(r => (!verdict || r.verdict === verdict) &&
      (!name || (r.robot + " " + r.run + " " + r.file).toLowerCase().includes(name)));
    if (state.sort) rows = rows.slice().sort(compare);
    tbody.replaceChildren(...rows.map(r => rowEls.get(r.key)));
    document.getElementById("row-count").textContent =
      "showing " + rows.length + " of " + doc.rows.length + " rows";
  }
  document.getElementById("verdict-filter").addEventListener("change", renderTable);
  document.getElementById("name-filter").addEventListener("input", renderTable);

  // ---- the timeline ------------------------------------------------------------------
  const chart = document.getElementById("chart");
  const tip = document.getElementById("tooltip");
  const view = { s: null, a: 0, b: 1 };
  const M = { l: 58, r: 18, t: 22, gap: 30, b: 34, hA: 230, hB: 110 };

  function select(key, scroll) {
    const s = doc.series[key];
    if (state.selected) { const o = rowEls.get(state.selected); if (o) o.classList.remove("selected"); }
    state.selected = key;
    const tr = rowEls.get(key);
    if (tr) { tr.classList.add("selected"); tr.setAttribute("aria-selected", "true"); }
    const title = document.getElementById("timeline-title");
    if (!s) {
      view.s = null; chart.replaceChildren(el("p", { class: "hint" }, "no samples for this row"));
      title.textContent = ""; return;
    }
    title.textContent = "· " + s.robot + " · " + s.channel + " · run " + s.run +
      (doc.files > 1 ? " · " + s.file : "");
    view.s = s; view.a = s.t0; view.b = s.t1;
    draw();
    legend(s);
    const sw = document.getElementById("channel-switch");
    sw.replaceChildren();
    doc.rows.filter(r => r.file === s.file && r.run === s.run && r.robot === s.robot)
      .forEach(r => {
        const b = el("button", { type: "button", "data-channel": r.channel }, r.channel);
        b.disabled = r.key === key;
        b.addEventListener("click", () => select(r.key, false));
        sw.appendChild(b);
      });
    if (scroll) document.getElementById("timeline").scrollIntoView({ block: "start" });
  }

  function legend(s) {
    const p = document.getElementById("legend");
    p.replaceChildren();
    const add = (color, text, dash) => {
      const sw = el("span", { class: "swatch" + (dash ? " dash" : "") });
      sw.style.background = dash ? "none" : color; sw.style.borderColor = color;
      p.appendChild(sw); p.appendChild(document.createTextNode(" " + text + "   "));
    };
    for (const c in s.curves) add(COLORS[c], c + " (true)");
    if (!Object.keys(s.curves).length && s.d_true.some(v => v !== null)) add(COLORS.d_true, "d_true");
    if (doc.ground_truth) add("#000", "d0 = " + doc.d0, true);
    add(COLORS.d_est, "d_est (the model's estimate, while detected)");
    add(COLORS.span, "detected");
    add(COLORS.onset, "▼ onset");
    add(COLORS.x, "x: strongest population above F (lower panel)");
    if (s.F !== null) add("#c0392b", "F = " + s.F, true);
  }

  function lower(arr, t) { // first index with arr[i] >= t
    let lo = 0, hi = arr.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (arr[m] < t) lo = m + 1; else hi = m; }
    return lo;
  }

  function draw() {
    const s = view.s;
    if (!s) return;
    const W = Math.max(520, chart.clientWidth || 900);
    const H = M.t + M.hA + M.gap + M.hB + M.b;
    const pw = W - M.l - M.r;
    const X = t => M.l + (t - view.a) / (view.b - view.a) * pw;
    const yA = v => M.t + (1 - v / 1.05) * M.hA;
    const xs = s.x.filter(v => v !== null);
    const top = Math.max(s.F !== null ? s.F * 1.6 : 1, xs.length ? Math.max(...xs) * 1.1 : 0) || 1;
    const b0 = M.t + M.hA + M.gap;
    const yB = v => b0 + (1 - v / top) * M.hB;
    const svg = sv("svg", { width: W, height: H, viewBox: "0 0 " + W + " " + H, role: "img",
      "data-view": view.a.toFixed(2) + "," + view.b.toFixed(2), id: "timeline-svg" });
    const defs = sv("defs");
    const clip = sv("clipPath", { id: "plot-clip" });
    clip.appendChild(sv("rect", { x: M.l, y: 0, width: pw, height: H }));
    defs.appendChild(clip); svg.appendChild(defs);
    // frames and grids
    for (const [y0, h] of [[M.t, M.hA], [b0, M.hB]]) {
      svg.appendChild(sv("rect", { x: M.l, y: y0, width: pw, height: h, class: "frame" }));
    }
    for (const v of [0, 0.25, 0.5, 0.75, 1]) {
      svg.appendChild(sv("line", { x1: M.l, x2: M.l + pw, y1: yA(v), y2: yA(v), class: "grid" }));
      svg.appendChild(sv("text", { x: M.l - 6, y: yA(v) + 4, class: "tick", "text-anchor": "end" }, v));
    }
    for (const v of niceTicks(0, top, 3)) {
      svg.appendChild(sv("line", { x1: M.l, x2: M.l + pw, y1: yB(v), y2: yB(v), class: "grid" }));
      svg.appendChild(sv("text", { x: M.l - 6, y: yB(v) + 4, class: "tick", "text-anchor": "end" },
        +v.toFixed(2)));
    }
    const ticks = niceTicks(view.a, view.b, Math.max(3, Math.floor(pw / 110)));
    for (const t of ticks) {
      const x = X(t);
      svg.appendChild(sv("line", { x1: x, x2: x, y1: M.t, y2: b0 + M.hB, class: "grid" }));
      svg.appendChild(sv("text", { x: x, y: b0 + M.hB + 16, class: "tick", "text-anchor": "middle" },
        tickLabel(t, view.b - view.a, view.b >= 3600)));
    }
    svg.appendChild(sv("text", { x: M.l + pw / 2, y: H - 2, class: "axis", "text-anchor": "middle" },
      "time since recording start" +
      (view.b - view.a >= 600 ? (view.b >= 3600 ? " (h:mm:ss)" : " (m:ss)") : "")));
    svg.appendChild(sv("text", { x: 12, y: M.t + M.hA / 2, class: "axis", "text-anchor": "middle",
      transform: "rotate(-90 12 " + (M.t + M.hA / 2) + ")" }, "coefficient (1 = healthy)"));
    svg.appendChild(sv("text", { x: 12, y: b0 + M.hB / 2, class: "axis", "text-anchor": "middle",
      transform: "rotate(-90 12 " + (b0 + M.hB / 2) + ")" }, "population x"));
    const g = sv("g", { "clip-path": "url(#plot-clip)" });
    svg.appendChild(g);
    // detection spans (both panels) and onsets
    for (const [a, b] of s.spans) {
      if (b < view.a || a > view.b) continue;
      for (const [y0, h] of [[M.t, M.hA], [b0, M.hB]]) {
        g.appendChild(sv("rect", { x: X(a), y: y0, width: Math.max(1, X(b) - X(a)), height: h,
          fill: COLORS.span, class: "span" }));
      }
      g.appendChild(sv("rect", { x: X(a), y: M.t, width: Math.max(1, X(b) - X(a)), height: 5,
        fill: COLORS.onset }));
    }
    for (const [t] of s.onsets) {
      const x = X(t);
      g.appendChild(sv("path", { d: "M" + (x - 6) + "," + (M.t - 12) + "L" + (x + 6) + "," +
        (M.t - 12) + "L" + x + "," + (M.t - 1) + "Z", fill: COLORS.onset, class: "onset" }));
    }
    if (doc.ground_truth) {
      g.appendChild(sv("line", { x1: M.l, x2: M.l + pw, y1: yA(doc.d0), y2: yA(doc.d0),
        class: "threshold" }));
    }
    if (s.F !== null) {
      g.appendChild(sv("line", { x1: M.l, x2: M.l + pw, y1: yB(s.F), y2: yB(s.F),
        class: "threshold red" }));
    }
    const line = (vals, y, color, cls) => {
      let d = "", pen = false;
      for (let i = 0; i < s.t.length; i++) {
        const v = vals[i];
        if (v === null) { pen = false; continue; }
        d += (pen ? "L" : "M") + X(s.t[i]).toFixed(1) + "," + y(v).toFixed(1);
        pen = true;
      }
      if (d) g.appendChild(sv("path", { d: d, stroke: color, class: cls || "curve" }));
    };
    const dots = (vals, y, color, r) => {
      const i0 = Math.max(0, lower(s.t, view.a) - 1), i1 = Math.min(s.t.length, lower(s.t, view.b) + 1);
      const step = Math.max(1, Math.floor((i1 - i0) / 1500));
      for (let i = i0; i < i1; i += step) {
        if (vals[i] === null) continue;
        g.appendChild(sv("circle", { cx: X(s.t[i]), cy: y(vals[i]), r: r, fill: color }));
      }
    };
    const curves = Object.keys(s.curves);
    for (const c of curves) line(s.curves[c], yA, COLORS[c]);
    if (!curves.length) line(s.d_true, yA, COLORS.d_true);
    line(s.d_est, yA, COLORS.d_est, "curve est");
    dots(s.d_est, yA, COLORS.d_est, 2.5);
    dots(s.x, yB, COLORS.x, 2.5);
    if (!xs.length) {
      svg.appendChild(sv("text", { x: M.l + 8, y: b0 + 16, class: "tick" },
        s.F === null ? "no populations in this file (not an AAPD detector)"
          : "no population above F = " + s.F + " in this run"));
    }
    // hover
    const cursor = sv("line", { y1: M.t, y2: b0 + M.hB, class: "cursor", visibility: "hidden" });
    svg.appendChild(cursor);
    const hit = sv("rect", { x: M.l, y: M.t, width: pw, height: b0 + M.hB - M.t, class: "hit",
      id: "timeline-hit" });
    svg.appendChild(hit);
    hit.addEventListener("pointermove", e => hover(e, svg, cursor, X, pw));
    hit.addEventListener("pointerleave", () => { cursor.setAttribute("visibility", "hidden"); tip.hidden = true; });
    attachZoom(hit, pw);
    chart.replaceChildren(svg);
  }

  function hover(e, svg, cursor, X, pw) {
    const s = view.s;
    const box = svg.getBoundingClientRect();
    const px = e.clientX - box.left;
    const t = view.a + (px - M.l) / pw * (view.b - view.a);
    let i = lower(s.t, t);
    if (i >= s.t.length || (i > 0 && t - s.t[i - 1] < s.t[i] - t)) i = Math.max(0, i - 1);
    const ti = s.t[i];
    cursor.setAttribute("x1", X(ti)); cursor.setAttribute("x2", X(ti));
    cursor.setAttribute("visibility", "visible");
    const span = s.spans.find(([a, b]) => ti >= a && ti < b);
    const onset = s.onsets.find(([o]) => Math.abs(o - ti) < 0.5);
    const lines = ["t = " + ti.toFixed(1) + " s (" + clock(ti) + ")" + (s.computed[i] ? ", a computation" : "")];
    const parts = [];
    for (const c in s.curves) parts.push(c + " " + fmt(s.curves[c][i], 2));
    if (s.d_true[i] !== null) lines.push("d_true = " + fmt(s.d_true[i], 2) + (parts.length ? " (" + parts.join(", ") + ")" : ""));
    else lines.push("d_true: not known (no ground truth)");
    lines.push("d_est = " + fmt(s.d_est[i], 2));
    if (s.F !== null) lines.push("x = " + (s.x[i] === null ? "none above F" : fmt(s.x[i], 3)) + " (F = " + s.F + ")");
    lines.push(span ? "detected, " + span[0].toFixed(1) + "–" + span[1].toFixed(1) + " s" : "not detected");
    if (onset) lines.push("onset" + (onset[1] ? ", diagnosis " + onset[1] : ""));
    tip.replaceChildren(...lines.map(l => el("div", {}, l)));
    tip.hidden = false;
    const wrap = chart.getBoundingClientRect();
    let left = e.clientX - wrap.left + 14;
    if (left + 260 > wrap.width) left = e.clientX - wrap.left - 270;
    tip.style.left = Math.max(0, left) + "px";
    tip.style.top = (e.clientY - wrap.top + 12) + "px";
  }

  function setView(a, b) {
    const s = view.s;
    if (!s) return;
    const full = s.t1 - s.t0, minw = Math.min(full, Math.max(5, full / 2000));
    let w = Math.min(full, Math.max(minw, b - a));
    a = Math.min(Math.max(s.t0, a), s.t1 - w);
    view.a = a; view.b = a + w;
    draw();
  }
  function zoom(f, at) {
    const c = at === undefined ? (view.a + view.b) / 2 : at;
    setView(c - (c - view.a) * f, c + (view.b - c) * f);
  }
  function attachZoom(hit, pw) {
    hit.addEventListener("wheel", e => {
      e.preventDefault();
      const box = hit.getBoundingClientRect();
      const t = view.a + (e.clientX - box.left) / pw * (view.b - view.a);
      zoom(e.deltaY < 0 ? 0.8 : 1.25, t);
    }, { passive: false });
    hit.addEventListener("pointerdown", e => {
      const x0 = e.clientX, a0 = view.a, b0 = view.b;
      const move = ev => {
        const dt = (ev.clientX - x0) / pw * (b0 - a0);
        if (Math.abs(ev.clientX - x0) > 2) setView(a0 - dt, b0 - dt);
      };
      const up = () => { window.removeEventListener("pointermove", move); window.removeEventListener("pointerup", up); };
      window.addEventListener("pointermove", move);
      window.addEventListener("pointerup", up);
    });
    hit.addEventListener("dblclick", () => { if (view.s) setView(view.s.t0, view.s.t1); });
  }
  document.getElementById("zoom-in").addEventListener("click", () => zoom(0.5));
  document.getElementById("zoom-out").addEventListener("click", () => zoom(2));
  document.getElementById("zoom-reset").addEventListener("click", () => { if (view.s) setView(view.s.t0, view.s.t1); });
  let resizeTimer = 0;
  window.addEventListener("resize", () => { clearTimeout(resizeTimer); resizeTimer = setTimeout(draw, 100); });

  // ---- the earliness frontier --------------------------------------------------------
  function drawFrontier() {
    const box = document.getElementById("frontier-chart");
    if (!box || !doc.frontier.length) return;
    const channels = [...new Set(doc.frontier.map(f => f.channel))];
    const colorOf = new Map();
    doc.frontier.forEach(f => { if (!colorOf.has(f.label)) colorOf.set(f.label, GROUP_COLORS[colorOf.size % GROUP_COLORS.length]); });
    const W = 420, H = 300, m = { l: 50, r: 14, t: 26, b: 40 };
    const pw = W - m.l - m.r, ph = H - m.t - m.b;
    const X = d => m.l + (0.78 - d) / (0.78 - 0.27) * pw; // earlier (higher δ) left
    const Y = v => m.t + (1 - v) * ph;
    for (const ch of channels) {
      const svg = sv("svg", { width: W, height: H, viewBox: "0 0 " + W + " " + H, class: "frontier", role: "img" });
      svg.appendChild(sv("text", { x: m.l + pw / 2, y: 16, class: "axis", "text-anchor": "middle" }, ch));
      svg.appendChild(sv("rect", { x: m.l, y: m.t, width: pw, height: ph, class: "frame" }));
      for (const v of [0, 0.25, 0.5, 0.75, 1]) {
        svg.appendChild(sv("line", { x1: m.l, x2: m.l + pw, y1: Y(v), y2: Y(v), class: "grid" }));
        svg.appendChild(sv("text", { x: m.l - 6, y: Y(v) + 4, class: "tick", "text-anchor": "end" }, v));
      }
      for (const d of [0.7, 0.6, 0.5, 0.4, 0.3]) {
        svg.appendChild(sv("text", { x: X(d), y: m.t + ph + 16, class: "tick", "text-anchor": "middle" }, d));
      }
      svg.appendChild(sv("text", { x: m.l + pw / 2, y: H - 4, class: "axis", "text-anchor": "middle" }, "δ (coefficient at detection; earlier ←)"));
      svg.appendChild(sv("text", { x: 12, y: m.t + ph / 2, class: "axis", "text-anchor": "middle", transform: "rotate(-90 12 " + (m.t + ph / 2) + ")" }, "median Ψ_T"));
      for (const f of doc.frontier.filter(f => f.channel === ch)) {
        const color = colorOf.get(f.label);
        let d = "";
        for (const [x, y] of f.curve) if (y !== null) d += (d ? "L" : "M") + X(x).toFixed(1) + "," + Y(y).toFixed(1);
        if (d) { const p = sv("path", { d: d, stroke: color, class: "curve" }); p.appendChild(sv("title", {}, f.label + ": the limit")); svg.appendChild(p); }
        const [pd, pp] = f.point;
        if (pd !== null && pp !== null) {
          const c = sv("circle", { cx: X(pd), cy: Y(pp), r: 5, fill: color, class: "detector-point" });
          c.appendChild(sv("title", {}, f.label + ": δ_TP " + fmt(pd, 2) + ", Ψ_T " + fmt(pp, 2) + ", limit " + fmt(f.limit, 2)));
          svg.appendChild(c);
        }
      }
      box.appendChild(svg);
    }
    const keys = el("p", { class: "hint" });
    colorOf.forEach((color, label) => {
      const sw = el("span", { class: "swatch" }); sw.style.background = color; sw.style.borderColor = color;
      keys.appendChild(sw); keys.appendChild(document.createTextNode(" " + label + "   "));
    });
    box.appendChild(keys);
  }

  // ---- at a glance: per run, the detected rows' spans on one time axis ---------------
  function drawGlance() {
    const box = document.getElementById("glance");
    if (!box) return;
    const MAX = 40;
    const byRun = new Map();
    doc.rows.forEach(r => {
      const k = r.file + "\u001f" + r.run;
      if (!byRun.has(k)) byRun.set(k, []);
      if (r.onsets > 0) byRun.get(k).push(r);
    });
    byRun.forEach((rows, k) => {
      const [file, run] = k.split("\u001f");
      const head = el("h3", {}, "run " + run + (doc.files > 1 ? " · " + file : ""));
      box.appendChild(head);
      if (!rows.length) { box.appendChild(el("p", { class: "hint" }, "no detections in this run")); return; }
      rows.sort((a, b) => a.first_onset_s - b.first_onset_s);
      const shown = rows.slice(0, MAX);
      const series = shown.map(r => doc.series[r.key]).filter(Boolean);
      const t0 = Math.min(...series.map(s => s.t0)), t1 = Math.max(...series.map(s => s.t1));
      const W = Math.max(520, box.clientWidth || 900), L = 170, R = 18, rowH = 16, T = 4;
      const H = T + rowH * shown.length + 24, pw = W - L - R;
      const X = t => L + (t - t0) / (t1 - t0 || 1) * pw;
      const svg = sv("svg", { width: W, height: H, viewBox: "0 0 " + W + " " + H, class: "glance", role: "img" });
      for (const t of niceTicks(t0, t1, Math.max(3, Math.floor(pw / 110)))) {
        svg.appendChild(sv("line", { x1: X(t), x2: X(t), y1: T, y2: H - 20, class: "grid" }));
        svg.appendChild(sv("text", { x: X(t), y: H - 6, class: "tick", "text-anchor": "middle" },
          tickLabel(t, t1 - t0, t1 >= 3600)));
      }
      shown.forEach((r, i) => {
        const s = doc.series[r.key];
        const y = T + i * rowH;
        const g = sv("g", { class: "glance-row", "data-key": r.key, tabindex: "0" });
        g.appendChild(sv("rect", { x: 0, y: y, width: W, height: rowH, class: "glance-bg" }));
        g.appendChild(sv("text", { x: L - 6, y: y + rowH - 4, class: "tick", "text-anchor": "end" },
          r.robot + " · " + r.channel));
        for (const [a, b] of (s ? s.spans : [])) {
          g.appendChild(sv("rect", { x: X(a), y: y + 3, width: Math.max(1.5, X(b) - X(a)), height: rowH - 6,
            fill: r.channel === "motor" ? "#c0392b" : "#2e6fba" }));
        }
        g.appendChild(sv("title", {}, r.robot + " · " + r.channel + ": first detection " +
          fmt(r.first_onset_s, 1) + " s, " + r.onsets + " onset(s)"));
        g.addEventListener("click", () => select(r.key, true));
        g.addEventListener("keydown", e => { if (e.key === "Enter") select(r.key, true); });
        svg.appendChild(g);
      });
      box.appendChild(svg);
      if (rows.length > MAX) {
        box.appendChild(el("p", { class: "hint" }, "the first " + MAX + " of " + rows.length +
          " detected rows by first detection; the table below lists them all"));
      }
    });
  }

  renderTable();
  drawGlance();
  drawFrontier();
  const first = doc.rows.find(r => r.verdict === "detected") || doc.rows[0];
  if (first) select(first.key, false);
  document.body.setAttribute("data-ready", "1");
})();

"""report.html without a browser: one self-contained file, escaped text, the data it embeds."""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from report_pages import EVIL, ROBOTS, page_data, write

from aapd_tools.model.metrics import MetricsConfig, summarise
from aapd_tools.model.timeline import read_timeline
from aapd_tools.report import write_report
from aapd_tools.report.format import num
from aapd_tools.report.markdown import to_html
from aapd_tools.report.page import embed_json
from aapd_tools.reproduce.writer import html_beside
from aapd_tools.units import SAMPLE_PERIOD_S


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    root = tmp_path_factory.mktemp("html")
    one = write(root, "aapd", 1)
    peer = write(root, "zscore", 2, detector="zscore", threshold=0.5)
    single = write_report([one], root / "one", max_timelines=1)
    both = write_report([one, peer], root / "both", max_timelines=0)
    return {"one": one, "peer": peer, "single": single.out, "both": both.out, "res": single}


def _html(pages, which="single") -> str:
    return (pages[which] / "report.html").read_text(encoding="utf-8")


def test_report_html_is_listed_and_self_contained(pages):
    assert "report.html" in pages["res"].files
    text = _html(pages)
    # nothing the browser would fetch: no external script, style, link, image or frame
    assert not re.search(r"<(link|iframe|object|embed)\b", text)
    assert not re.search(r"<script[^>]*\bsrc=", text)
    assert not re.search(r"""\b(src|href)=["']?(https?:|//)""", text)
    for src in re.findall(r'<img[^>]*\bsrc="([^"]*)"', text):
        assert src.startswith("data:image/png;base64,")
    # the CSP allows exactly the page's own script, by its hash
    csp = html.unescape(re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"',
                                  text)[1])  # fmt: skip
    assert "default-src 'none'" in csp
    scripts = re.findall(r"<script>(.*?)</script>", text, flags=re.S)
    assert len(scripts) == 1
    digest = base64.b64encode(hashlib.sha256(scripts[0].encode()).digest()).decode()
    assert f"script-src 'sha256-{digest}';" in csp


def test_markup_in_names_is_text(pages):
    text = _html(pages)
    tags: list[tuple[str, list]] = []

    class Tags(HTMLParser):
        def handle_starttag(self, tag, attrs):
            tags.append((tag, attrs))

    Tags().feed(text)
    assert not [t for t, attrs in tags if any(k.startswith("on") for k, _ in attrs)]
    assert {t for t, _ in tags if t == "script"} and "<img src=x" not in text
    assert sum(t == "script" for t, _ in tags) == 2  # the data and the page's own script
    doc = page_data(text)
    assert EVIL in {r["robot"] for r in doc["rows"]}  # the name itself survives, as data


def test_embed_json_cannot_close_its_tag():
    doc = {"a": "</script><!-- & >", "n": float("nan")}
    text = embed_json(doc)
    assert "<" not in text and ">" not in text and "&" not in text
    assert json.loads(text) == {"a": "</script><!-- & >", "n": None}


def test_every_robot_row_and_its_series(pages):
    doc = page_data(_html(pages))
    tl, _ = read_timeline(pages["one"])
    keys = {(str(r), str(b), str(c)) for r, b, c in
            tl[["run", "robot", "channel"]].drop_duplicates().itertuples(index=False)}  # fmt: skip
    rows = {(r["run"], r["robot"], r["channel"]) for r in doc["rows"]}
    assert rows == keys and len(doc["rows"]) == 2 * len(ROBOTS) * 2
    first = [r["robot"] for r in doc["rows"] if r["run"] == "run-0" and r["channel"] == "motor"]
    assert first[1:] == ["tb3_0", "tb3_1", "tb3_2", "tb3_9", "tb3_10"]  # natural order
    assert [r["channel"] for r in doc["rows"][:2]] == ["motor", "sensor"]
    for r in doc["rows"]:
        s = doc["series"][r["key"]]
        g = tl[(tl["run"] == r["run"]) & (tl["robot"] == r["robot"])
               & (tl["channel"] == r["channel"])]  # fmt: skip
        t = g["t_ns"].to_numpy() / 1e9
        comp = g["computed"].to_numpy(dtype=bool)
        # one point per computation, plus the first and last sample
        assert sum(s["computed"]) == comp.sum() == r["computations"]
        assert len(s["t"]) == comp.sum() + 2
        np.testing.assert_allclose([s["t"][0], s["t"][-1]], [t[0], t[-1]], atol=0.01)
        # spans are the intervals where `detected` holds
        det = g["detected"].to_numpy(dtype=bool)
        edges = np.flatnonzero(np.diff(np.r_[0, det.astype(int), 0]))
        want = [[t[a], t[b - 1] + SAMPLE_PERIOD_S] for a, b in edges.reshape(-1, 2)]
        np.testing.assert_allclose(np.array(s["spans"]).reshape(-1, 2),
                                   np.array(want).reshape(-1, 2), atol=0.01)  # fmt: skip
        assert [o[0] for o in s["onsets"]] == pytest.approx(
            list(t[g["onset"].to_numpy(dtype=bool)]), abs=0.01)
        assert r["detected_s"] == pytest.approx(det.sum() * SAMPLE_PERIOD_S, abs=0.01)
        assert s["F"] == 1.0
        assert all(o[1] == "undiagnosed" for o in s["onsets"] if r["channel"] == "motor")
    degr = next(r for r in doc["rows"] if r["robot"] == "tb3_0" and r["channel"] == "motor")
    fp = next(r for r in doc["rows"] if r["robot"] == "tb3_10" and r["channel"] == "motor")
    assert degr["verdict"] == "detected" and degr["psi_t"] > 0.5
    assert fp["verdict"] == "detected" and fp["fp_onsets"] == 1
    assert doc["verdict"].startswith("2 robots detected (tb3_0, tb3_10)")


def test_provenance_names_command_detector_config_and_version(pages):
    text = _html(pages)
    prov = text[text.index('id="provenance"') : text.index('id="robots"')]
    assert "aapd detect in.parquet --out aapd.parquet &lt;&amp;&gt;" in prov
    assert "custom config 0123456789ab" in prov and "9.9.9" in prov and "in.parquet" in prov


def test_peers_table_when_several_detectors(pages):
    md = (pages["both"] / "report.md").read_text()
    assert "## Detectors side by side" in md
    assert "## Detectors side by side" not in (pages["single"] / "report.md").read_text()
    tl, _ = read_timeline(pages["peer"])
    from aapd_tools.model.metrics import compute_metrics

    m = compute_metrics(tl)
    s = summarise(m.rows, m.onsets, MetricsConfig())["motor"]
    line = next(x for x in md.splitlines() if x.startswith("| zscore | motor |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3:6] == [num(s["psi_t"]), num(s["psi_f"]), num(s["delta_tp"])]
    assert "Detectors side by side" in _html(pages, "both")
    series = page_data(_html(pages, "both"))["series"].values()
    assert {s["F"] for s in series if s["file"] == "zscore"} == {None}  # a peer: no F
    assert {s["F"] for s in series if s["file"] == "aapd"} == {1.0}


def test_markdown_subset_is_escaped():
    out = to_html("# T <b>\n\n| a | b |\n|---|---|\n| <i>x</i> | `y<z` \\| w |\n\n"
                  "- [bad](javascript:alert(1)) and **bold** _it_\n\n> quoted <q>\n"
                  "![fig](figures/f.png)")  # fmt: skip
    assert "<b>" not in out and "&lt;b&gt;" in out and "&lt;i&gt;x&lt;/i&gt;" in out
    assert "<code>y&lt;z</code>" in out and "| w" in out
    assert 'href="#"' in out and "javascript" not in out.split("</a>")[0].split(">")[0]
    assert "<strong>bold</strong>" in out and "<em>it</em>" in out
    assert "<blockquote><p>quoted &lt;q&gt;</p></blockquote>" in out
    assert "[figure fig not embedded]" in out


def test_reproduction_html_beside_the_markdown(tmp_path):
    (tmp_path / "figures").mkdir()
    png = b"\x89PNG\r\n\x1a\nfake"
    (tmp_path / "figures" / "f.png").write_bytes(png)
    md = tmp_path / "REPRODUCTION.md"
    text = '# Reproduction\n\n<a id="x"></a>\n\n## X <y>\n\n![f.png](figures/f.png)\n\n' \
           "![g.png](figures/g.png)\n\n![up](../secret.png)\n"
    md.write_text(text)
    out = html_beside(md, text)
    page = out.read_text()
    assert out.name == "REPRODUCTION.html"
    assert "data:image/png;base64," + base64.b64encode(png).decode() in page
    assert "[figure g.png not embedded]" in page and "[figure up not embedded]" in page
    assert '<a id="x"></a>' in page and "<h2>X &lt;y&gt;</h2>" in page
    assert "<script" not in page


def test_long_series_keep_every_kth_computation_and_every_onset(pages):
    from aapd_tools.report.inputs import load_detections
    from aapd_tools.report.page import _series

    inp = load_detections([pages["one"]])[0]
    full = {(s["run"], s["robot"], s["channel"]): s for s in _series(inp)}
    thin = {(s["run"], s["robot"], s["channel"]): s for s in _series(inp, thin=5)}
    for key, s in thin.items():
        f = full[key]
        n = sum(f["computed"])
        step = -(-n // 5)  # every k-th computation, k = ceil(n / 5)
        comp_t = [t for t, c in zip(f["t"], f["computed"], strict=True) if c]
        kept = set(comp_t[::step]) | {f["t"][0], f["t"][-1]} | {o[0] for o in f["onsets"]}
        assert set(s["t"]) == kept and len(s["t"]) < len(f["t"])
        assert s["spans"] == f["spans"] and s["onsets"] == f["onsets"]


def test_an_onset_without_diagnosis_has_none():
    from pathlib import Path

    from aapd_tools.report import synthetic_timeline
    from aapd_tools.report.inputs import DetectionsInput
    from aapd_tools.report.page import _series

    det = np.zeros((1, 2, 900), dtype=bool)
    det[0, 0, 400:] = True
    labels = np.full(det.shape, None, dtype=object)
    tl = synthetic_timeline({"motor": det}, diagnosis={"motor": labels}, period=60)
    (s, _) = _series(DetectionsInput(Path("p.parquet"), "p", tl, {}, 0, "", {}))
    assert s["onsets"] == [[pytest.approx(s["spans"][0][0]), None]]

"""report.html in a real browser: headless Chromium (the OS package) driven by Playwright.

The page is opened from a file with every other request aborted (and recorded): none may
be attempted, no console error may appear, every robot is in the table, sorting and
filtering work, a picked row opens its timeline, hovering it shows its values, zooming
and panning move the view, and the screenshot is not blank. Skipped only when no
Chromium executable is found (``.ci/run`` installs Debian's ``chromium``; set
``AAPD_CHROMIUM`` to use another) or Playwright for Python is missing.
"""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from report_pages import EVIL, ROBOTS, page_data, write

from aapd_tools.model.timeline import read_timeline
from aapd_tools.report import write_report

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"

CHROMIUM = os.environ.get("AAPD_CHROMIUM") or next(
    (p for n in ("chromium", "chromium-browser", "google-chrome", "chrome")
     if (p := shutil.which(n))), None)  # fmt: skip
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no Chromium executable found (apt-get install chromium)"
)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("browser")
    path = write(root, "det", 4)
    out = write_report([path], root / "rep", max_timelines=0).out / "report.html"
    return out, page_data(out.read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def browser():
    sync = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    with sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture
def page(browser, report):
    """The report opened offline; yields (page, doc, what went wrong)."""
    path, doc = report
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = ctx.new_page()
    trouble: dict[str, list[str]] = {"requests": [], "console": [], "errors": []}

    def route(r):
        if r.request.url.startswith("file:"):
            r.continue_()
        else:
            trouble["requests"].append(r.request.url)
            r.abort()

    pg.route("**/*", route)
    pg.on("console", lambda m: m.type in ("error", "warning") and trouble["console"].append(m.text))
    pg.on("pageerror", lambda e: trouble["errors"].append(str(e)))
    pg.on("requestfailed", lambda r: trouble["requests"].append(r.url))
    pg.goto(path.as_uri())
    pg.wait_for_selector("body[data-ready='1']", timeout=10_000)
    yield pg, doc, trouble
    ctx.close()


def _column(pg, name: str) -> list[str]:
    idx = pg.eval_on_selector_all("#robot-table thead th", "(ths) => ths.map(t => t.dataset.col)")
    i = idx.index(name) + 1
    return pg.eval_on_selector_all(f"#robot-table tbody tr td:nth-child({i})",
                                   "(tds) => tds.map(t => t.textContent)")  # fmt: skip


def test_opens_offline_without_errors_and_lists_every_robot(page):
    pg, doc, trouble = page
    assert trouble == {"requests": [], "console": [], "errors": []}
    assert pg.title() == "AAPD detection report"  # the markup in a robot name did not run
    robots = set(_column(pg, "robot"))
    assert robots == set(ROBOTS) and EVIL in robots
    assert pg.locator("#robot-table tbody tr").count() == len(doc["rows"]) == 2 * 2 * 6
    assert pg.text_content("#verdict") == doc["verdict"]


def test_sorting(page):
    pg, _, _ = page
    pg.click("#robot-table th[data-col='robot']")
    got = list(dict.fromkeys(_column(pg, "robot")))  # each robot once, in table order
    numbered = [r for r in got if r.startswith("tb3_")]
    assert numbered == ["tb3_0", "tb3_1", "tb3_2", "tb3_9", "tb3_10"]  # natural order
    assert set(got) == set(ROBOTS)
    pg.click("#robot-table th[data-col='robot']")
    assert list(dict.fromkeys(_column(pg, "robot"))) == got[::-1]  # descending
    pg.click("#robot-table th[data-col='first_onset_s']")
    first = _column(pg, "first_onset_s")
    values = [float(v) for v in first if v != "–"]
    assert values == sorted(values) and len(values) == 4
    assert all(v == "–" for v in first[len(values):])  # missing values last


def test_filtering(page):
    pg, doc, _ = page
    pg.select_option("#verdict-filter", "detected")
    verdicts = _column(pg, "verdict")
    want = [r for r in doc["rows"] if r["verdict"] == "detected"]
    assert verdicts == ["detected"] * len(want) and len(want) == 4
    assert pg.text_content("#row-count") == f"showing 4 of {len(doc['rows'])} rows"
    pg.select_option("#verdict-filter", "")
    pg.fill("#name-filter", "tb3_1")
    assert set(_column(pg, "robot")) == {"tb3_1", "tb3_10"}


def _series(doc, robot, channel, run):
    return next(doc["series"][r["key"]] for r in doc["rows"]
                if (r["robot"], r["channel"], r["run"]) == (robot, channel, run))  # fmt: skip


def test_picked_robot_opens_its_timeline_and_hover_shows_values(page):
    pg, doc, trouble = page
    pg.fill("#name-filter", "tb3_10")
    pg.locator("#robot-table tbody tr", has_text="run-1").filter(has_text="motor").click()
    assert pg.text_content("#timeline-title") == "· tb3_10 · motor · run run-1"
    s = _series(doc, "tb3_10", "motor", "run-1")
    view = [float(v) for v in pg.get_attribute("#timeline-svg", "data-view").split(",")]
    assert view == pytest.approx([s["t0"], s["t1"]], abs=0.01)
    pg.locator("#timeline-hit").scroll_into_view_if_needed()
    box = pg.locator("#timeline-hit").bounding_box()
    k = next(i for i, t in enumerate(s["t"]) if s["spans"][0][0] <= t < s["spans"][0][1])
    px = box["x"] + (s["t"][k] - s["t0"]) / (s["t1"] - s["t0"]) * box["width"]
    pg.mouse.move(px, box["y"] + box["height"] / 2)
    tip = pg.locator("#tooltip")
    assert tip.is_visible()
    lines = tip.locator("div").all_text_contents()
    assert lines[0].startswith(f"t = {s['t'][k]:.1f} s")
    assert f"d_true = {s['d_true'][k]:.2f}" in lines[1]
    assert any(line.startswith("x = 1.500 (F = 1)") for line in lines)
    assert any(line.startswith("detected, ") for line in lines)
    pg.click("#channel-switch button[data-channel='sensor']")  # the same robot's other channel
    assert pg.text_content("#timeline-title") == "· tb3_10 · sensor · run run-1"
    assert pg.locator("#channel-switch button[data-channel='motor']").is_enabled()
    assert trouble["errors"] == []


def test_a_detected_recording_opens_with_every_robot(browser, tmp_path):
    """The whole path on a fixture bag: detect (AAPD, order 0), report, open offline."""
    from aapd_tools.workflows.detect import detect_files

    det = detect_files([FIXTURES / "motor.mcap"], tmp_path / "d.parquet").out
    page_path = write_report([det], tmp_path / "rep", max_timelines=0).out / "report.html"
    doc = page_data(page_path.read_text(encoding="utf-8"))
    tl, _ = read_timeline(det)
    pg = browser.new_page(viewport={"width": 1280, "height": 900})
    asked: list[str] = []
    errors: list[str] = []
    pg.route("**/*", lambda r: r.continue_() if r.request.url.startswith("file:")
             else (asked.append(r.request.url), r.abort()))  # fmt: skip
    pg.on("console", lambda m: m.type == "error" and errors.append(m.text))
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.goto(page_path.as_uri())
    pg.wait_for_selector("body[data-ready='1']", timeout=10_000)
    assert asked == [] and errors == []
    assert set(_column(pg, "robot")) == {str(r) for r in tl["robot"].unique()}
    det_rows = [r for r in doc["rows"] if r["verdict"] == "detected"]
    assert det_rows  # the fixture's degrading robot
    s = doc["series"][det_rows[0]["key"]]
    assert s["F"] is not None and any(x is not None and x > s["F"] for x in s["x"])
    pg.locator("#timeline-hit").scroll_into_view_if_needed()
    box = pg.locator("#timeline-hit").bounding_box()
    k = max(i for i, x in enumerate(s["x"]) if x is not None)
    pg.mouse.move(box["x"] + (s["t"][k] - s["t0"]) / (s["t1"] - s["t0"]) * box["width"] - 0.5,
                  box["y"] + 10)  # fmt: skip
    lines = pg.locator("#tooltip div").all_text_contents()
    assert f"x = {s['x'][k]:.3f} (F = {s['F']:g})" in lines
    pg.close()


def test_at_a_glance_lists_detected_rows_and_opens_them(page):
    pg, doc, _ = page
    keys = pg.eval_on_selector_all("#glance .glance-row", "(gs) => gs.map(g => g.dataset.key)")
    want = [r for r in doc["rows"] if r["onsets"] > 0]
    assert sorted(keys) == sorted(r["key"] for r in want) and len(keys) == 4
    for run in ("run-0", "run-1"):  # earliest first detection first, per run
        firsts = [next(r["first_onset_s"] for r in want if r["key"] == k)
                  for k in keys if doc["series"][k]["run"] == run]  # fmt: skip
        assert firsts == sorted(firsts) and len(firsts) == 2
    target = next(r for r in want if r["robot"] == "tb3_0" and r["run"] == "run-1")
    pg.locator(f"#glance .glance-row >> nth={keys.index(target['key'])}").click()
    assert pg.text_content("#timeline-title") == "· tb3_0 · motor · run run-1"


def test_zoom_pan_and_reset(page):
    pg, _, _ = page

    def view():
        return [float(v) for v in pg.get_attribute("#timeline-svg", "data-view").split(",")]

    a, b = view()
    pg.click("#zoom-in")
    a1, b1 = view()
    assert b1 - a1 == pytest.approx((b - a) / 2, rel=1e-3)
    pg.locator("#timeline-hit").scroll_into_view_if_needed()
    box = pg.locator("#timeline-hit").bounding_box()
    y = box["y"] + box["height"] / 2
    pg.mouse.move(box["x"] + box["width"] * 0.5, y)
    pg.mouse.down()
    pg.mouse.move(box["x"] + box["width"] * 0.3, y, steps=5)
    pg.mouse.up()
    a2, b2 = view()
    assert a2 > a1 and b2 - a2 == pytest.approx(b1 - a1, rel=1e-3)  # panned later in time
    pg.mouse.wheel(0, -200)
    a3, b3 = view()
    assert b3 - a3 < b2 - a2
    pg.click("#zoom-reset")
    assert view() == pytest.approx([a, b], abs=0.01)


def test_screenshot_is_not_blank(page):
    pg, _, _ = page
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(pg.screenshot())).convert("RGB")).astype(np.int64)
    chart = np.asarray(Image.open(io.BytesIO(pg.locator("#chart").screenshot())).convert("RGB"))
    colours = np.unique((img[..., 0] << 16) | (img[..., 1] << 8) | img[..., 2])
    assert img.std() > 10 and len(colours) > 50
    assert chart.std() > 10  # the timeline itself was drawn


def test_reproduction_page_opens_offline(browser, tmp_path):
    from aapd_tools.reproduce.writer import html_beside

    md = tmp_path / "REPRODUCTION.md"
    text = "# Reproduction\n\n## A <b>\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"
    md.write_text(text)
    out = html_beside(md, text)
    pg = browser.new_page()
    errors: list[str] = []
    pg.on("console", lambda m: m.type == "error" and errors.append(m.text))
    pg.goto(out.as_uri())
    assert pg.text_content("h2") == "A <b>" and pg.locator("table td").count() == 2
    assert errors == []
    pg.close()

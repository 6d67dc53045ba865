"""`aapd report` end to end on synthetic detections files: outputs, numbers, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import invoke

from aapd_tools.model.metrics import compute_metrics, true_category
from aapd_tools.model.timeline import write_timeline
from aapd_tools.report import synthetic_timeline
from aapd_tools.telemetry import empty_table, write_table

T = 720  # 2 minutes at 6 Hz
PNG = b"\x89PNG\r\n\x1a\n"


def _detections(
    seed: int, order: int, healthy: float, *, gt: bool = True, diag: bool = False, n_rob: int = 4
):
    rng = np.random.default_rng(seed)
    n_run = 2
    d = rng.uniform(healthy, 1.0, (n_run, n_rob, 1)).repeat(T, axis=2)
    d[:, 0] = np.linspace(1.0, 0.3, T)  # robot 0 degrades
    det = d < 0.6 + 0.05 * order
    det[:, 3, 400:] = True  # a false positive on robot 3
    labels = None
    if diag:
        cats = true_category(d.reshape(-1), d.reshape(-1)).reshape(d.shape)
        labels = {"motor": cats}
    tl = synthetic_timeline(
        {"motor": det, "sensor": np.zeros_like(det)},
        d_l=d if gt else None,
        d_r=d if gt else None,
        d_s=np.ones_like(d) if gt else None,
        first_computation=120,
        period=60,
        diagnosis=labels,
    )
    meta = {
        "aapd.order": str(order),
        "aapd.seed": str(seed),
        "aapd.source": "sim" if gt else "bag",
        "aapd.scenario": json.dumps(
            {"name": "single-degrading", "params": {"healthy_range": healthy}, "seed": seed}
        ),
    }
    return tl, meta


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("det")
    out = {}
    for name, args, kw in [
        ("h75-o0", (1, 0, 0.75), {}),
        ("h75-o1", (1, 1, 0.75), {"diag": True}),
        ("h85-o0", (2, 0, 0.85), {}),
        ("real", (3, 0, 0.75), {"gt": False}),
    ]:
        tl, meta = _detections(*args, **kw)
        out[name] = write_timeline(tl, root / f"{name}.parquet", meta=meta)
    out["telemetry"] = write_table(empty_table(), root / "telemetry.parquet")
    text = root / "notes.txt"
    text.write_text("not parquet\n")
    out["text"] = text
    return out


@pytest.fixture(scope="module")
def report(files, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "report"
    r = invoke("report", files["h75-o0"], files["h75-o1"], files["h85-o0"], "--out", out,
             "--max-timelines", "1")  # fmt: skip
    assert r.exit_code == 0, r.output
    return out


def test_report_writes_markdown_json_and_figures(report, files):
    names = sorted(p.name for p in report.iterdir())
    assert {"report.md", "metrics.json", "orders.png", "diagnosis.png"} <= set(names)
    # every run has N = 4: a figure against N would be one column, so it is left out
    assert "groups.png" not in names
    timelines = [n for n in names if n.startswith("timeline-")]
    assert len(timelines) == 1  # --max-timelines 1 of 6 runs
    for n in names:
        if n.endswith(".png"):
            data = (report / n).read_bytes()
            assert data.startswith(PNG) and b"Software" not in data
    md = (report / "report.md").read_text()
    assert "Table 2" in md and "single-degrading 0.75 < d < 1 · Y_1" in md
    assert "first 1 of 6 runs" in md
    assert "## Diagnosis" in md
    assert "No groups.png" in md and "same swarm size N (4)" in md


def test_groups_figure_drawn_when_swarm_size_varies(tmp_path):
    paths = []
    for n_rob in (4, 6):
        tl, meta = _detections(5, 0, 0.75, n_rob=n_rob)
        paths.append(write_timeline(tl, tmp_path / f"n{n_rob}.parquet", meta=meta))
    r = invoke("report", *paths, "--out", tmp_path / "rep", "--max-timelines", "0")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "rep" / "groups.png").read_bytes().startswith(PNG)
    assert "No groups.png" not in (tmp_path / "rep" / "report.md").read_text()


def test_metrics_json_matches_compute_metrics(report, files):
    doc = json.loads((report / "metrics.json").read_text())
    assert doc["d0"] == 0.75 and doc["ground_truth"] is True
    for key in ("psi_t", "psi_f", "delta_tp", "delta_all", "tp_onsets", "fp_onsets"):
        assert key in doc["summary"]["motor"]
    groups = {(g["scenario"], g["order"], g["channel"]): g["summary"] for g in doc["groups"]}
    assert len(groups) == 6  # 2 scenarios x orders (2 + 1) x... per channel
    from aapd_tools.model.timeline import read_timeline

    tl, _ = read_timeline(files["h75-o0"])
    want = compute_metrics(tl).summary["motor"]
    got = groups[("single-degrading healthy_range=0.75", 0, "motor")]
    for key in ("psi_t", "psi_f", "delta_tp", "delta_all", "tp_onsets", "fp_onsets"):
        assert got[key] == pytest.approx(want[key], nan_ok=True)
    assert got["tp_onsets"] == 2 and got["fp_onsets"] == 2  # per run: robot 0 TP, robot 3 FP
    rows = [r for r in doc["robots"] if r["file"] == "h75-o0"]
    assert len(rows) == 2 * 4 * 2
    assert {"run", "robot", "channel", "psi_t", "psi_f", "order"} <= set(rows[0])
    dg = groups[("single-degrading healthy_range=0.75", 1, "motor")]["diagnosis"]
    assert dg["diagnosed"] > 0 and dg["accuracy"] == 1.0


def test_report_is_deterministic(report, files, tmp_path):
    out = tmp_path / "again"
    r = invoke("report", files["h75-o0"], files["h75-o1"], files["h85-o0"], "--out", out,
             "--max-timelines", "1")  # fmt: skip
    assert r.exit_code == 0, r.output
    for p in report.iterdir():
        assert (out / p.name).read_bytes() == p.read_bytes(), p.name


def test_json_flag_prints_one_object(files, tmp_path):
    r = invoke("report", files["h75-o0"], "--out", tmp_path / "j", "--json", "--max-timelines", "0",
             "--d0", "0.6", "--beta", "2")  # fmt: skip
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert r.stdout.count("\n") == 1
    assert doc["summary"]["motor"]["d0"] == 0.6 and doc["summary"]["motor"]["beta"] == 2.0
    assert doc["ground_truth"] is True and "report.md" in doc["files"]


def test_no_ground_truth_still_lists_detections(files, tmp_path):
    out = tmp_path / "real"
    r = invoke("report", files["real"], "--out", out, "--max-timelines", "1")
    assert r.exit_code == 0, r.output
    md = (out / "report.md").read_text()
    assert "Metrics need ground truth" in md and "## Detections (onsets)" in md
    names = {p.name for p in out.iterdir()}
    assert "orders.png" not in names and any(n.startswith("timeline-") for n in names)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["ground_truth"] is False
    assert doc["summary"]["motor"]["psi_t"] is None and doc["summary"]["motor"]["onsets"] == 4


def test_existing_folder_refused_unless_force(files, tmp_path):
    out = tmp_path / "exists"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = invoke("report", files["real"], "--out", out, "--max-timelines", "0")
    assert r.exit_code == 2
    assert r.stderr.startswith("error:") and r.stderr.count("\n") == 1
    assert (out / "keep.txt").exists()
    r = invoke("report", files["real"], "--out", out, "--max-timelines", "0", "--force")
    assert r.exit_code == 0, r.output
    assert not (out / "keep.txt").exists() and (out / "report.md").exists()


@pytest.mark.parametrize(
    ("key", "extra", "word"),
    [
        ("telemetry", [], "not a detections table"),
        ("text", [], "not a readable Parquet"),
        ("missing", [], "no such file"),
        ("h75-o0", ["--d0", "2"], "d0"),
        ("h75-o0", ["--beta", "0"], "beta"),
    ],
)
def test_bad_input_is_one_error_line(files, tmp_path, key, extra, word):
    path = files.get(key, tmp_path / "nope.parquet")
    out = tmp_path / "out"
    r = invoke("report", path, "--out", out, *extra)
    assert r.exit_code == 2, r.output
    assert r.stderr.startswith("error:") and r.stderr.count("\n") == 1
    assert word in r.stderr and "Traceback" not in r.output
    assert not out.exists()


def test_cli_default_timelines_is_the_librarys():
    from aapd_tools.cli import report as cli_report
    from aapd_tools.report import MAX_TIMELINES

    assert cli_report.MAX_TIMELINES == MAX_TIMELINES


def test_count_from_is_a_choice(files, tmp_path, capsys):
    from aapd_tools.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main(["report", str(files["h75-o0"]), "--out", str(tmp_path / "o"), "--count-from", "x"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and err.startswith("error: ")
    assert "'x' is not one of 'first-computation', '0'" in err
    assert not (tmp_path / "o").exists()


def test_cli_min_computations_is_the_librarys():
    from aapd_tools.cli import report as cli_report
    from aapd_tools.model.metrics import MIN_COMPUTATIONS

    assert cli_report.MIN_COMPUTATIONS == MIN_COMPUTATIONS

"""The earliness frontier in `aapd report`: figure, table, the line, metrics.json."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aapd_tools.model.earliness import LIMIT_DELTAS
from aapd_tools.model.timeline import write_timeline
from aapd_tools.report import synthetic_timeline
from aapd_tools.report.build import write_report

T = 900


def _file(root: Path, name: str, order: int, fire_at: float) -> Path:
    # robot 0 wears linearly 1.0 -> 0.1; the detector fires (and holds) once d < fire_at
    k = np.arange(T)
    d = np.ones((2, 3, T))
    d[:, 0] = np.linspace(1.0, 0.1, T)
    det = d < fire_at
    tl = synthetic_timeline({"motor": det}, d_l=d, d_r=np.ones_like(d),
                            first_computation=60, period=60)  # fmt: skip
    assert k.size == T
    meta = {"aapd.order": str(order), "aapd.source": "sim",
            "aapd.scenario": json.dumps({"name": "single-degrading", "params": {}})}  # fmt: skip
    return write_timeline(tl, root / f"{name}.parquet", meta=meta)


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("fr")
    late = _file(root, "late", 0, 0.45)
    early = _file(root, "early", 1, 0.7)
    return write_report([late, early], root / "rep", max_timelines=0).out


def test_frontier_figure_table_and_line(report):
    assert (report / "frontier.png").read_bytes().startswith(b"\x89PNG")
    md = (report / "report.md").read_text()
    assert "## How early was possible (the earliness limit)" in md
    assert "![frontier.png](frontier.png)" in md
    lines = [x for x in md.splitlines() if x.startswith("- Earliness (motor")]
    assert len(lines) == 2
    # this detector is the ideal detector at its own δ: it sits on the frontier (gap 0)
    assert all("(gap +0.00)" in x for x in lines), lines
    assert "| scenario · order | channel | δ_TP | Ψ_T | Ψ_T possible at δ_TP | gap |" in md


def test_metrics_json_carries_the_limit_per_group(report):
    doc = json.loads((report / "metrics.json").read_text())
    groups = {g["order"]: g["summary"] for g in doc["groups"] if g["channel"] == "motor"}
    early, late = groups[1], groups[0]
    for s in (early, late):
        assert s["psi_t_limit"] == pytest.approx(s["psi_t"], abs=1e-9)
        assert set(s["psi_t_limit_curve"]) == {f"{d:.2f}" for d in LIMIT_DELTAS}
        assert s["n"]["psi_t_limit"] == 2  # two runs, robot 0 faulty in each
    assert early["psi_t"] > late["psi_t"]  # earlier detection, more faulty time caught
    assert early["psi_t_limit_curve"] == late["psi_t_limit_curve"]  # same ground truth
    assert doc["summary"]["motor"]["psi_t_limit"] is not None


def test_no_ground_truth_no_frontier(tmp_path):
    d = np.ones((1, 2, T))
    tl = synthetic_timeline({"motor": d < 0.5}, first_computation=60, period=60)
    f = write_timeline(tl, tmp_path / "real.parquet", meta={"aapd.order": "0"})
    out = write_report([f], tmp_path / "rep", max_timelines=0).out
    assert not (out / "frontier.png").exists()
    assert "earliness limit" not in (out / "report.md").read_text()


def test_readme_shows_the_line_report_md_writes(report):
    import re

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    shown = [x for x in readme.splitlines() if x.startswith("- Earliness (")]
    assert len(shown) == 1
    num = r"(\d\.\d\d|–)"
    pattern = (rf"- Earliness \((motor|sensor), .+ · Y_\d\): Ψ_T {num} at δ_TP {num}; firing at "
               rf"δ {num} and staying on reaches {num} \(gap [+-]\d\.\d\d\), firing at δ 0\.75 "
               rf"would reach {num}\.")  # fmt: skip
    assert re.fullmatch(pattern, shown[0]), shown[0]
    written = [x for x in (report / "report.md").read_text().splitlines()
               if x.startswith("- Earliness (")]  # fmt: skip
    assert written and all(re.fullmatch(pattern, x) for x in written), written

"""``aapd demo``: a reduced demo through the library, and the CLI's refusals."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.errors import ConfigError
from aapd_tools.workflows.demo import DemoConfig, run_demo

SMALL = DemoConfig(robots=4, duration_s=150.0, train_replicates=1)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    steps = []
    out = tmp_path_factory.mktemp("demo") / "out"
    return run_demo(out, config=SMALL, on_step=lambda s, i: steps.append(s)), steps


def test_reduced_demo_writes_report_and_metrics(small):
    res, steps = small
    assert steps[0] == "simulate" and steps[-1] == "report" and len(steps) == 7
    for name in ("report.md", "report.html", "metrics.json", "demo.mcap", "Y1.parquet",
                 "detections-order0.parquet", "detections-order1.parquet"):  # fmt: skip
        assert (res.out / name).is_file(), name
    doc = json.loads((res.out / "metrics.json").read_text())
    for ch in ("motor", "sensor"):
        for key in ("psi_t", "psi_f", "delta_tp", "delta_all", "tp_onsets", "fp_onsets"):
            assert key in doc["summary"][ch]
    assert {g["order"] for g in doc["groups"]} == {0, 1}
    assert set(res.summary) == {0, 1}
    assert set(res.robots["robot"]) == {f"tb3_{i}" for i in range(4)}
    assert res.timings_s["total"] > 0
    js = res.to_json()
    assert set(js["summary"]) == {"order0", "order1"}
    json.dumps(js, allow_nan=False)


def test_cli_refuses_existing_dir(tmp_path):
    (tmp_path / "d").mkdir()
    r = CliRunner().invoke(app, ["demo", "--out", str(tmp_path / "d")])
    assert r.exit_code == 2
    assert r.output.strip().splitlines()[-1].startswith("error: ")
    assert "exists" in r.output


@pytest.mark.parametrize(
    "kwargs",
    [{"robots": 2}, {"duration_s": 10}, {"train_replicates": 0}, {"seed": 5, "train_seed": 5}],
)
def test_bad_demo_config(kwargs):
    with pytest.raises(ConfigError):
        DemoConfig(**kwargs)

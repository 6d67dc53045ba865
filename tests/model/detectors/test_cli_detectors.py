"""`aapd fit` and `aapd detect --detector/--train/--model` from a bag and from Parquet."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from aapd_tools.cli.main import app
from aapd_tools.telemetry import write_table

ROOT = Path(__file__).resolve().parents[3]
BAG = ROOT / "data" / "fixtures" / "motor.mcap"


@pytest.fixture(scope="module")
def train_dir(tmp_path_factory, training_runs) -> Path:
    d = tmp_path_factory.mktemp("train")
    for r in training_runs[:3]:
        write_table(r.table, d / f"{r.run.replace('/', '-')}.parquet")
    return d


@pytest.fixture(scope="module")
def parquet(tmp_path_factory, h1_tables) -> Path:
    p = tmp_path_factory.mktemp("in") / "h1.parquet"
    write_table(h1_tables[0], p)
    return p


def _json(res):
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.mark.parametrize("name", ["zscore", "iforest", "crm", "gbm", "aapd"])
def test_fit_then_detect_bag_and_parquet(name, train_dir, parquet, tmp_path):
    r = CliRunner()
    model = tmp_path / "m.model"
    fit = _json(r.invoke(app, ["fit", "--detector", name, str(train_dir), "--out", str(model),
                               "--json"]))  # fmt: skip
    assert fit["detector"] == name and fit["runs"] == 3
    for src in (BAG, parquet):
        out = tmp_path / f"{src.stem}.parquet"
        j = _json(r.invoke(app, ["detect", str(src), "--model", str(model), "--out", str(out),
                                 "--json"]))  # fmt: skip
        assert j["detector"] == name and j["robots"]
        assert "latency_s" in j["metrics"]["motor"]
        rep = r.invoke(app, ["report", str(out), "--out", str(tmp_path / f"rep-{src.stem}")])
        assert rep.exit_code == 0, rep.output
        doc = json.loads((tmp_path / f"rep-{src.stem}" / "metrics.json").read_text())
        assert doc["inputs"][0]["detector"] == name
        assert doc["inputs"][0]["training"]["fingerprint"] == fit["training"]["fingerprint"]
        md = (tmp_path / f"rep-{src.stem}" / "report.md").read_text()
        assert f"{name} (trained: {fit['training']['fingerprint']}" in md
    import pyarrow.parquet as pq

    meta = {k.decode(): v.decode() for k, v in pq.read_metadata(out).metadata.items()}
    assert meta["aapd.detector"] == name
    assert json.loads(meta["aapd.training"])["fingerprint"] == fit["training"]["fingerprint"]


def test_train_is_repeatable_and_a_needed_fit_is_asked_for(train_dir, tmp_path):
    r = CliRunner()
    files = sorted(train_dir.glob("*.parquet"))[:2]
    args = ["detect", str(BAG), "--detector", "zscore", "--out", str(tmp_path / "z.parquet")]
    for f in files:
        args += ["--train", str(f)]
    assert r.invoke(app, args).exit_code == 0
    res = r.invoke(app, ["detect", str(BAG), "--detector", "gbm", "--out",
                         str(tmp_path / "g.parquet")])  # fmt: skip
    assert res.exit_code == 2
    assert "needs training" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "g.parquet").exists()

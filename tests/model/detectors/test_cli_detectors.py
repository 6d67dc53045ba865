"""`aapd fit` and `aapd detect --detector/--train/--model` from a bag and from Parquet.

These test the plumbing (fit -> model file -> detect -> report -> metadata), not quality
(tests/model/detectors/test_peer_floors.py holds the seeded floors): the peers are fitted
small through ``--set`` on two training runs, and the Parquet input is 200 s of H1.
"""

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
    for r in training_runs[:2]:
        write_table(r.table, d / f"{r.run.replace('/', '-')}.parquet")
    return d


@pytest.fixture(scope="module")
def parquet(tmp_path_factory, h1_tables) -> Path:
    p = tmp_path_factory.mktemp("in") / "h1.parquet"
    t = h1_tables[0]
    write_table(t[t["t_ns"] < 200 * 10**9].reset_index(drop=True), p)
    return p


#: Small fits (the defaults are what `aapd reproduce compare` runs; the floors use theirs).
SMALL = {
    "iforest": ["n_estimators=10", "max_samples=64"],
    "gbm": ["max_iter=10", "folds=2", "max_leaf_nodes=7"],
    "crm": ["quantiles=0.99,0.999"],
    "zscore": ["threshold=3.0"],
    "aapd": [],
}


def _set(name):
    return [a for kv in SMALL[name] for a in ("--set", kv)]


def _json(res):
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


NAMES = ["zscore", "iforest", "crm", "gbm", "aapd"]


@pytest.fixture(scope="module")
def cli_runs(train_dir, parquet, tmp_path_factory) -> dict:
    """Per detector: ``aapd fit`` (small, --set) then ``aapd detect --model`` on the bag
    and on the Parquet file; the JSON each printed and the detections files."""
    r = CliRunner()
    d = tmp_path_factory.mktemp("cli")
    runs = {}
    for name in NAMES:
        model = d / f"{name}.model"
        fit = _json(r.invoke(app, ["fit", "--detector", name, str(train_dir), "--out",
                                   str(model), *_set(name), "--json"]))  # fmt: skip
        outs, dets = [], []
        for src in (BAG, parquet):
            out = d / f"{name}-{src.stem}.parquet"
            dets.append(_json(r.invoke(app, ["detect", str(src), "--model", str(model),
                                             "--out", str(out), "--json"])))  # fmt: skip
            outs.append(out)
        runs[name] = {"fit": fit, "detect": dets, "outs": outs}
    return runs


@pytest.mark.parametrize("name", NAMES)
def test_fit_then_detect_bag_and_parquet(name, cli_runs):
    fit = cli_runs[name]["fit"]
    assert fit["detector"] == name and fit["runs"] == 2
    for kv in SMALL[name]:  # the settings reached the detector and its file
        key, value = kv.split("=")
        got = fit["params"][key]
        assert (list(got) if isinstance(got, list) else [got]) == [
            float(v) for v in value.split(",")
        ]
    for j in cli_runs[name]["detect"]:
        assert j["detector"] == name and j["robots"]
        assert "latency_s" in j["metrics"]["motor"]
    import pyarrow.parquet as pq

    for out in cli_runs[name]["outs"]:
        meta = {k.decode(): v.decode() for k, v in pq.read_metadata(out).metadata.items()}
        assert meta["aapd.detector"] == name
        assert json.loads(meta["aapd.detector_params"])["params"] == fit["params"]
        assert json.loads(meta["aapd.training"])["fingerprint"] == fit["training"]["fingerprint"]


def test_one_report_names_every_detector_and_its_training(cli_runs, tmp_path):
    """One ``aapd report`` over all ten detections files (figures are the report's cost)."""
    outs = [str(o) for name in NAMES for o in cli_runs[name]["outs"]]
    rep_dir = tmp_path / "rep"
    rep = CliRunner().invoke(app, ["report", *outs, "--out", str(rep_dir), "--max-timelines", "0"])
    assert rep.exit_code == 0, rep.output
    doc = json.loads((rep_dir / "metrics.json").read_text())
    md = (rep_dir / "report.md").read_text()
    assert [i["detector"] for i in doc["inputs"]] == [n for n in NAMES for _ in range(2)]
    for k, inp in enumerate(doc["inputs"]):
        fit = cli_runs[NAMES[k // 2]]["fit"]
        assert inp["training"]["fingerprint"] == fit["training"]["fingerprint"]
        assert f"{fit['detector']} (trained: {fit['training']['fingerprint']}" in md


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
    # zscore untrained would flag every robot 10-12 % of the time: refused the same way,
    # unless its threshold is given by hand (then no warning: the user chose it)
    z = tmp_path / "z0.parquet"
    res = r.invoke(app, ["detect", str(BAG), "--detector", "zscore", "--out", str(z)])
    assert res.exit_code == 2 and not z.exists()
    (line,) = res.stderr.strip().splitlines()
    assert "zscore detector needs training" in line and "--set threshold=X" in line
    res = r.invoke(app, ["detect", str(BAG), "--detector", "zscore", "--set", "threshold=3.5",
                         "--out", str(z), "--json"])  # fmt: skip
    assert res.exit_code == 0 and not any("not calibrated" in w for w in _json(res)["warnings"])


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["--detector", "gbm", "--set", "nope=1"], "unknown parameter 'nope'"),
        (["--detector", "gbm", "--set", "folds=1"], "folds must be an integer >= 2"),
        (["--detector", "iforest", "--set", "n_estimators=ten"], "n_estimators must be"),
        (["--detector", "crm", "--set", "quantiles=0.3"], "quantiles must be"),
        (["--detector", "zscore", "--set", "threshold"], "expected KEY=VALUE"),
        (["--detector", "zscore", "--set", "d0=0.5", "--set", "d0=0.6"], "given twice"),
        (["--detector", "aapd", "--set", "engine=gpu"], "engine"),
    ],
)
def test_bad_settings_are_one_error_line(args, said, train_dir, tmp_path):
    r = CliRunner()
    out = tmp_path / "m.model"
    res = r.invoke(app, ["fit", str(train_dir), "--out", str(out), *args])
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and said in lines[0], lines
    assert not out.exists()
    res = r.invoke(app, ["detect", str(BAG), "--train", str(train_dir), "--out",
                         str(tmp_path / "d.parquet"), *args])  # fmt: skip
    assert res.exit_code == 2 and said in res.stderr, res.output
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "d.parquet").exists()


def test_set_on_detect_fits_with_it_and_is_refused_with_a_model(train_dir, tmp_path):
    r = CliRunner()
    out = tmp_path / "z.parquet"
    j = _json(r.invoke(app, ["detect", str(BAG), "--detector", "zscore", "--set",
                             "threshold=5.5", "--out", str(out), "--json"]))  # fmt: skip
    assert j["detector"] == "zscore"
    import pyarrow.parquet as pq

    meta = pq.read_metadata(out).metadata
    assert json.loads(meta[b"aapd.detector_params"])["params"]["threshold"] == 5.5
    model = tmp_path / "z.model"
    _json(r.invoke(app, ["fit", "--detector", "zscore", str(train_dir), "--out", str(model),
                         "--json"]))  # fmt: skip
    res = r.invoke(app, ["detect", str(BAG), "--model", str(model), "--set", "threshold=4",
                         "--out", str(tmp_path / "y.parquet")])  # fmt: skip
    assert res.exit_code == 2 and "--set" in res.stderr, res.output
    assert len(res.stderr.strip().splitlines()) == 1

"""Results that look fine but are empty are never silent.

A repertoire of no paratopes is refused with exit 1 and the reason (too short, no
ground truth, no degraded robot, a maintenance log whose parts never degraded), nothing
written; a repertoire with an empty channel is a warning at training and at detection.
The recordings are simulated here: a healthy swarm (every d in (0.75, 1], so the model
forms no population above F), the same without its ground truth, and a 30 s run.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import aapd

from aapd_tools.sim import simulate
from aapd_tools.telemetry import write_table


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("empty")
    out: dict[str, Path] = {}
    healthy = simulate("single-degrading", seed=3, robots=6, duration_s=300, replicates=2,
                       overrides={"n_degrading": 0})  # fmt: skip
    for i, run in enumerate(healthy):
        assert run.telemetry[["d_l", "d_r"]].min().min() > 0.75  # nobody degrades
        out[f"healthy{i}"] = write_table(run.telemetry, root / f"healthy{i}.parquet")
        blind = run.telemetry.copy()
        blind[["d_l", "d_r", "d_s"]] = np.nan
        out[f"blind{i}"] = write_table(blind, root / f"blind{i}.parquet")
    short = simulate("single-degrading", seed=4, robots=4, duration_s=30)[0]
    out["short"] = write_table(short.telemetry, root / "short.parquet")
    deg = simulate("single-degrading", seed=7, robots=6, duration_s=900)[0]
    out["degrading"] = write_table(deg.telemetry, root / "degrading.parquet")
    log = root / "repairs.csv"
    log.write_text("robot,time_s,part\ntb3_1,200,left\n")
    out["log"] = log
    return out


@pytest.mark.parametrize(
    ("inputs", "extra", "said"),
    [
        (["short"], [], "too short (the longest spans 30.0 s"),
        (["healthy0", "healthy1"], [], "no robot degraded (the lowest true coefficient"),
        (["blind0", "blind1"], [], "carry no ground truth"),
        (["blind0", "blind1"], ["--maintenance-log", "log"], "parts it names never degraded"),
    ],
)
def test_an_empty_repertoire_is_not_written(capsys, runs, tmp_path, inputs, extra, said):
    out = tmp_path / "Y1.parquet"
    extra = [runs[e] if e in runs else e for e in extra]
    code, stdout, err = aapd(capsys, "train-repertoire", *(runs[i] for i in inputs),
                              *extra, "--out", out)  # fmt: skip
    assert code == 1, err  # the work ran; its result is unusable
    assert not out.exists() and list(tmp_path.iterdir()) == []
    (line,) = err.strip().splitlines()
    assert line.startswith("error: no paratopes learned") and said in line, line
    assert "nothing written" in line
    code, stdout, _ = aapd(capsys, "train-repertoire", *(runs[i] for i in inputs), *extra,
                            "--out", out, "--json")  # fmt: skip
    assert code == 1 and not out.exists()
    doc = json.loads(stdout)
    assert doc["exit"] == 1 and said in doc["error"]


def test_an_empty_channel_warns_at_training_and_at_detection(capsys, runs, tmp_path):
    y = tmp_path / "Y1.parquet"
    code, _, err = aapd(capsys, "train-repertoire", runs["degrading"], "--out", y)
    assert code == 0 and y.exists(), err
    assert "warning: sensor: no paratopes" in err  # only a motor degrades in that run
    code, stdout, _ = aapd(capsys, "detect", runs["healthy0"], "--order", "1", "--repertoire",
                            y, "--out", tmp_path / "d.parquet", "--json")  # fmt: skip
    assert code == 0
    warnings = json.loads(stdout)["warnings"]
    assert any("holds no sensor paratopes" in w and "order 1" in w for w in warnings), warnings
    assert not any("holds no motor paratopes" in w for w in warnings)


def test_demo_help_says_what_the_demo_does(capsys):
    """The numbers in ``aapd demo --help`` are the embedded default's, and the options it
    names are the ones it has."""
    from aapd_tools.workflows.demo import DemoConfig

    code, out, _ = aapd(capsys, "demo", "--help")
    assert code == 0
    text = " ".join(out.split())
    d = DemoConfig()
    assert f"Simulates {d.robots} robots for {d.duration_s:.0f} s (seed {d.seed};" in text
    assert f"trains Y_1 on {d.train_replicates} training runs (seed {d.train_seed})" in text
    named = set(re.findall(r"(--[a-z][a-z-]+)", text))
    listed = {"--out", "--force", "--json", "--help"}
    assert named <= listed, named - listed


@pytest.mark.parametrize(
    "argv",
    [
        ["detect", "nope.mcap", "--out", "d.parquet", "--json"],  # a library error
        ["detect", "--json", "--out", "d.parquet", "--order", "x", "a.mcap"],  # usage error
        ["detect", "a.mcap", "--out", "d.parquet", "--config", "c.toml", "--profile",
         "tuned", "--json"],  # a refusal of the command itself
    ],
)  # fmt: skip
def test_a_refusal_under_json_is_json_too(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a.mcap").write_bytes(b"")
    (tmp_path / "c.toml").write_text("")
    code, out, err = aapd(capsys, *argv)
    assert code == 2
    (line,) = err.strip().splitlines()
    assert line.startswith("error: ")
    doc = json.loads(out)  # one JSON object on stdout, nothing else
    assert doc == {"error": line.removeprefix("error: "), "exit": 2, "warnings": doc["warnings"]}
    assert isinstance(doc["warnings"], list)

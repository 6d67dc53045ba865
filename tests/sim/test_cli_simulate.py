"""``aapd simulate``: outputs, manifest, --json and bad input (one error line, no files)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import invoke

from aapd_tools.telemetry import read_table


def test_simulate_parquet_with_manifest(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    res = invoke(
        "simulate", "--scenario", "single-degrading", "--robots", "3", "--replicates", "2",
        "--seed", "4", "--duration", "10", "--format", "parquet",
        "--set", "channel=sensor", "--set", "healthy_range=0.85", "--out", str(out), "--json",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    manifest = json.loads(res.stdout)
    assert manifest == json.loads((out / "manifest.json").read_text()) | {
        "out": str(out),
        "warnings": [],
    }
    assert manifest["scenario"] == "single-degrading" and manifest["format"] == "parquet"
    assert manifest["params"]["channel"] == "sensor"
    assert manifest["params"]["healthy_range"] == [0.85, 1.0]
    assert [f["file"] for f in manifest["files"]] == [
        "single-degrading-r0.parquet",
        "single-degrading-r1.parquet",
    ]
    assert [f["seed_sequence"]["spawn_key"] for f in manifest["files"]] == [[0], [1]]
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "manifest.json",
        "single-degrading-r0.events.parquet",
        "single-degrading-r0.parquet",
        "single-degrading-r1.events.parquet",
        "single-degrading-r1.parquet",
    ]
    tel, meta = read_table(out / "single-degrading-r1.parquet")
    assert tel["robot"].nunique() == 3 and len(tel) == 3 * 60
    assert json.loads(meta["aapd.scenario"])["params"]["channel"] == "sensor"
    # --force replaces
    again = invoke("simulate", "--scenario", "training", "--robots", "2", "--duration", "5",
                 "--format", "parquet", "--out", str(out), "--force")  # fmt: skip
    assert again.exit_code == 0, again.output
    assert sorted(p.name for p in out.iterdir())[1].startswith("training-r0")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scenario", "nope"], "unknown scenario 'nope'"),
        (["--scenario", "training", "--robots", "0"], "robots"),
        (["--scenario", "training", "--duration", "0"], "duration_s"),
        (["--scenario", "training", "--duration", "-3"], "duration_s"),
        (["--scenario", "training", "--set", "bogus=1"], "unknown scenario key 'bogus'"),
        (["--scenario", "training", "--set", "robots"], "expected key=value"),
        (["--scenario", "training", "--set", "d0=high"], "cannot parse"),
        (["--scenario", "training", "--replicates", "0"], "--replicates"),
    ],
)
def test_bad_input(tmp_path: Path, args: list[str], message: str) -> None:
    out = tmp_path / "sim"
    res = (
        invoke("simulate", *args, "--duration", "5", "--format", "parquet", "--out", str(out))
        if ("--duration" not in args)
        else invoke("simulate", *args, "--format", "parquet", "--out", str(out))
    )
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]
    assert "Traceback" not in res.output
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_existing_output_refused(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    res = invoke("simulate", "--scenario", "training", "--duration", "2", "--format", "parquet",
               "--out", str(out))  # fmt: skip
    assert res.exit_code == 2 and "exists already" in res.stderr
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sim"]


def test_unwritable_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out in (blocker / "sim", tmp_path / "missing" / "sim"):
        res = invoke("simulate", "--scenario", "training", "--duration", "2", "--format", "parquet",
                   "--out", str(out))  # fmt: skip
        assert res.exit_code == 2 and res.stderr.startswith("error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_failure_midway_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from aapd_tools.errors import OutputError
    from aapd_tools.sim import output

    calls = []

    def broken(result, path):
        calls.append(path)
        if len(calls) == 2:
            raise OutputError("disk full")
        return output.write_replicate(result, path)

    monkeypatch.setitem(output.WRITERS, output.OutputFormat.parquet, broken)
    out = tmp_path / "sim"
    res = invoke("simulate", "--scenario", "training", "--robots", "2", "--replicates", "3",
               "--duration", "2", "--format", "parquet", "--out", str(out))  # fmt: skip
    assert res.exit_code == 2 and "disk full" in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_format_option_parses_to_output_format(tmp_path: Path) -> None:
    res = invoke("simulate", "--scenario", "training", "--duration", "2", "--format", "xml",
               "--out", str(tmp_path / "o"))  # fmt: skip
    assert res.exit_code == 2
    assert list(tmp_path.iterdir()) == []


def test_default_format_is_mcap(tmp_path: Path) -> None:
    out = tmp_path / "sim"
    res = invoke(
        "simulate", "--scenario", "training", "--robots", "2", "--duration", "3", "--out", str(out)
    )
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "training-r0.mcap"]
    assert json.loads((out / "manifest.json").read_text())["format"] == "mcap"

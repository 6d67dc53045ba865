"""Detections name what made them: the aapd version and the command line (aapd.command)."""

from __future__ import annotations

import subprocess
import sys

from synth import synthetic_table

from aapd_tools import __version__
from aapd_tools.model.timeline import read_timeline
from aapd_tools.provenance import ENV, command, set_command
from aapd_tools.telemetry import write_table
from aapd_tools.workflows.detect import detect_files


def test_detections_carry_version_and_command(tmp_path, monkeypatch):
    rec = write_table(synthetic_table(3, 120.0, seed=1), tmp_path / "rec.parquet")
    monkeypatch.setenv(ENV, "")  # restored (unset) after the test, set_command included
    detect_files([rec], tmp_path / "lib.parquet")
    _, meta = read_timeline(tmp_path / "lib.parquet")
    assert meta["aapd.detect_version"] == __version__ and meta["aapd.command"] == ""
    set_command(["detect", str(rec), "--out", "my file.parquet"])
    assert command() == f"aapd detect {rec} --out 'my file.parquet'"
    detect_files([rec], tmp_path / "cli.parquet")
    _, meta = read_timeline(tmp_path / "cli.parquet")
    assert meta["aapd.command"] == command()
    assert meta["aapd.config_hash"] and meta["aapd.inputs"] == f'["{rec}"]'


def test_console_script_records_its_command(tmp_path, monkeypatch):
    rec = write_table(synthetic_table(3, 120.0, seed=2), tmp_path / "rec.parquet")
    out = tmp_path / "d.parquet"
    monkeypatch.delenv(ENV, raising=False)
    code = "import sys; from aapd_tools.cli.main import main; sys.argv[0] = 'aapd'; main()"
    r = subprocess.run([sys.executable, "-c", code, "detect", str(rec), "--out", str(out)],
                       capture_output=True, text=True, check=False)  # fmt: skip
    assert r.returncode == 0, r.stderr
    _, meta = read_timeline(out)
    assert meta["aapd.command"] == f"aapd detect {rec} --out {out}"

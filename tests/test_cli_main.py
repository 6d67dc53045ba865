"""The entry point: usage errors are one `error:` line and exit 2, like every user error."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import aapd


@pytest.mark.parametrize(
    "argv",
    [
        ("simulate", "--robots", "abc", "--out", "x"),
        ("simulate", "--no-such-option"),
        ("no-such-command",),
    ],
)
def test_usage_errors_are_one_line(capsys, argv):
    code, out, err = aapd(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: ")
    assert "Traceback" not in err


def test_version_and_bare_help(capsys):
    code, out, _ = aapd(capsys, "--version")
    assert code == 0
    assert out.startswith("aapd ")
    code, out, _ = aapd(
        capsys,
    )
    assert code == 0
    assert "simulate" in out


def test_every_command_is_registered(capsys):
    code, out, _ = aapd(capsys, "--help")
    assert code == 0
    for name in ("simulate", "ingest", "detect", "train-repertoire", "report", "demo", "reproduce",
                 "tune"):  # fmt: skip
        assert name in out


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_a_command_module_that_cannot_be_imported_is_an_error():
    blocked = "import sys; sys.modules['aapd_tools.cli.report'] = None; "
    r = _python(blocked + "import aapd_tools.cli.main")
    assert r.returncode == 1 and "aapd_tools.cli.report halted" in r.stderr

"""The library surface (`aapd_tools.__all__`): the README's "Library use" block runs as
written, the entry points' docstring examples hold, and ``import aapd_tools`` stays light."""

from __future__ import annotations

import doctest
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import readme_block

import aapd_tools
from aapd_tools.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_readme_library_block_runs_as_written(tmp_path: Path) -> None:
    script = readme_block("## Library use", "python")
    done = subprocess.run(
        [sys.executable, "-W", "error", "-c", script],
        cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = re.findall(r"^(.+?)\s+motor Ψ_T (\d\.\d\d)  Ψ_F (\d\.\d{3})$", done.stdout, re.M)
    assert [r[0] for r in rows] == ["AAPD Y_0", "AAPD Y_1", "z-score", "iforest"]
    psi = {label: (float(t), float(f)) for label, t, f in rows}
    assert psi["AAPD Y_0"][0] > 0.3  # the wearing robot is found ...
    assert psi["AAPD Y_0"][1] <= 0.01  # ... at the paper's false-positive budget
    assert (tmp_path / "out" / "lib-Y1.parquet").is_file()
    # the README shows what the block prints
    text = README.read_text(encoding="utf-8")
    shown = text.split("## Library use", 1)[1].split("## ", 1)[0]
    assert done.stdout.strip() in shown


def test_docstring_examples() -> None:
    found = doctest.testmod(aapd_tools, optionflags=doctest.ELLIPSIS, raise_on_error=False)
    assert found.attempted >= 5 * 3  # every entry point has an example
    assert found.failed == 0


def test_import_is_light() -> None:
    code = "import sys, aapd_tools; print(sorted({'numpy', 'pandas', 'numba'} & set(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    assert out.strip() == "[]"


def test_make_detector_repertoire_only_for_aapd() -> None:
    with pytest.raises(ConfigError, match="only the aapd detector"):
        aapd_tools.make_detector("zscore", repertoire="Y1.parquet")

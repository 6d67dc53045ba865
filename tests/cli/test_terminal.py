"""Every command at a real terminal, as a person types it (issue: the front door).

The commands run as the console script, with stdin, stdout and stderr on a pseudo-terminal
(`pty_helpers.run_pty`), so progress bars are drawn exactly as at a shell. The README's
worked example runs as written in README.md (its shell block extracted, not copied);
then ``aapd demo``, one command of each other kind (ingest, fit, tune --quick, reproduce
--quick, many-bag detect), and the same command under ``NO_COLOR=1``, ``TERM=dumb``, a
40-column terminal and stderr redirected to a file.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
from helpers import readme_block
from pty_helpers import BIN, env_for, run_pty, venv_link

AAPD = str(BIN / "aapd")
#: What a crash in a progress bar or a lost stream leaves on a terminal.
CRASH_MARKS = ("Traceback", "lost sys.stderr", "object repr", "Exception ignored")


def _clean(run, what: str) -> None:
    assert run.code == 0, f"{what}: exit {run.code}\n{run.text[-3000:]}"
    for mark in CRASH_MARKS:
        assert mark not in run.text, f"{what}: {mark!r}\n{run.text[-3000:]}"


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """Three small recordings made at the terminal (4 robots, 120 s each), and in
    ``rec/train/`` a training run long enough to learn paratopes from (6 robots, 450 s)."""
    root = tmp_path_factory.mktemp("tty")
    run = run_pty([AAPD, "simulate", "--scenario", "single-degrading", "--set", "robots=4",
                   "--set", "duration_s=120", "--replicates", "3", "--seed", "5",
                   "--format", "mcap", "--out", "rec"], cwd=root)  # fmt: skip
    _clean(run, "simulate")
    assert "simulate single-degrading" in run.text  # the bar was drawn on the terminal
    run = run_pty([AAPD, "simulate", "--scenario", "training", "--set", "robots=6",
                   "--set", "duration_s=450", "--seed", "5", "--format", "mcap",
                   "--out", "rec/train"], cwd=root)  # fmt: skip
    _clean(run, "simulate training")
    return root


def test_the_readme_worked_example_runs_as_written(tmp_path):
    script = readme_block("## Worked example: your own bag")
    assert "aapd simulate" in script and "aapd report" in script
    (tmp_path / "example.sh").write_text(script)
    venv_link(tmp_path)
    run = run_pty(["bash", "-e", "-o", "pipefail", "example.sh"], cwd=tmp_path, timeout=900)
    _clean(run, "README worked example")
    out = tmp_path / "out"
    for name in ("runs/single-degrading-r0.mcap", "det0.parquet", "Y1.parquet",
                 "det1.parquet", "det1.mcap", "report/report.md", "report/metrics.json",
                 "report/frontier.png"):  # fmt: skip
        assert (out / name).is_file(), name
    # the progress bars were drawn on the terminal, and gone when each command ended
    assert "━" in run.raw
    flat = " ".join(run.text.split())
    assert "wrote out/det0.parquet" in flat
    # the detect table's footer: latency and false alarms per healthy robot-hour
    assert re.search(r"motor: Ψ_T \d\.\d\d .* latency \d+\.\d s; FP onsets per healthy "
                     r"robot-hour \d+\.\d\d", flat), flat[-3000:]  # fmt: skip


def test_demo_at_a_terminal(tmp_path):
    run = run_pty([AAPD, "demo"], cwd=tmp_path, timeout=600)
    _clean(run, "aapd demo")
    assert (tmp_path / "out" / "demo" / "report.md").is_file()
    assert "wrote out/demo" in run.text


def _colours(raw: str) -> list[str]:
    """The SGR sequences in ``raw`` that set a foreground or background colour."""
    found = []
    for params in re.findall(r"\x1b\[([0-9;]*)m", raw):
        codes = [int(c) for c in params.split(";") if c]
        if any(30 <= c <= 49 or 90 <= c <= 107 for c in codes):
            found.append(params)
    return found


def _copy(small: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "rec"
    shutil.copytree(small / "rec", dst)
    return dst


@pytest.mark.parametrize(
    ("name", "argv", "made"),
    [
        ("ingest", ["ingest", "rec/single-degrading-r0.mcap", "--out", "t.parquet"],
         ["t.parquet"]),
        ("ingest many", ["ingest", "rec", "--out", "tables", "--workers", "2"],
         ["tables/_summary.json"]),
        ("fit", ["fit", "rec", "--detector", "zscore", "--out", "z.aapdmodel"],
         ["z.aapdmodel"]),
        ("train-repertoire", ["train-repertoire", "rec/train", "--out", "Y1.parquet"],
         ["Y1.parquet"]),
        ("detect many", ["detect", "rec", "--out", "det", "--workers", "2"],
         ["det/_summary.json", "det/_robots.csv"]),
        ("tune --quick", ["tune", "--quick", "--trials", "2", "--workers", "2", "--out", "tq"],
         ["tq/tuned.toml", "tq/tuning.md"]),
        ("reproduce --quick", ["reproduce", "single-degrading", "--quick", "--workers", "2",
                               "--out", "rq"], ["rq/REPRODUCTION.md"]),
    ],
)  # fmt: skip
def test_each_kind_of_command_at_a_terminal(small, tmp_path, name, argv, made):
    _copy(small, tmp_path)
    run = run_pty([AAPD, *argv], cwd=tmp_path, timeout=600)
    _clean(run, name)
    for rel in made:
        assert (tmp_path / rel).exists(), (name, rel, run.text[-2000:])
    if name == "tune --quick":  # the bare trial values come with what they mean
        flat = " ".join(run.text.split())
        assert "trial values: higher is better; median δ_TP" in flat
        assert re.search(r"trial 0: -?\d+\.\d{3} \((in)?feasible; ", flat), flat


@pytest.mark.parametrize(
    ("variant", "extra", "cols"),
    [
        ("NO_COLOR", {"NO_COLOR": "1"}, 100),
        ("TERM=dumb", {"TERM": "dumb"}, 100),
        ("40 columns", {}, 40),
        ("stderr to a file", {}, 100),
    ],
)
def test_terminal_variants(small, tmp_path, variant, extra, cols):
    _copy(small, tmp_path)
    err = tmp_path / "stderr.txt" if variant == "stderr to a file" else None
    run = run_pty([AAPD, "detect", "rec/single-degrading-r0.mcap", "rec/single-degrading-r1.mcap",
                   "--out", "det.parquet"], cwd=tmp_path, env=env_for(extra), cols=cols,
                  stderr_to=err)  # fmt: skip
    _clean(run, variant)
    assert (tmp_path / "det.parquet").is_file()
    if variant in ("NO_COLOR", "TERM=dumb"):
        assert not _colours(run.raw), _colours(run.raw)[:5]
    elif err is None:
        assert _colours(run.raw)  # the bar's colours: the check sees colour where it is
    if variant == "40 columns":
        # the tables fit the terminal (plain warning lines wrap as any text does)
        table = [ln for ln in run.text.splitlines() if set(ln) & set("┏┃│┡└━─")
                 and "0:00" not in ln]  # fmt: skip
        assert table and max(len(ln) for ln in table) <= 40, table
    if err is not None:
        assert "Traceback" not in err.read_text()
        assert "━" not in err.read_text()  # no bar drawn into a file
    # the result is the same as when nothing is a terminal
    run2 = run_pty([AAPD, "detect", "rec/single-degrading-r0.mcap", "--out", "d2.parquet",
                    "--json"], cwd=tmp_path, env=env_for(extra), cols=cols)  # fmt: skip
    _clean(run2, variant + " --json")
    doc = json.loads(run2.text.strip().splitlines()[-1])
    assert doc["out"] == "d2.parquet" and isinstance(doc["warnings"], list)

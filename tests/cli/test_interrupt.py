"""Issue 23 §3: an interrupt ends every command cleanly, and the next run recovers.

Each long command runs as the console script in a subprocess of its own session
(the environment's ``aapd``), is sent SIGINT or SIGTERM, to its main process or
to its whole process group, at a point drawn from a seeded Generator once its workers
are up, and must end within seconds with one line ``error: interrupted``, exit 130 / 143,
no traceback and no process of its own left (every process that carries the run's
marker in its environment is gone); its rerun (``--force``, or the resume of
reproduce and tune) then succeeds. The recordings are the simulator's, written as MCAP.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import psutil
import pytest

if not Path(sys.executable).with_name("aapd").is_file():  # pragma: no cover
    pytest.skip("the console script is not installed beside this Python", allow_module_level=True)

from aapd_tools.atomic import sweep_leftovers
from aapd_tools.errors import OutputError
from aapd_tools.rosio.write import write_bag
from aapd_tools.sim import simulate
from aapd_tools.tune.search import repair_journal
from aapd_tools.workflows.batch import INCOMPLETE, check_out_dir

#: Seconds a command may take to end after the signal (the clean path's own deadline is 5).
ENDS_WITHIN_S = 10.0
RNG = np.random.default_rng(23)


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> list[Path]:
    """Eight 400 s recordings of four robots (a few seconds of work for two workers)."""
    root = tmp_path_factory.mktemp("bags")
    out = []
    for i in range(8):
        run = simulate("single-degrading", seed=40 + i, robots=4, duration_s=400.0)[0]
        out.append(write_bag(run.telemetry, run.events, root / f"r{i}.mcap", fmt="mcap",
                             meta=run.parquet_meta()))  # fmt: skip
    return out


def _copies(bags: list[Path], folder: Path, tag: str) -> list[Path]:
    """The recordings again under other names (other runs of the same data)."""
    out = []
    for b in bags:
        dst = folder / f"{b.stem}{tag}.mcap"
        dst.write_bytes(b.read_bytes())
        out.append(dst)
    return out


def _ours(tag: str) -> list[psutil.Process]:
    """Live processes whose environment carries the run's marker (the command and every
    process it started, however deep, even one re-parented after its parent died)."""
    found = []
    for p in psutil.process_iter():
        try:
            if p.environ().get("AAPD_TEST_RUN") == tag and p.status() != psutil.STATUS_ZOMBIE:
                found.append(p)
        except (psutil.Error, OSError):
            continue
    return found


#: The console script of this environment (as a user's shell runs it).
AAPD = str(Path(sys.executable).with_name("aapd"))


def _aapd(*argv: object) -> list[str]:
    return [AAPD, *map(str, argv)]


def _env(tag: str) -> dict[str, str]:
    env = dict(os.environ, AAPD_TEST_RUN=tag, COLUMNS="120")
    env.pop("PYTEST_CURRENT_TEST", None)
    return env


def interrupt(argv: list[str], tmp: Path, *, sig: int, group: bool, extra: tuple[float, float],
              signals: int = 1, workers: bool = True) -> tuple[int, str, float]:  # fmt: skip
    """Run ``argv``, wait until it has started a worker process (``workers``; else from
    its start), then a random ``extra`` (seconds, from `RNG`), send ``sig`` (``signals``
    times, 0.2 s apart) to its main process or its group; returns (exit status, stderr,
    seconds to end)."""
    tag = uuid.uuid4().hex
    err_path = tmp / f"stderr-{tag}.txt"
    # a SIGINT this process ignores (run from a script's background job) would be
    # inherited, and the command rightly keeps ignoring it: give it the default
    ignored = signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    if ignored:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    with open(err_path, "w") as err, open(os.devnull, "w") as out:
        try:
            proc = subprocess.Popen(argv, stdout=out, stderr=err, env=_env(tag), cwd=tmp,
                                    start_new_session=True)  # fmt: skip
        finally:
            if ignored:
                signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            t0 = time.monotonic()
            while workers and proc.poll() is None and time.monotonic() - t0 < 60:
                kids = psutil.Process(proc.pid).children(recursive=True)
                if any("resource_tracker" not in " ".join(k.cmdline()) for k in kids):
                    break
                time.sleep(0.05)
            time.sleep(float(RNG.uniform(*extra)))
            assert proc.poll() is None, "the command ended before the signal: give it more work"
            sent = time.monotonic()
            for k in range(signals):
                if k:
                    time.sleep(0.2)
                with_group = os.killpg if group else os.kill
                try:
                    with_group(proc.pid, sig)
                except ProcessLookupError:
                    break
            code = proc.wait(timeout=30)
            took = time.monotonic() - sent
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    deadline = time.monotonic() + 2.0
    while (left := _ours(tag)) and time.monotonic() < deadline:
        time.sleep(0.1)
    for p in left:
        p.kill()
    assert not left, f"processes left behind: {[p.cmdline()[:3] for p in left]}"
    return code, err_path.read_text(), took


def _clean(code: int, err: str, took: float, sig: int) -> None:
    assert code == 128 + sig, err
    assert "Traceback" not in err and "Trial 0 failed" not in err, err
    assert err.strip().splitlines() == ["error: interrupted"], err
    assert took < ENDS_WITHIN_S, took


def _ok(argv: list[str], tmp: Path) -> subprocess.CompletedProcess[str]:
    res = subprocess.run(argv, capture_output=True, text=True, env=_env("rerun"), cwd=tmp,
                         timeout=300, check=False)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    return res


# (signal, to the whole group): the case first; each pairing is used below
INT_MAIN = (signal.SIGINT, False)
INT_GROUP = (signal.SIGINT, True)
TERM_MAIN = (signal.SIGTERM, False)
TERM_GROUP = (signal.SIGTERM, True)


@pytest.mark.parametrize(("how", "executor"), [(INT_MAIN, "process"), (INT_GROUP, "dask")])
def test_ingest_interrupted_then_forced(bags, tmp_path, how, executor):
    out = tmp_path / "tables"
    argv = _aapd("ingest", *bags, "--out", out, "--workers", 2, "--executor", executor)
    extra = (0.0, 0.6) if executor == "process" else (1.0, 2.5)
    _clean(*interrupt(argv, tmp_path, sig=how[0], group=how[1], extra=extra), how[0])
    assert (out / INCOMPLETE).is_file()  # marked as ours before any table
    assert not (out / "_summary.json").exists()
    _ok(_aapd("ingest", *bags, "--out", out, "--workers", 2, "--force"), tmp_path)
    doc = json.loads((out / "_summary.json").read_text())
    assert doc["inputs"] == len(bags) and doc["failed"] == 0
    assert len(list(out.glob("*.parquet"))) == len(bags) and not (out / INCOMPLETE).exists()
    assert not list(out.glob(".*"))  # no half-written table of a killed worker is left


def test_second_signal_during_cleanup(bags, tmp_path):
    argv = _aapd("ingest", *bags, "--out", tmp_path / "tables", "--workers", 2)
    code, err, took = interrupt(argv, tmp_path, sig=signal.SIGINT, group=True,
                                extra=(0.0, 0.4), signals=2)  # fmt: skip
    _clean(code, err, took, signal.SIGINT)


@pytest.mark.parametrize(("how", "workers"), [(TERM_GROUP, 2), (TERM_MAIN, 1)])
def test_detect_interrupted_then_forced(bags, tmp_path, how, workers):
    out = tmp_path / "det"
    if workers == 1:  # serial: three times the recordings, so a quiet machine is still busy
        bags = [*bags, *_copies(bags, tmp_path, "a"), *_copies(bags, tmp_path, "b")]
    argv = _aapd("detect", *bags, "--out", out, "--workers", workers)
    extra = (0.0, 1.0) if workers > 1 else (2.0, 3.0)  # serial: from the start
    _clean(*interrupt(argv, tmp_path, sig=how[0], group=how[1], extra=extra,
                      workers=workers > 1), how[0])  # fmt: skip
    assert (out / INCOMPLETE).is_file() or (workers == 1 and not out.exists())
    _ok([*argv, "--force"], tmp_path)
    doc = json.loads((out / "_summary.json").read_text())
    assert doc["ok"] == len(bags)
    assert sorted(p.name for p in out.glob("run=*")) == sorted(f"run={b.stem}" for b in bags)
    assert not list(out.glob(".*"))


def test_reproduce_interrupted_then_resumed(tmp_path):
    out = tmp_path / "rep"
    argv = _aapd("reproduce", "single-degrading", "--quick", "--out", out, "--workers", 2)
    _clean(*interrupt(argv, tmp_path, sig=signal.SIGINT, group=True, extra=(1.0, 2.5)),
           signal.SIGINT)  # fmt: skip
    cached = len(list((out / "cache").rglob("*.json")))
    res = _ok(argv, tmp_path)
    assert (out / "REPRODUCTION.md").is_file()
    reused = int(res.stdout.split(" reused from an earlier run")[0].rsplit(", ", 1)[1])
    assert reused == cached > 0  # what the interrupted run finished is not run again


def test_tune_interrupted_then_resumed(tmp_path):
    out = tmp_path / "tune"
    argv = _aapd("tune", "--quick", "--trials", 1, "--channel", "motor", "--out", out,
                 "--workers", 2)  # fmt: skip
    # the signal lands inside trial 0, the only trial: its four jobs take ~1-2 s on two
    # workers, and a signal after it (in the held-out scoring) would test something else
    _clean(*interrupt(argv, tmp_path, sig=signal.SIGTERM, group=False, extra=(0.0, 0.5)),
           signal.SIGTERM)  # fmt: skip
    assert (out / "journal.log").read_bytes().endswith(b"\n")
    _ok(argv, tmp_path)
    doc = json.loads((out / "tune.json").read_text())
    # the interrupted trial 0 (the paper's values) failed and was run again
    assert doc["train_scores"]["paper"] is not None
    assert doc["trials"] >= 2 and doc["best_trial"] >= 1


def test_incomplete_mark_is_ours(tmp_path):
    out = tmp_path / "d"
    out.mkdir()
    (out / "r0.parquet").write_bytes(b"x")
    with pytest.raises(OutputError, match="folder of other things"):
        check_out_dir(out, force=True)
    (out / INCOMPLETE).write_text(json.dumps({"format": "aapd-detections-dataset/1"}))
    assert check_out_dir(out, force=True) == out
    with pytest.raises(OutputError, match="use --force"):
        check_out_dir(out, force=False)
    with pytest.raises(OutputError, match="folder of other things"):  # another batch's mark
        check_out_dir(out, force=True, formats=("aapd-telemetry-folder/1",))


def test_leftovers_of_killed_writes_are_swept(tmp_path):
    keep = ["r0.parquet", "_summary.json", ".hidden", "run=r0", ".r0.parquet.tmp.note"]
    gone = [".r1.parquet.a8x2k1qz.tmp", ".run=r2.p0c3ab9e.tmp", ".run=r3.old-4242"]
    for name in keep + gone:
        (tmp_path / name).mkdir() if "run=" in name else (tmp_path / name).write_text("x")
    (tmp_path / gone[1] / "part-0.parquet").write_text("x")  # a folder, with its files
    assert sweep_leftovers(tmp_path) == sorted(gone)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(keep)


def test_journal_cut_inside_a_line_is_repaired(tmp_path):
    path = tmp_path / "journal.log"
    path.write_bytes(b'{"op_code": 0}\n{"op_code": 1}\n{"op_co')
    assert repair_journal(path)
    assert path.read_bytes() == b'{"op_code": 0}\n{"op_code": 1}\n'
    assert not repair_journal(path) and not repair_journal(tmp_path / "none.log")


def test_optuna_notes_of_an_interrupted_trial_are_dropped():
    import logging

    from aapd_tools.tune.search import _NoInterruptNotes

    note = _NoInterruptNotes()

    def record(msg: str, exc: BaseException | None) -> logging.LogRecord:
        info = (type(exc), exc, None) if exc is not None else None
        return logging.LogRecord("optuna", logging.WARNING, "x", 1, msg, None, info)

    assert not note.filter(record("Trial 0 failed with parameters: {}", KeyboardInterrupt()))
    assert not note.filter(record("Trial 0 failed ... error: KeyboardInterrupt()", None))
    assert note.filter(record("Trial 0 failed ... error: ValueError('x')", ValueError("x")))
    assert note.filter(record("Trial 3 finished with value: 0.5", None))

"""``aapd watch`` follows a recording another writer is writing.

The recorder is made up here (`paced.paced_copy`: a finished simulated recording copied
message by message into a new MCAP at a multiple of its clock, chunks flushed as they
fill, irregular pauses, or dying mid-chunk), in a thread beside the watch, which runs
as the console script in its own process. What the watch writes must equal ``aapd
detect`` on the file as it was left, and every onset that detect finds must have been
printed as an event.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from paced import paced_copy

from aapd_tools.model.timeline import read_timeline
from aapd_tools.rosio.read.follow import Follow, FollowError
from aapd_tools.rosio.write import write_bag
from aapd_tools.sim import simulate

AAPD = str(Path(sys.executable).parent / "aapd")


@pytest.fixture(scope="module")
def rec(tmp_path_factory) -> Path:
    """A 6-robot, 400 s recording in which tb3_0's motors wear fast (detections early)."""
    run = simulate("single-degrading", seed=7, robots=6, duration_s=400,
                   overrides={"degradation_prob": (0.15, 0.15)})[0]  # fmt: skip
    root = tmp_path_factory.mktemp("watch")
    return write_bag(run.telemetry, run.events, root / "rec.mcap", fmt="mcap",
                     meta=run.parquet_meta())  # fmt: skip


def _detect(path: Path, out: Path) -> None:
    subprocess.run([AAPD, "detect", str(path), "--out", str(out), "--force"], check=True,
                   capture_output=True)  # fmt: skip


def _watch(live: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([AAPD, "watch", str(live), "--out", str(out), "--json", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip


def _onsets(tl) -> set[tuple[str, str, float]]:
    o = tl[tl["onset"].to_numpy(dtype=bool)]
    return {(str(r), str(c), round(t / 1e9, 3)) for r, c, t in
            zip(o["robot"], o["channel"], o["t_ns"], strict=True)}  # fmt: skip


def _events(stdout: str) -> list[dict]:
    lines = [json.loads(ln) for ln in stdout.strip().splitlines()]
    assert all(isinstance(d, dict) and "event" in d for d in lines)
    return lines


def test_watch_equals_detect_on_the_finished_file(rec, tmp_path):
    live, out, ref = tmp_path / "live.mcap", tmp_path / "live.parquet", tmp_path / "ref.parquet"
    proc = _watch(live, out, "--idle", "30")  # started before the file exists
    time.sleep(0.5)
    pace = {"speed": 60.0, "chunk_size": 16 * 1024, "seed": 3}
    writer = threading.Thread(target=paced_copy, args=(rec, live), kwargs=pace)
    writer.start()
    writer.join()
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    _detect(live, ref)
    got, want = read_timeline(out)[0], read_timeline(ref)[0]
    assert got.equals(want)
    events = _events(stdout)
    assert events[-1]["event"] == "end" and events[-1]["ended"] == "closed"
    printed = {(e["robot"], e["channel"], round(e["t_s"], 3)) for e in events
               if e["event"] == "detected"}  # fmt: skip
    assert _onsets(want), "the recording must hold a detection for this test to mean much"
    assert _onsets(want) <= printed
    kinds = {e["event"] for e in events}
    assert "not judged yet" in kinds  # every robot x channel starts unjudged


def test_a_recorder_that_dies_mid_chunk_ends_the_watch_cleanly(rec, tmp_path):
    live, out, ref = tmp_path / "live.mcap", tmp_path / "live.parquet", tmp_path / "ref.parquet"
    paced_copy(rec, live, speed=1e6, die_after=0.7, pauses=False)
    proc = _watch(live, out, "--idle", "2")
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    assert "the recorder stopped without closing it" in stderr
    assert "bytes after them were cut" in stderr
    end = _events(stdout)[-1]
    assert end["ended"] == "idle" and any("stopped without closing" in w for w in end["warnings"])
    _detect(live, ref)  # detect on the file as the recorder left it
    assert read_timeline(out)[0].equals(read_timeline(ref)[0])


def test_sigint_is_the_normal_stop(rec, tmp_path):
    live, out = tmp_path / "live.mcap", tmp_path / "live.parquet"
    paced_copy(rec, live, speed=1e6, die_after=0.6, pauses=False)
    proc = subprocess.Popen([AAPD, "watch", str(live), "--out", str(out), "--idle", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    time.sleep(8.0)
    os.kill(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr and "interrupted" not in stderr
    assert "watch ended: interrupted" in stdout and "detections" in stdout  # the final table
    assert out.exists()


def test_exec_runs_on_each_event_and_a_failing_one_is_a_warning(rec, tmp_path):
    live, out = tmp_path / "live.mcap", tmp_path / "live.parquet"
    paced_copy(rec, live, speed=1e6, pauses=False)
    log = tmp_path / "events.txt"
    hook = tmp_path / "hook.py"
    hook.write_text(
        "import os, sys\n"
        f"open({str(log)!r}, 'a').write(' '.join(os.environ[k] for k in ('AAPD_EVENT', "
        "'AAPD_ROBOT', 'AAPD_CHANNEL', 'AAPD_T_S')) + '\\n')\n"
        "sys.exit(3 if os.environ['AAPD_EVENT'] == 'detected' else 0)\n"
    )
    proc = _watch(live, out, "--exec", f"{sys.executable} {hook}")
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0, stderr
    events = [e for e in _events(stdout) if e["event"] != "end"]
    lines = log.read_text().splitlines()
    assert len(lines) == len(events)
    said = sorted((ln.rsplit(" ", 3)[0], ln.rsplit(" ", 3)[1]) for ln in lines)
    assert said == sorted((e["event"], e["robot"]) for e in events)  # the event's own env
    detected = [e for e in events if e["event"] == "detected"]
    if detected:  # a failing hook is a warning naming it, never the end of the watch
        assert "exited 3" in stderr and "warning: --exec" in stderr


def test_db3_and_peers_are_refused_in_one_line(tmp_path):
    for argv in (["watch", str(tmp_path / "rec.db3")],
                 ["watch", str(tmp_path / "x.mcap"), "--detector", "zscore"]):  # fmt: skip
        done = subprocess.run([AAPD, *argv, "--idle", "1"], capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        (line,) = done.stderr.strip().splitlines()
        assert line.startswith("error: ")
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "bag_0.db3").write_bytes(b"SQLite format 3\0")
    with pytest.raises(FollowError, match="db3 storage cannot be followed"):
        Follow(folder).poll()


def test_the_follower_never_counts_a_chunk_still_being_written(rec, tmp_path):
    data = rec.read_bytes()
    live = tmp_path / "live.mcap"
    f = Follow(live)
    seen = []
    with live.open("wb") as out:
        for i in range(0, len(data), 997):  # bytes landing at arbitrary boundaries
            out.write(data[i : i + 997])
            out.flush()
            f.poll()
            seen.append((f.whole_bytes, f.chunks, f.closed))
    assert f.closed and f.whole_bytes == len(data)
    for (w0, c0, _), (w1, c1, _) in itertools.pairwise(seen):
        assert w1 >= w0 and c1 >= c0
    assert not any(closed for *_, closed in seen[:-1])


def test_a_channel_file_runs_under_watch_as_under_detect(tmp_path):
    """Rovers no project made (`aapd_tools.sim.foreign`), a minimal channel file: the
    watch's detections equal detect's with the same file, the worn rover's onset printed."""
    rec = tmp_path / "rovers.mcap"
    subprocess.run([sys.executable, "-m", "aapd_tools.sim.foreign", "skid", str(rec)],
                   check=True, capture_output=True)  # fmt: skip
    chans = tmp_path / "wheels.toml"
    chans.write_text('[channels.wheel_effort]\ntopic = "/{robot}/joint_states"\n'
                     'fields = ["effort[0]", "effort[1]", "effort[2]", "effort[3]"]\n')  # fmt: skip
    live, out, ref = tmp_path / "live.mcap", tmp_path / "live.parquet", tmp_path / "ref.parquet"
    proc = _watch(live, out, "--channels", str(chans), "--idle", "30")
    paced_copy(rec, live, speed=200.0, seed=5)
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0, stderr
    subprocess.run([AAPD, "detect", str(live), "--channels", str(chans), "--out", str(ref)],
                   check=True, capture_output=True)  # fmt: skip
    want = read_timeline(ref)[0]
    assert read_timeline(out)[0].equals(want)
    ons = _onsets(want)
    assert any(ch == "wheel_effort" for _, ch, _ in ons)
    printed = {(e["robot"], e["channel"], round(e["t_s"], 3)) for e in _events(stdout)
               if e["event"] == "detected"}  # fmt: skip
    assert ons <= printed

"""Issue 11's bars on bags of our own: every trap a new user fell into, closed.

Each command runs through ``aapd_tools.cli.main.main`` (the console script), so a usage
error and a library error take the path a user's shell takes. The bags are written in
tmp_path with the project's own writers (simulator + `aapd_tools.rosio.write.write_bag`).
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import aapd as run_aapd
from mcap.reader import make_reader

from aapd_tools.model.timeline import read_timeline
from aapd_tools.rosio.write import write_bag
from aapd_tools.sim import simulate
from aapd_tools.telemetry import read_meta, read_table, write_table
from aapd_tools.warnlog import from_meta

#: Every exit here is 0 or one ``error:`` line (exit 2).
aapd = functools.partial(run_aapd, codes=(0, 2))


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> dict[str, Path]:
    """A 170 s recording (3 computations), a 20 s one (none), a cut-short copy, and a
    telemetry Parquet without battery, power and handshake data."""
    root = tmp_path_factory.mktemp("front")
    out = {}
    for name, seconds in (("long", 170.0), ("short", 20.0)):
        run = simulate("single-degrading", seed=3, robots=4, duration_s=seconds)[0]
        out[name] = write_bag(run.telemetry, run.events, root / f"{name}.mcap", fmt="mcap",
                              meta=run.parquet_meta())  # fmt: skip
        if name == "long":
            bare = run.telemetry.copy()
            bare[["battery", "power", "gamma"]] = np.nan
            out["bare"] = write_table(bare, root / "bare.parquet")
    whole = out["long"].read_bytes()
    (root / "cut.mcap").write_bytes(whole[: int(len(whole) * 0.6)])
    out["cut"] = root / "cut.mcap"
    return out


def _json(out: str) -> dict:
    lines = out.strip().splitlines()
    assert len(lines) == 1, out  # one JSON object, nothing else on stdout
    return json.loads(lines[0])


def test_cut_short_mcap_warns_everywhere(capsys, bags, tmp_path):
    det = tmp_path / "det.parquet"
    code, out, err = aapd(capsys, "detect", bags["cut"], "--out", det, "--json")
    assert code == 0
    doc = _json(out)
    cut = [w for w in doc["warnings"] if "cut.mcap" in w and "truncated" in w]
    assert cut, doc["warnings"]
    # how much of the 170 s the results cover: the span of the messages read
    read_s = float(cut[0].split("what was read spans ")[1].split(" s")[0])
    assert 0 < read_s < 170 and "the results cover only that" in cut[0]
    assert abs(read_s - (read_timeline(det)[0]["t_ns"].max() / 1e9)) < 1.0
    assert f"warning: {cut[0]}" in err  # on stderr too
    _, meta = read_timeline(det)
    assert cut[0] in json.loads(meta["aapd.warnings"])  # in the detections file
    rep = tmp_path / "rep"
    code, out, _ = aapd(capsys, "report", det, "--out", rep, "--json", "--max-timelines", "0")
    assert code == 0 and cut[0] in _json(out)["warnings"]
    assert cut[0] in json.loads((rep / "metrics.json").read_text())["warnings"]
    assert (
        "## Warnings" in (rep / "report.md").read_text()
        and cut[0] in (rep / "report.md").read_text()
    )


def test_warnings_survive_ingest_then_detect(capsys, bags, tmp_path):
    tele = tmp_path / "t.parquet"
    code, out, err = aapd(capsys, "ingest", bags["cut"], "--out", tele)
    assert code == 0 and "wrote" in out and "truncated" in err
    assert "truncated" in read_meta(tele)["aapd.warnings"]
    code, out, _ = aapd(capsys, "detect", tele, "--out", tmp_path / "d.parquet", "--json")
    assert any("truncated" in w for w in _json(out)["warnings"])


def test_too_short_to_judge_is_never_a_clean_result(capsys, bags, tmp_path):
    det = tmp_path / "short-det.parquet"
    code, out, _ = aapd(capsys, "detect", bags["short"], "--out", det, "--json")
    doc = _json(out)
    assert code == 0 and doc["judged"] is False and doc["warnings"]
    assert {r["verdict"] for r in doc["robots"]} == {"never ran"}
    assert all(r["computations"] == 0 and not r["judged"] for r in doc["robots"])
    assert any("never ran" in w and "spans 20.0 s" in w for w in doc["warnings"])
    code, out, _ = aapd(capsys, "detect", bags["short"], "--out", det, "--force")
    assert "Nothing could be judged" in out and "never ran" in out
    assert "0.0" not in out  # never ran: no "detected (s) 0.0", which reads as healthy
    rep = tmp_path / "rep"
    aapd(capsys, "report", det, "--out", rep, "--max-timelines", "0")
    metrics = json.loads((rep / "metrics.json").read_text())
    assert metrics["min_computations"] == 3 and metrics["warnings"]
    assert {r["judged"] for r in metrics["robots"]} == {False}
    assert "never ran" in (rep / "report.md").read_text()


def test_long_enough_is_judged_and_min_computations_is_a_choice(capsys, bags, tmp_path):
    det = tmp_path / "d.parquet"
    _, out, _ = aapd(capsys, "detect", bags["long"], "--out", det, "--json")
    doc = _json(out)
    assert doc["judged"] is True and {r["computations"] for r in doc["robots"]} == {3}
    assert not any("judge" in w for w in doc["warnings"])
    _, out, _ = aapd(capsys, "report", det, "--out", tmp_path / "r", "--min-computations",
                     "4", "--max-timelines", "0")  # fmt: skip
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert {r["judged"] for r in metrics["robots"]} == {False}
    assert metrics["summary"]["motor"]["not_judged"] == 4
    # the medians say they rest on rows that were not judged: stdout and both tables
    assert out.count("4 of 4 robot rows not judged") == 2  # motor and sensor lines
    md = (tmp_path / "r" / "report.md").read_text()
    assert "| robot rows not judged | 4 of 4 |" in md
    assert "| robot rows | not judged | runs |" in md  # the groups table's column


def test_every_output_is_checked_before_any_work(capsys, bags, tmp_path):
    exists = tmp_path / "exists.mcap"
    exists.write_bytes(b"mine")
    before = sorted(tmp_path.iterdir())
    for args in (
        ["--out", tmp_path / "a.parquet", "--annotate", exists],
        ["--out", tmp_path / "same.mcap", "--annotate", tmp_path / "same.mcap"],
        ["--out", bags["long"]],  # the input itself, even with --force
        ["--out", tmp_path, "--force"],  # a folder is never replaced by a file
    ):
        force = ["--force"] if bags["long"] in args else []
        code, _, err = aapd(capsys, "detect", bags["long"], *args, *force)
        assert code == 2, args
        assert sorted(tmp_path.iterdir()) == before, err
    assert exists.read_bytes() == b"mine" and bags["long"].stat().st_size > 0


@pytest.mark.parametrize(
    "argv",
    [
        ["ingest", "BAG", "--out", "/proc/x.parquet"],
        ["detect", "BAG", "--out", "/proc/x.parquet"],
        ["train-repertoire", "BAG", "--out", "/proc/y.parquet"],
        ["report", "DET", "--out", "/proc/rep"],
        ["simulate", "--scenario", "training", "--duration", "5", "--out", "/proc/sim"],
        ["demo", "--out", "/proc/demo"],
        ["reproduce", "comparison", "--quick", "--out", "/proc/repro/x"],
    ],
)
def test_no_temp_file_where_no_file_can_be_made(capsys, bags, tmp_path, argv):
    det = tmp_path / "det.parquet"
    det_args = ["detect", bags["long"], "--out", det]
    if "DET" in argv:
        aapd(capsys, *det_args)
    argv = [{"BAG": bags["long"], "DET": det}.get(a, a) for a in argv]
    code, _, err = aapd(capsys, *argv)
    assert code == 2 and "/proc" in err


def test_no_input_allocates_without_bound(capsys, tmp_path):
    code, _, err = aapd(capsys, "simulate", "--scenario", "training", "--duration", "1e12",
                        "--out", tmp_path / "sim")  # fmt: skip
    assert code == 2 and "not enough memory" in err and list(tmp_path.iterdir()) == []


def test_samples_before_the_start_are_refused_not_dropped(capsys, bags, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from aapd_tools.telemetry import read_table

    table, _ = read_table(bags["bare"])
    table["t_ns"] -= 10**9  # the first second now lies before the recording start
    bad = tmp_path / "early.parquet"
    pq.write_table(pa.Table.from_pandas(table, preserve_index=False), bad)
    code, _, err = aapd(capsys, "detect", bad, "--out", tmp_path / "d.parquet")
    assert code == 2 and "before the recording start" in err and "tb3_0" in err


def test_an_os_error_while_writing_is_one_line_and_leaves_nothing(capsys, bags, tmp_path):
    import pyarrow.parquet as pq

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    mp = pytest.MonkeyPatch()
    mp.setattr(pq, "write_table", full)
    mp.setattr(pq.ParquetWriter, "write_table", full)  # the streamed path writes in pieces
    try:
        code, _, err = aapd(capsys, "detect", bags["long"], "--out", tmp_path / "d.parquet")
    finally:
        mp.undo()
    assert code == 2 and "No space left on device" in err
    assert list(tmp_path.iterdir()) == []  # no temporary file left


def test_annotate_from_parquet_writes_only_what_the_input_held(capsys, bags, tmp_path):
    out = tmp_path / "a.mcap"
    code, text, _ = aapd(capsys, "detect", bags["bare"], "--out", tmp_path / "d.parquet",
                         "--annotate", out)  # fmt: skip
    assert code == 0 and f"wrote {out}" in text
    with out.open("rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    robots = [f"tb3_{i}" for i in range(4)]
    assert {f"/{r}/odom" for r in robots} <= topics
    assert {f"/{r}/aapd/detection" for r in robots} <= topics
    for suffix in ("battery_state", "handshake"):  # no battery, no handshake in the input
        assert not any(t.endswith(suffix) for t in topics), topics
    assert "/swarm/events" not in topics  # a Parquet input holds no events


def _pose_twist_bag(path: Path, seconds: float = 60.0) -> Path:
    """Two robots on PoseStamped ``/rN/location`` + TwistStamped ``/rN/velocity`` (no
    Odometry, as the TurtleBot3 sample of ros_amr_interop), written with mcap's writer."""
    import mcap.writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.LATEST)
    t = store.types
    w_rng = np.random.default_rng(0)
    with path.open("wb") as f:
        w = mcap.writer.Writer(f)
        w.start(profile="ros2", library="test")
        chans = {}
        for typ in ("geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped"):
            text = store.generate_msgdef(typ, ros_version=2)[0]
            sid = w.register_schema(typ, "ros2msg", text.encode())
            for r in ("r1", "r2"):
                topic = f"/{r}/location" if "Pose" in typ else f"/{r}/velocity"
                chans[(r, typ)] = w.register_channel(topic, "cdr", sid)
        for k in range(int(seconds * 6)):
            ns = 1_600_000_000_000_000_000 + k * 10**9 // 6
            stamp = t["builtin_interfaces/msg/Time"](ns // 10**9, ns % 10**9)
            hdr = t["std_msgs/msg/Header"](stamp, "map")
            for r in ("r1", "r2"):
                p = t["geometry_msgs/msg/Pose"](
                    t["geometry_msgs/msg/Point"](0.01 * k, 0.0, 0.0),
                    t["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0),
                )
                vec = t["geometry_msgs/msg/Vector3"]
                tw = t["geometry_msgs/msg/Twist"](
                    vec(0.2 + 0.01 * w_rng.standard_normal(), 0.0, 0.0), vec(0.0, 0.0, 0.1)
                )
                for typ, msg in (
                    ("geometry_msgs/msg/PoseStamped", t["geometry_msgs/msg/PoseStamped"](hdr, p)),
                    (
                        "geometry_msgs/msg/TwistStamped",
                        t["geometry_msgs/msg/TwistStamped"](hdr, tw),
                    ),
                ):
                    data = bytes(store.serialize_cdr(msg, typ))
                    w.add_message(chans[(r, typ)], log_time=ns, data=data, publish_time=ns)
        w.finish()
    return path


def test_detect_takes_the_topic_map(capsys, tmp_path):
    """A bag without Odometry: its PoseStamped robots are found by type, v and ω
    derived from the pose (issue 26); ``aapd detect BAG --topic-map MAP`` reads the
    mapped twist instead."""
    bag = _pose_twist_bag(tmp_path / "poses.mcap")
    code, out, err = aapd(capsys, "detect", bag, "--out", tmp_path / "p.parquet", "--json")
    assert code == 0 and "v and omega derived from the pose /r1/location" in err
    assert {r["robot"] for r in _json(out)["robots"]} == {"r1", "r2"}
    tmap = tmp_path / "map.toml"
    tmap.write_text(
        '[robots.one]\npose = "/r1/location"\ntwist = "/r1/velocity"\n'
        '[robots.two]\npose = "/r2/location"\ntwist = "/r2/velocity"\n'
    )
    code, out, _ = aapd(capsys, "detect", bag, "--topic-map", tmap, "--out",
                        tmp_path / "d.parquet", "--json")  # fmt: skip
    doc = _json(out)
    assert code == 0 and {r["robot"] for r in doc["robots"]} == {"one", "two"}
    assert {r["computations"] for r in doc["robots"]} == {1}  # 60 s: one computation
    code, out, _ = aapd(capsys, "train-repertoire", bag, "--topic-map", tmap, "--out",
                        tmp_path / "y.parquet", "--json", codes=(1,))  # fmt: skip
    # read with the map (no odometry refusal), but one computation without ground truth
    # gives no paratope: refused with exit 1 and nothing written
    doc = _json(out)
    assert doc["exit"] == 1 and "carry no ground truth" in doc["error"]
    assert not (tmp_path / "y.parquet").exists()
    # the detectors' training inputs are read with it too (aapd fit, detect --train)
    code, out, _ = aapd(capsys, "fit", bag, "--topic-map", tmap, "--out", tmp_path / "m.model",
                        "--json")  # fmt: skip
    assert code == 0 and _json(out)["runs"] == 1 and isinstance(_json(out)["warnings"], list)
    code, _, err = aapd(capsys, "detect", bag, "--train", bag, "--out",
                        tmp_path / "t0.parquet")  # fmt: skip
    assert code == 0 and "derived from the pose" in err and (tmp_path / "t0.parquet").exists()
    code, out, _ = aapd(capsys, "detect", bag, "--train", bag, "--topic-map", tmap, "--out",
                        tmp_path / "t.parquet", "--json")  # fmt: skip
    assert code == 0 and _json(out)["detector"] == "aapd" and _json(out)["order"] == 1


def test_every_json_has_warnings(capsys, bags, tmp_path):
    for argv in (
        ["simulate", "--scenario", "training", "--duration", "5", "--robots", "2",
         "--out", tmp_path / "s"],
        ["ingest", bags["long"], "--out", tmp_path / "t.parquet"],
        ["detect", bags["long"], "--out", tmp_path / "d.parquet"],
        ["train-repertoire", bags["long"], "--out", tmp_path / "y.parquet"],
        ["report", tmp_path / "d.parquet", "--out", tmp_path / "r", "--max-timelines", "0"],
    ):  # fmt: skip
        empty = argv[0] == "train-repertoire"  # no robot degrades: no paratope, exit 1
        _, out, _ = aapd(capsys, *argv, "--json", codes=(1,) if empty else (0,))
        assert isinstance(_json(out)["warnings"], list), argv
        assert ("error" in _json(out)) == empty


def test_results_on_stdout_progress_and_warnings_on_stderr(capsys, bags, tmp_path):
    code, out, err = aapd(capsys, "simulate", "--scenario", "training", "--duration", "5",
                          "--robots", "2", "--out", tmp_path / "s")  # fmt: skip
    assert code == 0 and out.startswith(f"wrote {tmp_path / 's'}") and err == ""
    code, out, err = aapd(capsys, "ingest", bags["long"], "--out", tmp_path / "t.parquet")
    assert "tb3_0" in out and "wrote" in out
    assert all(line.startswith("warning: ") for line in err.splitlines())
    code, out, _ = aapd(capsys, "detect", bags["long"], "--out", tmp_path / "d.parquet")
    assert "detected (s): total time the robot was flagged" in out  # the table's footer
    assert "'undiagnosed'" in out


HELP_COMMANDS = ("", "simulate", "ingest", "detect", "fit", "train-repertoire", "report",
                 "demo", "reproduce", "tune")  # fmt: skip


@pytest.mark.parametrize("cmd", HELP_COMMANDS)
def test_help_reads_like_a_man_page(capsys, cmd):
    code, out, err = aapd(capsys, *([cmd] if cmd else []), "--help")
    assert code == 0 and err == ""
    for bad in ("<bool>", "<list[", "{", "``", "<path>", "<int>", "see the list below"):
        assert bad not in out, (cmd, bad)
    assert out.startswith("Usage: aapd")
    # lines break at spaces, never inside a hyphenated word ("train-" / "repertoire")
    split = [ln for ln in out.splitlines() if re.search(r"[A-Za-z]-$", ln)]
    assert not split and "\u2011" not in out, (cmd, split)


def test_help_shows_defaults_and_choices(capsys):
    _, out, _ = aapd(capsys, "simulate", "--help")
    assert "--robots N" in out and "[default: 10]" in out and "[default: 900]" in out
    _, out, _ = aapd(capsys, "report", "--help")
    assert "--count-from first-computation|0" in out
    _, out, _ = aapd(capsys, "detect", "--help")
    assert out.splitlines()[0] == "Usage: aapd detect INPUT... --out FILE|DIR [OPTIONS]"
    assert "--order 0|1|2" in out and "--topic-map MAP.toml" in out


def test_a_refused_input_among_several_is_named(capsys, bags, tmp_path):
    """A one-robot recording given with a swarm one: the error names the input it is about."""
    table, _ = read_table(bags["bare"])
    lone = write_table(table[table["robot"] == "tb3_0"].reset_index(drop=True),
                       tmp_path / "lone.parquet")  # fmt: skip
    out = tmp_path / "d.parquet"
    code, _, err = aapd(capsys, "detect", bags["bare"], lone, "--out", out)
    assert code == 2 and err.startswith("error: lone: ") and "at least 2 robots" in err
    assert not out.exists()


# The many-input forms (``--out DIR``, issue 15) keep the same bars.


def _folder(tmp_path: Path, *paths: Path) -> Path:
    d = tmp_path / "in"
    d.mkdir()
    for p in paths:
        (d / p.name).symlink_to(p)
    return d


def test_many_inputs_carry_warnings_and_verdicts(capsys, bags, tmp_path):
    src = _folder(tmp_path, bags["long"], bags["short"], bags["cut"])
    det = tmp_path / "det"
    code, out, err = aapd(capsys, "detect", src, "--out", det, "--workers", "1", "--json")
    doc = _json(out)
    assert code == 0 and isinstance(doc["warnings"], list)
    cut = [w for w in doc["warnings"] if w.startswith("cut: ") and "truncated" in w]
    assert cut and f"warning: {cut[0]}" in err  # each line names its run
    assert any(w.startswith("short: the model never ran") for w in doc["warnings"])
    verdicts = {r["run"]: {x["verdict"] for x in doc["robots"] if x["run"] == r["run"]}
                for r in doc["runs"]}  # fmt: skip
    assert verdicts["short"] == {"never ran"} and "never ran" not in verdicts["long"]
    assert {r["run"]: r["judged"] for r in doc["runs"]} == {"cut": False, "long": True,
                                                             "short": False}  # fmt: skip
    assert not doc["judged"]
    assert cut[0] in from_meta(read_meta(det / "run=cut" / "part-0.parquet"))
    assert "never ran" in (det / "_robots.csv").read_text()
    code, out, _ = aapd(capsys, "report", det, "--out", tmp_path / "rep", "--json",
                        "--max-timelines", "0")  # fmt: skip
    assert code == 0 and cut[0] in _json(out)["warnings"]  # every run's, not only shared
    code, out, err = aapd(capsys, "detect", src, "--out", tmp_path / "det2", "--workers", "1")
    assert "runs" in out and "not judged" in out and f"wrote {tmp_path / 'det2'}" in out
    assert err and all(line.startswith("warning: ") for line in err.splitlines())


def test_many_inputs_check_every_output_first(capsys, bags, tmp_path):
    src = _folder(tmp_path, bags["long"])
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    gold = tmp_path / "g.json"
    gold.write_text("mine")
    before = sorted(tmp_path.rglob("*"))
    for cmd, args in (
        ("detect", ["--out", tmp_path / "det", "--write-golden", gold]),  # exists
        ("detect", ["--out", tmp_path / "det", "--write-golden", tmp_path / "det"]),
        ("detect", ["--out", src, "--force"]),  # the input folder itself
        ("detect", ["--out", mine, "--force"]),  # a folder of other things
        ("ingest", ["--out", mine, "--force"]),
        ("detect", ["--out", "/proc/det"]),
        ("ingest", ["--out", "/proc/tel"]),
    ):
        code, _, err = aapd(capsys, cmd, src, *args)
        assert code == 2, (cmd, args, err)
        assert sorted(tmp_path.rglob("*")) == before, (cmd, args)
    assert gold.read_text() == "mine"


def test_many_inputs_take_the_topic_map(capsys, tmp_path):
    src = _folder(tmp_path, _pose_twist_bag(tmp_path / "poses.mcap"))
    code, out, err = aapd(capsys, "detect", src, "--out", tmp_path / "d0", "--workers", "1",
                          codes=(0,))  # fmt: skip
    assert "skipped" not in err and "v and omega derived from the pose /r1/location" in err
    tmap = tmp_path / "map.toml"
    tmap.write_text(
        '[robots.one]\npose = "/r1/location"\ntwist = "/r1/velocity"\n'
        '[robots.two]\npose = "/r2/location"\ntwist = "/r2/velocity"\n'
    )
    code, out, _ = aapd(capsys, "detect", src, "--topic-map", tmap, "--out", tmp_path / "d1",
                        "--workers", "1", "--json")  # fmt: skip
    doc = _json(out)
    assert code == 0 and {r["robot"] for r in doc["robots"]} == {"one", "two"}
    code, out, _ = aapd(capsys, "ingest", src, "--topic-map", tmap, "--out", tmp_path / "tel",
                        "--workers", "1", "--json")  # fmt: skip
    assert code == 0 and _json(out)["runs"][0]["robots"] == ["one", "two"]
    table, _ = read_table(tmp_path / "tel" / "poses.parquet")
    assert set(table["robot"].astype(str)) == {"one", "two"}

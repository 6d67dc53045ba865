"""A ROS 1 bag whose index is missing or damaged is still read, by scanning its chunks.

Damage is made here, on bags of our own writer and of other projects (rosbag.js' bz2 and
lz4 examples): the index cut off (a bag cut short after its last chunk), ``index_pos``
zeroed (a recorder that died before writing the index), a chunk cut in the middle.
What the scan reads is compared with rosbags' reader on the intact bag.
"""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from aapd_tools.cli.main import main
from aapd_tools.ingest import ingest
from aapd_tools.rosio.read import open_input
from aapd_tools.rosio.read.rosbag1_scan import scan_bag1
from aapd_tools.rosio.write import write_bag


def _index_pos(data: bytes) -> tuple[int, int]:
    """(byte offset of the ``index_pos`` value in the bag header, its value)."""
    at = data.index(b"index_pos=", 13, 13 + 4096) + len(b"index_pos=")
    return at, struct.unpack_from("<Q", data, at)[0]


def _damaged(src: Path, folder: Path) -> dict[str, Path]:
    data = src.read_bytes()
    at, pos = _index_pos(data)
    assert 4096 < pos < len(data)
    out = {}
    out["no index"] = folder / "no-index.bag"
    out["no index"].write_bytes(data[:pos])  # cut short after the last chunk
    zero = bytearray(data)
    zero[at : at + 8] = struct.pack("<Q", 0)
    out["unindexed"] = folder / "unindexed.bag"
    out["unindexed"].write_bytes(bytes(zero)[:pos])  # a recorder that died
    return out


def _rosbags_messages(path: Path) -> list[tuple[str, int, bytes]]:
    from rosbags.rosbag1 import Reader

    with Reader(path) as r:
        return sorted((c.topic, t, bytes(raw)) for c, t, raw in r.messages())


def _scanned(path: Path) -> tuple[list[tuple[str, int, bytes]], list[str]]:
    conns: dict[int, tuple[str, str, str]] = {}
    warnings: list[str] = []
    got = [(m.conn, m.t_ns, m.raw) for m in scan_bag1(path, conns, warnings)]
    return sorted((conns[c][0], t, raw) for c, t, raw in got), warnings


@pytest.fixture(scope="module")
def ours(tmp_path_factory) -> Path:
    from aapd_tools.sim import simulate

    run = simulate("single-degrading", seed=2, robots=4, duration_s=120)[0]
    root = tmp_path_factory.mktemp("bag1")
    return write_bag(run.telemetry, run.events, root / "run.bag", fmt="rosbag1",
                     meta=run.parquet_meta())  # fmt: skip


def test_the_scan_reads_what_the_index_reads(ours, tmp_path):
    want = _rosbags_messages(ours)
    for kind, bag in _damaged(ours, tmp_path).items():
        got, warnings = _scanned(bag)
        assert got == want, kind
        assert warnings == [], kind


@pytest.mark.parametrize("name", ["example-bz2.bag", "example-lz4.bag", "example.bag"])
def test_other_projects_bags_without_their_index(peer, tmp_path, name):
    src = peer / "rosbag.js" / "fixtures" / name
    want = _rosbags_messages(src)
    for kind, bag in _damaged(src, tmp_path).items():
        got, _ = _scanned(bag)
        assert got == want, (name, kind)
        sources, _, _ = open_input(bag)
        n = sum(len(b.channel) for s in sources for b in s.batches())
        assert n == len(want)
        assert any("index is missing or damaged" in w for w in sources[0].warnings)


def test_ingest_of_a_damaged_bag_equals_the_intact_one_and_warns(capsys, ours, tmp_path):
    intact = ingest([ours])
    for kind, bag in _damaged(ours, tmp_path).items():
        got = ingest([bag])
        assert got.telemetry.equals(intact.telemetry), kind
        said = got.report.warnings
        assert any("read by scanning its chunks, as `rosbag reindex` would" in w
                   for w in said), (kind, said)  # fmt: skip
    # at the command line: exit 0, the warning on stderr
    out = tmp_path / "t.parquet"
    with pytest.raises(SystemExit) as exc:
        main(["ingest", str(tmp_path / "unindexed.bag"), "--out", str(out)])
    _, err = capsys.readouterr()
    assert (exc.value.code or 0) == 0 and out.exists()
    assert "warning:" in err and "rosbag reindex" in err and "Traceback" not in err


def test_a_chunk_cut_in_the_middle_keeps_what_came_before(ours, tmp_path):
    data = ours.read_bytes()
    _, pos = _index_pos(data)
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: pos // 2])
    got, warnings = _scanned(cut)
    want = _rosbags_messages(ours)
    assert 0 < len(got) < len(want)
    assert set(got) <= set(want)
    assert warnings and "reading stopped at a damaged record" in warnings[0]


def test_no_message_at_all_is_one_error(capsys, tmp_path):
    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 5000)
    with pytest.raises(SystemExit) as exc:
        main(["ingest", str(bad), "--out", str(tmp_path / "t.parquet")])
    _, err = capsys.readouterr()
    assert exc.value.code == 2
    (line,) = err.strip().splitlines()
    assert "not a readable ROS 1 bag" in line and "without the index found no message" in line

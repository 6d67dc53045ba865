"""Bags written one time slice at a time: the bytes of the whole-table path, bounded memory.

The committed fixture bags (data/fixtures, written before the writers streamed) are
rewritten here with several slice lengths and compared byte for byte; synthetic tables
with ties, shuffled events and small chunks check the chunk cut carried across slices.
"""

from __future__ import annotations

import io
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from aapd_tools.errors import OutputError
from aapd_tools.rosio.well_known import BAG_EPOCH_NS, METADATA_RECORD, METADATA_TOPIC
from aapd_tools.rosio.write import (
    McapRos2Writer,
    bag_meta,
    encode_slices,
    encode_tables,
    plan_bag,
    plan_topics,
    write_bag,
    write_mcap,
    write_rosbag1,
    write_rosbag1_slices,
)
from aapd_tools.rosio.write.rosbag2_writer import qos_yaml
from aapd_tools.rosio.write.synthetic import synthetic_tables

FIXTURES = Path(__file__).resolve().parents[2] / "data" / "fixtures"
S = 1_000_000_000


def _fixture_result(name: str):
    sys.path.insert(0, str(FIXTURES))
    try:
        import regenerate
    finally:
        sys.path.remove(str(FIXTURES))
    from aapd_tools.sim import simulate

    spec = regenerate.FIXTURES[name]
    [res] = simulate(
        spec["scenario"],
        seed=spec["seed"],
        robots=spec["robots"],
        duration_s=spec["duration_s"],
        overrides=spec["overrides"],
    )
    return res


def _mcap_meta(path: Path) -> dict[str, str]:
    with path.open("rb") as f:
        [meta] = [m for m in make_reader(f).iter_metadata() if m.name == METADATA_RECORD]
    return dict(meta.metadata)


def _ros1_meta(path: Path) -> dict[str, str]:
    with AnyReader([path]) as reader:
        [conn] = [c for c in reader.connections if c.topic == METADATA_TOPIC]
        [(_, _, raw)] = list(reader.messages(connections=[conn]))
        return json.loads(reader.deserialize(raw, conn.msgtype).data)


@pytest.mark.parametrize("slice_ns", [S // 3, 7 * S, 10**15])
def test_fixture_bags_are_rewritten_byte_for_byte(slice_ns):
    """The committed bags, written by the whole-table writers, come back byte for byte
    (with their own ``aapd.*`` metadata: the fixtures predate newer metadata keys)."""
    path = FIXTURES / "motor.mcap"
    res = _fixture_result(path.name)
    out = io.BytesIO()
    write_mcap(res.telemetry, res.events, out, meta=_mcap_meta(path), slice_ns=slice_ns)
    assert out.getvalue() == path.read_bytes()

    path = FIXTURES / "sensor-rosbag2" / "sensor-rosbag2_0.mcap"
    res = _fixture_result("sensor-rosbag2")
    out = io.BytesIO()
    meta = _mcap_meta(path)
    write_mcap(
        res.telemetry, res.events, out, meta=meta, rosbag2_storage=path.name, slice_ns=slice_ns
    )
    assert out.getvalue() == path.read_bytes()

    path = FIXTURES / "complete-h1-ros1.bag"
    res = _fixture_result(path.name)
    out = io.BytesIO()
    start = plan_bag(res.telemetry, res.events).start_ns
    slices = encode_slices(res.telemetry, res.events, "ros1", slice_ns)
    topics = plan_topics(res.telemetry, res.events)
    write_rosbag1_slices(out, topics, slices, _ros1_meta(path), start, compression="bz2")
    assert out.getvalue() == path.read_bytes()


def _odd_tables(seed: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Tables with event ties (among themselves and with samples), shuffled events and a
    robot whose samples stop early."""
    rng = np.random.default_rng(seed)
    tel, ev = synthetic_tables(3, 12.0, seed=seed, n_events=40)
    last = tel["robot"].cat.categories[-1]
    keep = ~((tel["robot"] == last) & (tel["t_ns"] > 5 * S))
    tel = tel[keep].reset_index(drop=True)
    grid = tel["t_ns"].to_numpy()
    t = ev["t_ns"].to_numpy().copy()
    t[:10] = rng.choice(grid, 10)  # on a sample time
    t[10:20] = t[0]  # many events at one instant
    t[20] = 20 * S  # after the last sample
    ev = ev.assign(t_ns=t).iloc[rng.permutation(len(ev))].reset_index(drop=True)
    return tel, ev


def _whole_mcap(tel, ev, meta, chunk_size: int) -> bytes:
    """One flush of everything: the path every bag took before slices."""
    out = io.BytesIO()
    w = McapRos2Writer(out, chunk_size=chunk_size)
    ids = {
        t.name: w.add_channel(t.name, t.typename, metadata={"offered_qos_profiles": qos_yaml()})
        for t in plan_topics(tel, ev)
    }
    for b in encode_tables(tel, ev, "cdr"):
        w.add_messages(ids[b.topic], b.log_time, b.data)
    w.add_metadata("aapd", meta)
    w.finish()
    return out.getvalue()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_any_slice_length_and_chunk_size_give_the_same_bytes(seed):
    tel, ev = _odd_tables(seed)
    meta = bag_meta({"seed": seed})
    rng = np.random.default_rng(100 + seed)
    for chunk_size in (1, int(rng.integers(200, 5000)), 1 << 20):
        whole = _whole_mcap(tel, ev, meta, chunk_size)
        for slice_ns in (1, int(rng.integers(S // 10, 3 * S)), 10**12):
            out = io.BytesIO()
            write_mcap(tel, ev, out, meta=meta, chunk_size=chunk_size, slice_ns=slice_ns)
            assert out.getvalue() == whole, (chunk_size, slice_ns)
    ros1 = io.BytesIO()
    write_rosbag1(ros1, plan_topics(tel, ev), encode_tables(tel, ev, "ros1"), meta)
    for slice_ns in (1, int(rng.integers(S // 10, 3 * S))):
        out = io.BytesIO()
        start = plan_bag(tel, ev).start_ns
        slices = encode_slices(tel, ev, "ros1", slice_ns)
        write_rosbag1_slices(out, plan_topics(tel, ev), slices, meta, start)
        assert out.getvalue() == ros1.getvalue(), slice_ns


def test_slices_partition_the_messages_in_time_order():
    tel, ev = _odd_tables(4)
    whole = encode_tables(tel, ev, "ros1")
    slices = list(encode_slices(tel, ev, "ros1", S))
    assert sum(b.log_time.size for s in slices for b in s) == sum(b.log_time.size for b in whole)
    bounds = [(min(b.log_time.min() for b in s), max(b.log_time.max() for b in s)) for s in slices]
    for (_, hi), (lo, _) in itertools.pairwise(bounds):
        assert (lo - BAG_EPOCH_NS) // S > (hi - BAG_EPOCH_NS) // S  # one second per slice
    assert len(slices) == len({(t - BAG_EPOCH_NS) // S for b in whole for t in b.log_time})
    plan = plan_bag(tel, ev)
    counts = dict.fromkeys(plan.topic_counts, 0)
    for b in whole:
        counts[b.topic] += b.log_time.size
    assert counts == plan.topic_counts
    assert plan.start_ns == min(b.log_time.min() for b in whole)
    assert plan.end_ns == max(b.log_time.max() for b in whole)


def test_writer_keeps_at_most_one_partial_chunk():
    tel, ev = synthetic_tables(4, 60.0, seed=9, n_events=20)
    out = io.BytesIO()
    w = McapRos2Writer(out, chunk_size=4096)
    ids = {t.name: w.add_channel(t.name, t.typename) for t in plan_topics(tel, ev)}
    sizes = []
    for blocks in encode_slices(tel, ev, "cdr", 5 * S):
        for b in blocks:
            w.add_messages(ids[b.topic], b.log_time, b.data)
        w.flush()
        assert not w._blocks
        sizes.append(sum(len(r) for r in w._pending[0]))
        assert sizes[-1] <= 4096
        assert len(out.getvalue()) > 0
    summary = w.finish()
    assert summary.chunk_count > 10
    assert summary.message_count == sum(plan_bag(tel, ev).topic_counts.values())


def test_out_of_order_flush_and_late_registration_are_refused():
    w = McapRos2Writer(io.BytesIO())
    cid = w.add_channel("/a", "aapd_msgs/msg/Handshake")
    w.add_messages(cid, np.array([10, 20]), np.zeros((2, 4), np.uint8))
    w.flush()
    w.add_messages(cid, np.array([15]), np.zeros((1, 4), np.uint8))
    with pytest.raises(OutputError, match="earlier"):
        w.flush()
    with pytest.raises(OutputError, match="before the first flush"):
        w.add_channel("/b", "aapd_msgs/msg/Handshake")
    with pytest.raises(OutputError, match="before the first flush"):
        w.add_metadata("x", {})
    with pytest.raises(ValueError, match="slice_ns"):
        encode_slices(*synthetic_tables(1, 1.0), "cdr", 0)


def test_write_bag_without_messages_still_writes_every_format(tmp_path):
    tel, ev = synthetic_tables(2, 1.0, n_events=0)
    tel = tel.iloc[:0]
    for fmt, name in (("mcap", "a.mcap"), ("rosbag2", "b"), ("rosbag1", "c.bag")):
        path = write_bag(tel, ev, tmp_path / name, fmt=fmt)
        assert path.exists()

"""Bag writers: third-party readers decode every format; determinism, refusals, the API."""

from __future__ import annotations

import io
import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from aapd_tools import sim
from aapd_tools.errors import OutputError, TelemetryError
from aapd_tools.rosio.serde import compile_layout, ros1_typestore, ros2_typestore
from aapd_tools.rosio.well_known import (
    BAG_EPOCH_NS,
    BATTERY_DESIGN_CAPACITY_AH,
    BATTERY_VOLTAGE_V,
    EVENTS_TOPIC,
    METADATA_RECORD,
    METADATA_TOPIC,
    ROBOT_TOPICS,
)
from aapd_tools.rosio.write import (
    CMD_VEL_LINEAR_MPS,
    McapRos2Writer,
    bag_meta,
    plan_topics,
    write_bag,
    write_mcap,
)
from aapd_tools.rosio.write.rosbag2_writer import to_yaml
from aapd_tools.rosio.write.synthetic import synthetic_tables
from aapd_tools.telemetry import empty_events

FORMATS = {"mcap": "bag.mcap", "rosbag2": "bag_dir", "rosbag1": "bag.bag"}
META = {"seed": 7, "scenario": {"name": "synthetic", "robots": 3}, "source": "test"}


@pytest.fixture(scope="module")
def tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    return synthetic_tables(3, 5.0, seed=3, n_events=6)


@pytest.fixture(scope="module")
def bags(tmp_path_factory, tables) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("bags")
    tel, ev = tables
    return {
        fmt: write_bag(tel, ev, root / name, fmt=fmt, meta=META) for fmt, name in FORMATS.items()
    }


# -- decoding every format with third-party readers ---------------------------------------


def _expected_counts(tel: pd.DataFrame, ev: pd.DataFrame, ground_truth: bool = True) -> dict:
    out = {}
    for robot, n in tel.groupby("robot", observed=True).size().items():
        for suffix in ROBOT_TOPICS:
            if suffix == "ground_truth" and not ground_truth:
                continue
            out[f"/{robot}/{suffix}"] = int(n)
    out[EVENTS_TOPIC] = len(ev)
    return out


def _read_anyreader(path: Path) -> tuple[dict[str, list], dict[str, str]]:
    """topic -> [(log_time, message)], and topic -> msgtype, via rosbags AnyReader."""
    msgs: dict[str, list] = {}
    with AnyReader([path], default_typestore=ros2_typestore()) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return msgs, types


def _check_values(msgs: dict[str, list], tel: pd.DataFrame, ev: pd.DataFrame) -> None:
    f32 = np.float32
    for robot, df in tel.groupby("robot", observed=True):
        t = df["t_ns"].to_numpy() + BAG_EPOCH_NS
        odom = msgs[f"/{robot}/odom"]
        assert [m[0] for m in odom] == t.tolist()
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in odom]
        assert stamps == t.tolist()
        assert {m.header.frame_id for _, m in odom} == {"odom"}
        assert {m.child_frame_id for _, m in odom} == {f"{robot}/base_footprint"}
        np.testing.assert_array_equal([m.pose.pose.position.x for _, m in odom], df["x"])
        np.testing.assert_array_equal([m.pose.pose.position.y for _, m in odom], df["y"])
        yaw = [
            2 * np.arctan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w) for _, m in odom
        ]
        np.testing.assert_allclose(
            np.angle(np.exp(1j * (np.array(yaw) - df["theta"]))), 0, atol=1e-12
        )
        np.testing.assert_array_equal([m.twist.twist.linear.x for _, m in odom], df["v"])
        np.testing.assert_array_equal([m.twist.twist.angular.z for _, m in odom], df["omega"])

        bat = [m for _, m in msgs[f"/{robot}/battery_state"]]
        power = df["power"].to_numpy(dtype=float, na_value=np.nan)
        current = np.array([m.current for m in bat], dtype=np.float32)
        np.testing.assert_array_equal(current, f32(-power * BATTERY_DESIGN_CAPACITY_AH * 3600))
        back = (
            BATTERY_VOLTAGE_V
            * -current.astype(float)
            / (BATTERY_VOLTAGE_V * BATTERY_DESIGN_CAPACITY_AH * 3600)
        )
        ok = ~np.isnan(power)
        np.testing.assert_allclose(back[ok], power[ok], rtol=2**-23)
        assert np.isnan(back[~ok]).all()
        np.testing.assert_array_equal([m.percentage for m in bat], f32(df["battery"]))
        assert {m.voltage for m in bat} == {f32(BATTERY_VOLTAGE_V)}
        assert {(m.power_supply_status, m.present, len(m.cell_voltage)) for m in bat} == {
            (2, True, 0)
        }

        cmd = [m for _, m in msgs[f"/{robot}/cmd_vel"]]
        np.testing.assert_array_equal(
            [m.twist.linear.x for m in cmd], np.where(df["moving"], CMD_VEL_LINEAR_MPS, 0.0)
        )
        assert all(m.twist.angular.z == 0 for m in cmd)
        hs = [m.gamma for _, m in msgs[f"/{robot}/handshake"]]
        np.testing.assert_array_equal(hs, df["gamma"])
        gt = [m for _, m in msgs[f"/{robot}/ground_truth"]]
        for name in ("d_l", "d_r", "d_s"):
            np.testing.assert_array_equal([getattr(m, name) for m in gt], df[name])
        cs = msgs[f"/{robot}/controller_state"]
        assert [t for t, _ in cs] == t.tolist()
        states = df["state"].astype(object).where(df["state"].notna(), "").tolist()
        assert [m.state for _, m in cs] == states
        assert [m.moving for _, m in cs] == df["moving"].tolist()

    got = [(t, m.robot, m.kind, m.detail) for t, m in msgs.get(EVENTS_TOPIC, [])]
    want = sorted(
        (int(t) + BAG_EPOCH_NS, str(r), str(k), "" if pd.isna(d) else str(d))
        for t, r, k, d in ev.itertuples(index=False)
    )
    assert got == want


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_anyreader_decodes_every_message(fmt, bags, tables):
    tel, ev = tables
    msgs, types = _read_anyreader(bags[fmt])
    counts = {topic: len(v) for topic, v in msgs.items()}
    want = _expected_counts(tel, ev)
    if fmt == "rosbag1":
        want[METADATA_TOPIC] = 1
    assert {k: v for k, v in counts.items() if v} == {k: v for k, v in want.items() if v}
    assert set(types) == set(want)
    for topic, typename in types.items():
        suffix = topic.rsplit("/", 1)[-1]
        if suffix in ROBOT_TOPICS:
            assert typename == ROBOT_TOPICS[suffix]
    _check_values(msgs, tel, ev)


def test_ros1_connections_have_ros1_types_and_md5(bags):
    with AnyReader([bags["rosbag1"]]) as reader:
        conns = {c.topic: c for c in reader.connections}
    store = ros1_typestore()
    for topic, conn in conns.items():
        _, md5 = store.generate_msgdef(conn.msgtype, ros_version=1)
        assert conn.digest == md5, topic
    assert conns["/tb3_0/odom"].digest == "cd5e73d190d741a2f92e81eda573aca7"  # nav_msgs/Odometry
    assert conns[METADATA_TOPIC].ext.latching == 1
    raw = bags["rosbag1"].read_bytes()
    assert raw.startswith(b"#ROSBAG V2.0\n")
    assert b"type=nav_msgs/Odometry" in raw and b"type=aapd_msgs/Handshake" in raw


def test_ros1_metadata_message(bags):
    with AnyReader([bags["rosbag1"]]) as reader:
        conn = next(c for c in reader.connections if c.topic == METADATA_TOPIC)
        [(_, t, raw)] = list(reader.messages([conn]))
        text = reader.deserialize(raw, conn.msgtype).data
    assert t == BAG_EPOCH_NS
    assert json.loads(text) == bag_meta(META)
    assert json.loads(json.loads(text)["aapd.scenario"]) == META["scenario"]


@pytest.mark.parametrize("fmt", ["mcap", "rosbag2"])
def test_mcap_ros2_decoder_and_crcs(fmt, bags, tables):
    tel, ev = tables
    path = bags[fmt]
    if fmt == "rosbag2":
        path = path / f"{path.name}_0.mcap"
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        header = reader.get_header()
        decoded: dict[str, int] = {}
        last = 0
        for schema, channel, message, ros_msg in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert message.log_time == message.publish_time >= last
            last = message.log_time
            assert ros_msg is not None
            decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    want = {k: v for k, v in _expected_counts(tel, ev).items() if v}
    assert decoded == want
    stats = summary.statistics
    assert stats.message_count == sum(want.values())
    assert stats.message_start_time == BAG_EPOCH_NS
    assert stats.message_end_time == BAG_EPOCH_NS + int(tel["t_ns"].max())
    assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
    assert metadata[METADATA_RECORD] == bag_meta(META)
    if fmt == "rosbag2":
        assert "serialized_metadata" in metadata["rosbag2"]
    # the data section and summary CRCs, as a strict linear reader checks them
    with path.open("rb") as f:
        records = list(StreamReader(f, skip_magic=False, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"
    raw = path.read_bytes()
    footer = records[-1]
    crc = zlib.crc32(raw[footer.summary_start : len(raw) - 8 - 4])
    assert crc == footer.summary_crc
    ch = {c.topic: c for c in summary.channels.values()}
    assert "offered_qos_profiles" in ch["/tb3_0/odom"].metadata


def test_small_chunks_many_indexes(tables, tmp_path):
    tel, ev = tables
    buf = io.BytesIO()
    res = write_mcap(tel, ev, buf, meta=bag_meta(None), chunk_size=4096)
    assert res.chunk_count > 10
    buf.seek(0)
    reader = make_reader(buf, validate_crcs=True, decoder_factories=[DecoderFactory()])
    summary = reader.get_summary()
    assert len(summary.chunk_indexes) == res.chunk_count
    times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
    assert len(times) == res.message_count == summary.statistics.message_count
    assert times == sorted(times)
    # every chunk index points at its message index records (rosbags relies on this)
    path = tmp_path / "small.mcap"
    path.write_bytes(buf.getvalue())
    msgs, _ = _read_anyreader(path)
    assert sum(len(v) for v in msgs.values()) == res.message_count
    _check_values(msgs, tel, ev)


# -- rosbag2 directory ---------------------------------------------------------------------


def test_rosbag2_metadata_yaml(bags, tables):
    from rosbags.rosbag2 import Reader
    from ruamel.yaml import YAML

    tel, ev = tables
    path = bags["rosbag2"]
    assert sorted(p.name for p in path.iterdir()) == ["bag_dir_0.mcap", "metadata.yaml"]
    meta = YAML(typ="safe").load(path / "metadata.yaml")["rosbag2_bagfile_information"]
    with Reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        storage_total = sum(1 for _ in reader.messages())
        assert reader.message_count == storage_total
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_dir_0.mcap"]
    assert meta["message_count"] == storage_total == sum(counts.values())
    assert counts == _expected_counts(tel, ev)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == BAG_EPOCH_NS
    assert meta["duration"]["nanoseconds"] == int(tel["t_ns"].max())
    assert meta["custom_data"] == bag_meta(META)
    for topic in meta["topics_with_message_count"]:
        md = topic["topic_metadata"]
        assert md["serialization_format"] == "cdr"
        assert md["offered_qos_profiles"][0]["reliability"] == "reliable"
        assert md["type_description_hash"].startswith("RIHS01_")


def test_to_yaml_round_trips_through_a_yaml_parser():
    from ruamel.yaml import YAML

    value = {
        "a": [{"b": 1, "c": {"d": "x: y"}}, {"e": []}],
        "f": {},
        "g": True,
        "h": 'quote " and \\ and ünïcode',
        "i": [1, 2],
    }
    assert YAML(typ="safe").load(to_yaml(value)) == value


# -- contract: determinism, refusals, nulls, empty events ----------------------------------


def _digest(path: Path) -> dict[str, bytes]:
    if path.is_dir():
        return {p.name: p.read_bytes() for p in sorted(path.iterdir())}
    return {path.name: path.read_bytes()}


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_same_tables_same_bytes(fmt, tables, tmp_path):
    tel, ev = tables
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = write_bag(tel, ev, tmp_path / "a" / FORMATS[fmt], fmt=fmt, meta=META)
    b = write_bag(tel.copy(), ev.copy(), tmp_path / "b" / FORMATS[fmt], fmt=fmt, meta=dict(META))
    assert _digest(a) == _digest(b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]  # no temporaries left


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_existing_path_refused(fmt, tables, tmp_path):
    tel, ev = tables
    target = tmp_path / FORMATS[fmt]
    if fmt == "rosbag2":
        target.mkdir()
    else:
        target.write_bytes(b"keep me")
    with pytest.raises(OutputError, match="exists already"):
        write_bag(tel, ev, target, fmt=fmt)
    if fmt != "rosbag2":
        assert target.read_bytes() == b"keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]


def test_bad_format_and_folder(tables, tmp_path):
    tel, ev = tables
    with pytest.raises(OutputError, match="unknown bag format"):
        write_bag(tel, ev, tmp_path / "x.db3", fmt="sqlite3")
    with pytest.raises(OutputError, match="does not exist"):
        write_bag(tel, ev, tmp_path / "missing" / "x.mcap", fmt="mcap")


def test_bad_table_refused(tables, tmp_path):
    tel, ev = tables
    with pytest.raises(TelemetryError):
        write_bag(tel.drop(columns=["gamma"]), ev, tmp_path / "x.mcap", fmt="mcap")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_no_ground_truth_no_topic_and_empty_events(fmt, tmp_path):
    tel, _ = synthetic_tables(2, 2.0, seed=5, ground_truth=False, infinite_battery=True)
    ev = empty_events()
    assert not any(t.name.endswith("ground_truth") for t in plan_topics(tel, ev))
    path = write_bag(tel, ev, tmp_path / FORMATS[fmt], fmt=fmt)
    msgs, types = _read_anyreader(path)
    assert not any(topic.endswith("/ground_truth") for topic in types)
    assert EVENTS_TOPIC in types and EVENTS_TOPIC not in msgs
    counts = {k: len(v) for k, v in msgs.items() if k != METADATA_TOPIC}
    assert counts == {k: v for k, v in _expected_counts(tel, ev, False).items() if v}
    pct = [m.percentage for _, m in msgs["/tb3_0/battery_state"]]
    assert np.isinf(pct).all()


def test_empty_telemetry_table(tmp_path):
    tel, ev = synthetic_tables(1, 0.0, n_events=0)
    assert len(tel) == 0
    path = write_bag(tel, ev, tmp_path / "empty.mcap", fmt="mcap")
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 0
    assert [c.topic for c in summary.channels.values()] == [EVENTS_TOPIC]


# -- the bulk writer on its own ------------------------------------------------------------


def test_mcap_writer_api(tmp_path):
    path = tmp_path / "w.mcap"
    layout = compile_layout("aapd_msgs/msg/Handshake", "cdr", {"header.frame_id": "r"})
    t = BAG_EPOCH_NS + np.array([30, 10, 20], dtype=np.int64)
    with McapRos2Writer(path) as w:
        cid = w.add_channel("/r/handshake", "aapd_msgs/msg/Handshake")
        with pytest.raises(OutputError, match="registered already"):
            w.add_channel("/r/handshake", "aapd_msgs/msg/Handshake")
        with pytest.raises(OutputError, match="shape"):
            w.add_messages(cid, t, np.zeros((2, 4), np.uint8))
        with pytest.raises(OutputError, match="unknown channel"):
            w.add_messages(99, t, np.zeros((3, 4), np.uint8))
        w.add_messages(cid, t, layout.encode(3, {"gamma": [3.0, 1.0, 2.0]}, stamp_ns=t))
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        got = [(m.log_time, m.sequence, d.gamma) for _, _, m, d in reader.iter_decoded_messages()]
    assert got == [(t[1], 0, 1.0), (t[2], 1, 2.0), (t[0], 2, 3.0)]
    with pytest.raises(OutputError, match="compression"):
        McapRos2Writer(tmp_path / "x.mcap", compression="brotli")
    with pytest.raises(OutputError, match="cannot create"):
        McapRos2Writer(path).finish()  # exists


def test_footer_layout(bags):
    raw = bags["mcap"].read_bytes()
    assert raw[:8] == raw[-8:] == b"\x89MCAP0\r\n"
    opcode, length = struct.unpack("<BQ", raw[-8 - 29 : -8 - 20])
    assert (opcode, length) == (0x02, 20)


def test_ros1_bz2_chunks(tables, tmp_path):
    from aapd_tools.rosio.write import encode_tables, write_rosbag1

    tel, ev = tables
    path = tmp_path / "bz2.bag"
    with path.open("wb") as stream:
        counts = write_rosbag1(
            stream, plan_topics(tel, ev), encode_tables(tel, ev, "ros1"), {}, compression="bz2"
        )
    assert b"compression=bz2" in path.read_bytes()
    msgs, _ = _read_anyreader(path)
    assert {k: len(v) for k, v in msgs.items()} == {k: v for k, v in counts.items() if v}
    _check_values(msgs, tel, ev)
    with pytest.raises(OutputError, match="compression"):
        write_rosbag1(io.BytesIO(), [], [], {}, compression="zip")


# -- on the simulator's own output, through its adapters (aapd_tools.sim.output) ----------


@pytest.fixture(scope="module")
def sim_result():
    [result] = sim.simulate("foraging", robots=3, duration_s=60.0, seed=4)
    return result


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_bag_writers_on_simulated_output(fmt, sim_result, tmp_path):
    from aapd_tools.sim import OutputFormat, get_writer

    writer = get_writer(OutputFormat(fmt))
    path = writer(sim_result, tmp_path / FORMATS[fmt])
    assert path == tmp_path / FORMATS[fmt]
    msgs, _ = _read_anyreader(path)
    tel, ev = sim_result.telemetry, sim_result.events
    want = {k: v for k, v in _expected_counts(tel, ev).items() if v}
    if fmt == "rosbag1":
        want[METADATA_TOPIC] = 1
    assert {k: len(v) for k, v in msgs.items()} == want
    _check_values(msgs, tel, ev)
    expected_meta = bag_meta(sim_result.parquet_meta())
    assert json.loads(expected_meta["aapd.scenario"])["name"] == "foraging"
    if fmt == "rosbag1":
        [(_, meta_msg)] = msgs[METADATA_TOPIC]
        assert json.loads(meta_msg.data) == expected_meta
    else:
        mcap_path = path / f"{path.name}_0.mcap" if fmt == "rosbag2" else path
        with mcap_path.open("rb") as f:
            meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
        assert meta[METADATA_RECORD] == expected_meta


@pytest.mark.parametrize("compression", ["", "lz4"])
def test_mcap_writer_other_compressions(compression, tables):
    from aapd_tools.rosio.write import encode_tables

    tel, ev = tables
    buf = io.BytesIO()
    writer = McapRos2Writer(buf, compression=compression, chunk_size=1 << 14)
    ids = {t.name: writer.add_channel(t.name, t.typename) for t in plan_topics(tel, ev)}
    blocks = encode_tables(tel, ev, "cdr")
    for b in blocks:
        writer.add_messages(ids[b.topic], b.log_time, b.data)
    summary = writer.finish()
    buf.seek(0)
    reader = make_reader(buf, validate_crcs=True, decoder_factories=[DecoderFactory()])
    assert {c.compression for c in reader.get_summary().chunk_indexes} == {compression}
    n = sum(1 for _ in reader.iter_decoded_messages())
    assert n == summary.message_count == sum(b.log_time.size for b in blocks)

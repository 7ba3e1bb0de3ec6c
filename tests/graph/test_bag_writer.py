"""The bag core (no ROS graph): write a rosbag2 bag, read it back with independent readers.

- ``rosbags.rosbag2.Reader`` with its CDR deserializer (types registered from the schemas
  stored in the bag), and the ``mcap`` reader with CRC validation plus the ``mcap_ros2``
  decoder: same topics, types, counts and values; the real generated type support
  (``rclpy.serialization``) decodes every stored message as well.
- Our reader reads rosbag2's own recordings (the shared testdata) like the mcap library.
- A writer that dies without closing loses at most the last flush interval; repair
  rebuilds a bag that every reader accepts. Bad input gets a clear error.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic
from mcap_ros2.decoder import DecoderFactory
from probe import rosbag2_testdata
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.msg import normalize_msgtype

from dock_bag import BagError, BagReader, BagWriter, qos_profile, repair_bag
from dock_bag.schema import import_message_class, message_definition

TESTDATA = rosbag2_testdata()

N = 50
T0 = 1_700_000_000_000_000_000
TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/dock/encoders/gyro_x": "dock_msgs/msg/EncoderReading",
    "/dock/damper_state": "dock_msgs/msg/DamperState",
    "/dock/start_scenario/_service_event": "dock_msgs/srv/StartScenario_Event",
    "/clock": "rosgraph_msgs/msg/Clock",
}


def _typestore():
    """rosbags' Jazzy store plus the dock types, parsed from the schemas we write."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for type_name in TOPICS.values():
        d = message_definition(type_name)
        store.register(get_types_from_msg(d.text, normalize_msgtype(type_name)))
    return store


def _values(type_name: str, i: int) -> dict:
    """The field values of message ``i`` of a topic (what every reader must decode)."""
    if type_name.endswith("JointState"):
        return {
            "sec": i,
            "name": ["gyro_x", "gyro_y", "gyro_z", "slide_z"],
            "position": [0.1 * i, -0.2 * i, 0.3 * i, 1e-3 * i],
        }
    if type_name.endswith("EncoderReading"):
        return {"joint_name": "gyro_x", "counts": i - 25, "angle": (i - 25) * 2 * np.pi / 4096}
    if type_name.endswith("DamperState"):
        return {
            "damping": [1.0 + i, 2.0, 3.0, 4.0],
            "lock_state": [i % 4, 0, 1, 2],
            "dissipated_energy": 0.5 * i,
        }
    if type_name.endswith("StartScenario_Event"):
        return {"event_type": i % 4, "scenario": "pulse_6d", "magnitude": 100.0 + i}
    return {"sec": i // 10, "nanosec": (i % 10) * 100_000_000}


def _make(store, type_name: str, i: int):
    v = _values(type_name, i)
    ns = normalize_msgtype(type_name)
    T = store.types
    Time = T["builtin_interfaces/msg/Time"]
    Header = T["std_msgs/msg/Header"]
    if type_name.endswith("JointState"):
        return T[ns](
            Header(Time(v["sec"], 0), "base_link"),
            v["name"],
            np.array(v["position"]),
            np.zeros(0),
            np.zeros(0),
        )
    if type_name.endswith("EncoderReading"):
        return T[ns](
            Header(Time(i, 0), "gyro_frame_2"), v["joint_name"], v["counts"], 4096, v["angle"]
        )
    if type_name.endswith("DamperState"):
        z = np.zeros(4)
        return T[ns](
            Header(Time(i, 0), ""),
            ["gyro_x", "gyro_y", "gyro_z", "slide_z"],
            z,
            np.array(v["damping"]),
            z,
            z,
            np.array(v["lock_state"], np.uint8),
            z,
            v["dissipated_energy"],
            0.0,
        )
    if type_name.endswith("StartScenario_Event"):
        info = T["service_msgs/msg/ServiceEventInfo"](
            v["event_type"], Time(i, 5), np.arange(16, dtype=np.uint8), i
        )
        vec = T["geometry_msgs/msg/Vector3"]
        req = T["dock_msgs/msg/StartScenario_Request"](
            v["scenario"],
            "",
            "",
            v["magnitude"],
            vec(1.0, 2.0, 3.0),
            vec(0.0, 0.0, 0.5),
            0.01,
            0.0,
            "",
            False,
        )
        return T[ns](info, [req], [])
    return T[ns](Time(v["sec"], v["nanosec"]))


def _check_decoded(type_name: str, i: int, msg) -> None:
    """``msg`` (from any decoder: rosbags, mcap_ros2, rclpy) carries message ``i``'s values."""
    v = _values(type_name, i)
    if type_name.endswith("JointState"):
        assert msg.header.stamp.sec == v["sec"]
        assert list(msg.name) == v["name"]
        assert list(msg.position) == pytest.approx(v["position"], abs=0)
    elif type_name.endswith("EncoderReading"):
        assert (msg.joint_name, msg.counts) == (v["joint_name"], v["counts"])
        assert msg.angle == v["angle"]
    elif type_name.endswith("DamperState"):
        assert list(msg.damping) == v["damping"]
        assert list(msg.lock_state) == v["lock_state"]
        assert msg.dissipated_energy == v["dissipated_energy"]
    elif type_name.endswith("StartScenario_Event"):
        assert msg.info.event_type == v["event_type"]
        assert len(msg.request) == 1 and len(msg.response) == 0
        assert msg.request[0].scenario == v["scenario"]
        assert msg.request[0].magnitude == v["magnitude"]
        assert msg.request[0].force.z == 3.0
    else:
        assert (msg.clock.sec, msg.clock.nanosec) == (v["sec"], v["nanosec"])


def _write_bag(path: Path, store, **writer_kwargs) -> dict[str, list[bytes]]:
    """Write N messages per topic, interleaved, 10 ms apart; return the bytes per topic."""
    sent: dict[str, list[bytes]] = {t: [] for t in TOPICS}
    best_effort = qos_profile(reliability="best_effort", depth=5)
    with BagWriter(path, **writer_kwargs) as writer:
        ids = {
            topic: writer.add_topic(
                topic,
                type_name,
                offered_qos_profiles=[best_effort] if topic == "/joint_states" else [qos_profile()],
            )
            for topic, type_name in TOPICS.items()
        }
        for i in range(N):
            for k, (topic, type_name) in enumerate(TOPICS.items()):
                data = bytes(
                    store.serialize_cdr(_make(store, type_name, i), normalize_msgtype(type_name))
                )
                writer.write(ids[topic], T0 + i * 10_000_000 + k, data, T0 + i * 10_000_000)
                sent[topic].append(data)
    return sent


@pytest.fixture(scope="module")
def store():
    return _typestore()


def test_metadata_is_rosbag2_jazzy(tmp_path: Path, store) -> None:
    bag = tmp_path / "run1"
    _write_bag(bag, store)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run1_0.mcap"]
    assert info["message_count"] == N * len(TOPICS)
    assert info["starting_time"]["nanoseconds_since_epoch"] == T0
    assert info["duration"]["nanoseconds"] == (N - 1) * 10_000_000 + len(TOPICS) - 1
    assert info["custom_data"] is None  # the provisional marker is gone after close
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(TOPICS)
    for name, t in topics.items():
        meta = t["topic_metadata"]
        assert meta["type"] == TOPICS[name] and meta["serialization_format"] == "cdr"
        assert t["message_count"] == N
        assert meta["type_description_hash"].startswith("RIHS01_")
    js_qos = topics["/joint_states"]["topic_metadata"]["offered_qos_profiles"]
    assert js_qos[0]["reliability"] == "best_effort" and js_qos[0]["depth"] == 5


def test_two_independent_readers_agree(tmp_path: Path, store) -> None:
    bag = tmp_path / "two_readers"
    sent = _write_bag(bag, store, compression="zstd", chunk_size=4096)

    # 1. rosbags: its own rosbag2 reader, types registered from the bag's schemas.
    fresh = get_typestore(Stores.EMPTY)
    got: dict[str, list[bytes]] = {t: [] for t in TOPICS}
    with RosbagsReader(bag) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        assert {c.topic: c.msgcount for c in reader.connections} == {t: N for t in TOPICS}
        for conn in reader.connections:
            fresh.register(get_types_from_msg(conn.msgdef.data, normalize_msgtype(conn.msgtype)))
        for conn, _t, data in reader.messages():
            i = len(got[conn.topic])
            _check_decoded(
                conn.msgtype, i, fresh.deserialize_cdr(data, normalize_msgtype(conn.msgtype))
            )
            got[conn.topic].append(bytes(data))
    assert got == sent

    # 2. mcap with CRC validation, decoded by mcap_ros2 from the stored schema text.
    (storage,) = bag.glob("*.mcap")
    counts = dict.fromkeys(TOPICS, 0)
    with open(storage, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.chunk_count > 1
        decoders = {}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert schema.name == TOPICS[channel.topic]
            if schema.name not in decoders:
                # mcap_ros2 insists on names without '_' (rosidl's .msg rule), which the
                # generated service-event types break: parse the same text with them renamed.
                text, name = schema.data.decode(), schema.name
                if "_" in name.rsplit("/", 1)[1]:
                    text = text.replace("StartScenario_", "StartScenario")
                    name = name.replace("/srv/StartScenario_Event", "/msg/StartScenarioEvent")
                decoders[schema.name] = generate_dynamic(name, text)[name]
            i = counts[channel.topic]
            _check_decoded(schema.name, i, decoders[schema.name](message.data))
            assert message.data == sent[channel.topic][i]
            counts[channel.topic] += 1
    assert counts == dict.fromkeys(TOPICS, N)

    # 3. The real generated type support decodes every stored message, and our reader
    #    yields the same (topic, type, time, bytes).
    ours = list(BagReader(bag).messages())
    assert len(ours) == N * len(TOPICS)
    assert [m.timestamp_ns for m in ours] == sorted(m.timestamp_ns for m in ours)
    seen = dict.fromkeys(TOPICS, 0)
    for m in ours:
        assert m.type == TOPICS[m.topic]
        _check_decoded(
            m.type, seen[m.topic], deserialize_message(m.data, import_message_class(m.type))
        )
        assert m.data == sent[m.topic][seen[m.topic]]
        seen[m.topic] += 1


def test_schema_of_service_event_is_the_generated_message() -> None:
    d = message_definition("dock_msgs/srv/OptimizeStiffness_Event")
    first = d.text.split("\n", 3)[:3]
    assert first == [
        "service_msgs/ServiceEventInfo info",
        "dock_msgs/OptimizeStiffness_Request[<=1] request",
        "dock_msgs/OptimizeStiffness_Response[<=1] response",
    ]
    headers = [line for line in d.text.splitlines() if line.startswith("MSG: ")]
    assert headers == [
        "MSG: service_msgs/ServiceEventInfo",
        "MSG: builtin_interfaces/Time",
        "MSG: dock_msgs/OptimizeStiffness_Request",
        "MSG: dock_msgs/OptimizeStiffness_Response",
    ]
    assert d.type_hash.startswith("RIHS01_")
    nested = message_definition("nav_msgs/msg/Odometry").text
    assert nested.count("=" * 80 + "\nMSG: ") == len(
        set(line for line in nested.splitlines() if line.startswith("MSG: "))
    )


@pytest.mark.parametrize("name", ["cdr_test", "bag_with_topics_and_service_events"])
def test_reads_rosbag2s_own_bags(name: str) -> None:
    bag = TESTDATA / name
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    reader = BagReader(bag)
    assert reader.complete and not reader.provisional
    expected = {
        t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
        for t in info["topics_with_message_count"]
    }
    assert {n: (t.type, t.message_count) for n, t in reader.topics.items()} == expected
    assert all(t.schema_encoding == "ros2msg" for t in reader.topics.values() if t.message_count)
    ours = list(reader.messages())
    assert len(ours) == info["message_count"]
    assert ours[0].timestamp_ns == info["starting_time"]["nanoseconds_since_epoch"]
    with open(reader.files[0], "rb") as f:
        theirs = [
            (c.topic, s.name, m.log_time, m.data)
            for s, c, m in make_reader(f, validate_crcs=True).iter_messages(log_time_order=True)
        ]
    assert [tuple(m) for m in ours] == theirs
    # QoS of every version is normalised to rosbag2 v9 names.
    for t in reader.topics.values():
        assert all(p["reliability"] == "reliable" for p in t.offered_qos_profiles)


def test_killed_writer_loses_at_most_the_flush_interval(tmp_path: Path, store) -> None:
    """Copy the files of an open writer (what a SIGKILL leaves), repair the copy."""
    now = [0.0]
    bag = tmp_path / "killed"
    writer = BagWriter(bag, flush_interval=1.0, clock=lambda: now[0]).open()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert "dock_recording_state" in meta["custom_data"]  # provisional from the start
    cid = writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    data = [
        bytes(
            store.serialize_cdr(
                _make(store, "rosgraph_msgs/msg/Clock", i), "rosgraph_msgs/msg/Clock"
            )
        )
        for i in range(300)
    ]
    for i in range(300):
        now[0] = i * 0.01  # 100 Hz: flushes at t = 1.0 s and 2.0 s (messages 0..100, ..200)
        writer.write(cid, T0 + i * 10_000_000, data[i])
    killed = tmp_path / "copy"
    shutil.copytree(bag, killed)
    writer.close()  # the original is fine and complete
    assert len(list(BagReader(bag).messages())) == 300

    reader = BagReader(killed)
    assert not reader.complete and reader.provisional
    assert len(list(reader.messages())) == 201  # readable as it is, up to the last flush
    report = repair_bag(killed)
    assert report.message_count == 201 and report.files[0].rewritten
    assert (killed / "killed_0.mcap.orig").is_file()
    with RosbagsReader(killed) as r:
        got = [bytes(d) for _c, _t, d in r.messages()]
    assert got == data[:201]  # everything up to the last flush, nothing else
    assert BagReader(killed).complete
    assert repair_bag(killed).message_count == 201  # a second repair changes nothing


def test_repair_salvages_complete_chunks_of_a_cut_file(tmp_path: Path, store) -> None:
    bag = tmp_path / "cut"
    sent = _write_bag(bag, store, chunk_size=2048)
    storage = bag / "cut_0.mcap"
    with open(storage, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 4
    cut_at = chunks[3].chunk_start_offset + chunks[3].chunk_length // 2  # mid-chunk 4
    # Times grow strictly, so the first three chunks hold exactly the messages up to the
    # third chunk's end time.
    with open(storage, "rb") as f:
        times = [m.log_time for _s, _c, m in make_reader(f).iter_messages()]
    whole = sum(1 for t in times if t <= chunks[2].message_end_time)
    in_cut = sum(1 for t in times if chunks[2].message_end_time < t <= chunks[3].message_end_time)
    with open(storage, "r+b") as f:
        f.truncate(cut_at)
    (bag / "metadata.yaml").unlink()
    with pytest.raises(BagError, match="dock bag repair"):
        BagReader(bag)
    report = repair_bag(bag)
    # the three whole chunks, and the records of the cut chunk that were written whole
    expected = report.message_count
    assert whole < expected < whole + in_cut, (whole, expected, in_cut)
    with open(storage, "rb") as f:  # the new file passes the CRC checks
        rebuilt = list(make_reader(f, validate_crcs=True).iter_messages(log_time_order=False))
    assert len(rebuilt) == expected
    per_topic: dict[str, list[bytes]] = {}
    for _s, channel, message in rebuilt:
        per_topic.setdefault(channel.topic, []).append(message.data)
    for topic, datas in per_topic.items():
        assert datas == sent[topic][: len(datas)]  # a prefix of what was written, unchanged


def test_clear_errors(tmp_path: Path, store) -> None:
    with pytest.raises(BagError, match="no such bag"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="not a bag"):
        BagReader(tmp_path / "empty")
    bag = tmp_path / "ok"
    _write_bag(bag, store)
    with pytest.raises(BagError, match=r"no topic /nope; its topics are: /clock"):
        list(BagReader(bag).messages(["/nope"]))
    with pytest.raises(Exception, match="exists already"):
        BagWriter(bag).open()
    (bag / "metadata.yaml").write_text("not: [a, rosbag2 file")
    with pytest.raises(BagError, match="dock bag repair"):
        BagReader(bag)
    assert len(list(BagReader(bag / "ok_0.mcap").messages())) == N * len(TOPICS)

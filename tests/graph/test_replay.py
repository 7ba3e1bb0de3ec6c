"""``dock replay`` with real processes and Fast DDS (no mocks).

The test process subscribes (raw, and to /clock with use_sim_time) while a player
process replays a bag: every message arrives byte-identical and in order per topic,
/clock follows the bag's timestamps, --rate scales the timing, --loop repeats until
SIGINT. A bag written by rosbag2 itself plays too, its test_msgs topics included
(ros-jazzy-test-msgs is in requirements.txt): what arrives equals the bag's messages.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rclpy
from probe import rosbag2_testdata
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.msg import normalize_msgtype
from rosgraph_msgs.msg import Clock

from dock_bag import BagReader, BagWriter
from dock_bag.player import PlayOptions, play
from dock_bag.schema import import_message_class, message_definition

TESTDATA = rosbag2_testdata()

T0 = 1_750_000_000_000_000_000
STEP_NS = 10_000_000  # 100 Hz
EVENT = "/dock/start_scenario/_service_event"


def _write_bag(path: Path, n: int) -> None:
    """n JointState + n EncoderReading (100 Hz) and a service event, serialized as on the wire."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for t in ("dock_msgs/msg/EncoderReading", "dock_msgs/srv/StartScenario_Event"):
        store.register(get_types_from_msg(message_definition(t).text, normalize_msgtype(t)))
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    with BagWriter(path) as w:
        js = w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        enc = w.add_topic("/dock/encoders/gyro_x", "dock_msgs/msg/EncoderReading")
        ev = w.add_topic(EVENT, "dock_msgs/srv/StartScenario_Event")
        for i in range(n):
            t = T0 + i * STEP_NS
            msg = T["sensor_msgs/msg/JointState"](
                Header(Time(i, 0), "base_link"),
                ["gyro_x"],
                np.array([0.01 * i]),
                np.zeros(0),
                np.zeros(0),
            )
            w.write(js, t, bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState")))
            msg = T["dock_msgs/msg/EncoderReading"](
                Header(Time(i, 0), ""), "gyro_x", i, 4096, i * 1e-3
            )
            data = store.serialize_cdr(msg, "dock_msgs/msg/EncoderReading")
            w.write(enc, t + 1000, bytes(data))
            if i == n // 2:
                vec = T["geometry_msgs/msg/Vector3"]
                req = T["dock_msgs/msg/StartScenario_Request"](
                    "pulse_6d",
                    "",
                    "",
                    100.0,
                    vec(0.0, 0.0, 1.0),
                    vec(0.0, 0.0, 0.0),
                    0.01,
                    0.0,
                    "",
                    False,
                )
                info = T["service_msgs/msg/ServiceEventInfo"](
                    1, Time(i, 0), np.zeros(16, np.uint8), 1
                )
                name = normalize_msgtype("dock_msgs/srv/StartScenario_Event")
                event = T[name](info, [req], [])
                w.write(ev, t + 2000, bytes(store.serialize_cdr(event, name)))


class Listener:
    """A node in the test process: raw subscriptions, /clock, and a use_sim_time clock."""

    def __init__(self, topics: dict[str, str]) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(
            "replay_listener",
            context=self.context,
            parameter_overrides=[Parameter("use_sim_time", value=True)],
        )
        self.received: dict[str, list[bytes]] = {t: [] for t in topics}
        self.clock: list[int] = []
        self.lock = threading.Lock()
        for topic, type_name in topics.items():
            self.node.create_subscription(
                import_message_class(type_name),
                topic,
                lambda data, topic=topic: self._got(topic, data),
                QoSProfile(depth=1000),
                raw=True,
            )
        self.node.create_subscription(
            Clock,
            "/clock",
            lambda m: self.clock.append(m.clock.sec * 10**9 + m.clock.nanosec),
            QoSProfile(depth=1000),
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _got(self, topic: str, data: bytes) -> None:
        with self.lock:
            self.received[topic].append(data)

    def count(self) -> int:
        with self.lock:
            return sum(len(v) for v in self.received.values())

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.thread.join(timeout=5)


def _have(type_name: str) -> bool:
    try:
        import_message_class(type_name)
    except ImportError:
        return False
    return True


HAVE_TEST_MSGS = _have("test_msgs/msg/Strings")
if HAVE_TEST_MSGS:
    from test_msgs.msg import Strings


@pytest.fixture
def listener() -> Iterator[Listener]:
    topics = {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/dock/encoders/gyro_x": "dock_msgs/msg/EncoderReading",
        EVENT: "dock_msgs/srv/StartScenario_Event",
    }
    if HAVE_TEST_MSGS:
        topics["/test_topic1"] = "test_msgs/msg/Strings"
    lst = Listener(topics)
    yield lst
    lst.close()


def _replay(spawn, python_exe: str, *args: str):
    # The listener exists before the player starts: --wait only bounds discovery on a
    # loaded machine (two cores shared with other test runs).
    return spawn([python_exe, "-m", "dock_tools.cli", "replay", "--wait", "20", *args])


def _settle(listener: Listener, expected: int, clock_end: int | None, timeout: float) -> None:
    """Wait until ``expected`` messages (and, given ``clock_end``, the /clock message of that
    bag time) reached the listener's callbacks. The player exits once every reliable reader
    acknowledged them, but the listener's executor thread may take them later on a loaded
    machine. Fails naming what is missing."""
    end = time.monotonic() + timeout

    def done() -> bool:
        with listener.lock:
            clock_ok = clock_end is None or (
                bool(listener.clock) and listener.clock[-1] == clock_end
            )
        return listener.count() >= expected and clock_ok

    while not done():
        assert time.monotonic() < end, (
            f"after {timeout} s the listener has {listener.count()} of {expected} messages"
            f", /clock at {listener.clock[-1] if listener.clock else None} of {clock_end}"
        )
        time.sleep(0.05)


def test_replay_is_byte_identical_in_order_with_clock(
    spawn, python_exe, tmp_path, listener
) -> None:
    n = 100
    bag = tmp_path / "bag"
    _write_bag(bag, n)
    expected: dict[str, list[bytes]] = {t: [] for t in listener.received}
    for m in BagReader(bag).messages():
        expected[m.topic].append(m.data)
    player = _replay(spawn, python_exe, str(bag), "--rate", "2", "--clock", "50")
    player.wait_for_output(r"played \d+ messages", timeout=30)
    assert player.popen.wait(timeout=10) == 0, player.describe()
    end = T0 + (n - 1) * STEP_NS + 1000
    _settle(listener, 2 * n + 1, end, timeout=20)
    out = player.stdout()
    assert f"played {2 * n + 1} messages" in out
    for topic in ("/joint_states", "/dock/encoders/gyro_x", EVENT):
        assert listener.received[topic] == expected[topic], topic  # bytes and order
    # /clock: from the first to the last bag time, never backwards, about 50 Hz of wall time.
    clock = listener.clock
    assert clock[0] == T0 and clock[-1] == end
    assert all(b >= a for a, b in zip(clock, clock[1:], strict=False))
    assert 15 <= len(clock) <= 60, len(clock)  # ~0.5 s of wall time at rate 2, 50 Hz
    assert listener.node.get_clock().now().nanoseconds == end  # use_sim_time followed


def test_replay_loops_until_sigint(spawn, python_exe, tmp_path, listener) -> None:
    bag = tmp_path / "short"
    _write_bag(bag, 10)
    player = _replay(
        spawn, python_exe, str(bag), "--loop", "--rate", "4", "--topics", "/joint_states"
    )
    player.wait_for_output("looping", timeout=30)
    _settle(listener, 35, None, timeout=15)
    os.killpg(player.pid, signal.SIGINT)
    assert player.popen.wait(timeout=10) == 0, player.describe()
    got = listener.received["/joint_states"]
    assert len(got) >= 30 and not listener.received["/dock/encoders/gyro_x"]
    one_pass = [m.data for m in BagReader(bag).messages(["/joint_states"])]
    assert got[:30] == one_pass * 3


def test_replay_of_a_rosbag2_recording(spawn, python_exe) -> None:
    bag = TESTDATA / "bag_with_topics_and_service_events"
    reader = BagReader(bag)
    assert HAVE_TEST_MSGS, "ros-jazzy-test-msgs (requirements.txt) is not installed"
    # A subscriber on every topic the player can play (rosbag2_interfaces is not installed:
    # /events/write_split is skipped), so that it starts without waiting out --wait.
    playable = {name: t.type for name, t in reader.topics.items() if _have(t.type)}
    assert "/test_topic1" in playable and "/events/write_split" not in playable
    listener = Listener(playable)
    try:
        player = _replay(spawn, python_exe, str(bag), "--clock", "200")
        player.wait_for_output(r"played \d+ messages", timeout=30)
        assert player.popen.wait(timeout=10) == 0, player.describe()
        out = player.stdout()
        assert "not every topic has a subscriber" not in out, out
        assert "skipping /test_topic1" not in out
        assert "skipping /events/write_split" in out
        start, end = reader.start_ns, reader.start_ns + reader.duration_ns
        count = sum(reader.topics[t].message_count for t in playable)
        _settle(listener, count, end, timeout=20)
        assert listener.clock[0] == start and listener.clock[-1] == end
        # the contents, decoded (the CDR bytes may differ in trailing alignment padding)
        from rclpy.serialization import deserialize_message

        for topic, type_name in playable.items():
            msg_class = import_message_class(type_name)
            expected = [deserialize_message(m.data, msg_class) for m in reader.messages([topic])]
            got = [deserialize_message(d, msg_class) for d in listener.received[topic]]
            assert expected and got == expected, topic
        first = deserialize_message(next(reader.messages(["/test_topic1"])).data, Strings)
        assert first.string_value_default1 == "Hello world!"  # rosbag2's test data
    finally:
        listener.close()


def test_clear_errors(tmp_path: Path) -> None:
    logged: list[str] = []
    assert play(PlayOptions(bag=str(tmp_path / "nope"), log=logged.append)) == 2
    assert "no such bag" in logged[-1]
    bag = tmp_path / "bag"
    _write_bag(bag, 3)
    assert play(PlayOptions(bag=str(bag), topics=["/nope"], log=logged.append)) == 2
    assert "no topic /nope" in logged[-1] and "/joint_states" in logged[-1]
    assert play(PlayOptions(bag=str(bag), rate=0.0, log=logged.append)) == 2
    (bag / "metadata.yaml").unlink()
    assert play(PlayOptions(bag=str(bag), log=logged.append)) == 2
    assert "dock bag repair" in logged[-1]

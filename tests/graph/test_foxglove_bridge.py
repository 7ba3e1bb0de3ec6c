"""foxglove_bridge between the real suite and a real Foxglove WebSocket client (loopback).

sim_node, controller_node and the bridge run as real processes (Fast DDS); the client
is the ``websockets`` library speaking foxglove.websocket.v1 as its specification says.
What the client receives is decoded with the schema the bridge advertised by an
independent ROS 2 decoder (mcap_ros2's, generated from the ``ros2msg`` text) and
compared with what an rclpy subscriber in the test received from sim_node itself.
A second test checks that a client which subscribes and never reads leaves sim_node's
pace as a client that reads the same topics does, that the bridge counts and logs what
it drops for it, and that the client is removed, its ROS subscriptions with it, when it
vanishes. A third starts the bridge with ``dock up --foxglove PORT`` and stops it with
the suite.
"""

from __future__ import annotations

import json
import os
import re
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from mcap_ros2._dynamic import generate_dynamic
from probe import Probe
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray
from websockets.sync.client import ClientConnection, connect

from dock_common import topics
from dock_common.proc import node_command
from dock_common.stamps import seconds
from dock_foxglove import protocol as P

ROOT = Path(__file__).resolve().parents[2]
SIM_PARAMS = ROOT / "ros2_ws/src/dock_sim/config/sim_node.yaml"
LAYOUT = ROOT / "docs/foxglove/dock_layout.json"
WATCHED = (topics.absolute(topics.JOINT_STATES), topics.TF, topics.absolute(topics.MARKERS))


def start_bridge(spawn: Callable[..., Any], python_exe: str, *params: str) -> tuple[Any, int]:
    bridge = spawn(node_command("dock_foxglove.bridge_node", "port:=0", *params, python=python_exe))
    text = bridge.wait_for_output(r"open ws://127\.0\.0\.1:\d+ in Foxglove", timeout=60)
    port = int(re.search(r"ws://127\.0\.0\.1:(\d+)", text).group(1))  # type: ignore[union-attr]
    return bridge, port


class FoxgloveClient:
    """A Foxglove WebSocket client; a thread stores what arrives (unless ``reading`` is
    False: then nothing is read after the handshake, as a stalled app would)."""

    def __init__(self, port: int, *, sock: socket.socket | None = None, max_queue: int = 16):
        self.ws: ClientConnection = connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[P.SUBPROTOCOL],  # type: ignore[list-item]
            open_timeout=10,
            sock=sock,
            max_queue=max_queue,
            legacy=True,  # closed by close()
        )
        self.channels: dict[str, dict[str, Any]] = {}  # topic → advertised channel
        self.data: list[tuple[int, int, bytes]] = []
        #: the connection graph: topic → publishers, service → providers
        self.publishers: dict[str, list[str]] = {}
        self.services: dict[str, list[str]] = {}
        self.lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def _take(self, message: str | bytes) -> None:
        if isinstance(message, bytes):
            with self.lock:
                self.data.append(P.parse_message_data(message))
            return
        msg = json.loads(message)
        with self.lock:
            if msg["op"] == "advertise":
                for c in msg["channels"]:
                    self.channels[c["topic"]] = c
            elif msg["op"] == "connectionGraphUpdate":
                for t in msg["publishedTopics"]:
                    self.publishers[t["name"]] = t["publisherIds"]
                for srv in msg["advertisedServices"]:
                    self.services[srv["name"]] = srv["providerIds"]
                for name in msg["removedTopics"]:
                    self.publishers.pop(name, None)
                for name in msg["removedServices"]:
                    self.services.pop(name, None)
            elif msg["op"] == "unadvertise":
                gone = set(msg["channelIds"])
                self.channels = {t: c for t, c in self.channels.items() if c["id"] not in gone}

    def wait_for_channels(self, wanted: Iterable[str], timeout: float) -> None:
        """Read control messages until every topic in ``wanted`` is advertised."""
        deadline = time.monotonic() + timeout
        while not set(wanted) <= set(self.channels):
            left = deadline - time.monotonic()
            assert left > 0, (
                f"not advertised within {timeout} s: {set(wanted) - set(self.channels)}"
            )
            try:
                self._take(self.ws.recv(timeout=left))
            except TimeoutError:
                continue

    def subscribe(self, topics_: Iterable[str]) -> dict[int, str]:
        """Subscribe (subscription id = channel id); subscription id → topic."""
        subs = {self.channels[t]["id"]: t for t in topics_}
        self.ws.send(
            json.dumps(
                {"op": "subscribe", "subscriptions": [{"id": i, "channelId": i} for i in subs]}
            )
        )
        return subs

    def read_in_background(self) -> None:
        def run() -> None:
            try:
                for message in self.ws:
                    self._take(message)
            except Exception:  # the connection ends at close()
                pass

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def received(self) -> list[tuple[int, int, bytes]]:
        with self.lock:
            return list(self.data)

    def close(self) -> None:
        self.ws.close()
        if self._thread is not None:
            self._thread.join(10)


def decoder(channel: dict[str, Any]) -> Callable[[bytes], Any]:
    """An independent CDR decoder (mcap_ros2) built from the advertised ros2msg schema."""
    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg"
    return generate_dynamic(channel["schemaName"], channel["schema"])[channel["schemaName"]]


def ns_of(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def joint_values(msg: Any) -> dict[int, tuple]:
    return {
        ns_of(msg.header.stamp): (
            tuple(msg.name),
            tuple(msg.position),
            tuple(msg.velocity),
        )
    }


def tf_values(msg: Any) -> dict[tuple, tuple]:
    out = {}
    for t in msg.transforms:
        p, q = t.transform.translation, t.transform.rotation
        key = (ns_of(t.header.stamp), t.header.frame_id, t.child_frame_id)
        out[key] = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    return out


def marker_values(msg: Any) -> dict[tuple, tuple]:
    out = {}
    for m in msg.markers:
        p, q = m.pose.position, m.pose.orientation
        key = (ns_of(m.header.stamp), m.ns, m.id)
        out[key] = (m.type, p.x, p.y, p.z, q.x, q.y, q.z, q.w, m.scale.x, m.scale.y, m.scale.z)
    return out


VALUES = {
    topics.absolute(topics.JOINT_STATES): (JointState, joint_values),
    topics.TF: (TFMessage, tf_values),
    topics.absolute(topics.MARKERS): (MarkerArray, marker_values),
}


def layout_topics(node: Any) -> set[str]:
    """Every topic the Foxglove layout names (panel topics, URDF sources, message paths)."""
    found: set[str] = set()
    if isinstance(node, dict):
        for key, value in node.items():
            if key == "topics" and isinstance(value, dict):
                found |= {t for t in value if t.startswith("/")}
            elif key == "topic" and isinstance(value, str):
                found.add(value)
            elif key == "value" and isinstance(value, str) and value.startswith("/"):
                found.add(re.split(r"[.{\[]", value, maxsplit=1)[0])
            else:
                found |= layout_topics(value)
    elif isinstance(node, list):
        for value in node:
            found |= layout_topics(value)
    return found


def test_bridge_forwards_what_sim_node_publishes(spawn: Any, python_exe: str, probe: Probe) -> None:
    spawn(node_command("dock_sim.sim_node", params_file=SIM_PARAMS, python=python_exe))
    spawn([python_exe, "-m", "dock_controller.controller_node", "--ros-args"])
    bridge, port = start_bridge(spawn, python_exe)
    direct = {t: probe.listen(msg_type, t) for t, (msg_type, _) in VALUES.items()}
    client = FoxgloveClient(port)

    def counts() -> dict[str, int]:
        got = [subs[s] for s, _, _ in client.received()]
        return {t: got.count(t) for t in WATCHED}

    probe.describe_state = lambda: f"received {counts()}\n{bridge.describe()}"
    try:
        needed = layout_topics(json.loads(LAYOUT.read_text()))
        assert {"/joint_states", "/dock/markers", "/robot_description"} <= needed
        # The shipped layout opens unchanged: every topic it names is advertised.
        client.wait_for_channels(needed | set(WATCHED), timeout=60)
        subs = client.subscribe(WATCHED)
        client.ws.send(json.dumps({"op": "subscribeConnectionGraph"}))
        client.read_in_background()
        probe.spin_until(
            lambda: probe.node.count_subscribers(WATCHED[0]) >= 2, 20, "the bridge's subscription"
        )
        response = probe.scenario(scenario="pulse_6d")
        assert response.success, response.message

        probe.spin_until(
            lambda: min(counts().values()) >= 20,
            60,
            "20 messages of each watched topic through the bridge",
        )
        decode = {t: decoder(client.channels[t]) for t in WATCHED}

        def stamp_of(key: Any) -> int:
            return key[0] if isinstance(key, tuple) else key

        # ... and 20 of them from the direct subscriber's first sample on (the comparison
        # below starts there): under load the direct reader matched sim_node late and only
        # 19 forwarded /joint_states were left after it (seen in a fresh-clone CI run)
        stamps: dict[str, list[int]] = {t: [] for t in WATCHED}
        taken = [0]

        def overlap() -> bool:
            new = client.received()[taken[0] :]
            taken[0] += len(new)
            for sub_id, _, payload in new:
                topic = subs[sub_id]
                keys = VALUES[topic][1](decode[topic](payload))
                stamps[topic] += [stamp_of(k) for k in keys]
            for t in WATCHED:
                if not direct[t]:
                    return False
                first = min(stamp_of(k) for k in VALUES[t][1](direct[t][0]))
                if sum(1 for s in stamps[t] if s >= first) < 20:
                    return False
            return True

        probe.spin_until(overlap, 60, "20 forwarded messages of each topic from the direct first")
        received = client.received()
        via_bridge: dict[str, dict] = {t: {} for t in WATCHED}
        log_times = []
        for sub_id, log_time, payload in received:
            topic = subs[sub_id]
            via_bridge[topic].update(VALUES[topic][1](decode[topic](payload)))
            log_times.append(log_time)

        # Every message the bridge forwarded reached the test's own subscriber as well
        # (it subscribed first): spin until the direct side has caught up (the messages
        # that arrived since the last check are converted, not all of them each time).
        direct_values: dict[str, dict] = {t: {} for t in WATCHED}
        converted = dict.fromkeys(WATCHED, 0)

        # Compared from the direct subscriber's first sample of a topic on: its reader
        # matched sim_node's writer (volatile) at some moment of its own, under load
        # after the bridge's; from then on reliable delivery owes it every message.
        def missing(t: str) -> list:
            if not direct_values[t]:
                return sorted(via_bridge[t], key=stamp_of)
            first = min(stamp_of(k) for k in direct_values[t])
            return sorted(
                (k for k in via_bridge[t] if stamp_of(k) >= first and k not in direct_values[t]),
                key=stamp_of,
            )

        def caught_up() -> bool:
            for t in WATCHED:
                for m in direct[t][converted[t] :]:
                    direct_values[t].update(VALUES[t][1](m))
                converted[t] = len(direct[t])
            return not any(missing(t) for t in WATCHED)

        state = probe.describe_state
        probe.describe_state = lambda: (
            f"{state()}\nmissing on the direct side: "
            f"{ {t: (len(m), m[:3]) for t in WATCHED if (m := missing(t))} }"
        )
        probe.spin_until(caught_up, 20, "the direct subscriber to have every forwarded message")
        for t in WATCHED:  # only what both sides got from the direct reader's match on
            first = min(stamp_of(k) for k in direct_values[t])
            via_bridge[t] = {k: v for k, v in via_bridge[t].items() if stamp_of(k) >= first}
        for t in WATCHED:
            assert len(via_bridge[t]) >= 20, t
            for key, value in via_bridge[t].items():
                assert value == direct_values[t][key], (t, key)
        print(
            f"\ncompared with the direct subscriber: { {t: len(v) for t, v in via_bridge.items()} }"
        )
        moving = [v[1] for v in via_bridge["/joint_states"].values()]
        assert max(max(abs(x) for x in pos) for pos in moving) > 1e-3  # the pulse moved them

        # The connection graph lists the nodes' topics and services.
        def graph_seen() -> bool:
            with client.lock:
                return "/sim_node" in client.services.get("/dock/start_scenario", []) and (
                    "/controller_node" in client.publishers.get("/dock/damper_command", [])
                )

        probe.spin_until(graph_seen, 20, "the connection graph with sim_node's service")
        assert "/sim_node" in client.publishers["/joint_states"]
        # Log times are receive times on this host's clock (as the recorder's bag has them).
        assert all(abs(t - time.time_ns()) < 120e9 for t in log_times)
    finally:
        client.close()


def _pace(probe: Probe, clock: list[Any], wall: float) -> float:
    """Simulated seconds per wall second over ``wall`` s from now."""
    probe.spin_until(lambda: bool(clock), 30, "/clock")
    t0, s0 = time.monotonic(), seconds(clock[-1].clock)
    probe.spin_until(lambda: time.monotonic() - t0 >= wall, wall + 5, "the measurement")
    return (seconds(clock[-1].clock) - s0) / (time.monotonic() - t0)


def test_stalled_client_does_not_slow_sim_node(spawn: Any, python_exe: str, probe: Probe) -> None:
    # Half real time: sim_node keeps its pace on a loaded machine, so a stall would show.
    sim = node_command(
        "dock_sim.sim_node", "real_time_factor:=0.5", params_file=SIM_PARAMS, python=python_exe
    )
    spawn(sim)
    bridge, port = start_bridge(
        spawn,
        python_exe,
        "client_queue_depth:=16",
        "drop_report_period:=1.0",
        "send_buffer_bytes:=8192",
        "client_timeout:=120.0",
    )
    clock = probe.listen(Clock, topics.absolute(topics.CLOCK))
    joint_states = WATCHED[0]
    before_subscribers = probe.node.count_subscribers(joint_states)
    response = probe.scenario(scenario="pulse_6d")  # markers, tf and joints all moving
    assert response.success, response.message

    # The same topics forwarded to a client that reads them (the bridge does the same
    # work), then to one that does not.
    reader = FoxgloveClient(port)
    reader.wait_for_channels(WATCHED, timeout=60)
    reader.subscribe(WATCHED)
    reader.read_in_background()
    probe.spin_until(lambda: len(reader.received()) > 50, 30, "data for the reading client")
    served = _pace(probe, clock, 5.0)
    reader.close()
    probe.spin_until(
        lambda: probe.node.count_subscribers(joint_states) == before_subscribers,
        20,
        "the bridge to unsubscribe after the reading client left",
    )

    # A client with a tiny receive window that reads nothing after the handshake.
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    stalled = FoxgloveClient(port, sock=sock, max_queue=1)
    stalled.wait_for_channels(WATCHED, timeout=30)
    stalled.subscribe(WATCHED)
    probe.spin_until(
        lambda: probe.node.count_subscribers(joint_states) == before_subscribers + 1,
        20,
        "the bridge's subscription for the stalled client",
    )
    bridge.wait_for_output(r"reads too slowly: dropped \d+ messages", timeout=30, stream="stderr")
    with_stalled = _pace(probe, clock, 5.0)
    print(
        f"\nsim_node pace [simulated s / wall s]: {served:.3f} with a reading client, "
        f"{with_stalled:.3f} with a stalled one"
    )
    assert with_stalled > 0.6 * served, (served, with_stalled)
    assert bridge.poll() is None

    # The client vanishes (no closing handshake): removed, the ROS subscription with it.
    sock.shutdown(socket.SHUT_RDWR)
    sock.close()
    bridge.wait_for_output(r"removed with its [1-9]\d* subscriptions", timeout=30, stream="stderr")
    probe.spin_until(
        lambda: probe.node.count_subscribers(joint_states) == before_subscribers,
        20,
        "the bridge to drop its /joint_states subscription",
    )
    report = re.findall(r"dropped (\d+) messages in the last", bridge.stderr())
    assert report and all(int(n) > 0 for n in report)


def test_dock_up_foxglove_starts_and_stops_the_bridge(spawn: Any) -> None:
    port = 20000 + int(os.environ["ROS_DOMAIN_ID"])  # one per test run's domain
    up = spawn(
        [sys.executable, "-m", "dock_tools.cli", "up", "--no-record", "--no-controller"]
        + ["--no-optimizer", "--foxglove", str(port)]
    )
    up.wait_for_output(rf"open ws://127\.0\.0\.1:{port} in Foxglove", timeout=60)
    client = FoxgloveClient(port)
    try:
        client.wait_for_channels([WATCHED[0]], timeout=60)
    finally:
        client.close()
    assert up.stop() == 0, up.describe()
    assert "dock up: foxglove_bridge stopped (exit code 0)" in up.stdout(), up.describe()

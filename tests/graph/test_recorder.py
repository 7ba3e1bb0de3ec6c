"""recorder_node with real processes and Fast DDS (no mocks).

A publisher process sends N JointState and N dock_msgs EncoderReading messages at
about 100 Hz, a latched (transient local) message published before the recorder
subscribes, a topic that appears only halfway, and one call of a
``/dock/start_scenario`` server with service introspection on. The recorder runs in
its own process and is stopped with SIGINT (complete bag: counts and values equal what
was sent), or killed with SIGKILL mid-recording and repaired (everything up to the last
flush comes back, as an unbroken prefix of what was sent).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message

from dock_bag import BagReader
from dock_bag.schema import import_message_class
from dock_common.proc import node_command

N = 200
RATE_HZ = 100.0

PUBLISHER = r'''
"""Test publisher for test_recorder.py (argv: N RATE LATE_AFTER SERVICE)."""
import json, sys, threading, time
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_system_default
from rclpy.service_introspection import ServiceIntrospectionState
from dock_msgs.msg import EncoderReading
from dock_msgs.srv import StartScenario
from sensor_msgs.msg import JointState
from std_msgs.msg import String

n, rate, late_after = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
service = sys.argv[4] == "1"
rclpy.init()
node = Node("test_publisher")
executor = SingleThreadedExecutor()
executor.add_node(node)
threading.Thread(target=executor.spin, daemon=True).start()
latched = node.create_publisher(
    String, "/latched", QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
latched.publish(String(data="published before anyone listened"))
pj = node.create_publisher(JointState, "/joint_states", 10)
pe = node.create_publisher(EncoderReading, "/dock/encoders/gyro_x", 10)
sent = {"/joint_states": 0, "/dock/encoders/gyro_x": 0, "/late_topic": 0, "/latched": 1}

def wait_matched(count, what, timeout=20.0):
    end = time.time() + timeout
    while count() == 0:
        if time.time() > end:
            sys.exit(f"nobody subscribed to {what}")
        time.sleep(0.01)

wait_matched(pj.get_subscription_count, "/joint_states")
wait_matched(pe.get_subscription_count, "/dock/encoders/gyro_x")
if service:
    srv = node.create_service(StartScenario, "/dock/start_scenario",
                              lambda req, res: setattr(res, "success", True) or res)
    srv.configure_introspection(node.get_clock(), qos_profile_system_default,
                                ServiceIntrospectionState.CONTENTS)
    wait_matched(lambda: node.count_subscribers("/dock/start_scenario/_service_event"),
                 "/dock/start_scenario/_service_event")
    client = node.create_client(StartScenario, "/dock/start_scenario")
    client.wait_for_service(timeout_sec=10)
    future = client.call_async(StartScenario.Request(scenario="pulse_6d", magnitude=42.0))
    end = time.time() + 10
    while not future.done() and time.time() < end:
        time.sleep(0.01)
    sent["service_ok"] = bool(future.done() and future.result().success)
print("publishing", flush=True)
late = None
t0 = time.time()
for i in range(n):
    js = JointState(name=["gyro_x", "gyro_y", "gyro_z", "slide_z"],
                    position=[0.1 * i, -0.2 * i, 0.3 * i, 1e-3 * i])
    js.header.stamp.sec = i
    pj.publish(js)
    pe.publish(EncoderReading(joint_name="gyro_x", counts=i - 500, counts_per_revolution=4096,
                              angle=(i - 500) * 1.5e-3))
    sent["/joint_states"] += 1
    sent["/dock/encoders/gyro_x"] += 1
    if i == late_after:
        late = node.create_publisher(String, "/late_topic", 10)
        wait_matched(late.get_subscription_count, "/late_topic")
    if late is not None:
        late.publish(String(data=f"late {i}"))
        sent["/late_topic"] += 1
    if i % 10 == 9:
        print(f"sent {i + 1}", flush=True)
    time.sleep(max(0.0, t0 + (i + 1) / rate - time.time()))
time.sleep(0.3)
print("done " + json.dumps(sent), flush=True)
time.sleep(60)  # stay (with the latched sample) until the test stops us
'''


def _publisher(tmp_path: Path) -> str:
    path = tmp_path / "test_publisher.py"
    path.write_text(PUBLISHER)
    return str(path)


def _recorder(spawn, python_exe: str, bag: Path, *params: str):
    cmd = node_command(
        "dock_bag.recorder_node",
        f"output:={bag}",
        "discovery_period:=0.1",
        *params,
        python=python_exe,
    )
    rec = spawn(cmd)
    rec.wait_for_output("recording to", timeout=30, stream="stderr")
    return rec


def _check_joint_state(i: int, msg) -> None:
    assert msg.header.stamp.sec == i
    assert list(msg.position) == [0.1 * i, -0.2 * i, 0.3 * i, 1e-3 * i]


def _check_encoder(i: int, msg) -> None:
    assert (msg.joint_name, msg.counts, msg.counts_per_revolution) == ("gyro_x", i - 500, 4096)
    assert msg.angle == (i - 500) * 1.5e-3


def _decoded(bag: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in BagReader(bag).messages():
        msg = deserialize_message(m.data, import_message_class(m.type))
        out.setdefault(m.topic, []).append(msg)
    return out


def test_sigint_gives_a_complete_bag_with_every_message(spawn, python_exe, tmp_path) -> None:
    bag = tmp_path / "complete"
    rec = _recorder(spawn, python_exe, bag)
    pub = spawn([python_exe, _publisher(tmp_path), str(N), str(RATE_HZ), str(N // 2), "1"])
    text = pub.wait_for_output(r"done \{.*\}", timeout=60)
    sent = json.loads(re.search(r"done (\{.*\})", text).group(1))
    assert sent["service_ok"]
    time.sleep(0.3)
    os.killpg(rec.pid, signal.SIGINT)
    assert rec.popen.wait(timeout=20) == 0, rec.describe()
    summary = rec.stdout()
    assert f"/joint_states: {N}" in summary and f"/dock/encoders/gyro_x: {N}" in summary

    reader = BagReader(bag)
    assert reader.complete and not reader.provisional
    counts = {name: t.message_count for name, t in reader.topics.items()}
    for topic in ("/joint_states", "/dock/encoders/gyro_x", "/late_topic", "/latched"):
        assert counts.get(topic) == sent[topic], (topic, counts, rec.describe())
    assert 0 < sent["/late_topic"] < N  # the late topic appeared halfway and was picked up
    assert "/rosout" not in counts and "/parameter_events" not in counts

    types = {name: t.type for name, t in reader.topics.items()}
    assert types["/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/dock/encoders/gyro_x"] == "dock_msgs/msg/EncoderReading"
    event_topic = "/dock/start_scenario/_service_event"
    assert types[event_topic] == "dock_msgs/srv/StartScenario_Event"
    latched_qos = reader.topics["/latched"].offered_qos_profiles
    assert latched_qos and latched_qos[0]["durability"] == "transient_local"
    assert reader.topics["/joint_states"].type_description_hash.startswith("RIHS01_")

    decoded = _decoded(bag)
    for i, msg in enumerate(decoded["/joint_states"]):
        _check_joint_state(i, msg)
    for i, msg in enumerate(decoded["/dock/encoders/gyro_x"]):
        _check_encoder(i, msg)
    assert decoded["/latched"][0].data == "published before anyone listened"
    late = [m.data for m in decoded["/late_topic"]]
    first = N - len(late)
    assert late == [f"late {i}" for i in range(first, N)]
    events = decoded[event_topic]
    assert len(events) >= 2  # the server's REQUEST_RECEIVED and RESPONSE_SENT
    requests = [e.request[0] for e in events if e.request]
    assert requests and all(r.scenario == "pulse_6d" and r.magnitude == 42.0 for r in requests)
    assert any(e.response and e.response[0].success for e in events)


def test_sigkill_then_repair_keeps_everything_up_to_the_last_flush(
    spawn, python_exe, tmp_path
) -> None:
    bag = tmp_path / "killed"
    flush_s = 0.5
    # Through the command line this time, with a chosen topic list.
    rec = spawn(
        [
            python_exe,
            "-m",
            "dock_tools.cli",
            "record",
            "-o",
            str(bag),
            "--flush-interval",
            str(flush_s),
            "--topics",
            "/joint_states",
            "/dock/encoders/gyro_x",
        ]
    )
    rec.wait_for_output("recording to", timeout=30, stream="stderr")
    pub = spawn([python_exe, _publisher(tmp_path), "400", str(RATE_HZ), "-1", "0"])
    pub.wait_for_output(r"sent 200\b", timeout=60)
    sent_before_kill = int(re.findall(r"sent (\d+)", pub.stdout())[-1])
    os.killpg(rec.pid, signal.SIGKILL)
    rec.popen.wait(timeout=10)
    pub.wait_for_output(r"done \{", timeout=30)

    bad = subprocess.run(
        [python_exe, "-m", "dock_tools.cli", "bag", "info", str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert "dock bag repair" in bad.stdout  # the cut bag says how to mend it
    done = subprocess.run(
        [python_exe, "-m", "dock_tools.cli", "bag", "repair", str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "rebuilt a complete MCAP file" in done.stdout

    reader = BagReader(bag)
    assert reader.complete and not reader.provisional
    assert set(reader.topics) == {"/joint_states", "/dock/encoders/gyro_x"}  # not /latched
    decoded = _decoded(bag)
    joint_states, encoders = decoded["/joint_states"], decoded["/dock/encoders/gyro_x"]
    for i, msg in enumerate(joint_states):  # an unbroken prefix of what was sent
        _check_joint_state(i, msg)
    for i, msg in enumerate(encoders):
        _check_encoder(i, msg)
    # At most flush_interval of data (plus delivery and scheduling slack) is lost.
    lost_at_most = int(RATE_HZ * flush_s) + 25
    assert len(joint_states) >= sent_before_kill - lost_at_most, (
        len(joint_states),
        sent_before_kill,
    )
    assert len(joint_states) <= 400
    assert reader.topics["/joint_states"].message_count == len(joint_states)


def test_bad_parameters_and_existing_bag_are_refused(python_exe, tmp_path) -> None:
    bag = tmp_path / "exists"
    bag.mkdir()
    (bag / "something").write_text("x")
    out = subprocess.run(
        [python_exe, "-m", "dock_tools.cli", "record", "-o", str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "exists already" in out.stdout
    out = subprocess.run(
        node_command(
            "dock_bag.recorder_node",
            f"output:={tmp_path / 'x'}",
            "flush_interval:=-1.0",
            python=python_exe,
        ),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "flush_interval" in out.stderr


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-v"]))

"""Two suites on one ROS domain, moved apart by their namespaces alone (no crosstalk).

``dock up -n /chaser`` and ``dock up -n /target`` (sim_node, controller_node and the
recorder each) run side by side on the test's one ROS_DOMAIN_ID. Checked with the
``ros2`` command and with the bags (mcap reader): every topic and service of a suite is
under its namespace, a scenario started in /chaser moves only the /chaser mechanism, and
each recorder recorded its own namespace only.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

SUITES = ("/chaser", "/peer")


def _wait_for_publishers(topics: list[str], timeout: float) -> list[str]:
    """The graph's topic names once every one of ``topics`` has a publisher."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("_test_namespaces_probe", context=context)
    try:
        deadline = time.monotonic() + timeout
        while not all(node.count_publishers(t) > 0 for t in topics):
            assert time.monotonic() < deadline, [(t, node.count_publishers(t)) for t in topics]
            time.sleep(0.1)
        return [name for name, _types in node.get_topic_names_and_types()]
    finally:
        node.destroy_node()
        context.try_shutdown()


def _ros2(*args: str) -> str:
    proc = subprocess.run(
        ["ros2", *args], capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL
    )
    assert proc.returncode == 0, (args, proc.stdout, proc.stderr)
    return proc.stdout


def test_two_namespaced_suites_on_one_domain(spawn: Any, tmp_path: Path) -> None:
    ups = {}
    for ns in SUITES:
        ups[ns] = spawn(
            [
                sys.executable,
                "-m",
                "dock_tools.cli",
                "up",
                "-n",
                ns,
                "--no-optimizer",
                "-o",
                str(tmp_path / ns.strip("/")),
            ]
        )
    for up in ups.values():
        up.wait_for_output(r"running; Ctrl-C stops everything", timeout=30)
    relative = (
        "joint_states",
        "dock/encoders/gyro_x",
        "dock/damper_command",
        "clock",
        "dock/damper_state",
        "diagnostics",
        "dock/base/odom",
    )
    topic_names = _wait_for_publishers([f"{ns}/{t}" for ns in SUITES for t in relative], 120.0)
    # every name of a suite is under its namespace; none at the root
    for rel in relative:
        assert f"/{rel}" not in topic_names, topic_names
    info = _ros2("node", "info", "/chaser/sim_node")
    assert "    /chaser/dock/damper_command: dock_msgs/msg/DamperCommand" in info
    assert "    /chaser/dock/start_scenario: dock_msgs/srv/StartScenario" in info
    assert "    /peer/" not in info
    # a collision in /chaser only
    out = _ros2(
        "service",
        "call",
        "/chaser/dock/start_scenario",
        "dock_msgs/srv/StartScenario",
        "{scenario: pulse_6d}",
    )
    assert "success=True" in out
    time.sleep(2.0)
    for up in ups.values():
        assert up.stop() == 0, up.describe()

    for ns in SUITES:
        bag = tmp_path / ns.strip("/")
        (mcap_file,) = sorted(bag.glob("*.mcap"))
        topics: dict[str, list[Any]] = {}
        with mcap_file.open("rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()], validate_crcs=True)
            for _s, channel, message in reader.iter_messages():
                topics.setdefault(channel.topic, []).append(message)
            decoded = {}
            stream.seek(0)
            for _s, channel, _m, msg in make_reader(
                stream, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(topics=[f"{ns}/joint_states", f"{ns}/dock/scenario"]):
                decoded.setdefault(channel.topic, []).append(msg)
        assert topics and all(t.startswith(f"{ns}/") for t in topics), sorted(topics)
        assert f"{ns}/dock/damper_command" in topics and f"{ns}/clock" in topics
        peak = max(max(abs(p) for p in m.position) for m in decoded[f"{ns}/joint_states"])
        if ns == "/chaser":
            assert len(decoded[f"{ns}/dock/scenario"]) == 1
            assert peak > math.radians(1.0)  # the pulse moved the joints
        else:
            assert f"{ns}/dock/scenario" not in decoded
            assert peak == 0.0  # never touched: at rest

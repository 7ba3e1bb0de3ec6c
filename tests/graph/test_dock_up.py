"""``dock up``: the four components as real processes, one bag, one Ctrl-C stops all.

Checked independently: the nodes are seen in the graph by a separate rclpy node, the
controller's commands and the sim's sensors land in the bag (read with the mcap reader),
and after one SIGINT to the process group every component has exited with code 0.

On a loaded machine the recorder subscribes to sim_node's dozen topics over seconds
(each new type's import and subscription; sim_node's own start-up competes for the
CPU), so the moment of running starts once the recorder said it subscribed to the
topics checked in the bag, not when sim_node is ready. A node still tearing down when
``dock up`` repeats the SIGINT after its grace must still exit 0.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from mcap.reader import make_reader

NODES = {"/sim_node", "/controller_node", "/optimizer_node", "/dock_recorder"}
#: Topics that must be in the bag: a sensor, the controller's command, the ground truth.
CHECKED = ("/dock/encoders/gyro_x", "/dock/damper_command", "/joint_states")


def _graph_nodes(timeout: float, wanted: set[str], topics: tuple[str, ...]) -> set[str]:
    """Node names once ``wanted`` are all there and every topic has a publisher."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("_test_dock_up_probe", context=context)
    try:
        deadline = time.monotonic() + timeout
        while True:
            names = {ns.rstrip("/") + "/" + n for n, ns in node.get_node_names_and_namespaces()}
            published = all(node.count_publishers(t) > 0 for t in topics)
            if (wanted <= names and published) or time.monotonic() > deadline:
                return names
            time.sleep(0.1)
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_dock_up_starts_all_records_and_stops_on_ctrl_c(spawn: Any, tmp_path: Path) -> None:
    bag = tmp_path / "up"
    up = spawn([sys.executable, "-m", "dock_tools.cli", "up", "-o", str(bag)])
    up.wait_for_output(r"running; Ctrl-C stops everything", timeout=30)
    assert f"recording to {bag}" in up.stdout()
    assert "sim_node.yaml" in up.stdout() and "controller_node.yaml" in up.stdout()
    seen = _graph_nodes(120.0, NODES, ("/dock/encoders/gyro_x", "/dock/damper_command"))
    assert NODES <= seen, (seen, up.describe())
    # every node has said it is ready (their logs come through dock up's stderr)
    up.wait_for_output(r"sim_node ready", timeout=120, stream="stderr")
    up.wait_for_output(r"ready: /?optimize_stiffness", timeout=120, stream="stderr")
    for topic in CHECKED:
        up.wait_for_output(rf"subscribed to {topic} ", timeout=120, stream="stderr")
    time.sleep(2.0)  # a moment of running, every checked topic subscribed
    assert up.stop() == 0, up.describe()
    out = up.stdout()
    for name in ("recorder_node", "sim_node", "controller_node", "optimizer_node"):
        assert f"dock up: {name} stopped (exit code 0)" in out, up.describe()
    (mcap_file,) = sorted(bag.glob("*.mcap"))
    counts: dict[str, int] = {}
    with mcap_file.open("rb") as stream:
        for _schema, channel, _message in make_reader(stream, validate_crcs=True).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    for topic in CHECKED:
        assert counts.get(topic, 0) > 0, counts


def test_dock_up_bad_input_is_one_line(tmp_path: Path) -> None:
    for argv, needle in (
        (["--sim-params", str(tmp_path / "missing.yaml")], "missing.yaml"),
        (["--namespace", "bad ns"], "--namespace"),
        (["--no-sim", "--no-controller", "--no-optimizer", "--no-record"], "nothing to start"),
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "dock_tools.cli", "up", *argv],
            capture_output=True,
            text=True,
            timeout=60,
            stdin=subprocess.DEVNULL,
        )
        assert proc.returncode == 2, proc
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr

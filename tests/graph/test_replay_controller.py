"""Replaying a recorded closed-loop run into a fresh controller_node reproduces its commands.

1. sim_node + controller_node (use_sim_time) + the recorder: the Section 5.1 collision.
2. A new controller_node (use_sim_time) hears only the replayed sensor topics, the
   damper state and the recorded /clock, and its DamperCommands are compared with the
   ones recorded in step 1, stamp by stamp.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from dock_bag.reader import BagReader
from dock_common import topics
from dock_common.proc import node_command
from dock_msgs.msg import DamperCommand
from dock_msgs.srv import StartScenario

PY = sys.executable
SENSORS = [
    *topics.ENCODERS,
    topics.SLIDE_DISPLACEMENT,
    topics.BASE_ODOM,
    topics.DAMPER_STATE,
    topics.CLOCK,
]


def _stamp(msg: Any) -> float:
    return round(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, 6)


def _spin_until(node: Any, cond: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        rclpy.spin_once(node, timeout_sec=0.05)


def test_replayed_run_reproduces_the_controller_commands(spawn, tmp_path):
    bag = tmp_path / "closed_loop"
    controller = node_command(
        "dock_controller.controller_node", "use_sim_time:=true", "mode:=lyapunov", python=PY
    )
    rclpy.init()
    node = rclpy.create_node("replay_probe")
    try:
        commands: list[DamperCommand] = []
        clock = [0.0]
        node.create_subscription(DamperCommand, topics.DAMPER_COMMAND, commands.append, 1000)
        node.create_subscription(
            Clock,
            topics.CLOCK,
            lambda m: clock.__setitem__(0, m.clock.sec + 1e-9 * m.clock.nanosec),
            100,
        )
        sim = spawn(node_command("dock_sim.sim_node", "real_time_factor:=1.0", python=PY))
        ctl = spawn(controller)
        rec = spawn([PY, "-m", "dock_tools.cli", "record", "-o", str(bag)])
        client = node.create_client(StartScenario, topics.START_SCENARIO)
        _spin_until(node, lambda: client.service_is_ready(), 60.0, "sim_node")
        _spin_until(node, lambda: len(commands) > 5, 30.0, "controller commands")
        _spin_until(
            node,
            lambda: node.count_subscribers(topics.ENCODER_GYRO_X) >= 2,
            30.0,
            "the recorder and the controller",
        )
        time.sleep(1.5)
        future = client.call_async(StartScenario.Request(scenario="pulse_6d", reset=True))
        rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
        start = future.result().start_time
        _spin_until(node, lambda: clock[0] > start + 3.0, 60.0, "3 s of simulated time")
        for proc in (sim, ctl):
            proc.stop()
        time.sleep(1.0)
        os.killpg(rec.pid, signal.SIGINT)
        assert rec.popen.wait(timeout=20) == 0, rec.stderr()

        recorded = {}
        for m in BagReader(bag).messages([topics.absolute(topics.DAMPER_COMMAND)]):
            msg = deserialize_message(m.data, DamperCommand)
            recorded[_stamp(msg)] = msg
        window = [t for t in recorded if start - 0.5 <= t <= start + 2.5]
        assert len(window) > 100, len(window)

        # the replay: a fresh controller, the recorded sensors and /clock
        commands.clear()
        ctl2 = spawn(controller)
        _spin_until(
            node,
            lambda: node.count_publishers(topics.DAMPER_COMMAND) >= 1,
            30.0,
            "the second controller",
        )
        play = spawn(
            [
                PY,
                "-m",
                "dock_tools.cli",
                "replay",
                str(bag),
                "--wait",
                "20",
                "--topics",
                *(topics.absolute(t) for t in SENSORS),
            ]
        )
        end = time.monotonic() + 90.0
        while play.poll() is None and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.02)
        assert play.poll() == 0, play.stderr()
        ctl2.stop()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()

    replayed = {_stamp(m): m for m in commands}
    common = [t for t in window if t in replayed]
    assert len(common) > 0.8 * len(window), (len(common), len(window))
    same = [
        np.allclose(recorded[t].damping, replayed[t].damping, rtol=1e-6, atol=1e-9)
        and list(recorded[t].lock) == list(replayed[t].lock)
        for t in common
    ]
    print(
        f"{np.mean(same):.2%} of {len(common)} recorded commands reproduced "
        f"({len(window)} in the window)"
    )
    # the rest differ where a sensor message and the timer tick swap order in the replay
    assert np.mean(same) > 0.8, f"{np.mean(same):.2%} of {len(common)} commands reproduced"
    # the collision really drove the controller away from its idle command
    assert len({tuple(np.round(recorded[t].damping, 9)) for t in common}) > 2

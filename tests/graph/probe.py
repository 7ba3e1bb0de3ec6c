"""The test side of every graph test: :class:`Probe` (the ``probe`` fixture, conftest.py).

A Probe is an rclpy node in a context of its own, spun by hand while a test waits for
something (so a test never sleeps blindly), that subscribes, calls services and sets
other nodes' parameters. A test module that needs more (publishers, clients of its own)
overrides the ``probe`` fixture by requesting it and adding to it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import QoSProfile, ReliabilityPolicy

from dock_common import topics
from dock_common.stamps import seconds
from dock_msgs.srv import StartScenario


def rosbag2_testdata() -> Path:
    """shared/testdata/rosbag2: $DOCK_SHARED, else shared/ beside the checkout (as in CI)."""
    candidates = [Path(os.environ["DOCK_SHARED"])] if os.environ.get("DOCK_SHARED") else []
    candidates += [Path(__file__).resolve().parents[3] / "shared"]
    for shared in candidates:
        if (shared / "testdata" / "rosbag2").is_dir():
            return shared / "testdata" / "rosbag2"
    raise RuntimeError(f"shared/testdata/rosbag2 not found in any of {candidates}")


def dock_report(bag: Path) -> dict[str, Any]:
    """``dock report BAG --no-animation`` in a child process (it must succeed); the
    summary.json it wrote. The callers judge the summary only; animation.gif, the slowest
    output, is judged by test_viz_animation and test_report's full report."""
    proc = subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "report", str(bag), "--no-animation"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads((bag / "report" / "summary.json").read_text())


def wrench_values(msg: Any) -> list[float]:
    """Force x, y, z then torque x, y, z of a geometry_msgs/WrenchStamped."""
    f, m = msg.wrench.force, msg.wrench.torque
    return [f.x, f.y, f.z, m.x, m.y, m.z]


#: Deep enough that a test reading after the fact loses nothing.
QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
#: Shortest time spin_until spins between two checks of its condition [s].
SPIN_SLICE_S = 0.01


class Probe:
    """A test-side node in its own context, spun by hand while waiting."""

    def __init__(self, name: str = "dock_test_probe") -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, context=self.ctx, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.msgs: dict[str, list[Any]] = {}
        #: the node whose parameters set_parameter/get_parameters address by default
        self.target_node = "/sim_node"
        #: extra text for a timeout message (e.g. the last state seen)
        self.describe_state: Callable[[], str] | None = None
        self._clients: dict[str, Any] = {}
        self._subs: list[Any] = []

    # ---------------------------------------------------------------- topics
    def listen(self, msg_type: type, topic: str, qos: QoSProfile | int = QOS) -> list[Any]:
        """A fresh list of what arrives on ``topic`` from now on (also in ``msgs``)."""
        self.msgs[topic] = received = []
        self._subs.append(self.node.create_subscription(msg_type, topic, received.append, qos))
        return received

    def drop_subscriptions(self) -> None:
        """Stop every subscription made by listen()."""
        for sub in self._subs:
            self.node.destroy_subscription(sub)
        self._subs = []

    # ---------------------------------------------------------------- waiting
    def spin_until(self, cond: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``cond()``; fails after ``timeout`` s naming ``what``.

        ``cond`` is checked between slices of spinning, not after every callback: a slice
        runs every callback that is ready for at least 10 ms and twice as long as the last
        check took. A check that grows with what was received (a test comparing every
        message so far) then cannot starve the subscriptions: with one callback per check,
        a probe taking 200 messages/s behind a 20 ms check falls behind by 150 a second
        until its KEEP_LAST history overwrites what it had not taken yet (a loaded machine
        makes every check slower).
        """
        deadline = time.monotonic() + timeout
        while True:
            t_check = time.monotonic()
            if cond():
                return
            now = time.monotonic()
            if now > deadline:
                extra = f"; {self.describe_state()}" if self.describe_state else ""
                raise AssertionError(f"timed out after {timeout} s waiting for {what}{extra}")
            slice_end = now + max(SPIN_SLICE_S, 2.0 * (now - t_check))
            # Always the same timeout: rclpy's executor keeps the ready list of one wait
            # across spin_once calls only while their arguments stay the same; a new
            # timeout each call starts a new wait that yields the subscriptions first
            # again, and a service response behind a stream of messages never comes.
            while time.monotonic() < slice_end:
                self.executor.spin_once(timeout_sec=SPIN_SLICE_S)

    def wait_sim_time(self, clock: list[Any], t: float, timeout: float) -> None:
        """Spin until the last /clock message (in ``clock``) reaches t [s]."""

        def reached() -> bool:
            return bool(clock) and seconds(clock[-1].clock) >= t

        self.spin_until(reached, timeout, f"simulated time {t:.2f} s")

    # ---------------------------------------------------------------- services
    def client(self, srv_type: type, name: str) -> Any:
        """One client per service name."""
        if name not in self._clients:
            self._clients[name] = self.node.create_client(srv_type, name)
        return self._clients[name]

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 10.0) -> Any:
        """Call a service and wait for the response (20 s for the service to appear)."""
        client = self.client(srv_type, name)
        assert client.wait_for_service(timeout_sec=20.0), f"{name} not available"
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"a response from {name}")
        return future.result()

    def scenario(self, timeout: float = 30.0, **fields: Any) -> StartScenario.Response:
        """sim_node's StartScenario with the given request fields."""
        request = StartScenario.Request(**fields)
        return self.call(StartScenario, topics.START_SCENARIO, request, timeout)

    def set_parameter(self, name: str, value: Any, node: str | None = None) -> SetParametersResult:
        """Set one parameter of ``node`` (default ``target_node``); the node's answer."""
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        service = f"{node or self.target_node}/set_parameters"
        return self.call(SetParameters, service, req).results[0]

    def get_parameters(
        self, names: list[str], node: str | None = None, timeout: float = 10.0
    ) -> dict[str, Any]:
        """Name → value of parameters of ``node`` (default ``target_node``)."""
        req = GetParameters.Request(names=names)
        service = f"{node or self.target_node}/get_parameters"
        resp = self.call(GetParameters, service, req, timeout)
        return {n: parameter_value_to_python(v) for n, v in zip(names, resp.values, strict=True)}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

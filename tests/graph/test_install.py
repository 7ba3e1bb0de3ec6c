"""The installation works: dock_msgs is generated and usable with real rclpy and Fast DDS.

1. Every dock_msgs message and service exists with exactly the documented fields.
2. EncoderReading messages published by a child process (run by dock_common.node.main) arrive
   in this process.
3. A StartScenario service served by a child process answers a client here.
4. The ament_python packages are laid out as `ros2 run` expects.
"""

from __future__ import annotations

import math
import os
import textwrap
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

DISCOVERY_TIMEOUT_S = 15.0

F64_SEQ = "sequence<double>"
EXPECTED_MESSAGES = {
    "EncoderReading": {
        "header": "std_msgs/Header",
        "joint_name": "string",
        "counts": "int64",
        "counts_per_revolution": "uint32",
        "angle": "double",
    },
    "LinearDisplacement": {
        "header": "std_msgs/Header",
        "joint_name": "string",
        "counts": "int64",
        "resolution": "double",
        "displacement": "double",
    },
    "DamperCommand": {
        "header": "std_msgs/Header",
        "damping": F64_SEQ,
        "lock": "sequence<boolean>",
        "sensor_stamp": "builtin_interfaces/Time",
    },
    "DamperState": {
        "header": "std_msgs/Header",
        "joint_names": "sequence<string>",
        "commanded_damping": F64_SEQ,
        "damping": F64_SEQ,
        "coil_current": F64_SEQ,
        "effort": F64_SEQ,
        "lock_state": "sequence<uint8>",
        "lock_effort": F64_SEQ,
        "dissipated_energy": "double",
        "lock_energy": "double",
    },
    "OptimizationProgress": {
        "header": "std_msgs/Header",
        "iteration": "uint32",
        "max_iterations": "uint32",
        "simulations": "uint32",
        "best_fitness": "double",
        "best_stiffness": F64_SEQ,
        "feasible_fraction": "double",
    },
    "ScenarioEvent": {
        "header": "std_msgs/Header",
        "scenario": "string",
        "force": "geometry_msgs/Vector3",
        "torque": "geometry_msgs/Vector3",
        "start_time": "double",
        "duration": "double",
    },
}
EXPECTED_SERVICES = {
    "StartScenario": (
        {
            "scenario": "string",
            "axis": "string",
            "mode": "string",
            "magnitude": "double",
            "force": "geometry_msgs/Vector3",
            "torque": "geometry_msgs/Vector3",
            "duration": "double",
            "start": "double",
            "file": "string",
            "reset": "boolean",
        },
        {"success": "boolean", "message": "string", "start_time": "double"},
    ),
    "OptimizeStiffness": (
        {
            "swarm_size": "uint32",
            "max_iterations": "uint32",
            "horizon": "double",
            "lower_bound": F64_SEQ,
            "upper_bound": F64_SEQ,
            "weights": F64_SEQ,
            "c1": "double",
            "c2": "double",
            "inertia_min": "double",
            "inertia_max": "double",
            "seed": "uint32",
            "run_all_iterations": "boolean",
            "damping": F64_SEQ,
            "force": F64_SEQ,
            "torque": F64_SEQ,
            "pulse": "double",
            "apply_to_sim": "boolean",
            "mechanism_file": "string",
        },
        {
            "success": "boolean",
            "message": "string",
            "stiffness": F64_SEQ,
            "fitness": "double",
            "peaks": F64_SEQ,
            "iterations": "uint32",
            "simulations": "uint32",
            "criterion_met": "boolean",
            "wall_time": "double",
        },
    ),
}


@pytest.mark.parametrize("name", sorted(EXPECTED_MESSAGES))
def test_message_fields(name: str) -> None:
    import dock_msgs.msg

    cls = getattr(dock_msgs.msg, name)
    assert cls.get_fields_and_field_types() == EXPECTED_MESSAGES[name]
    cls()  # constructible with defaults


def test_damper_state_lock_constants() -> None:
    from dock_msgs.msg import DamperState

    assert (
        DamperState.LOCK_RELEASED,
        DamperState.LOCK_ENGAGING,
        DamperState.LOCK_ENGAGED,
        DamperState.LOCK_SLIPPING,
    ) == (0, 1, 2, 3)


@pytest.mark.parametrize("name", sorted(EXPECTED_SERVICES))
def test_service_fields(name: str) -> None:
    import dock_msgs.srv

    srv = getattr(dock_msgs.srv, name)
    request_fields, response_fields = EXPECTED_SERVICES[name]
    assert srv.Request.get_fields_and_field_types() == request_fields
    assert srv.Response.get_fields_and_field_types() == response_fields


@pytest.fixture
def ros_node():
    """A node of this test process in its own rclpy context, with an executor."""
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("dock_test_install", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def spin_until(executor: SingleThreadedExecutor, done, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not done():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        executor.spin_once(timeout_sec=0.05)


def write_child(tmp_path: Path, name: str, body: str) -> Path:
    script = tmp_path / name
    script.write_text(textwrap.dedent(body))
    return script


ENCODER_PUBLISHER = """
    import math
    import os
    import sys

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from dock_common.node import main
    from dock_msgs.msg import EncoderReading

    CPR = 4096


    def make_node():
        node = rclpy.create_node("dock_test_encoder_publisher")
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(EncoderReading, "/dock_test/encoder", qos)
        state = {"i": 0}

        def tick():
            i = state["i"]
            msg = EncoderReading()
            msg.header.stamp.sec = i
            msg.header.stamp.nanosec = 500
            msg.header.frame_id = "gyro_frame_3"
            msg.joint_name = "gyro_y"
            msg.counts = i - 7
            msg.counts_per_revolution = CPR
            msg.angle = msg.counts * 2.0 * math.pi / CPR
            pub.publish(msg)
            state["i"] = i + 1

        node.create_timer(0.05, tick)
        print("READY domain=%s" % os.environ.get("ROS_DOMAIN_ID"), flush=True)
        return node


    if __name__ == "__main__":
        sys.exit(main(make_node, name="encoder_publisher"))
"""


def test_encoder_reading_crosses_processes(tmp_path, spawn, python_exe, ros_node) -> None:
    node, executor = ros_node
    from dock_msgs.msg import EncoderReading

    received: list[EncoderReading] = []
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(EncoderReading, "/dock_test/encoder", received.append, qos)

    child = spawn([python_exe, str(write_child(tmp_path, "encoder_pub.py", ENCODER_PUBLISHER))])
    ready = child.wait_for_output(r"READY domain=\d+", timeout=DISCOVERY_TIMEOUT_S)
    assert f"domain={os.environ['ROS_DOMAIN_ID']}" in ready  # the child inherited our domain

    spin_until(executor, lambda: len(received) >= 5, DISCOVERY_TIMEOUT_S, "5 EncoderReading")
    for msg in received:
        i = msg.header.stamp.sec
        assert msg.header.stamp.nanosec == 500
        assert msg.header.frame_id == "gyro_frame_3"
        assert msg.joint_name == "gyro_y"
        assert msg.counts == i - 7
        assert msg.counts_per_revolution == 4096
        assert msg.angle == pytest.approx((i - 7) * 2.0 * math.pi / 4096, abs=1e-12)
    stamps = [m.header.stamp.sec for m in received]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)

    # The spawn helper's SIGINT reaches the child, which shuts down cleanly.
    assert child.stop() == 0, child.describe()


SCENARIO_SERVER = """
    import sys

    import rclpy

    from dock_common.node import main
    from dock_msgs.srv import StartScenario


    def handle(request, response):
        response.success = request.scenario == "unidirectional" and request.reset
        response.message = "%s/%s/%g/%g/%g/%g" % (
            request.scenario, request.axis, request.magnitude,
            request.force.x, request.torque.z, request.duration,
        )
        response.start_time = 1.25
        return response


    def make_node():
        node = rclpy.create_node("dock_test_scenario_server")
        node.create_service(StartScenario, "/dock_test/start_scenario", handle)
        print("READY", flush=True)
        return node


    if __name__ == "__main__":
        sys.exit(main(make_node, name="scenario_server"))
"""


def test_start_scenario_service_crosses_processes(tmp_path, spawn, python_exe, ros_node) -> None:
    node, executor = ros_node
    from dock_msgs.srv import StartScenario

    child = spawn([python_exe, str(write_child(tmp_path, "scenario_srv.py", SCENARIO_SERVER))])
    child.wait_for_output("READY", timeout=DISCOVERY_TIMEOUT_S)

    client = node.create_client(StartScenario, "/dock_test/start_scenario")
    spin_until(executor, client.service_is_ready, DISCOVERY_TIMEOUT_S, "the StartScenario service")

    request = StartScenario.Request()
    request.scenario = "unidirectional"
    request.axis = "fy"
    request.magnitude = 100.0
    request.force.x = 3.5
    request.torque.z = -2.0
    request.duration = 0.01
    request.reset = True
    future = client.call_async(request)
    spin_until(executor, future.done, DISCOVERY_TIMEOUT_S, "the StartScenario response")

    response = future.result()
    assert response.success
    assert response.message == "unidirectional/fy/100/3.5/-2/0.01"
    assert response.start_time == 1.25


@pytest.mark.parametrize(
    ("package", "executables"),
    [
        ("dock_common", []),
        ("dock_bag", ["recorder_node", "player_node"]),
        ("dock_ros2cli", []),
        ("dock_sim", ["sim_node"]),
        ("dock_controller", ["controller_node", "optimizer_node"]),
        ("dock_tools", ["dock"]),
        ("dock_foxglove", ["foxglove_bridge"]),
    ],
)
def test_python_packages_laid_out_for_ros2_run(package: str, executables: list[str]) -> None:
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    share = Path(get_package_share_directory(package))
    assert (share / "package.xml").is_file()
    prefix = Path(get_package_prefix(package))
    for exe in executables:
        path = prefix / "lib" / package / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert Path(get_package_share_directory("dock_msgs"), "msg", "EncoderReading.msg").is_file()


STUBBORN = """
    import signal
    import subprocess
    import sys
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    print("CHILD", child.pid, flush=True)
    time.sleep(600)
"""


def test_spawn_stops_the_whole_process_group(tmp_path, spawn, python_exe) -> None:
    proc = spawn([python_exe, str(write_child(tmp_path, "stubborn.py", STUBBORN))])
    grandchild = int(proc.wait_for_output(r"CHILD \d+").split()[1])
    proc.stop(grace=0.5)  # SIGINT is ignored: SIGKILL to the group must follow
    assert proc.poll() is not None
    deadline = time.monotonic() + 5.0
    while Path(f"/proc/{grandchild}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)  # the grandchild is reparented and reaped by init
    stat = Path(f"/proc/{grandchild}/stat")
    assert not stat.exists() or stat.read_text().split()[2] == "Z", "grandchild survived"

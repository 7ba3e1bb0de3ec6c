"""sim_node's StartScenario serves every scenario of the registry (real rclpy, Fast DDS).

One sim_node process; for each registered scenario a request with reset, then the
wrench on ``/dock/load`` in the ticks after the reported start is compared with the
load written by hand for that request (the mean over each 10 ms tick of a load whose
bounds fall on tick boundaries is the load itself); the docking answers with its
ScenarioEvent. A field the scenario does not use is refused, naming it, and the node
keeps serving.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import Vector3, WrenchStamped
from probe import Probe, wrench_values
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from dock_common import topics
from dock_common.stamps import seconds
from dock_msgs.msg import ScenarioEvent
from dock_sim.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / "ros2_ws/src/dock_sim/config/sim_node.yaml"
RATE = 100.0
QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

#: request fields and the expected wrench per tick after the start: {tick k: (6,)}
#: (ticks 1, 2, ... after the reported start; every other tick of the window is zero)
CASES: dict[str, tuple[dict[str, Any], dict[int, list[float]]]] = {
    "pulse_6d": ({"magnitude": 50.0}, {1: [50.0] * 6}),
    "custom": (
        {"force": Vector3(x=60.0, y=-120.0, z=80.0), "torque": Vector3(x=-90.0, y=40.0, z=110.0)},
        {1: [60.0, -120.0, 80.0, -90.0, 40.0, 110.0]},
    ),
    "unidirectional": (
        {"axis": "my", "duration": 0.02, "start": 0.03},
        {4: [0, 0, 0, 0, 100.0, 0], 5: [0, 0, 0, 0, 100.0, 0]},
    ),
    # constant 70 N along X for 0.02 s, 0.01 s after the start
    "wrench_csv": ({"start": 0.01}, {2: [70.0, 0, 0, 0, 0, 0], 3: [70.0, 0, 0, 0, 0, 0]}),
    "docking": ({"mode": "damping1"}, {}),
}


def test_every_scenario_is_a_case() -> None:
    assert set(CASES) == set(SCENARIOS)


@pytest.mark.parametrize("name", SCENARIOS)
def test_start_scenario_serves_every_registered_scenario(
    name: str, spawn: Any, python_exe: str, probe: Probe, tmp_path: Path
) -> None:
    node = spawn(
        [
            python_exe,
            "-m",
            "dock_sim.sim_node",
            "--ros-args",
            "--params-file",
            str(PARAMS_FILE),
            "-p",
            "real_time_factor:=5.0",
        ]
    )
    clock = probe.listen(Clock, topics.CLOCK)
    load = probe.listen(WrenchStamped, topics.LOAD, QOS)
    events = probe.listen(ScenarioEvent, topics.SCENARIO_EVENT, LATCHED)
    probe.spin_until(lambda: bool(clock) and bool(load), 30.0, "sim_node's /clock and load")

    fields, expected = CASES[name]
    fields = dict(fields)
    if name == "wrench_csv":
        csv = tmp_path / "w.csv"
        csv.write_text("t,Fx,Fy,Fz,Mx,My,Mz\n0,70,0,0,0,0,0\n0.02,70,0,0,0,0,0\n")
        fields["file"] = str(csv)
    # a field the scenario does not use is refused, naming it (axis: unidirectional's;
    # file: wrench_csv's)
    unused = {"file": "w.csv"} if name == "unidirectional" else {"axis": "fz"}
    refused = probe.scenario(scenario=name, reset=True, **fields, **unused)
    assert not refused.success, refused.message
    assert refused.message.startswith(f"{next(iter(unused))}: not used by scenario '{name}'")
    resp = probe.scenario(scenario=name, reset=True, **fields)
    assert resp.success, resp.message
    start = resp.start_time
    probe.wait_sim_time(clock, start + 0.2, timeout=30.0)
    probe.spin_until(lambda: any(e.scenario == name for e in events), 5.0, "the ScenarioEvent")
    if name == "docking":
        assert "damping1" in resp.message
        assert node.stop() == 0
        return
    # the reported start is when the load begins: the request's tick plus its start
    tick0 = round((start - fields.get("start", 0.0)) * RATE)
    got = {
        round(seconds(m) * RATE) - tick0: wrench_values(m)
        for m in load
        if tick0 < round(seconds(m) * RATE) <= tick0 + 15
    }
    assert len(got) >= 14, f"only {len(got)} load messages in the window"
    for k, w in got.items():
        np.testing.assert_allclose(
            w, expected.get(k, [0.0] * 6), rtol=1e-9, atol=1e-9, err_msg=f"tick {k}"
        )
    assert node.poll() is None
    assert node.stop() == 0
    assert "Traceback" not in node.stderr()

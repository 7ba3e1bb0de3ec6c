"""Every registered scenario through the lock-step node pair and the offline closed loop,
with the same metrics from both (real processes, real rclpy and Fast DDS).

For each scenario of ``dock_sim.scenarios.SCENARIOS``: ``dock evaluate --scenario ...``
(sim_node and controller_node in lock-step over DDS, the run recorded to a bag and the
metrics read back from it) and ``dock simulate --scenario ... --controller ...`` (the
fused offline loop, no ROS) are run as a user runs them, in controller mode lyapunov.
The two paths share nothing but the plant and controller kernels: one reads what the
nodes published from an MCAP file, the other the rollout's arrays. Every metric both
report must agree:

- exactly (to the last bit), except
- the docking's ``peak_contact_force``, to 1e-12: sim_node takes the tick's contact
  force as −(m·v₁ − m·v₀)/dt (dock_sim.tick_wrench.contact_wrench, through the target's
  momenta), the rollout as −m·(v₁ − v₀)/dt; the two roundings differ in the last bits.

The open-loop path of every scenario is tests/unit/test_simulate_scenarios.py's and the
StartScenario service's tests/graph/test_sim_node_scenarios.py's.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from dock_sim.scenarios import SCENARIOS

ROOT = Path(__file__).resolve().parents[2]
MODE = "lyapunov"
#: keys one path reports and the other cannot: the node pair's wall clock, bag and
#: lock-step timeouts; the offline run's settings echo, integrator status and the peaks
#: tracked inside its steps (a bag holds the 10 ms samples only)
ONE_PATH_ONLY = {
    "achieved_real_time_factor",
    "bag",
    "lockstep_timeouts",
    "wall_s",
    "scenario",
    "noise_seed",
    "encoder_noise_std",
    "displacement_noise_std",
    "integrator_status",
    "integrator_peaks",
    "contact",
}


def _csv(tmp_path: Path) -> Path:
    csv = tmp_path / "w.csv"
    csv.write_text("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.005,150,0,0,0,0,80\n0.01,0,0,0,0,0,0\n")
    return csv


def _cases(name: str, tmp_path: Path) -> tuple[str, list[str], float]:
    """(dock evaluate's scenario word, dock simulate's options, duration [s])."""
    if name == "unidirectional":
        return "unidirectional:mz", ["--scenario", "unidirectional", "--axis", "mz"], 0.5
    if name == "wrench_csv":
        csv = str(_csv(tmp_path))
        return f"wrench_csv:{csv}", ["--scenario", "wrench_csv", "--file", csv], 0.5
    if name == "docking":  # the collision comes 0.3 s after the start
        return "docking", ["--scenario", "docking"], 1.0
    return name, ["--scenario", name], 0.5


DOCK = [sys.executable, "-m", "dock_tools.cli"]


def _simulate(*args: str) -> dict[str, Any]:
    """``dock simulate ...``: its JSON line (no ROS: a plain subprocess)."""
    res = subprocess.run(
        [*DOCK, "simulate", *args], capture_output=True, text=True, timeout=300, cwd=ROOT
    )
    assert res.returncode == 0, (args, res.stderr[-2000:])
    assert "Traceback" not in res.stderr, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def _same(key: str, node: Any, offline: Any) -> bool:
    if key == "peak_contact_force" and node is not None and offline is not None:
        return math.isclose(node, offline, rel_tol=1e-12)
    return node == offline


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_scenario_gives_the_same_metrics_through_the_nodes_and_offline(
    name: str, tmp_path: Path, spawn: Any
) -> None:
    word, options, duration = _cases(name, tmp_path)
    out = tmp_path / "evaluate"
    # the run's ROS domain (tests/conftest.py); its own process group, stopped at teardown
    evaluate = spawn(
        [*DOCK, "evaluate", "--scenario", word, "--modes", MODE]
        + ["--duration", str(duration), "--output", str(out)],
        cwd=ROOT,
    )
    assert evaluate.popen.wait(timeout=300) == 0, evaluate.describe()
    assert "Traceback" not in evaluate.stderr(), evaluate.stderr()
    node = json.loads((out / "evaluation.json").read_text())["runs"][MODE]
    offline = _simulate(*options, "--controller", MODE, "--duration", str(duration))
    assert offline["scenario"] == name

    common = (set(node) & set(offline)) - ONE_PATH_ONLY
    assert (set(node) | set(offline)) - ONE_PATH_ONLY == common, "a metric one path lacks"
    assert {"peaks", "settling_s", "energy_total_j", "phases", "base_peak_rate"} <= common
    differ = {k: (node[k], offline[k]) for k in sorted(common) if not _same(k, node[k], offline[k])}
    assert not differ, differ
    # the run did something: a joint moved and the controller left STANDBY
    assert max(node["peaks"]) > 1e-4, node["peaks"]
    assert [p for _, p in node["phases"]][:2] == ["STANDBY", "BUFFERING"], node["phases"]

"""Issue 23's "done when", with the commands as a user types them, on an edit of the shipped file.

The 500 kg chaser is made the way docs/mechanism.md shows (its ``sed`` line, run as written
on ``dock_paper.urdf``); then, each a real process: ``dock simulate`` (pulse and docking),
``dock campaign`` with a ``mechanism:`` key, ``ros2 run dock_sim sim_node --ros-args -p
mechanism_file:=...``, ``ros2 service call /optimize_stiffness`` through the suite's
``ros2`` (dock_ros2cli) and ``dock up --mechanism``. The shipped file gives today's numbers
to the last digit (the JSON of ``dock simulate`` with and without it is identical); bad
files get one line naming the element. What each run did is checked independently:
motion against dock_sim's core run in this process, parameters through ``ros2 param get``,
``/robot_description`` by a subscriber of this test.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from probe import Probe
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from dock_common import paper_tables as P
from dock_common import topics
from dock_sim.description import PAPER, default_file, read_mechanism
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import IntegratorOptions, simulate

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "mechanism.md"
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)
BAD_ELEMENT = '<joint name="gyro_y"> <axis> xyz'


def _doc_sed_command() -> str:
    """The first command of the docs' 500 kg example block (the sed edit), joined."""
    text = DOC.read_text(encoding="utf-8")
    block = text.split("### Example: a 500 kg chaser", 1)[1].split("```bash\n", 1)[1]
    lines = []
    for line in block.splitlines():
        lines.append(line.rstrip("\\").strip())
        if not line.endswith("\\"):
            break
    command = " ".join(lines)
    assert command.startswith("sed ") and command.endswith("> chaser_500kg.urdf"), command
    return command


@pytest.fixture
def chaser(tmp_path: Path) -> Path:
    """chaser_500kg.urdf made from the shipped file by the docs' own command."""
    (tmp_path / "ros2_ws").symlink_to(ROOT / "ros2_ws")
    subprocess.run(["bash", "-c", _doc_sed_command()], cwd=tmp_path, check=True, timeout=30)
    path = tmp_path / "chaser_500kg.urdf"
    mech = read_mechanism(path)
    # the edit took: the base and the MR maximum, nothing else
    np.testing.assert_array_equal(mech.body.mass, [500.0, 1.9, 1.7, 1.7, 8.0])
    np.testing.assert_array_equal(mech.body.inertia[0], [137.5, 137.5, 125.0])
    np.testing.assert_array_equal(mech.damping_max, [2.0, 2.0, 2.0, 50.0])
    np.testing.assert_array_equal(mech.body.inertia[1:], PAPER.body.inertia[1:])
    np.testing.assert_array_equal(mech.stiffness, PAPER.stiffness)
    return path


def _bad(tmp_path: Path) -> Path:
    path = tmp_path / "tilted.urdf"
    text = default_file().read_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', 1)
    path.write_text(text)
    return path


def _run(*argv: str, cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        list(argv),
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def _ok(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 0, f"{proc.args}\n{proc.stdout}\n{proc.stderr}"
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.stdout


def _one_line(proc: subprocess.CompletedProcess, prefix: str) -> str:
    assert proc.returncode != 0 and "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix), lines
    return lines[0]


def _json(proc: subprocess.CompletedProcess) -> dict[str, Any]:
    return json.loads(_ok(proc).strip().splitlines()[-1])


@pytest.mark.timeout(900)
def test_dock_simulate_shipped_file_same_digits_and_the_edit(chaser: Path, tmp_path: Path):
    shipped = str(default_file())
    peaks = [f"peak_{j}" for j in ("x4", "x5", "x6", "x10")]
    edited = {}
    for name, scenario in (
        ("pulse", ["--duration", "5"]),
        ("docking", ["--scenario", "docking", "--duration", "0.6"]),
    ):
        today = _json(_run("dock", "simulate", *scenario, cwd=tmp_path))
        from_file = _json(_run("dock", "simulate", *scenario, "--mechanism", shipped, cwd=tmp_path))
        assert from_file.pop("mechanism", shipped) == shipped
        assert from_file == today  # every number, to the last digit
        edited[name] = _json(
            _run("dock", "simulate", *scenario, "--mechanism", "chaser_500kg.urdf", cwd=tmp_path)
        )
        assert edited[name]["status"] == today["status"]
        assert [edited[name][p] for p in peaks] != pytest.approx(
            [today[p] for p in peaks], rel=1e-3
        )
    # the pulse on the edit is dock_sim's model of that body (this process, its own run)
    ours = simulate(
        P.STIFFNESS_TABLE6,
        P.DAMPING_TABLE3,
        None,
        5.0,
        mechanism=read_mechanism(chaser).body,
        options=IntegratorOptions(method="dopri5", rtol=1e-8, atol=1e-10),
    )
    np.testing.assert_allclose([edited["pulse"][p] for p in peaks], ours.peaks, rtol=1e-9)
    line = _one_line(
        _run("dock", "simulate", "--mechanism", str(_bad(tmp_path)), cwd=tmp_path),
        "dock simulate: error: --mechanism:",
    )
    assert BAD_ELEMENT in line


@pytest.mark.timeout(600)
def test_dock_campaign_with_a_mechanism_key(chaser: Path, tmp_path: Path):
    config = tmp_path / "pulse_500kg.yaml"
    config.write_text(
        "scenario: pulse\ncases: 2\nseed: 1\nduration_s: 3.0\nmechanism: chaser_500kg.urdf\n"
        "dispersions:\n  mode: table3\ncriteria:\n  capture_within_s: null\n"
    )
    out = tmp_path / "campaign"
    _ok(
        _run(
            "dock",
            "campaign",
            str(config),
            "--out",
            str(out),
            "--workers",
            "1",
            "--no-plots",
            "--no-progress",
            cwd=tmp_path,
        )
    )
    with (out / "cases.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    # no dispersion but the damping set: each case is the Section 5.1 pulse on the file
    ours = simulate(
        P.STIFFNESS_TABLE6,
        P.DAMPING_TABLE3,
        LoadSchedule.pulse(),
        3.0,
        mechanism=read_mechanism(chaser).body,
        options=IntegratorOptions(method="dopri5", rtol=1e-8, atol=1e-10),
    )
    names = [k for k in rows[0] if k.startswith("peak_x")]
    assert len(names) == 4, list(rows[0])
    for row in rows:
        assert row["status"] == "ok", row
        np.testing.assert_allclose([float(row[n]) for n in names], ours.peaks, rtol=1e-9)
    kept = json.loads((out / "summary.json").read_text()).get("config", {}).get("mechanism")
    assert kept in (None, str(chaser.resolve()))
    bad = tmp_path / "bad.yaml"
    bad.write_text(config.read_text().replace("chaser_500kg.urdf", "tilted.urdf"))
    _bad(tmp_path)
    line = _one_line(
        _run("dock", "campaign", str(bad), "--out", str(tmp_path / "b"), cwd=tmp_path),
        "dock campaign: error:",
    )
    assert BAD_ELEMENT in line


def _param(node: str, name: str, cwd: Path) -> str:
    out = _ok(_run("ros2", "param", "get", node, name, cwd=cwd, timeout=60))
    return out.strip()


def _response(out: str) -> dict[str, str]:
    text = out.split("response:", 1)[1]
    success = re.search(r"success=(True|False)", text)
    message = re.search(r"message='((?:[^'\\]|\\.)*)'", text)
    fitness = re.search(r"fitness=([-0-9.eE+inf]+)", text)
    assert success and message, text
    return {
        "success": success.group(1),
        "message": message.group(1),
        "fitness": fitness.group(1) if fitness else "",
    }


@pytest.mark.timeout(900)
def test_ros2_run_and_service_call_with_the_file(
    chaser: Path, tmp_path: Path, spawn: Any, probe: Probe
):
    sim = spawn(
        [
            "ros2",
            "run",
            "dock_sim",
            "sim_node",
            "--ros-args",
            "-p",
            f"mechanism_file:={chaser}",
            "-p",
            "real_time_factor:=0.0",
        ],
        cwd=tmp_path,
    )
    sim.wait_for_output(r"sim_node ready", timeout=120, stream="stderr")
    description = probe.listen(String, topics.ROBOT_DESCRIPTION, LATCHED)
    probe.spin_until(lambda: bool(description), 60.0, "sim_node's /robot_description")
    assert description[-1].data == chaser.read_text()
    assert _param("/sim_node", "mechanism_file", tmp_path) == f"String value is: {chaser}"
    # a docking run starts from the file's springs and MR range
    out = _ok(
        _run(
            "ros2",
            "service",
            "call",
            "/dock/start_scenario",
            "dock_msgs/srv/StartScenario",
            "{scenario: docking, mode: damping2}",
            cwd=tmp_path,
            timeout=60,
        )
    )
    assert "success=True" in out and "chaser_500kg.urdf's springs" in out, out

    spawn(["ros2", "run", "dock_controller", "optimizer_node"], cwd=tmp_path).wait_for_output(
        r"ready: /?optimize_stiffness", timeout=120, stream="stderr"
    )
    small = "swarm_size: 4, max_iterations: 2, horizon: 2.0, run_all_iterations: true, seed: 3"

    def call(mechanism_file: str) -> dict[str, str]:
        request = f"{{mechanism_file: '{mechanism_file}', {small}}}"
        out = _ok(
            _run(
                "ros2",
                "service",
                "call",
                "/optimize_stiffness",
                "dock_msgs/srv/OptimizeStiffness",
                request,
                cwd=tmp_path,
                timeout=600,
            )
        )
        return _response(out)

    paper, edited = call(""), call(str(chaser))
    assert paper["success"] == edited["success"] == "True", (paper, edited)
    assert float(edited["fitness"]) != float(paper["fitness"])  # same swarm, other mechanism
    # dock optimize --mechanism sends the same request to the running node: the same answer
    cli = _json(
        _run(
            "dock",
            "optimize",
            "--mechanism",
            "chaser_500kg.urdf",
            "--swarm-size",
            "4",
            "--iterations",
            "2",
            "--horizon",
            "2",
            "--run-all",
            "--seed",
            "3",
            "--json",
            "--no-start",
            cwd=tmp_path,
            timeout=600,
        )
    )
    assert cli["fitness"] == pytest.approx(float(edited["fitness"]), rel=1e-12)
    bad = call(str(_bad(tmp_path)))
    assert bad["success"] == "False" and bad["message"].startswith(
        "invalid request: mechanism_file:"
    )
    assert BAD_ELEMENT.replace('"', '\\"') in bad["message"] or BAD_ELEMENT in bad["message"], bad
    assert "\\n" not in bad["message"]


@pytest.mark.timeout(600)
def test_dock_up_runs_every_node_on_the_file(
    chaser: Path, tmp_path: Path, spawn: Any, probe: Probe
):
    up = spawn(["dock", "up", "--mechanism", "chaser_500kg.urdf", "--no-record"], cwd=tmp_path)
    up.wait_for_output(r"running; Ctrl-C stops everything", timeout=60)
    up.wait_for_output(r"sim_node ready", timeout=180, stream="stderr")
    up.wait_for_output(r"ready: /?optimize_stiffness", timeout=180, stream="stderr")
    description = probe.listen(String, topics.ROBOT_DESCRIPTION, LATCHED)
    probe.spin_until(lambda: bool(description), 60.0, "/robot_description")
    assert description[-1].data == chaser.read_text()
    full = str(chaser.resolve())
    for node in ("/sim_node", "/controller_node", "/optimizer_node"):
        assert _param(node, "mechanism_file", tmp_path) == f"String value is: {full}", node
    # controller_node's defaults follow the file: the MR maximum for swing_brake_damping
    brake = _param("/controller_node", "swing_brake_damping", tmp_path)
    assert (
        brake == "Double values are: array('d', [2.0, 2.0, 2.0, 50.0])"
        or "2.0, 2.0, 2.0, 50.0" in brake
    ), brake
    assert up.stop() == 0, up.describe()

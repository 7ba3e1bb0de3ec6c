"""``dock report`` end to end, and its agreement with ``dock evaluate``'s analysis.

The analysis modules are unit-tested on hand-made signals in tests/unit/ (test_signals,
test_episodes, test_response_times, test_summary, test_figures). Here:

- A bag written with the project's writer (known joint bumps, a rotated base with a known
  twist, two contact episodes, a clutch engaging and releasing, a docking ScenarioEvent)
  goes through ``dock report`` as a subprocess; the PNGs must be valid images and the JSON
  summary must give the known peaks, settling times, velocities, contact duration and lock
  events. The same bag through the sensor topics alone gives the same peaks.
- ``dock report`` and ``dock evaluate``'s analysis (:func:`dock_tools.evaluation.load_run`,
  :func:`~dock_sim.evaluation.evaluate_run`) on one bag give the same peaks, settling
  times and capture time, each equal to the closed-form answer the bag was made with.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from probe import dock_report

from dock_common.units import DEG, MM, displacement_to_paper


def test_analysis_imports_no_rclpy() -> None:
    code = (
        "import sys, dock_tools.report, dock_tools.analysis.summary, "
        "dock_tools.analysis.markdown, dock_tools.figures.joints, dock_tools.figures.base, "
        "dock_tools.figures.contact, dock_tools.figures.dampers, "
        "dock_tools.figures.tradeoff, dock_sim.evaluation as ev; "
        "from dock_sim.response_times import settling_time; "
        "settling_time([0, 1], [1, 0]); "
        "assert 'rclpy' not in sys.modules, 'rclpy imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


# ---------------------------------------------------------------------- end to end
RATE = 100.0
T_SCENARIO = 5.0  # simulated time of the load start; the bag starts at 4 s
T_END = 12.0
T_WALL = 1_800_000_000_000_000_000  # receive times: some wall clock [ns]
PEAKS = {"gyro_x": 55.0, "gyro_y": -12.0, "gyro_z": 95.0, "slide_z": 20.0}  # deg, mm
BUMP_AT, BUMP_WIDTH = 1.0, 0.2  # joint bumps: P exp(-((τ - 1) / 0.2)²), τ = t - 5
SETTLING = BUMP_AT + BUMP_WIDTH * math.sqrt(math.log(50.0))
V_BODY = (0.1, 0.0, 0.0)  # m/s in base_link; base turned 90° about Z → +Y inertial
W_BODY = (0.0, 0.05, 0.0)  # rad/s in base_link → −X inertial


def _joint_si(tau: float) -> dict[str, float]:
    bump = math.exp(-(((tau - BUMP_AT) / BUMP_WIDTH) ** 2)) if tau >= 0 else 0.0
    return {n: p * bump * (MM if n == "slide_z" else DEG) for n, p in PEAKS.items()}


def _load(tau: float) -> tuple[float, ...]:
    """Two contact episodes: the step ending at τ = 0.01 (Fx 100 N) and 2.00..2.19 (Fz)."""
    if abs(tau - 0.01) < 1e-9:
        return (100.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if 1.995 < tau < 2.195:
        return (0.0, 0.0, 50.0, 0.0, 0.0, 5.0)
    return (0.0,) * 6


def _joint_rate_si(tau: float) -> dict[str, float]:
    """d/dτ of :func:`_joint_si`."""
    x = _joint_si(tau)
    return {n: v * -2.0 * (tau - BUMP_AT) / BUMP_WIDTH**2 for n, v in x.items()}


def _lock_gyro_x(tau: float) -> int:
    return 0 if tau < 3.0 else 1 if tau < 3.1 else 2 if tau < 6.0 else 0


#: Lock states (Gyro-X, Gyro-Y, Gyro-Z, Slide-Z) at τ: the Gyro-X clutch engaging at 3 s and
#: releasing at 6 s; none; all four engaging at 3 s and engaged from 3.1 s on (captured).
LOCKS = {
    "gyro_x": lambda tau: [_lock_gyro_x(tau), 0, 0, 0],
    "none": lambda tau: [0, 0, 0, 0],
    "captured": lambda tau: [0 if tau < 3.0 else 1 if tau < 3.1 else 2] * 4,
}
CAPTURED_AT = 3.1


def _write_test_bag(path: Path, locks: str = "gyro_x") -> None:
    """A synthetic run: the topics of sim_node (and a controller), with known answers."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from dock_bag import BagWriter
    from dock_msgs.msg import (
        DamperCommand,
        DamperState,
        EncoderReading,
        LinearDisplacement,
        ScenarioEvent,
    )

    def stamp(t: float) -> Time:
        ns = round(t * 1e9)
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    types = {
        "/joint_states": "sensor_msgs/msg/JointState",
        "/dock/encoders/gyro_x": "dock_msgs/msg/EncoderReading",
        "/dock/encoders/gyro_y": "dock_msgs/msg/EncoderReading",
        "/dock/encoders/gyro_z": "dock_msgs/msg/EncoderReading",
        "/dock/slide_z/displacement": "dock_msgs/msg/LinearDisplacement",
        "/dock/base/odom": "nav_msgs/msg/Odometry",
        "/dock/load": "geometry_msgs/msg/WrenchStamped",
        "/dock/damper_state": "dock_msgs/msg/DamperState",
        "/dock/damper_command": "dock_msgs/msg/DamperCommand",
        "/dock/scenario": "dock_msgs/msg/ScenarioEvent",
    }
    q = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    b = [0.0114, 0.0114, 0.0114, 0.01]
    with BagWriter(path) as writer:
        ids = {topic: writer.add_topic(topic, type_name) for topic, type_name in types.items()}

        def put(topic: str, t: float, msg) -> None:
            writer.write(ids[topic], T_WALL + round(t * 1e9), serialize_message(msg))

        event = ScenarioEvent(scenario="docking", start_time=T_SCENARIO, duration=0.01)
        event.header.stamp, event.header.frame_id = stamp(T_SCENARIO), "world"
        event.force.x = 100.0
        for k in range(int(4.0 * RATE), int(T_END * RATE) + 1):
            t = k / RATE
            tau = round(t - T_SCENARIO, 9)
            x, xd = _joint_si(tau), _joint_rate_si(tau)
            if k == int(T_SCENARIO * RATE):
                put("/dock/scenario", t, event)
            order = ["slide_z", "gyro_z", "gyro_y", "gyro_x"]  # any order
            js = JointState(
                name=order, position=[x[n] for n in order], velocity=[xd[n] for n in order]
            )
            js.header.stamp = stamp(t)
            put("/joint_states", t, js)
            for name in ("gyro_x", "gyro_y", "gyro_z"):
                enc = EncoderReading(
                    joint_name=name, counts=0, counts_per_revolution=131072, angle=x[name]
                )
                enc.header.stamp = stamp(t)
                put(f"/dock/encoders/{name}", t, enc)
            disp = LinearDisplacement(joint_name="slide_z", displacement=x["slide_z"])
            disp.header.stamp = stamp(t)
            put("/dock/slide_z/displacement", t, disp)
            odom = Odometry(child_frame_id="base_link")
            odom.header.stamp, odom.header.frame_id = stamp(t), "world"
            o = odom.pose.pose.orientation
            o.w, o.x, o.y, o.z = q
            on = tau >= 0.0
            lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
            lin.x, lin.y, lin.z = (v if on else 0.0 for v in V_BODY)
            ang.x, ang.y, ang.z = (v if on else 0.0 for v in W_BODY)
            put("/dock/base/odom", t, odom)
            load = WrenchStamped()
            load.header.stamp, load.header.frame_id = stamp(t), "world"
            f, m = load.wrench.force, load.wrench.torque
            f.x, f.y, f.z, m.x, m.y, m.z = _load(tau)
            put("/dock/load", t, load)
            ds = DamperState(
                joint_names=["gyro_x", "gyro_y", "gyro_z", "slide_z"],
                commanded_damping=b,
                damping=b,
                coil_current=[0.0] * 4,
                effort=[0.0] * 4,
                lock_state=LOCKS[locks](tau),
                lock_effort=[0.0] * 4,
                dissipated_energy=0.001 * max(tau, 0),
            )
            ds.header.stamp = stamp(t)
            put("/dock/damper_state", t, ds)
            if k % 50 == 0:  # a controller at 2 Hz: engage the Gyro-X clutch at τ = 3 s
                lock = (
                    []
                    if abs(tau - 3.0) > 1e-9 and abs(tau - 6.0) > 1e-9
                    else [tau < 5.0, False, False, False]
                )
                cmd = DamperCommand(damping=b, lock=lock)
                cmd.header.stamp = stamp(t)
                put("/dock/damper_command", t, cmd)


@pytest.fixture(scope="module")
def report_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp("report") / "synthetic-run"
    _write_test_bag(bag)
    return bag


def _check_png(path: Path) -> None:
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 600, (path, img.shape)
    assert float(np.ptp(img[..., :3])) > 0.5, f"{path} is blank"


def test_dock_report_end_to_end(report_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "report", str(report_bag), "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    printed = [Path(line) for line in proc.stdout.split()]
    names = [
        "joints.png",
        "base_velocity.png",
        "contact_wrench.png",
        "dampers.png",
        "summary.md",
        "summary.json",
    ]
    assert printed == [out / n for n in names]
    for p in printed[:4]:
        _check_png(p)
    s = json.loads((out / "summary.json").read_text())
    assert s["time_base"].startswith("header") and s["time_origin_abs_s"] == T_SCENARIO
    assert s["joint_source"] == "/joint_states" and s["warnings"] == []
    for name, p in PEAKS.items():
        j = s["joints"][name]
        assert j["peak"] == pytest.approx(abs(p), rel=1e-9), name
        assert j["peak_signed"] == pytest.approx(p, rel=1e-9), name
        assert j["peak_time_s"] == pytest.approx(BUMP_AT), name
        assert j["settling_time_s"] == pytest.approx(SETTLING, abs=2e-3), name
    assert [s["joints"][n]["band"] for n in PEAKS] == [
        "between control and limited amplitude",
        "below control amplitude",
        "above limited amplitude",
        "between control and limited amplitude",
    ]
    lin, ang = s["base"]["linear_velocity_mm_s"], s["base"]["angular_velocity_deg_s"]
    assert lin["Y"]["peak"] == pytest.approx(100.0) and lin["X"]["peak"] < 1e-9
    assert lin["Y"]["final"] == pytest.approx(100.0)
    assert ang["X"]["final"] == pytest.approx(-0.05 / DEG) and ang["Y"]["peak"] < 1e-9
    c = s["contact"]
    assert c["present"] and c["episodes"] == 2
    assert c["total_duration_s"] == pytest.approx(0.21)
    assert c["first_start_s"] == pytest.approx(0.0, abs=1e-9)
    assert c["last_end_s"] == pytest.approx(2.19)
    assert c["span_s"] == pytest.approx(2.19)
    assert c["episode_list"][1]["impulse"][2] == pytest.approx(50.0 * 0.2)
    d = s["dampers"]
    assert [(e["time_s"], e["joint"], e["from"], e["to"]) for e in d["lock_events"]] == [
        (pytest.approx(3.0), "gyro_x", "released", "engaging"),
        (pytest.approx(3.1), "gyro_x", "engaging", "engaged"),
        (pytest.approx(6.0), "gyro_x", "engaged", "released"),
    ]
    assert d["command"]["lock_commands"] == 2
    assert d["state"]["damping_max"][3] == pytest.approx(0.01 / 1000.0)  # N·s/mm
    md = (out / "summary.md").read_text()
    assert "| Gyro-Z | 95.00 deg |" in md and "0.18 s with the bionic mechanism" in md


def test_report_from_sensor_topics_and_errors(report_bag: Path, tmp_path: Path) -> None:
    from dock_tools.report import ReportError, make_report

    files = make_report(
        report_bag, tmp_path / "sensors", joints_from="sensors", time_origin="start"
    )
    s = files.summary
    assert s["joint_source"].startswith("sensors (")
    assert s["time_origin"] == "first sample" and s["time_origin_abs_s"] == 4.0
    for name, p in PEAKS.items():
        assert s["joints"][name]["peak"] == pytest.approx(abs(p), rel=1e-9)
        assert s["joints"][name]["peak_time_s"] == pytest.approx(BUMP_AT + 1.0)
    assert [p.name for p in files.figures][0] == "joints.png"
    # a bag with nothing to report on
    from dock_bag import BagWriter

    empty = tmp_path / "only-clock"
    with BagWriter(empty) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(ReportError, match="none of the topics"):
        make_report(empty)
    proc = subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "report", str(tmp_path / "missing")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "no such bag" in proc.stderr


# ------------------------------------------------- dock report and dock evaluate agree
@pytest.mark.parametrize("locks", ["none", "captured"])
def test_report_and_evaluate_agree_on_one_bag(locks: str, tmp_path: Path) -> None:
    """The same bag through ``dock report`` (a subprocess) and through ``dock evaluate``'s
    analysis gives the same peaks, settling times (one definition) and capture time (one
    definition), each the closed-form answer the bag was made with."""
    from dock_sim import evaluation as ev
    from dock_tools.evaluation import load_run

    bag = tmp_path / f"run-{locks}"
    _write_test_bag(bag, locks=locks)
    report = dock_report(bag)
    # dock evaluate: the scenario start it got from /dock/start_scenario, the horizon
    # up to the end of the record
    r = ev.evaluate_run(load_run(bag, T_SCENARIO), T_END - T_SCENARIO)
    assert r["collision_time_s"] == pytest.approx(report["time_origin_abs_s"]) == T_SCENARIO
    paper = displacement_to_paper(r["peaks"])
    for j, name in enumerate(PEAKS):
        assert paper[j] == pytest.approx(report["joints"][name]["peak"], rel=1e-12), name
        assert paper[j] == pytest.approx(abs(PEAKS[name]), rel=1e-9), name
    captured = report["dampers"]["state"]["captured_s"]
    if locks == "none":
        assert not r["locked"] and r["capture_s"] is None and captured is None
        for j, name in enumerate(PEAKS):
            ts = report["joints"][name]["settling_time_s"]
            assert r["settling_s"][j] == pytest.approx(ts, abs=1e-12), name
            assert ts == pytest.approx(SETTLING, abs=2e-3), name
    else:  # locks engaged: the joints are held, dock evaluate reports "locked"
        assert r["locked"] and r["settling_s"] is None
        assert r["capture_s"] == pytest.approx(captured, abs=1e-12)
        assert captured == pytest.approx(CAPTURED_AT, abs=1e-9)
        assert "captured) at t = 3.100 s" in (bag / "report" / "summary.md").read_text()


def test_capture_time_counts_the_message_constant() -> None:
    from dock_msgs.msg import DamperState
    from dock_sim.response_times import LOCK_ENGAGED

    assert DamperState.LOCK_ENGAGED == LOCK_ENGAGED

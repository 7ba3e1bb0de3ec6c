"""``dock report``: the analysis functions on hand-made signals, and the command end to end.

- Peaks, settling times (the paper's reading: the last time |x| exceeds 2 % of its peak)
  and contact episodes are checked against signals whose answers are known in closed
  form: an exponential, an exponentially decaying sine (crossing found by root finding),
  a Gaussian bump, a pulse train with a dropped message. The odometry rotation is
  checked against scipy's rotations. None of this needs rclpy (checked too).
- End to end: a bag written with the project's writer (known joint bumps, a rotated base
  with a known twist, two contact episodes, a clutch engaging and releasing, a docking
  ScenarioEvent) goes through ``dock report`` as a subprocess; the PNGs must be valid
  images and the JSON summary must give the known peaks, settling times, velocities,
  contact duration and lock events. The same bag through the sensor topics alone gives
  the same peaks.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from dock_common.units import DEG, MM
from dock_tools.report import (
    JointSeries,
    Run,
    break_gaps,
    contact_episodes,
    contact_summary,
    find_gaps,
    lock_events,
    peak,
    quat_rotate,
    settling_time,
    summarize_joints,
)

# --------------------------------------------------------------------------- peaks


def test_peak_is_largest_magnitude_with_sign_and_time() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    x = np.array([0.0, 1.0, -3.0, 2.0, np.nan])
    p = peak(t, x)
    assert (p.value, p.time, p.signed) == (3.0, 2.0, -3.0)
    later = peak(t, x, t_from=2.5)
    assert (later.value, later.time, later.signed) == (2.0, 3.0, 2.0)
    assert peak(t, x, t_from=10.0) is None
    with pytest.raises(ValueError):
        peak(t, x[:3])


# ------------------------------------------------------------------------ settling


def test_settling_time_of_an_exponential_is_tau_ln_50() -> None:
    tau = 0.8
    t = np.arange(0.0, 10.0, 1e-3)
    ts = settling_time(t, 3.0 * np.exp(-t / tau))
    assert ts == pytest.approx(tau * math.log(50.0), abs=1e-5)
    # the fraction is a parameter: 5 % → tau ln 20
    assert settling_time(t, np.exp(-t / tau), fraction=0.05) == pytest.approx(
        tau * math.log(20.0), abs=1e-5)


def test_settling_time_of_a_decaying_sine() -> None:
    a, w = 0.5, 2.0 * math.pi  # envelope e^{-0.5 t}, 1 Hz

    def x(t):
        return np.exp(-a * t) * np.sin(w * t)

    t_peak = math.atan2(w, a) / w  # first maximum: tan(w t) = w / a
    p = float(x(t_peak))
    band = 0.02 * p
    t_env = math.log(1.0 / band) / a  # envelope e^{-a t} = band: |x| ≤ band after it
    # The true answer: the last root of |x| = band, on the last lobe that leaves the band.
    lobe = math.floor(t_env * w / math.pi)  # lobes are [k π/w, (k+1) π/w]
    hi = (lobe + 1) * math.pi / w
    t_max = (math.atan2(w, a) + lobe * math.pi) / w  # the lobe's extremum
    if abs(float(x(t_max))) <= band:  # the last lobe stays inside: use the one before
        hi -= math.pi / w
        t_max -= math.pi / w
    exact = brentq(lambda s: abs(float(x(s))) - band, t_max, hi, xtol=1e-12)
    t = np.arange(0.0, 15.0, 1e-3)
    ts = settling_time(t, x(t))
    assert ts == pytest.approx(exact, abs=1e-4)
    assert t_env - math.pi / w < ts <= t_env
    assert np.all(np.abs(x(t[t > ts + 1e-3])) <= band)
    # reading the peak from t_from on gives the same answer here (the peak is after 0)
    assert settling_time(t, x(t), t_from=0.0) == pytest.approx(exact, abs=1e-4)


def test_settling_time_edge_cases() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    assert settling_time(t, np.sin(2 * np.pi * t) + 0.5) is None  # never settles
    assert settling_time(t, np.zeros_like(t)) == 0.0  # identically at the reference
    step = np.where(t < 9.5, 1.0, 0.0)  # leaves the band 0.5 s before the end
    assert settling_time(t, step) == pytest.approx(9.5, abs=0.011)
    assert settling_time(t, step, hold=1.0) is None  # ... which is within hold of it
    assert settling_time(t, np.full_like(t, 2.0), reference=2.0) == 0.0
    assert settling_time([], []) is None
    with pytest.raises(ValueError):
        settling_time(t, step, fraction=0.0)


# ------------------------------------------------------------------------- contact


def _pulse_train() -> tuple[np.ndarray, np.ndarray]:
    """100 Hz stamps at the end of each step; 3 pulses: 5, 1 and 20 samples long."""
    t = 0.01 * np.arange(1, 1001)
    w = np.zeros((t.size, 6))
    w[99:104, 0] = 7.0  # stamps 1.00..1.04: covers 0.99..1.04 → 0.05 s
    w[299, 4] = -3.0  # stamp 3.00: covers 2.99..3.00 → 0.01 s
    w[499:519, 2] = 50.0  # stamps 5.00..5.19: covers 4.99..5.19 → 0.20 s
    w[499:519, 3] = 2.0
    return t, w


def test_contact_episodes_of_a_pulse_train() -> None:
    t, w = _pulse_train()
    eps = contact_episodes(t, w)
    assert [e.samples for e in eps] == [5, 1, 20]
    assert [e.start for e in eps] == pytest.approx([0.99, 2.99, 4.99])
    assert [e.end for e in eps] == pytest.approx([1.04, 3.00, 5.19])
    assert [e.duration for e in eps] == pytest.approx([0.05, 0.01, 0.20])
    assert eps[0].impulse[0] == pytest.approx(7.0 * 0.05)
    assert eps[1].impulse[4] == pytest.approx(-3.0 * 0.01)
    assert eps[2].peak_force == pytest.approx(50.0) and eps[2].peak_torque == 2.0
    s = contact_summary(eps)
    assert s["present"] and s["episodes"] == 3
    assert s["total_duration_s"] == pytest.approx(0.26)
    assert s["first_start_s"] == pytest.approx(0.99)
    assert s["last_end_s"] == pytest.approx(5.19)
    assert s["span_s"] == pytest.approx(4.20)


def test_contact_episodes_dropped_message_noise_and_nothing() -> None:
    t, w = _pulse_train()
    keep = np.ones(t.size, dtype=bool)
    keep[509] = False  # one message lost in the middle of the long contact
    eps = contact_episodes(t[keep], w[keep])
    assert [e.samples for e in eps] == [5, 1, 19]
    assert eps[2].duration == pytest.approx(0.20)  # the episode still spans 4.99..5.19
    # a lost message just before an episode does not stretch it
    keep[:] = True
    keep[298] = False
    assert contact_episodes(t[keep], w[keep])[1].duration == pytest.approx(0.01)
    noisy = w + 1e-12
    assert len(contact_episodes(t, noisy)) == 3  # below the threshold
    none = contact_summary(contact_episodes(t, np.zeros_like(w)))
    assert not none["present"] and none["episodes"] == 0 and none["total_duration_s"] == 0
    assert contact_episodes([], np.zeros((0, 6))) == []


# -------------------------------------------------------------- rotation, locks, gaps


def test_quat_rotate_matches_scipy_and_turns_x_into_y_about_z() -> None:
    q = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    assert quat_rotate(q, [1.0, 0.0, 0.0]) == pytest.approx([0.0, 1.0, 0.0], abs=1e-15)
    rng = np.random.default_rng(3)
    qs = rng.normal(size=(50, 4)) * 3.0  # not normalised on purpose
    vs = rng.normal(size=(50, 3))
    ref = Rotation.from_quat(qs[:, [1, 2, 3, 0]]).apply(vs)  # scipy: (x, y, z, w)
    assert quat_rotate(qs, vs) == pytest.approx(ref, abs=1e-12)


def test_lock_events_lists_every_change() -> None:
    t = np.arange(6.0)
    s = np.array([[0, 0], [1, 0], [2, 0], [2, np.nan], [2, 3], [0, 3]], dtype=float)
    ev = [(e.time, e.joint, e.before, e.after)
          for e in lock_events(t, s, ("gyro_x", "slide_z"))]
    assert ev == [(1.0, "gyro_x", "released", "engaging"),
                  (2.0, "gyro_x", "engaging", "engaged"),
                  (4.0, "slide_z", "released", "slipping"),
                  (5.0, "gyro_x", "engaged", "released")]


def test_gaps_are_found_and_broken() -> None:
    t = np.concatenate([np.arange(0, 100) * 0.01, 2.0 + np.arange(0, 100) * 0.01])
    assert find_gaps(t) == [pytest.approx((0.99, 2.0))]
    tb, yb = break_gaps(t, np.ones((t.size, 2)))
    assert tb.size == t.size + 1 and np.isnan(yb[100]).all() and np.all(np.diff(tb) > 0)
    assert find_gaps(np.arange(10.0)) == []


def test_joint_summary_against_table1() -> None:
    t = np.arange(-1.0, 5.0, 0.01)
    bump = np.exp(-(((t - 1.0) / 0.2) ** 2))
    joints = {  # gyro_x between control (50) and limited (70); gyro_z above limited
        "gyro_x": JointSeries("gyro_x", t, 60.0 * DEG * bump, "/joint_states"),
        "gyro_z": JointSeries("gyro_z", t, -95.0 * DEG * bump, "/joint_states"),
        "slide_z": JointSeries("slide_z", t, 5.0 * MM * bump, "/joint_states"),
    }
    run = Run(bag=Path("x"), time_base="", origin=0.0, origin_label="", joints=joints)
    s = summarize_joints(run)
    assert s["gyro_x"]["peak"] == pytest.approx(60.0) and s["gyro_x"]["unit"] == "deg"
    assert s["gyro_x"]["band"] == "between control and limited amplitude"
    assert s["gyro_x"]["meets_control_amplitude"] and s["gyro_x"]["within_limited_amplitude"]
    assert s["gyro_z"]["peak_signed"] == pytest.approx(-95.0)
    assert s["gyro_z"]["band"] == "above limited amplitude"
    assert s["slide_z"]["peak"] == pytest.approx(5.0) and s["slide_z"]["unit"] == "mm"
    assert s["slide_z"]["band"] == "below control amplitude"
    assert s["slide_z"]["peak_over_control"] == pytest.approx(5.0 / 17.0)
    # |x| > 2 % of the peak while |t − 1| < 0.2 √ln 50
    assert s["gyro_x"]["settling_time_s"] == pytest.approx(1.0 + 0.2 * math.sqrt(math.log(50)),
                                                           abs=2e-3)
    assert s["gyro_y"]["peak"] is None and s["gyro_y"]["source"] is None


def test_analysis_imports_no_rclpy() -> None:
    code = ("import sys, dock_tools.report as r; r.settling_time([0, 1], [1, 0]); "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'")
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


def _lock_gyro_x(tau: float) -> int:
    return 0 if tau < 3.0 else 1 if tau < 3.1 else 2 if tau < 6.0 else 0


def _write_test_bag(path: Path) -> None:
    """A synthetic run: the topics of sim_node (and a controller), with known answers."""
    from builtin_interfaces.msg import Time
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from dock_msgs.msg import (
        DamperCommand,
        DamperState,
        EncoderReading,
        LinearDisplacement,
        ScenarioEvent,
    )
    from dock_tools.bag import BagWriter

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
            x = _joint_si(tau)
            if k == int(T_SCENARIO * RATE):
                put("/dock/scenario", t, event)
            js = JointState(name=["slide_z", "gyro_z", "gyro_y", "gyro_x"],  # any order
                            position=[x["slide_z"], x["gyro_z"], x["gyro_y"], x["gyro_x"]])
            js.header.stamp = stamp(t)
            put("/joint_states", t, js)
            for name in ("gyro_x", "gyro_y", "gyro_z"):
                enc = EncoderReading(joint_name=name, counts=0, counts_per_revolution=131072,
                                     angle=x[name])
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
            ds = DamperState(joint_names=["gyro_x", "gyro_y", "gyro_z", "slide_z"],
                             commanded_damping=b, damping=b, coil_current=[0.0] * 4,
                             effort=[0.0] * 4, lock_state=[_lock_gyro_x(tau), 0, 0, 0],
                             lock_effort=[0.0] * 4, dissipated_energy=0.001 * max(tau, 0))
            ds.header.stamp = stamp(t)
            put("/dock/damper_state", t, ds)
            if k % 50 == 0:  # a controller at 2 Hz: engage the Gyro-X clutch at τ = 3 s
                lock = [] if abs(tau - 3.0) > 1e-9 and abs(tau - 6.0) > 1e-9 else \
                    [tau < 5.0, False, False, False]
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
        [sys.executable, "-m", "dock_tools.cli", "report", str(report_bag), "--output",
         str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    printed = [Path(line) for line in proc.stdout.split()]
    names = ["joints.png", "base_velocity.png", "contact_wrench.png", "dampers.png",
             "summary.md", "summary.json"]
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
        "between control and limited amplitude", "below control amplitude",
        "above limited amplitude", "between control and limited amplitude"]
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
        (pytest.approx(6.0), "gyro_x", "engaged", "released")]
    assert d["command"]["lock_commands"] == 2
    assert d["state"]["damping_max"][3] == pytest.approx(0.01 / 1000.0)  # N·s/mm
    md = (out / "summary.md").read_text()
    assert "| Gyro-Z | 95.00 deg |" in md and "0.18 s with the bionic mechanism" in md


def test_report_from_sensor_topics_and_errors(report_bag: Path, tmp_path: Path) -> None:
    from dock_tools.report import ReportError, make_report

    files = make_report(report_bag, tmp_path / "sensors", joints_from="sensors",
                        time_origin="start")
    s = files.summary
    assert s["joint_source"].startswith("sensors (")
    assert s["time_origin"] == "first sample" and s["time_origin_abs_s"] == 4.0
    for name, p in PEAKS.items():
        assert s["joints"][name]["peak"] == pytest.approx(abs(p), rel=1e-9)
        assert s["joints"][name]["peak_time_s"] == pytest.approx(BUMP_AT + 1.0)
    assert [p.name for p in files.figures][0] == "joints.png"
    # a bag with nothing to report on
    from dock_tools.bag import BagWriter

    empty = tmp_path / "only-clock"
    with BagWriter(empty) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(ReportError, match="none of the topics"):
        make_report(empty)
    proc = subprocess.run([sys.executable, "-m", "dock_tools.cli", "report",
                           str(tmp_path / "missing")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "no such bag" in proc.stderr

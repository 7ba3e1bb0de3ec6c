"""controller_node with real rclpy and Fast DDS: the node runs as a real process.

What is checked:
- every mode turns real sensor messages (synthetic EncoderReading / LinearDisplacement /
  Odometry published by the test) into DamperCommands that agree with the pure law
  evaluated on the true motion; the mode changes at run time;
- the capture sequence runs on real messages up to CAPTURED (locks commanded); when the
  sensors stop, FAILSAFE is reported (WARN) within the timeout and the fail-safe command
  is published (critical damping, locks held); when they return the sequence resumes;
  /dock/release_locks releases; invalid parameters are refused with the reason (at run
  time and at start-up); SIGINT ends the node cleanly;
- closed loop with a real sim_node (real_time_factor 5): after the Section 5.1 collision
  the joints' motion over 3..8 s is far smaller with the Lyapunov law than with passive
  Damping 1 (RMS of the encoder readings).
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from probe import QOS, Probe
from std_srvs.srv import Trigger

from dock_common import paper_tables as P
from dock_common import topics
from dock_common.stamps import seconds
from dock_controller import control_laws as CL
from dock_msgs.msg import DamperCommand, EncoderReading, LinearDisplacement
from dock_msgs.srv import StartScenario

ROOT = Path(__file__).resolve().parents[2]
INSTALLED_EXE = ROOT / "ros2_ws/install/dock_controller/lib/dock_controller/controller_node"
RELEASE = "/dock/release_locks"
ENC_RES = 2 * math.pi / 2**17
SLIDE_RES = 1e-6
SENSOR_PERIOD = 0.01


def _stamp(msg: Any) -> float:
    return seconds(msg)


class ControllerProbe:
    """The shared probe plus what the controller needs: sensor publishers, the commands
    and diagnostics it answers with, and its parameters as the default target."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        node = probe.node
        probe.target_node = "/controller_node"
        probe.describe_state = lambda: f"last phase {self.phase()}"
        self.enc = [node.create_publisher(EncoderReading, name, QOS) for name in topics.ENCODERS]
        self.disp = node.create_publisher(LinearDisplacement, topics.SLIDE_DISPLACEMENT, QOS)
        self.odom = node.create_publisher(Odometry, topics.BASE_ODOM, QOS)
        self.commands = probe.listen(DamperCommand, topics.DAMPER_COMMAND, QOS)
        self.diags: list[DiagnosticStatus] = []
        self.diag_stamps: list[Any] = []  # header stamp of the array each status came in
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, QOS)

    def __getattr__(self, name: str) -> Any:  # everything else: the shared probe
        return getattr(self.probe, name)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        mine = [s for s in msg.status if s.name.startswith("controller_node")]
        self.diags.extend(mine)
        self.diag_stamps.extend(msg.header.stamp for _ in mine)

    def phase(self) -> str | None:
        if not self.diags:
            return None
        return {kv.key: kv.value for kv in self.diags[-1].values}["phase"]

    def publish_sensors(self, t: float, q: np.ndarray, omega: np.ndarray | None = None) -> None:
        """One sample of every sensor, stamped t (system time), quantised as sim_node does."""
        sec, nsec = int(t), int(round((t - int(t)) * 1e9)) % 1_000_000_000
        for i, pub in enumerate(self.enc):
            counts = int(round(q[i] / ENC_RES))
            msg = EncoderReading(
                joint_name=("gyro_x", "gyro_y", "gyro_z")[i],
                counts=counts,
                counts_per_revolution=2**17,
                angle=counts * ENC_RES,
            )
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            pub.publish(msg)
        counts = int(round(q[3] / SLIDE_RES))
        msg = LinearDisplacement(
            joint_name="slide_z",
            counts=counts,
            resolution=SLIDE_RES,
            displacement=counts * SLIDE_RES,
        )
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
        self.disp.publish(msg)
        if omega is not None:
            odom = Odometry(child_frame_id=topics.FRAME_BASE)
            odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nsec
            w = odom.twist.twist.angular
            w.x, w.y, w.z = (float(v) for v in omega)
            self.odom.publish(odom)

    def feed(
        self,
        duration: float,
        motion: Callable[[float], tuple[np.ndarray, np.ndarray]],
        with_odom: bool = False,
    ) -> None:
        """Publish the sensors every 10 ms for ``duration`` s; motion(t) -> (q, omega)."""
        end = time.monotonic() + duration
        next_t = time.monotonic()
        while time.monotonic() < end:
            q, omega = motion(time.time())
            self.publish_sensors(time.time(), q, omega if with_odom else None)
            next_t += SENSOR_PERIOD
            while time.monotonic() < next_t:
                self.probe.executor.spin_once(timeout_sec=max(0.0, next_t - time.monotonic()))


@pytest.fixture
def probe(probe: Probe) -> ControllerProbe:
    """The shared probe (graph/conftest.py), with sensor publishers and listeners."""
    return ControllerProbe(probe)


def _controller(python_exe: str, *params: str, installed: bool = False) -> list[str]:
    exe = (
        [str(INSTALLED_EXE)] if installed else [python_exe, "-m", "dock_controller.controller_node"]
    )
    args = ["--ros-args"]
    for p in params:
        args += ["-p", p]
    return exe + args


# ------------------------------------------------------------------ synthetic motion
# Small angles keep the carrier rates dominated by the base rate rather than by the
# kinematic cross terms (x4'·sin x5 on Gyro-Z), which would make groundhook switch on
# products of two joints' phases; every rate stays far above the collision thresholds.
AMP = np.array([0.02, 0.015, 0.03, 0.004])  # rad x3, m
PHASE = np.array([0.0, 1.0, 2.0, 3.0])
FREQ = 1.0  # Hz: q·qd changes sign every 0.25 s
BASE_RATIO = -0.04  # the base turns back at about 4 % of the joint rates


def _truth(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = 2 * math.pi * FREQ
    q = AMP * np.sin(w * t + PHASE)
    qd = AMP * w * np.cos(w * t + PHASE)
    return q, qd, BASE_RATIO * qd[:3]


def _motion(t: float) -> tuple[np.ndarray, np.ndarray]:
    q, _, omega = _truth(t)
    return q, omega


# ------------------------------------------------------------------ tests
def test_every_mode_commands_from_sensor_messages(
    spawn: Any, python_exe: str, probe: ControllerProbe
) -> None:
    # a long sensor timeout: a test loop stalled by a loaded machine must not look like
    # sensor loss here (the fail-safe has its own test)
    node = spawn(
        _controller(python_exe, "mode:=passive_damping1", "auto_lock:=false", "sensor_timeout:=5.0")
    )
    probe.spin_until(lambda: probe.phase() is not None, 20.0, "controller diagnostics")
    probe.feed(0.5, _motion, with_odom=True)
    probe.spin_until(lambda: probe.phase() == "STABILISING", 5.0, "STABILISING")
    params = CL.LawParameters()
    agreement = {}
    for mode in CL.MODES:
        assert probe.set_parameter("mode", mode).successful
        probe.feed(0.25, _motion, with_odom=True)  # switch, subscriptions, filter settle
        # the window by the commands' header stamps (the controller's clock, wall time
        # here), not by how many the probe had taken: on a loaded machine the probe's
        # reader holds a backlog (seen: the newest command taken at the end of the feed
        # was stamped 1.6 s before it, 223 taken, none inside the window), so the probe
        # first takes every command stamped up to the end of the feed
        settled = time.time()
        probe.feed(1.0, _motion, with_odom=True)
        fed = time.time()
        probe.spin_until(
            lambda fed=fed: bool(probe.commands) and _stamp(probe.commands[-1]) >= fed,
            10.0,
            f"{mode}: a command stamped after the feed",
        )
        cmds = [c for c in probe.commands if settled <= _stamp(c) <= fed]
        assert len(cmds) > 20, (mode, len(cmds))  # about 100 at 100 Hz (fewer when loaded)
        got = np.array([c.damping for c in cmds])
        assert got.shape[1] == 4 and all(list(c.lock) == [False] * 4 for c in cmds)
        assert np.all(got >= P.MR_DAMPING_OFF) and np.all(got <= P.MR_DAMPING_MAX)
        # the pure law on the true motion: the command reflects the state between its
        # stamp and 40 ms before (sample interval, the rate estimate's 18 ms delay, the
        # command period; 60 ms allowed for a loaded machine), so it must equal the law
        # at one of those instants
        match = np.zeros(got.shape, dtype=bool)
        for lag in np.arange(0.0, 0.0601, 0.005):
            expected = []
            for c in cmds:
                q, qd, omega = _truth(_stamp(c) - lag)
                expected.append(CL.command(mode, q, qd, CL.carrier_rates(q, qd, omega), params))
            match |= np.isclose(got, np.array(expected), rtol=0.05, atol=1e-9)
        if mode in ("skyhook", "groundhook"):
            # c = gain·v/qd is ill-conditioned near qd = 0 (and the carrier rate's cross
            # terms, e.g. x4'·sin x5, cross zero elsewhere): judged where |qd| > 30 % of peak
            qd = np.array([_truth(_stamp(c))[1] for c in cmds])
            well = np.abs(qd) > 0.3 * AMP * 2 * math.pi * FREQ
            agreement[mode] = (match & well).sum(axis=0) / well.sum(axis=0)
        else:
            agreement[mode] = match.mean(axis=0)
        if mode in ("balance", "lyapunov"):  # on-off: both states on every joint within 1 s
            on, off = got == P.MR_DAMPING_MAX, got == P.MR_DAMPING_OFF
            assert np.all(on | off) and np.all(on.any(axis=0)) and np.all(off.any(axis=0))
        if mode in CL.PASSIVE_MODES:
            assert match.all(), (mode, got[~match.all(axis=1)][:3])
    for mode, frac in agreement.items():
        assert np.all(frac >= 0.8), (mode, frac)
    # SIGTERM: clean exit as well
    node.popen.send_signal(signal.SIGTERM)
    assert node.popen.wait(timeout=10) == 0
    assert "Traceback" not in node.stderr(), node.stderr()


def test_capture_failsafe_release_refusals_and_clean_exit(
    spawn: Any, python_exe: str, probe: ControllerProbe
) -> None:
    # invalid start-up parameters: exit code 2 with the reason
    bad = spawn(_controller(python_exe, "lock_rate_threshold:=[1.0, 1.0, 1.0, 1.0]"))
    assert bad.popen.wait(timeout=30) == 2
    assert "lock_rate" in bad.stderr()

    assert INSTALLED_EXE.exists(), "run scripts/setup.sh first"
    node = spawn(_controller(python_exe, "mode:=lyapunov", "sensor_timeout:=0.25", installed=True))
    probe.spin_until(lambda: probe.phase() is not None, 20.0, "controller diagnostics")
    for name, value, words in [
        ("mode", "active", ["mode", "lyapunov"]),
        ("rate", -5.0, ["rate"]),
        ("passive_damping", [100.0, 1.0, 1.0, 100.0], ["passive_damping", "MR"]),
        ("failsafe_damping", [1.0, 1.0, 1.0], ["failsafe_damping", "4 values"]),
        ("lyapunov_zeta", 0.0, ["lyapunov_zeta"]),
        ("lock_rate_threshold", [0.1, 0.1, 0.1, 0.1], ["lock_rate", "below"]),
        ("collision_rate_threshold", [0.05, math.nan, 0.05, 0.01], ["finite"]),
    ]:
        result = probe.set_parameter(name, value)
        assert not result.successful, (name, value)
        assert all(w in result.reason for w in words), result.reason

    # a collision (decaying motion), then rest: BUFFERING -> STABILISING -> LOCKING -> CAPTURED
    t0 = time.time()

    def collision(t: float) -> tuple[np.ndarray, np.ndarray]:
        s = t - t0
        return AMP * math.exp(-s / 0.15) * np.sin(2 * math.pi * 2.0 * s + PHASE), np.zeros(3)

    probe.feed(0.3, lambda t: (np.zeros(4), np.zeros(3)))
    probe.spin_until(lambda: probe.phase() == "STANDBY", 5.0, "STANDBY")
    t0 = time.time()
    probe.feed(2.5, collision)
    phases = [{kv.key: kv.value for kv in d.values}["phase"] for d in probe.diags]
    assert phases[-1] == "CAPTURED", phases
    # (a stall of this test's feeding loop on a loaded machine is a real sensor gap: the
    # sequence then passes through FAILSAFE and resumes where it was)
    phases = [p for p in phases if p != "FAILSAFE"]
    seen = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert seen[-4:] == ["BUFFERING", "STABILISING", "LOCKING", "CAPTURED"], seen
    last = probe.commands[-1]
    assert list(last.lock) == [True] * 4
    np.testing.assert_array_equal(last.damping, P.MR_DAMPING_MAX)
    assert probe.diags[-1].level == DiagnosticStatus.OK

    # sensors stop: FAILSAFE (WARN) after the 0.25 s timeout, locks held, critical damping
    stopped = time.monotonic()
    probe.spin_until(lambda: probe.phase() == "FAILSAFE", 3.0, "FAILSAFE")
    delay = time.monotonic() - stopped
    assert 0.2 < delay < 1.0, delay
    status = probe.diags[-1]
    assert status.level == DiagnosticStatus.WARN and "FAILSAFE" in status.message

    # Commands published before the phase change may still be delivered after the
    # diagnostics (two topics, no order between them): judge those stamped after it.
    def ns(stamp: Any) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    entered = ns(probe.diag_stamps[-1])

    def failsafe_commands() -> list[Any]:
        return [c for c in probe.commands if ns(c.header.stamp) > entered]

    probe.spin_until(lambda: len(failsafe_commands()) > 10, 3.0, "fail-safe commands")
    for c in failsafe_commands():
        assert list(c.lock) == [True] * 4
        np.testing.assert_allclose(c.damping, CL.CRITICAL_DAMPING)
    # sensors back: resumes CAPTURED, OK
    probe.feed(0.3, lambda t: (np.zeros(4), np.zeros(3)))
    assert probe.phase() == "CAPTURED" and probe.diags[-1].level == DiagnosticStatus.OK

    # release: RELEASED at once, locks released; back to STANDBY after 0.5 s at rest
    resp = probe.call(Trigger, RELEASE, Trigger.Request())
    assert resp.success and "RELEASED" in resp.message, resp.message
    probe.feed(0.2, lambda t: (np.zeros(4), np.zeros(3)))
    assert list(probe.commands[-1].lock) == [False] * 4
    probe.feed(0.6, lambda t: (np.zeros(4), np.zeros(3)))
    assert probe.phase() == "STANDBY"

    # SIGINT: clean exit
    assert node.stop() == 0
    assert "Traceback" not in node.stderr(), node.stderr()


def _rms_after(encoders: list[list[Any]], start: float) -> np.ndarray:
    """RMS of each joint reading with start + 3 <= stamp <= start + 8 (Gyro-X/Y/Z, Slide-Z)."""
    out = []
    for msgs in encoders:
        values = [
            (m.angle if hasattr(m, "angle") else m.displacement)
            for m in msgs
            if start + 3.0 <= _stamp(m) <= start + 8.0
        ]
        assert len(values) > 450, len(values)  # 500 samples at 100 Hz
        out.append(math.sqrt(float(np.mean(np.square(values)))))
    return np.array(out)


def _collision_run(
    probe: ControllerProbe, encoders: list[list[Any]], mode: str
) -> tuple[np.ndarray, float]:
    """Mode set, sim reset, locks released, STANDBY, Section 5.1 pulse, 8 s recorded.

    Returns the RMS over 3..8 s after the collision and the simulated seconds per wall
    second achieved (sim_node's real pace)."""
    assert probe.set_parameter("mode", mode).successful
    assert probe.call(
        StartScenario, topics.START_SCENARIO, StartScenario.Request(scenario="", reset=True)
    ).success
    assert probe.call(Trigger, RELEASE, Trigger.Request()).success
    probe.spin_until(lambda: probe.phase() == "STANDBY", 20.0, "STANDBY after the release")
    for msgs in encoders:
        msgs.clear()
    resp = probe.call(
        StartScenario, topics.START_SCENARIO, StartScenario.Request(scenario="pulse_6d", reset=True)
    )
    assert resp.success, resp.message
    wall0, start = time.monotonic(), resp.start_time
    end = start + 8.0
    probe.spin_until(
        lambda: all(m and _stamp(m[-1]) >= end for m in encoders),
        30.0,
        "8 s of simulated time after the collision",
    )
    return _rms_after(encoders, start), 8.0 / (time.monotonic() - wall0)


def test_closed_loop_decays_faster_than_damping1(
    spawn: Any, python_exe: str, probe: ControllerProbe
) -> None:
    spawn([python_exe, "-m", "dock_sim.sim_node", "--ros-args", "-p", "real_time_factor:=5.0"])
    controller = spawn(_controller(python_exe, "mode:=passive_damping1"))
    encoders = [probe.listen(EncoderReading, name) for name in topics.ENCODERS]
    encoders.append(probe.listen(LinearDisplacement, topics.SLIDE_DISPLACEMENT))
    probe.spin_until(
        lambda: probe.phase() == "STANDBY" and len(probe.commands) > 10,
        30.0,
        "the controller in STANDBY with sim_node running",
    )
    damping1, pace = _collision_run(probe, encoders, "passive_damping1")
    print(
        f"\nRMS 3..8 s after the Section 5.1 collision [rad x3, m]: Damping 1 {damping1} "
        f"(pace {pace:.2f}x)"
    )
    # Damping 1 is the paper's lightly damped case: long oscillation
    assert np.all(damping1 > [0.2, 0.1, 0.4, 0.005])
    # The Lyapunov law: typically 1e-4..5e-3 of it (captured after about 4 s). On a
    # loaded machine sim_node falls behind its pace; it then catches up at most
    # dock_sim.pacing.MAX_CATCH_UP_TICKS (5) ticks per callback and runs slower, so a
    # command is at most 50 ms of simulated time stale; hence the margin. One run.
    controlled, pace = _collision_run(probe, encoders, "lyapunov")
    ratio = controlled / damping1
    print(f"lyapunov: {controlled} (pace {pace:.2f}x): ratio {ratio}")
    assert np.all(ratio < 0.9) and np.mean(ratio) < 0.5, ratio
    assert controller.poll() is None

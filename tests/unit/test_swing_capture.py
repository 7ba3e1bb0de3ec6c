"""Swing-timed capture (dock_controller.swing_capture): the energy rule and the state machine.

The energy rule is checked against an independent integration of a one-joint
oscillator with Coulomb slip (scipy solve_ivp, events), not against the module's
own arithmetic; the state machine on hand-made inputs; the whole strategy on the
Kane model with the real MR dampers and locks (DeviceSimulator), Section 5.1 pulse.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dock_controller.swing_capture import JointPhase, SwingCapture, SwingParameters


def _slip_stop(inertia: float, k: float, slip: float, q0: float, qd0: float) -> float:
    """Where a spring-mass joint with a slipping clutch (torque ``slip``) comes to rest."""

    def rhs(_t: float, s: np.ndarray) -> list[float]:
        q, qd = s
        return [qd, (-k * q - slip * math.copysign(1.0, qd)) / inertia]

    def stop(_t: float, s: np.ndarray) -> float:
        return s[1]

    stop.terminal = True
    sol = solve_ivp(rhs, (0.0, 100.0), [q0, qd0], events=stop, rtol=1e-11, atol=1e-13)
    return float(sol.y_events[0][0][0])


@pytest.mark.parametrize("inertia", [0.2, 1.1, 5.0])
def test_engaging_at_the_energy_offset_stops_the_joint_at_the_spring_zero(inertia: float) -> None:
    k, slip, qs = 1.72, 4.0, 0.3  # Gyro-X spring, 5 N·m clutch slipping at 80 %
    p = SwingParameters(stiffness=[k, 1, 1, 1], slip_torque=[slip, 1, 1, 1])
    qe = float(p.engage_offset([qs, 0, 0, 0])[0])
    # the free swing from rest at qs reaches qe with the energy it had at qs
    qd_e = -math.sqrt(k * (qs**2 - qe**2) / inertia)
    rest = _slip_stop(inertia, k, slip, qe, qd_e)
    assert abs(rest) < 1e-6 * qs  # whatever the (unknown) inertia


def _feed(sw: SwingCapture, q: float, qd: float, stuck: bool, t: float = 0.0) -> int:
    sw.step(t, [q, 0, 0, 0], [qd, 0, 0, 0], [stuck, True, True, True])
    return int(sw.phase[0])


def test_state_machine_brake_return_final_held() -> None:
    sw = SwingCapture()
    assert sw.locks == (False, False, False, False)
    sw.start()
    assert sw.locks == (True, True, True, True)
    np.testing.assert_array_equal(sw.damping, sw.params.brake_damping)
    assert _feed(sw, 0.2, 0.5, False) == JointPhase.BRAKE  # still slipping
    assert _feed(sw, 0.25, 0.0, True) == JointPhase.RETURN  # stuck far out: let it swing
    assert sw.locks[0] is False and sw.turning_point[0] == 0.25
    assert sw.damping[0] == sw.params.return_damping[0]
    qe = float(sw.params.engage_offset([0.25, 0, 0, 0])[0])
    assert _feed(sw, 0.24, -0.1, False) == JointPhase.RETURN  # not there yet
    assert _feed(sw, qe, -0.0, False) == JointPhase.RETURN  # not moving toward zero
    assert _feed(sw, qe, -0.5, False) == JointPhase.FINAL
    assert sw.locks[0] is True
    assert _feed(sw, 0.001, 0.0, True, t=1.5) == JointPhase.HELD
    assert sw.captured_at[0] == 1.5
    # the other three joints were stuck at zero from the start: held at once
    assert sw.done


def test_a_joint_that_passes_the_zero_is_braked_again_and_a_slip_is_caught() -> None:
    sw = SwingCapture()
    sw.start()
    _feed(sw, -0.3, 0.0, True)
    assert sw.phase[0] == JointPhase.RETURN
    assert _feed(sw, 0.05, 0.4, False) == JointPhase.BRAKE  # overshot, moving away
    _feed(sw, 0.0, 0.0, True)
    assert sw.phase[0] == JointPhase.HELD
    assert _feed(sw, 0.01, 0.3, False) == JointPhase.BRAKE  # lock slipped
    assert math.isnan(sw.captured_at[0])


def test_bad_parameters_name_the_field() -> None:
    with pytest.raises(ValueError, match="slip_torque"):
        SwingParameters(slip_torque=[0, 1, 1, 1])
    with pytest.raises(ValueError, match="stiffness"):
        SwingParameters(stiffness=[math.nan, 1, 1, 1])
    with pytest.raises(ValueError, match="lead_time"):
        SwingParameters(lead_time=-1.0)


def test_section_51_pulse_captured_within_2_s_near_the_spring_zero() -> None:
    """True joint states, real devices: every joint held within 2 s, offsets ≤ 1 deg / 0.5 mm."""
    from dock_common import paper_tables as P
    from dock_sim.devices import LOCK_ENGAGED, DeviceSimulator
    from dock_sim.loads import LoadSchedule
    from dock_sim.simulation import Simulator

    pos, rate = np.array([4, 5, 6, 10]), np.array([14, 15, 16, 20])
    sim = Simulator(P.STIFFNESS_TABLE6, P.DAMPING_1)
    dev = DeviceSimulator(sim)
    dev.dampers.set_now(P.DAMPING_1, 0.0)
    sim.load = LoadSchedule.pulse(P.PULSE_FORCE, P.PULSE_TORQUE, P.PULSE_DURATION)
    sw = SwingCapture()
    t = 0.0
    while t < 3.0 - 1e-9:
        if t >= 0.05 and sw.phase[0] == JointPhase.FREE:
            sw.start()
        if t >= 0.05:
            sw.step(t, sim.state[pos], sim.state[rate], dev.lock_state() == LOCK_ENGAGED)
            dev.command(damping=sw.damping, lock=sw.locks)
        dev.advance(t + 0.01)
        t = sim.t
    assert sw.done
    assert np.nanmax(sw.captured_at) < 2.0
    held = sim.state[pos]
    assert np.all(np.abs(held) <= sw.params.offset_tolerance)
    assert np.all(sim.state[rate] == 0.0)  # stuck for good


def test_capture_sequence_with_the_swing_strategy() -> None:
    from dock_controller.capture_sequence import CaptureSequence, Phase, SequenceParameters

    with pytest.raises(ValueError, match="lock_strategy"):
        SequenceParameters(lock_strategy="magic")
    seq = CaptureSequence(SequenceParameters(lock_strategy="swing"), wall=0.0)
    law = np.zeros(4)
    free, zero = [False] * 4, [0.0] * 4
    seq.step(0.0, [0.3] * 4, law, locks_engaged=free, q=zero)
    assert seq.phase is Phase.BUFFERING
    c = seq.step(0.06, [0.3] * 4, law, locks_engaged=free, q=[0.01] * 4)
    assert seq.phase is Phase.STABILISING and c.lock == (True,) * 4  # braking
    np.testing.assert_array_equal(c.damping, seq.params.swing.brake_damping)
    c = seq.step(0.3, [0.0] * 4, law, locks_engaged=[True] * 4, q=[0.2, 0.0, 0.0, 0.0])
    assert c.lock == (False, True, True, True) and seq.phase is Phase.STABILISING
    qe = float(seq.params.swing.engage_offset([0.2, 0, 0, 0])[0])
    c = seq.step(
        1.0, [-0.3, 0, 0, 0], law, locks_engaged=[False, True, True, True], q=[qe, 0, 0, 0]
    )
    assert c.lock == (True,) * 4
    c = seq.step(1.1, [0.2, 0, 0, 0], law, locks_engaged=[True] * 4, q=[0.001, 0, 0, 0])
    assert seq.phase is Phase.CAPTURED  # a decaying rate estimate is no slip
    c = seq.step(1.2, [0.0] * 4, law, locks_engaged=[True, False, True, True], q=zero)
    assert seq.phase is Phase.STABILISING  # the lock feedback says one slipped

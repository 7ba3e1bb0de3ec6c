"""dock_controller.controller_core: the controller without rclpy, fed sample by sample.

Synthetic joint motion with a known closed form (a decaying oscillation after a
collision) goes in; checked: the rate estimate against the analytic rate, the phase
sequence up to CAPTURED with the lock feedback, the commands of each phase (off-state
while buffering, MR maximum and locks while locking), and FAILSAFE on the freshness
clock when one sensor falls silent (locks held, fail-safe damping).
"""

from __future__ import annotations

import math
import pickle

import numpy as np

from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF
from dock_controller.capture_sequence import Phase
from dock_controller.controller_core import LOCK_ENGAGED, ControllerCore
from dock_controller.controller_settings import PARAMETERS, ControllerSettings

DT = 0.01
RES = np.array([2 * math.pi / 2**17] * 3 + [1e-6])
AMP = np.array([0.3, 0.2, 0.5, 0.02])  # rad x3, m
OMEGA = np.array([1.4, 3.6, 3.1, 10.5])  # rad/s
TAU = 0.25  # s, decay


def motion(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions and rates: zero until t = 0.1, then a decaying oscillation."""
    s = max(t - 0.1, 0.0)
    e = math.exp(-s / TAU)
    q = AMP * e * np.sin(OMEGA * s)
    qd = AMP * e * (OMEGA * np.cos(OMEGA * s) - np.sin(OMEGA * s) / TAU) if t > 0.1 else 0 * q
    return q, qd


def settings(**changes: object) -> ControllerSettings:
    values: dict[str, object] = {"hold_time": 0.1, **changes}
    assert PARAMETERS.validate(values) is None
    return PARAMETERS.settings(values)


def feed(core: ControllerCore, t: float, locks: list[int], skip: int | None = None) -> None:
    q, _ = motion(t)
    for j in range(4):
        if j != skip:
            core.joint_sample(j, t, float(np.round(q[j] / RES[j]) * RES[j]), RES[j], now=t)
    core.base_rate_sample(t, (0.0, 0.0, 0.0), now=t)
    core.lock_state_sample(locks, now=t)


def test_phases_commands_and_rate_estimate_on_a_known_motion() -> None:
    core = ControllerCore(settings(mode="lyapunov"))
    assert core.tick(0.0) is None  # nothing measured yet
    locks = [0, 0, 0, 0]
    seen: list[Phase] = []
    errors = []
    for k in range(1, 800):
        t = k * DT
        feed(core, t, locks)
        core.watchdog(t)
        cmd = core.tick(t)
        assert cmd is not None and cmd.sensor_stamp == t
        if not seen or seen[-1] is not cmd.phase:
            seen.append(cmd.phase)
        if cmd.phase is Phase.BUFFERING:
            np.testing.assert_array_equal(cmd.damping, MR_DAMPING_OFF)
        if cmd.phase is Phase.LOCKING:
            np.testing.assert_array_equal(cmd.damping, MR_DAMPING_MAX)
            assert cmd.lock == (True, True, True, True)
            locks = [LOCK_ENGAGED] * 4  # the locks report engaged from the next sample
        if 0.6 < t < 1.0:  # the Kalman estimate follows the analytic rate
            _, qd_est, _ = core.law_now(t)
            errors.append(np.abs(qd_est - motion(t - core.rate_delay)[1]) / (AMP * OMEGA))
        if cmd.phase is Phase.CAPTURED:
            break
    assert seen == [
        Phase.STANDBY,
        Phase.BUFFERING,
        Phase.STABILISING,
        Phase.LOCKING,
        Phase.CAPTURED,
    ]
    assert core.sequence.transitions[-1][2] == "locks engaged (feedback)"
    assert float(np.max(errors)) < 0.05

    # one sensor falls silent: FAILSAFE after sensor_timeout on the freshness clock
    timeout = float(core.settings.sensor_timeout)
    t_last = t
    for k in range(1, 40):
        t = t_last + k * DT
        feed(core, t, locks, skip=2)
        if core.watchdog(t):
            break
    assert core.phase is Phase.FAILSAFE
    assert t - t_last > timeout - 1e-9
    assert core.tick(t) is None
    fs = core.failsafe_command()
    assert fs.lock == (True, True, True, True) and fs.sensor_stamp is None
    np.testing.assert_allclose(fs.damping, core.sequence.params.failsafe_damping)


def test_configure_switches_the_law_at_the_next_tick() -> None:
    core = ControllerCore(settings(mode="passive_damping1", auto_lock=False))
    for k in range(1, 60):
        feed(core, k * DT, [0, 0, 0, 0])
        cmd = core.tick(k * DT)
    changed = {"mode": "passive", "passive_damping": [5.0, 5.0, 5.0, 100.0]}
    core.configure(PARAMETERS.replace(core.settings, changed))
    feed(core, 60 * DT, [0, 0, 0, 0])
    cmd = core.tick(60 * DT)
    assert cmd is not None and cmd.phase is Phase.STABILISING
    np.testing.assert_allclose(cmd.damping, [5.0, 5.0, 5.0, 100.0])


def test_a_pickled_core_goes_on_with_the_same_commands() -> None:
    """The compiled overloads the core calls (controller_core.compiled_overload) are
    resolved again after unpickling: the copy answers the same samples the same way."""
    core = ControllerCore(settings(mode="skyhook"))
    locks = [0, 0, 0, 0]
    for k in range(1, 40):
        feed(core, k * DT, locks)
        core.tick(k * DT)
    copy = pickle.loads(pickle.dumps(core))
    for k in range(40, 80):
        t = k * DT
        feed(core, t, locks)
        feed(copy, t, locks)
        a, b = core.tick(t), copy.tick(t)
        assert a is not None and b is not None and a.phase is b.phase
        np.testing.assert_array_equal(a.damping, b.damping)
        assert a.lock == b.lock and a.sensor_stamp == b.sensor_stamp
    assert core.law_now(0.8) is not None and copy.law_now(0.8) is not None
    np.testing.assert_array_equal(core.law_now(0.8)[2], copy.law_now(0.8)[2])

"""Pure tests (no ROS graph) of the controller's core: laws, rate estimator, capture sequence.

Expected values are computed by hand in the tests (or from an independent source:
the Kane model's own small-amplitude frequencies for the linearised inertias), not
taken from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_controller import control_laws as CL
from dock_controller.capture_sequence import (
    ENGAGED_LOCKS,
    RELEASED_LOCKS,
    CaptureSequence,
    Phase,
    SequenceParameters,
)
from dock_controller.rate_estimator import RateEstimator, SampleHistory
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import simulate

OFF, MAX = P.MR_DAMPING_OFF, P.MR_DAMPING_MAX


# ------------------------------------------------------------------ linearised model
def test_linearised_inertia_hand_values_and_kane_model_frequencies() -> None:
    inertia = CL.linearised_inertia()
    # Gyro-Z: segments 4+5 (0.004 + 0.25 about Z, centroids on the axis) against the
    # base side (segments 1..3: 50 + 0.03 + 0.005), a two-body reduced inertia
    side = 50.0 + 0.03 + 0.005
    assert inertia[2] == pytest.approx(0.254 * side / (0.254 + side), rel=1e-12)
    # Slide-Z: 8 kg against the other 205.3 kg
    assert inertia[3] == pytest.approx(8.0 * 205.3 / 213.3, rel=1e-12)
    # Gyro-X/Y lie below the fixed-base values about O (1.565, 1.530 kg·m²)
    fixed_x = 0.03 + 0.015 + 0.02 + 1.7 * 0.21**2 + 0.5 + 8.0 * 0.34**2
    assert fixed_x == pytest.approx(1.56477)
    assert 0.5 * fixed_x < inertia[0] < fixed_x
    # independent check: the Kane model's small-pulse frequencies with zero damping
    axes = (3, 4, 5, 2)  # Mx -> Gyro-X, My -> Gyro-Y, Mz -> Gyro-Z, Fz -> Slide-Z
    for joint, axis in enumerate(axes):
        w = np.zeros(6)
        w[axis] = 0.1
        tr = simulate(
            P.STIFFNESS_TABLE6,
            np.zeros(4),
            LoadSchedule.pulse(w[:3], w[3:]),
            duration=8.0,
            sample=0.002,
        )
        s = tr.state[25:, (4, 5, 6, 10)[joint]]
        k = np.flatnonzero(np.sign(s[:-1]) != np.sign(s[1:]))  # zero crossings
        tz = (k + s[k] / (s[k] - s[k + 1])) * 0.002
        omega = math.pi * (tz.size - 1) / (tz[-1] - tz[0])
        assert P.STIFFNESS_TABLE6[joint] / omega**2 == pytest.approx(inertia[joint], rel=3e-3)
    crit = CL.critical_damping()
    np.testing.assert_allclose(crit, 2.0 * np.sqrt(P.STIFFNESS_TABLE6 * inertia))
    assert np.all(crit > OFF) and np.all(crit < MAX)  # inside the MR range


# ------------------------------------------------------------------ laws
def test_passive_presets_and_clipping() -> None:
    z = np.zeros(4)
    np.testing.assert_array_equal(CL.command("passive_damping1", z, z, z), P.DAMPING_1)
    np.testing.assert_array_equal(CL.command("passive_damping2", z, z, z), P.DAMPING_2)
    params = CL.LawParameters(passive_damping=np.array([1.0, 2.0, 3.0, 50.0]))
    np.testing.assert_array_equal(CL.command("passive", z, z, z, params), [1.0, 2.0, 3.0, 50.0])
    np.testing.assert_array_equal(CL.passive([0.0, 1e3, 1.0, 1e6]), [OFF[0], MAX[1], 1.0, MAX[3]])
    rng = np.random.default_rng(1)
    huge = CL.LawParameters(skyhook_gain=np.full(4, 1e9), groundhook_gain=np.full(4, 1e9))
    for mode in CL.MODES:
        for _ in range(200):
            q, qd, r = rng.normal(size=(3, 4)) * rng.choice([1e-9, 1.0, 1e3])
            qd[rng.integers(4)] = 0.0  # division guard
            c = CL.command(mode, q, qd, r, huge)
            assert c.shape == (4,) and np.all(np.isfinite(c)), mode
            assert np.all(c >= OFF) and np.all(c <= MAX), (mode, c)
    with pytest.raises(ValueError, match="unknown mode"):
        CL.command("active", z, z, z)


def test_skyhook_hand_cases() -> None:
    qd = np.array([0.5, -0.2, 0.1, 0.02])
    carrier = np.array([0.1, 0.1, -0.2, 0.0])
    gain = np.array([2.0, 2.0, 2.0, 100.0])
    # v = carrier + qd = (0.6, -0.1, -0.1, 0.02); v·qd > 0 on joints 0, 1, 3
    c = CL.skyhook(qd, carrier, gain)
    np.testing.assert_allclose(c, [2.0 * 0.6 / 0.5, 2.0 * 0.1 / 0.2, OFF[2], 100.0])
    np.testing.assert_array_equal(
        CL.skyhook(qd, carrier, gain, on_off=True), [MAX[0], MAX[1], OFF[2], MAX[3]]
    )
    # a large ratio saturates at c_max
    assert CL.skyhook([1e-6] * 4, [1.0] * 4, [1.0] * 4)[0] == MAX[0]


def test_groundhook_hand_cases() -> None:
    qd = np.array([0.5, -0.2, 0.1, 0.02])
    carrier = np.array([-0.05, 0.01, 0.02, 0.0])
    gain = np.full(4, 50.0)
    # r·qd < 0 on joints 0, 1: c = -c_g·r/qd = 50·0.05/0.5, 50·0.01/0.2
    np.testing.assert_allclose(CL.groundhook(qd, carrier, gain), [5.0, 2.5, OFF[2], OFF[3]])


def test_balance_and_lyapunov_hand_cases() -> None:
    q = np.array([0.1, 0.1, -0.1, 0.01])
    qd = np.array([0.2, -0.2, -0.2, -0.01])
    np.testing.assert_array_equal(CL.balance(q, qd), [MAX[0], OFF[1], MAX[2], OFF[3]])
    # K = 4, I = 1 -> omega = 2; zeta = 0.5 -> switching line qd·(q + qd) > 0
    k, m = np.full(4, 4.0), np.ones(4)
    q = np.array([1.0, 1.0, 1.0, -1.0])
    qd = np.array([-2.0, -0.5, 0.5, 0.5])
    # -2·(1-2) = 2 > 0: on | -0.5·0.5 < 0: off | 0.5·1.5 > 0: on | 0.5·(-0.5) < 0: off
    np.testing.assert_array_equal(
        CL.lyapunov(q, qd, zeta=0.5, stiffness=k, inertia=m), [MAX[0], OFF[1], MAX[2], OFF[3]]
    )
    # P solves AᵀP + PA = -Q for A = [[0, 1], [-ω², -2ζω]], Q = diag(ω², 1)
    zeta = 0.7
    p12, p22 = CL.lyapunov_weights(zeta)
    for w, a12, a22 in zip(CL.natural_frequency(), p12, p22, strict=True):
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]])
        p = np.array([[w * w * a22 + 2.0 * zeta * w * a12, a12], [a12, a22]])
        np.testing.assert_allclose(a.T @ p + p @ a, -np.diag([w * w, 1.0]), atol=1e-12)
        assert np.all(np.linalg.eigvalsh(p) > 0)
    # limits: zeta -> inf is balance logic, zeta -> 0 is always c_max while moving
    rng = np.random.default_rng(2)
    q, qd = rng.normal(size=(2, 500, 4))
    for a, b in zip(q, qd, strict=True):
        np.testing.assert_array_equal(CL.lyapunov(a, b, zeta=1e9), CL.balance(a, b))
        np.testing.assert_array_equal(CL.lyapunov(a, b, zeta=1e-9), MAX)
    with pytest.raises(ValueError, match="zeta"):
        CL.lyapunov(q[0], qd[0], zeta=0.0)


def test_carrier_rates_follow_the_joint_axes() -> None:
    w = np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(CL.carrier_rates(np.zeros(4), np.zeros(4), w), [0.1, 0.2, 0.3, 0])
    np.testing.assert_allclose(CL.carrier_rates(np.zeros(4), np.zeros(4), None), np.zeros(4))
    # Gyro-X at 90°: the Gyro-Y axis is the base's Z axis, the Gyro-Z axis its -Y axis
    q = np.array([math.pi / 2, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(CL.carrier_rates(q, np.zeros(4), w), [0.1, 0.3, -0.2, 0], atol=1e-15)
    # Gyro-Y at 90°: the Gyro-Z axis is the base's X axis, and Gyro-X turns about it too
    q = np.array([0.0, math.pi / 2, 0.0, 0.0])
    qd = np.array([0.7, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(CL.carrier_rates(q, qd, w), [0.1, 0.2, 0.1 + 0.7, 0], atol=1e-15)


# ------------------------------------------------------------------ rate estimator
def test_rate_estimator_quantised_sine_error_bound() -> None:
    """17-bit encoder and 1 µm scale, 100 Hz with ±3 ms jitter and 10 % lost samples."""
    rng = np.random.default_rng(3)
    res = np.array([2 * math.pi / 2**17] * 3 + [1e-6])
    amp = np.array([0.5, 0.3, 0.8, 0.02])
    freq = np.array([0.5, 0.25, 1.0, 1.7])  # Hz; Slide-Z near its 10.5 rad/s
    est = RateEstimator(resolution=res, bandwidth_hz=10.0)
    tau = est.rate_delay
    # the documented steady state: alpha-beta gains of the 10 Hz Butterworth poles
    a = 2 * math.pi * 10.0 * 0.01 / math.sqrt(2)
    alpha = 1 - math.exp(-2 * a)
    beta = 2 - alpha - 2 * math.exp(-a) * math.cos(a)
    np.testing.assert_allclose(est.steady_state_gains(), ([alpha] * 4, [beta] * 4), rtol=1e-3)
    np.testing.assert_allclose(tau, 0.01 * (alpha / beta - 0.5), rtol=1e-3)
    assert 0.017 < tau[0] < 0.0225  # below the continuous-time value sqrt(2)/(2*pi*f_b)
    err, err_delayed = [], []
    for tk in np.arange(0.0, 6.0, 0.01):
        stamps = tk + rng.uniform(-0.003, 0.003, 4)
        z = np.round(amp * np.sin(2 * math.pi * freq * stamps) / res) * res
        est.update(stamps, z, valid=rng.random(4) > 0.1)
        if tk > 0.5:
            assert np.all(est.ready)
            w = 2 * math.pi * freq
            err.append(np.abs(est.v - amp * w * np.cos(w * est.stamp)))
            err_delayed.append(np.abs(est.v - amp * w * np.cos(w * (est.stamp - tau))))
    peak_rate = amp * 2 * math.pi * freq
    sigma = 2**0.25 * res / math.sqrt(12) * (2 * math.pi * 10.0) ** 1.5 * math.sqrt(0.01)
    # against the delayed rate: the jitter and the lost samples move the delay by a few
    # ms (0.2·f/f_b of the peak rate covers 3 ms at 10 Hz), plus 5 sigma of quantisation
    worst = np.max(err_delayed, axis=0)
    assert np.all(worst < 0.2 * freq / 10.0 * peak_rate + 5 * sigma), (worst / peak_rate, sigma)
    # against the rate itself: the delay's share 2*pi*f*tau on top
    worst = np.max(err, axis=0)
    assert np.all(worst < (2 * math.pi * freq * tau + 0.2 * freq / 10.0) * peak_rate + 5 * sigma)


def test_rate_estimator_scalar_path_equals_vectorised_and_handles_stamps() -> None:
    rng = np.random.default_rng(4)
    a, b = RateEstimator(), RateEstimator()
    t = 0.0
    for _ in range(300):
        t += rng.uniform(0.002, 0.03)
        z = rng.normal(size=4) * 0.01 + t
        valid = rng.random(4) > 0.3
        a.update(t, z, valid)
        for i in np.flatnonzero(valid):
            b.update_one(int(i), t, float(z[i]))
    for name in ("x", "v", "p11", "p12", "p22", "stamp"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(a.samples, b.samples)

    est = RateEstimator(max_gap=0.1)
    for k in range(50):  # a ramp of 0.2 rad/s (m/s) on every joint
        est.update(0.01 * k, 0.2 * 0.01 * k)
    np.testing.assert_allclose(est.v, 0.2, atol=2e-3)
    before = (est.x.copy(), est.v.copy(), est.samples.copy())
    est.update(0.49, 5.0)  # duplicate stamp: ignored
    est.update(0.45, 5.0)  # out of order: ignored
    np.testing.assert_array_equal(est.x, before[0])
    np.testing.assert_array_equal(est.samples, before[2])
    est.update(0.80, 1.0, valid=[True, False, False, False])  # gap 0.31 s > max_gap: restart
    assert est.x[0] == 1.0 and est.v[0] == 0.0 and est.samples[0] == 1 and not est.ready[0]
    assert est.v[1] == before[1][1]
    est.update(0.30, 2.0, valid=[False, True, False, False])  # back 0.19 s: restarted source
    assert est.x[1] == 2.0 and est.stamp[1] == 0.30
    x, v = est.predict(0.55)  # extrapolation, at most max_gap
    assert x[2] == pytest.approx(est.x[2] + est.v[2] * 0.06)
    with pytest.raises(ValueError, match="bandwidth"):
        RateEstimator(bandwidth_hz=0.0)


# ------------------------------------------------------------------ capture sequence
def _seq(**kw: object) -> CaptureSequence:
    return CaptureSequence(SequenceParameters(**kw), wall=0.0)


def _run(
    seq: CaptureSequence, t0: float, t1: float, rate: float, law: np.ndarray | None = None
) -> list:
    """Steps every 10 ms over [t0, t1) with every joint rate equal to ``rate``."""
    law = np.ones(4) if law is None else law
    out = []
    for t in np.arange(t0, t1, 0.01):
        out.append(seq.step(float(t), np.full(4, rate), law))
    return out


def test_capture_sequence_transitions() -> None:
    seq = _seq(buffer_time=0.05, hold_time=0.5, lock_engage_time=0.1)
    law = np.array([1.0, 2.0, 3.0, 50.0])
    c = _run(seq, 0.0, 1.0, 0.0, law)[-1]
    assert seq.phase is Phase.STANDBY and c.lock == RELEASED_LOCKS
    np.testing.assert_array_equal(c.damping, OFF)  # soft while waiting
    c = seq.step(1.0, [0.0, 0.0, 0.3, 0.0], law)  # Gyro-Z above 0.05 rad/s: collision
    assert seq.phase is Phase.BUFFERING
    np.testing.assert_array_equal(c.damping, OFF)
    c = seq.step(1.04, [0.3] * 4, law)
    assert seq.phase is Phase.BUFFERING
    c = seq.step(1.05, [0.3] * 4, law)
    assert seq.phase is Phase.STABILISING
    np.testing.assert_array_equal(c.damping, law)
    _run(seq, 1.06, 2.0, 0.1, law)
    assert seq.phase is Phase.STABILISING
    # quiet (below 0.005 rad/s, 0.001 m/s) from t = 2.0: LOCKING after exactly 0.5 s,
    # a rate spike in between restarts the hold timer
    _run(seq, 2.0, 2.3, 0.0005, law)
    seq.step(2.3, [0.0, 0.006, 0.0, 0.0], law)
    _run(seq, 2.31, 2.805, 0.0005, law)
    assert seq.phase is Phase.STABILISING
    c = seq.step(2.81, [0.0005] * 4, law)
    assert seq.phase is Phase.LOCKING and c.lock == ENGAGED_LOCKS
    np.testing.assert_array_equal(c.damping, MAX)
    c = seq.step(2.90, [0.0] * 4, law)
    assert seq.phase is Phase.LOCKING
    c = seq.step(2.91, [0.0] * 4, law)
    assert seq.phase is Phase.CAPTURED and c.lock == ENGAGED_LOCKS
    np.testing.assert_array_equal(c.damping, MAX)
    ok, message = seq.request_release()
    assert ok and "CAPTURED -> RELEASED" in message
    c = seq.step(3.0, [0.0] * 4, law)
    assert seq.phase is Phase.RELEASED and c.lock == RELEASED_LOCKS
    np.testing.assert_array_equal(c.damping, law)
    _run(seq, 3.01, 3.5, 0.0, law)
    assert seq.phase is Phase.RELEASED
    seq.step(3.51, [0.0] * 4, law)
    assert seq.phase is Phase.STANDBY
    phases = [b for _, b, _ in seq.transitions]
    assert phases == [
        Phase.BUFFERING,
        Phase.STABILISING,
        Phase.LOCKING,
        Phase.CAPTURED,
        Phase.RELEASED,
        Phase.STANDBY,
    ]


def test_capture_sequence_options_feedback_and_slip() -> None:
    # lock feedback ends LOCKING before the engage time
    seq = _seq(buffer_time=0.0, hold_time=0.0, lock_engage_time=1.0)
    seq.step(0.0, [1.0] * 4, np.ones(4))
    seq.step(0.01, [1.0] * 4, np.ones(4))
    assert seq.phase is Phase.STABILISING
    seq.step(0.02, [0.0] * 4, np.ones(4))
    assert seq.phase is Phase.LOCKING
    seq.step(0.03, [0.0] * 4, np.ones(4), locks_engaged=[True, True, False, True])
    assert seq.phase is Phase.LOCKING
    seq.step(0.04, [0.0] * 4, np.ones(4), locks_engaged=[True] * 4)
    assert seq.phase is Phase.CAPTURED
    # a lock that slips (joint motion while captured): law damping, locks released
    c = seq.step(0.05, [0.0, 0.2, 0.0, 0.0], np.ones(4))
    assert seq.phase is Phase.STABILISING and c.lock == RELEASED_LOCKS
    # auto_lock off: stays in STABILISING
    seq = _seq(auto_lock=False, buffer_time=0.0, hold_time=0.1)
    _run(seq, 0.0, 0.05, 1.0)
    _run(seq, 0.05, 2.0, 0.0)
    assert seq.phase is Phase.STABILISING
    # a passive preset is used in STANDBY and BUFFERING too (no switching)
    seq = _seq()
    law = P.DAMPING_2
    np.testing.assert_array_equal(seq.step(0.0, [0.0] * 4, law, passive=True).damping, law)
    np.testing.assert_array_equal(seq.step(0.01, [1.0] * 4, law, passive=True).damping, law)
    assert seq.phase is Phase.BUFFERING
    with pytest.raises(ValueError, match="lock_rate"):
        SequenceParameters(lock_rate=np.full(4, 1.0))
    with pytest.raises(ValueError, match="failsafe_damping"):
        SequenceParameters(failsafe_damping=np.array([1.0, 1.0, math.nan, 1.0]))


def test_failsafe_timing_and_recovery() -> None:
    seq = _seq(sensor_timeout=0.25)
    # no sensor ever: FAILSAFE once the timeout has passed since construction (wall 0)
    assert not seq.watchdog(0.25, [math.nan] * 4)
    assert seq.watchdog(0.2501, [math.nan] * 4) and seq.phase is Phase.FAILSAFE
    assert "gyro_x, gyro_y, gyro_z, slide_z" in seq.reason
    c = seq.command(np.ones(4))
    np.testing.assert_array_equal(c.damping, CL.CRITICAL_DAMPING)  # documented default
    assert c.lock == RELEASED_LOCKS  # nothing was locked: nothing is engaged blind
    assert seq.watchdog(1.0, [0.9, 0.95, 0.99, 1.0]) and seq.phase is Phase.STANDBY

    # captured: the locks stay engaged through FAILSAFE, one silent sensor is enough
    seq = _seq(buffer_time=0.0, hold_time=0.0, lock_engage_time=0.0)
    for t, rate in ((0.0, 1.0), (0.01, 1.0), (0.02, 0.0), (0.03, 0.0)):
        seq.step(t, [rate] * 4, np.ones(4))
    assert seq.phase is Phase.CAPTURED
    arrivals = np.array([10.0, 10.0, 10.0, 10.0])
    assert not seq.watchdog(10.2, arrivals)
    arrivals[:3] = 10.2
    assert not seq.watchdog(10.25, arrivals)
    assert seq.watchdog(10.26, arrivals) and seq.phase is Phase.FAILSAFE
    assert "slide_z" in seq.reason and "gyro_x" not in seq.reason
    c = seq.step(10.3, [5.0] * 4, np.ones(4))  # no transitions while FAILSAFE
    assert seq.phase is Phase.FAILSAFE and c.lock == ENGAGED_LOCKS
    np.testing.assert_array_equal(c.damping, CL.CRITICAL_DAMPING)
    arrivals[3] = 10.4
    assert seq.watchdog(10.45, arrivals) and seq.phase is Phase.CAPTURED
    assert seq.locks == ENGAGED_LOCKS

    # release during FAILSAFE: locks released at once, RELEASED when the sensors return
    assert seq.watchdog(11.0, arrivals) and seq.phase is Phase.FAILSAFE
    ok, message = seq.request_release()
    assert ok and "FAILSAFE" in message and seq.command(np.ones(4)).lock == RELEASED_LOCKS
    assert seq.watchdog(11.1, [11.05] * 4) and seq.phase is Phase.RELEASED

    # BUFFERING interrupted by FAILSAFE resumes in STABILISING
    seq = _seq()
    seq.step(0.0, [1.0] * 4, np.ones(4))
    assert seq.phase is Phase.BUFFERING
    seq.watchdog(1.0, [0.0] * 4)
    seq.watchdog(1.1, [1.05] * 4)
    assert seq.phase is Phase.STABILISING


def test_sample_history_interpolates_and_ignores_old_samples() -> None:
    h = SampleHistory(size=3)
    assert h.at(1.0) is None
    h.push(1.0, [0.0, 10.0])
    h.push(2.0, [1.0, 20.0])
    h.push(1.5, [9.0, 9.0])  # out of order: ignored
    np.testing.assert_allclose(h.at(1.25), [0.25, 12.5])
    np.testing.assert_allclose(h.at(0.0), [0.0, 10.0])  # clamped
    h.push(3.0, [2.0, 30.0])
    h.push(4.0, [3.0, 40.0])  # the oldest (t = 1) drops out
    assert len(h) == 3 and h.latest_stamp == 4.0
    np.testing.assert_allclose(h.at(1.0), [1.0, 20.0])

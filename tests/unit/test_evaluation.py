"""dock evaluate: the pure metric functions against synthetic signals with known answers
(the end-to-end run through the real nodes is tests/graph/test_evaluate_nodes.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dock_common.units import DEG
from dock_sim import evaluation as ev


def _rotz(angle: float) -> np.ndarray:
    return np.array(
        [
            [math.cos(angle), -math.sin(angle), 0.0],
            [math.sin(angle), math.cos(angle), 0.0],
            [0.0, 0.0, 1.0],
        ]
    )


def test_quat_rotate_matches_rotation_matrix() -> None:
    a = 0.7
    quat = np.array([[math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]] * 2)
    v = np.array([[1.0, 2.0, 3.0], [0.0, -1.0, 0.5]])
    np.testing.assert_allclose(ev.quat_rotate(quat, v), v @ _rotz(a).T, atol=1e-12)
    # a norm is frame independent
    np.testing.assert_allclose(
        np.linalg.norm(ev.quat_rotate(quat, v), axis=1), np.linalg.norm(v, axis=1)
    )


def test_match_stamps_pairs_equal_stamps_only() -> None:
    ta = np.array([0.0, 0.01, 0.02, 0.03, 0.05])
    tb = np.array([0.01, 0.02, 0.04, 0.05])
    ia, ib = ev.match_stamps(ta, tb)
    assert ia.tolist() == [1, 2, 4] and ib.tolist() == [0, 1, 3]


def test_peaks_settling_and_capture_of_a_decaying_oscillation() -> None:
    t = np.arange(0.0, 20.0, 0.001)
    zeta_w, w = 0.5, 2 * math.pi  # envelope e^{-0.5 t}
    x = np.exp(-zeta_w * t) * np.sin(w * t)
    q = np.stack([x * 0.5, x * 0.2, x * 0.8, x * 0.01], axis=1)
    qd = np.gradient(q, t, axis=0)
    peaks = ev.joint_peaks(q)
    np.testing.assert_allclose(peaks / np.array([0.5, 0.2, 0.8, 0.01]), peaks[0] / 0.5)
    settle = ev.settling_times(t, q)
    # envelope reaches 2 % of the first peak (≈ e^{-0.5·0.23}) near ln(50·0.89)/0.5 ≈ 7.6 s
    expected = math.log(peaks[0] / 0.5 / 0.02) / zeta_w
    for s in settle:
        assert s == pytest.approx(expected, abs=0.6)
    # the rest time (JSON only): slowest limit Gyro-Z, 0.8·2π·e^{-0.5t} < 1 deg/s
    from dock_sim.response_times import rest_time

    assert rest_time(t, qd) == pytest.approx(2 * math.log(0.8 * w / DEG), abs=0.6)
    # capture: all four locks engaged from 5 s on (DamperState at 100 Hz); the offsets the
    # locks hold are the joints then
    ds_t = np.arange(0.0, 20.0, 0.01)
    locks = np.where(ds_t[:, None] < 4.9, 0, np.where(ds_t[:, None] < 5.0 - 1e-9, 1, 2))
    tc, off = ev.capture(ds_t, np.broadcast_to(locks, (ds_t.size, 4)), t, q, 0.0)
    assert tc == pytest.approx(5.0)
    np.testing.assert_allclose(off, q[np.searchsorted(t, 5.0 - 1e-9)])


def test_capture_none_while_a_lock_slips_and_settled_none_at_the_end() -> None:
    t = np.linspace(0, 5, 501)
    q = np.stack([np.sin(3 * t)] * 4, axis=1)
    slipping = np.tile([2, 2, 3, 2], (t.size, 1))  # one lock never holds
    assert ev.capture(t, slipping, t, q, 0.0) == (None, None)
    assert ev.settling_times(t, q)[0] is None  # undamped: never settles
    pulse = np.stack([np.where(t < 1.0, np.sin(math.pi * t), 0.0)] * 4, axis=1)
    assert ev.settling_times(t, pulse)[0] == pytest.approx(0.99, abs=0.011)


def test_peak_velocity_change_and_angular_acceleration() -> None:
    v = np.array([[1.0, 0.0, 0.0], [1.0, 3.0, 4.0], [1.0, 0.0, 1.0]])
    assert ev.peak_velocity_change(v) == pytest.approx(5.0)
    t = np.array([0.0, 0.01, 0.02, 0.03])
    w = np.array([[0.0, 0, 0], [0.1, 0, 0], [0.1, 0, 0], [0.1, 0.2, 0]])
    ta, acc = ev.angular_acceleration(t, w)
    np.testing.assert_allclose(ta, t[1:])
    np.testing.assert_allclose(acc, [10.0, 0.0, 20.0])


def test_lock_jolt_ratio() -> None:
    t = np.arange(0.0, 3.0, 0.01)
    w = np.zeros((t.size, 3))
    w[t > 1.0 + 1e-9, 0] = 0.5  # collision step at 1.0 s: 50 rad/s² over one sample
    w[t > 2.0 + 1e-9, 0] = 0.6  # lock step at 2.0 s: 10 rad/s²
    j = ev.lock_jolt(t, w, 1.0, 2.0)
    assert j["collision_peak"] == pytest.approx(50.0)
    assert j["lock_peak"] == pytest.approx(10.0)
    assert j["ratio"] == pytest.approx(0.2)
    assert ev.lock_jolt(t, w, 1.0, None)["ratio"] is None
    assert ev.lock_jolt(t, w, 1.0, 0.5)["ratio"] is None  # locked before the collision


def test_first_lock_and_coverage() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    locks = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0], [2, 2, 2, 2]])
    assert ev.first_lock_time(t, locks, 0.5) == 2.0
    assert ev.first_lock_time(t, locks * 0, 0.5) is None
    ts = np.concatenate([np.arange(0, 1.0, 0.01), np.arange(1.5, 2.0, 0.01)])
    c = ev.coverage(ts, 0.0, 2.0)
    assert c["data_coverage"] == pytest.approx(0.75, abs=0.01)
    assert c["largest_gap_s"] == pytest.approx(0.5, abs=0.011)


def test_mechanism_state_layout_and_rigid_rate_of_a_rigid_spin() -> None:
    """All joints at rest and the base spinning about its axis: ω_rigid = ω_base."""
    n = 3
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    w = np.tile([0.0, 0.0, 0.1], (n, 1))
    s = ev.mechanism_states(
        quat, np.zeros((n, 3)), np.zeros((n, 3)), w, np.zeros((n, 4)), np.zeros((n, 4))
    )
    assert s.shape == (n, 23)
    np.testing.assert_allclose(s[:, 13], 0.1)
    from dock_sim.metrics import rigid_body_rate

    np.testing.assert_allclose(rigid_body_rate(s), w, atol=1e-12)


def test_markdown_table_marks_amplitudes() -> None:
    r = {
        "peaks": [60 * DEG, 10 * DEG, 10 * DEG, 0.030],
        "above_control_amplitude": [True, False, False, True],
        "above_limited_amplitude": [False, False, False, True],
        "capture_offsets": None,
        "base_peak_rate": 0.05,
        "base_peak_dv": 0.08,
        "locked": False,
        "settling_s": [1.0, None, 2.0, 3.0],
        "capture_s": None,
        "simulated_s": 10.0,
        "base_relative_settling_s": None,
        "energy_damper_j": 1.0,
        "energy_lock_j": 0.0,
        "first_lock_s": None,
        "jolt_ratio": None,
        "data_coverage": 1.0,
        "largest_gap_s": 0.0,
        "failsafe_after_collision": 0,
    }
    text = ev.markdown_table({"m": r})
    assert "60.0!/10.0/10.0/30.0!!" in text and "> 10.0" in text and "1.0/>10/2.0/3.0" in text


def test_ros_value_makes_numeric_lists_uniform() -> None:
    from dock_tools.commands.evaluate import ros_value

    assert ros_value("[1.6,4.0,0.8,80]") == "[1.6,4.0,0.8,80.0]"
    assert ros_value("[1,2,3,4]") == "[1,2,3,4]"
    assert ros_value("skyhook") == "skyhook" and ros_value("2.5") == "2.5"

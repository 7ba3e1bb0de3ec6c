"""dock_sim.response_times, the suite's one definition of settling, rest and capture time,
against answers known in closed form (an exponential, a decaying sine whose last crossing is
found by root finding, steps) and hand-made lock sequences (no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from dock_sim.response_times import LOCK_ENGAGED, capture_time, rest_time, settling_time


def test_settling_time_of_an_exponential_is_tau_ln_50() -> None:
    tau = 0.8
    t = np.arange(0.0, 10.0, 1e-3)
    ts = settling_time(t, 3.0 * np.exp(-t / tau))
    assert ts == pytest.approx(tau * math.log(50.0), abs=1e-5)
    # the fraction is a parameter: 5 % → tau ln 20
    assert settling_time(t, np.exp(-t / tau), fraction=0.05) == pytest.approx(
        tau * math.log(20.0), abs=1e-5
    )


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
    assert settling_time(t, step, hold=0.0) == pytest.approx(9.5, abs=0.011)
    assert settling_time(t, step) is None  # ... which is within the 1 s hold of it
    assert settling_time(t, np.full_like(t, 2.0), reference=2.0) == 0.0
    assert settling_time([], []) is None
    with pytest.raises(ValueError):
        settling_time(t, step, fraction=0.0)


def test_settling_time_interpolates_between_samples() -> None:
    # |x| = 1 − t/10 on a coarse grid: the 2 % band (0.02) is crossed at t = 9.8 exactly,
    # between the samples at 9.5 and 10.0 (a last-sample-outside rule would say 9.5)
    t = np.arange(0.0, 20.5, 0.5)
    x = np.clip(1.0 - t / 10.0, 0.0, None)
    assert settling_time(t, x) == pytest.approx(9.8, abs=1e-12)
    assert settling_time(t, x, t_from=5.0) == pytest.approx(9.9, abs=1e-12)  # peak 0.5


def test_rest_time_of_a_slide_moving_until_3_s() -> None:
    t = np.linspace(0, 10, 10001)
    rates = np.zeros((t.size, 4))
    rates[t < 3.0, 3] = 0.01  # 10 mm/s, above the 1 mm/s limit
    rates[t < 2.0, 0] = math.radians(0.5)  # 0.5 deg/s, below the 1 deg/s limit
    assert rest_time(t, rates) == pytest.approx(3.0, abs=1e-3)
    rates[-1, 0] = 1.0
    assert rest_time(t, rates) is None  # still moving at the end
    assert rest_time(t, np.zeros_like(rates)) == 0.0
    assert rest_time([], np.zeros((0, 4))) is None


def test_capture_time_is_all_four_locks_engaged_for_good() -> None:
    e = LOCK_ENGAGED
    t = np.arange(8.0)
    locks = np.array(
        [
            [0, 0, 0, 0],
            [1, 1, 0, 0],
            [e, e, 1, 1],
            [e, e, e, e],
            [e, 3, e, e],  # Gyro-Y slips: not captured for good yet
            [e, e, e, e],
            [e, e, e, e],
            [e, e, e, e],
        ]
    )
    assert capture_time(t, locks) == 5.0
    assert capture_time(t[:5], locks[:5]) is None  # not all engaged at the last sample
    assert capture_time(t[:4], locks[:4]) == 3.0
    assert capture_time(t, np.full((8, 4), e)) == 0.0
    assert capture_time(t, np.full((8, 4), e), t_from=2.5) == 3.0  # before the collision
    assert capture_time([], np.zeros((0, 4))) is None

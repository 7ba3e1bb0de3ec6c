"""dock_sim.signals: peaks, the odometry rotation (against scipy), lock events and
sample gaps, on hand-made signals with known answers (no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dock_sim.signals import break_gaps, find_gaps, lock_events, peak, quat_rotate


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
    ev = [(e.time, e.joint, e.before, e.after) for e in lock_events(t, s, ("gyro_x", "slide_z"))]
    assert ev == [
        (1.0, "gyro_x", "released", "engaging"),
        (2.0, "gyro_x", "engaging", "engaged"),
        (4.0, "slide_z", "released", "slipping"),
        (5.0, "gyro_x", "engaged", "released"),
    ]


def test_gaps_are_found_and_broken() -> None:
    t = np.concatenate([np.arange(0, 100) * 0.01, 2.0 + np.arange(0, 100) * 0.01])
    assert find_gaps(t) == [pytest.approx((0.99, 2.0))]
    tb, yb = break_gaps(t, np.ones((t.size, 2)))
    assert tb.size == t.size + 1 and np.isnan(yb[100]).all() and np.all(np.diff(tb) > 0)
    assert find_gaps(np.arange(10.0)) == []

"""The compiled controller (dock_controller.controller_kernel) against the Python one.

The oracle is the controller as it was written in Python before issue 20 compiled it
(tests/reference/python_controller: control laws, rate estimator, capture sequence
with the rate and swing strategies, ControllerCore). Random inputs go into both:
random joint states into every law; random stamped samples (with duplicates, gaps,
jumps back and resolution changes) into the rate estimator; random sample streams
(joint motions, base rates, lock codes, silent sensors, release requests, setting
changes) into ControllerCore, every mode with both lock strategies. Checked: the
same laws' outputs, filter states, commands, phases, lock commands and transition
texts.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from dock_controller import control_laws as CL
from dock_controller.controller_core import ControllerCore
from dock_controller.controller_settings import PARAMETERS
from dock_controller.rate_estimator import RateEstimator

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reference.python_controller import control_laws as PCL  # noqa: E402
from reference.python_controller.controller_core import ControllerCore as PyCore  # noqa: E402
from reference.python_controller.rate_estimator import RateEstimator as PyEstimator  # noqa: E402

RES = np.array([2 * math.pi / 2**17] * 3 + [1e-6])


def _values(**changes: object) -> dict[str, object]:
    return {p.name: p.default for p in PARAMETERS} | dict(changes)


@pytest.mark.parametrize("mode", CL.MODES)
def test_every_law_gives_the_python_law_on_random_states(mode: str) -> None:
    rng = np.random.default_rng(abs(hash(mode)) % 2**32)
    params = CL.LawParameters(
        passive_damping=rng.uniform(0.0, 12.0, 4) * np.array([1, 1, 1, 20]),
        skyhook_gain=rng.uniform(0.0, 10.0, 4),
        groundhook_gain=rng.uniform(0.0, 100.0, 4),
        lyapunov_zeta=float(rng.uniform(0.1, 10.0)),
    )
    py = PCL.LawParameters(
        passive_damping=params.passive_damping,
        skyhook_gain=params.skyhook_gain,
        groundhook_gain=params.groundhook_gain,
        lyapunov_zeta=params.lyapunov_zeta,
    )
    for _ in range(300):
        q, qd = rng.normal(0.0, 0.3, 4), rng.normal(0.0, 0.5, 4)
        qd[rng.random(4) < 0.1] = 0.0  # the qd = 0 branches
        w = rng.normal(0.0, 0.05, 3) if rng.random() < 0.8 else None
        carrier = CL.carrier_rates(q, qd, w)
        np.testing.assert_allclose(carrier, PCL.carrier_rates(q, qd, w), rtol=0, atol=1e-15)
        got = CL.command(mode, q, qd, carrier, params)
        want = PCL.command(mode, q, qd, carrier, py)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)


def test_the_rate_estimator_follows_the_python_filter_on_irregular_stamps() -> None:
    rng = np.random.default_rng(7)
    ours, theirs = (
        RateEstimator(bandwidth_hz=8.0, noise_std=1e-5),
        PyEstimator(bandwidth_hz=8.0, noise_std=1e-5),
    )
    t = np.zeros(4)
    for k in range(3000):
        j = int(rng.integers(4))
        step = rng.choice(
            [0.01, 0.0, -0.005, 0.3, -0.2, 0.013], p=[0.8, 0.05, 0.05, 0.03, 0.02, 0.05]
        )
        t[j] += step
        z = math.sin(t[j] * (j + 1)) + rng.normal(0.0, 1e-4)
        if k % 500 == 250:
            res = float(RES[j] * rng.uniform(0.5, 2.0))
            ours.set_resolution(j, res)
            theirs.set_resolution(j, res)
        ours.update_one(j, float(t[j]), z)
        theirs.update_one(j, float(t[j]), z)
        for name in ("x", "v", "p11", "p12", "p22", "stamp", "samples"):
            np.testing.assert_allclose(getattr(ours, name), getattr(theirs, name), rtol=1e-12)
    tq = float(t.max() + 0.02)
    for a, b in zip(ours.predict(tq), theirs.predict(tq), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12)
    np.testing.assert_allclose(ours.rate_delay, theirs.rate_delay, rtol=1e-12)


def _stream(rng: np.random.Generator, n: int) -> list[dict[str, object]]:
    """A random sample stream: a collision-like decaying motion plus noise, base
    rates, lock codes following the lock command with a lag, silent sensors,
    release requests."""
    amp = rng.uniform(0.05, 0.5, 4) * np.array([1, 1, 1, 0.05])
    omega = rng.uniform(1.0, 11.0, 4)
    decay = rng.uniform(0.2, 2.0)
    out = []
    for k in range(1, n + 1):
        t = k * 0.01
        s = max(t - 0.1, 0.0)
        q = amp * math.exp(-s / decay) * np.sin(omega * s) + rng.normal(0.0, 1e-5, 4)
        out.append(
            {
                "t": t,
                "q": np.round(q / RES) * RES,
                "silent": int(rng.integers(4)) if rng.random() < 0.01 else -1,
                "w": rng.normal(0.0, 0.02, 3),
                "codes": rng.integers(0, 4, 4) if rng.random() < 0.3 else None,
                "release": rng.random() < 0.003,
            }
        )
    return out


@pytest.mark.parametrize("strategy", ["rate", "swing"])
@pytest.mark.parametrize("mode", CL.MODES)
def test_controller_core_gives_the_python_core_commands(mode: str, strategy: str) -> None:
    rng = np.random.default_rng(abs(hash((mode, strategy))) % 2**32)
    values = _values(mode=mode, lock_strategy=strategy, hold_time=0.2, sensor_timeout=0.05)
    ours, theirs = ControllerCore(PARAMETERS.settings(values)), PyCore(values)
    codes = np.zeros(4, dtype=np.int64)
    silent_until, silent_joint = -1.0, -1
    for k, x in enumerate(_stream(rng, 600)):
        t = float(x["t"])
        if int(x["silent"]) >= 0 and t > silent_until:
            silent_joint, silent_until = int(x["silent"]), t + 0.08  # FAILSAFE and back
        for core in (ours, theirs):
            for j in range(4):
                if not (j == silent_joint and t < silent_until):
                    core.joint_sample(j, t, float(x["q"][j]), float(RES[j]), t)
            core.base_rate_sample(t, x["w"], t)
            core.lock_state_sample(codes if x["codes"] is None else x["codes"], t)
        if x["release"]:
            a, b = ours.release(t), theirs.release(t)
            assert a[:2] == b[:2]
        changed = [core.watchdog(t) for core in (ours, theirs)]
        assert changed[0] == changed[1]
        a, b = ours.tick(t), theirs.tick(t)
        assert (a is None) == (b is None), k
        if a is None:
            a, b = ours.failsafe_command(), theirs.failsafe_command()
        assert a.phase.value == b.phase.value, (k, a.phase, b.phase)
        assert a.lock == b.lock and a.sensor_stamp == b.sensor_stamp, k
        np.testing.assert_allclose(a.damping, b.damping, rtol=1e-13, atol=0)
        assert ours.wants_lock_feedback == theirs.wants_lock_feedback
        # the plant's locks follow the command with a lag (feedback for the swing rule)
        codes = np.where(np.array(a.lock), 2, 0) if rng.random() < 0.5 else codes
        if k == 300:  # a setting changed on the fly
            changed = {"lyapunov_zeta": 2.0, "rate_filter_bandwidth": 12.0}
            ours.configure(PARAMETERS.replace(ours.settings, changed))
            theirs.configure(changed)
    got = [(a.value, b.value, r) for a, b, r in ours.sequence.transitions]
    want = [(a.value, b.value, r) for a, b, r in theirs.sequence.transitions]
    assert got == want
    assert len(got) > 0

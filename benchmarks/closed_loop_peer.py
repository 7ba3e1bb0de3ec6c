"""A MuJoCo + Python closed loop: the peer of bench_closed_loop.py's offline case.

What a new user would write with MuJoCo's Python bindings for the same closed loop:
one ``mujoco.MjData`` of the mechanism twin of tests/reference/mujoco_dock.py (RK4 at
a fixed step), the Section 5.1 pulse through its ``load`` actuator for the first
10 ms, and every 10 ms (100 Hz) a controller in numpy:

* the sensors: the joint positions rounded to the 17-bit encoders' and the 1 µm
  scale's counts (the rates taken from ``qvel``, an ideal rate sensor: less work than
  our Kalman estimator);
* the law: the Lyapunov law with the same weights as ours (lyapunov_zeta 3, the
  linearised model of Table 2 and the Table 6 springs), off-state during the 50 ms
  buffering, clipped to the MR range;
* the MR lag: the same first-order lag (time constant of dock_common.paper_tables)
  evaluated at every MuJoCo step and written into ``model.dof_damping``.

It has no locks and no capture sequence (the 5 s after the pulse are damping only),
so it does less than our loop per tick. Peaks: the largest |q| of every joint, cubic
Hermite interpolation inside each step (mujoco_peer.hermite_peaks), as the Kane side
interpolates inside its steps.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import mujoco
import numpy as np

from dock_common import paper_tables as P
from dock_controller.control_laws import lyapunov_weights

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from mujoco_peer import FORCE, PULSE, TORQUE, hermite_peaks  # noqa: E402
from reference.mujoco_dock import JOINT_NAMES, build_model  # noqa: E402

RES = np.array([2.0 * math.pi / 2**17] * 3 + [1e-6])
TICK = 0.01
BUFFER = 0.05


class MujocoClosedLoop:
    """The peer: :meth:`run` integrates ``duration`` seconds and returns the peaks."""

    def __init__(self, timestep: float) -> None:
        self.h = float(timestep)
        self.model = build_model(
            P.STIFFNESS_TABLE6,
            P.DAMPING_1,
            self.h,
            "RK4",
            load=np.concatenate([FORCE, TORQUE]),
        )
        m = self.model
        jnt = [m.joint(n).id for n in JOINT_NAMES]
        self.qadr = np.array([int(m.jnt_qposadr[j]) for j in jnt])
        self.dadr = np.array([int(m.jnt_dofadr[j]) for j in jnt])
        self.data = mujoco.MjData(m)
        self.p12, self.p22 = lyapunov_weights(3.0)
        self.c_off, self.c_max = P.MR_DAMPING_OFF, P.MR_DAMPING_MAX
        self.tau = P.MR_TIME_CONSTANT

    def run(self, duration: float) -> np.ndarray:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        n_steps = int(round(duration / self.h))
        per_tick = int(round(TICK / self.h))
        n_pulse = int(round(PULSE / self.h))
        n_off = int(round((BUFFER + TICK) / TICK))  # ticks with the off-state (to t = 60 ms)
        qs = np.empty((n_steps + 1, 4))
        vs = np.empty((n_steps + 1, 4))
        qs[0], vs[0] = d.qpos[self.qadr], d.qvel[self.dadr]
        c0 = self.c_off.copy()
        target = self.c_off.copy()
        t0 = 0.0
        for i in range(n_steps):
            t = i * self.h
            if i % per_tick == 0 and i > 0:  # the controller's tick
                q = np.rint(d.qpos[self.qadr] / RES) * RES
                qd = d.qvel[self.dadr].copy()
                if i // per_tick <= n_off:  # by tick index: t = i·h rounds either way
                    law = self.c_off
                else:
                    law = np.where(
                        qd * (self.p12 * q + self.p22 * qd) > 0.0, self.c_max, self.c_off
                    )
                c0 = target + (c0 - target) * math.exp(-(t - t0) / self.tau)
                target, t0 = np.clip(law, self.c_off, self.c_max), t
            m.dof_damping[self.dadr] = target + (c0 - target) * math.exp(-(t - t0) / self.tau)
            d.ctrl[0] = 1.0 if i < n_pulse else 0.0
            mujoco.mj_step(m, d)
            qs[i + 1], vs[i + 1] = d.qpos[self.qadr], d.qvel[self.dadr]
        return hermite_peaks(qs[None], vs[None], self.h)[0]


def step_error(timestep: float, duration: float, refine: int = 10) -> np.ndarray:
    """|peaks at ``timestep`` − peaks at timestep/refine| (4,) in deg x3 and mm: how
    far the peer's step is from converged, judged as bench_sim.py judges a step (the
    1e-3 deg | mm bar)."""
    coarse = MujocoClosedLoop(timestep).run(duration)
    fine = MujocoClosedLoop(timestep / refine).run(duration)
    d = np.abs(coarse - fine)
    return np.concatenate([np.degrees(d[:3]), [d[3] * 1e3]])

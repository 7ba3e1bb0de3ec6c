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
* the MR lag: the same first-order lag (time constant of dock_common.paper_tables),
  as our plant has it, continuous in time (dock_sim.kane_model.device_damping, at every
  integrator stage): each MR damper is a MuJoCo ``general`` actuator on its joint with
  ``dyntype="filter"`` (its activation, the coefficient, follows
  ċ = (c_target − c)/τ, integrated by RK4 with the joints) and the affine gain
  −q̇ (force −c·q̇); numpy sets ``ctrl`` to the clipped target at every tick. (Writing
  the lagged coefficient into ``model.dof_damping`` before every step, the first
  version, holds it over each step: an error first order in the step, 0.55 deg at
  5 ms, 0.10 at 1 ms, so the peer could not meet the 1e-3 bar at any step it could
  afford; this converges at RK4's order.)

It has no locks and no capture sequence (the 5 s after the pulse are damping only),
so it does less than our loop per tick. Peaks: the largest |q| of every joint, cubic
Hermite interpolation inside each step (mujoco_peer.hermite_peaks), as the Kane side
interpolates inside its steps. :func:`choose_step` picks the largest step of a list
whose step error (:func:`step_error`) meets the 1e-3 deg | mm bar on every joint.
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
from reference.mujoco_dock import JOINT_NAMES, build_mjcf  # noqa: E402

RES = np.array([2.0 * math.pi / 2**17] * 3 + [1e-6])
TICK = 0.01
BUFFER = 0.05
#: Candidate RK4 steps [s], largest first; each divides the 10 ms tick and the pulse.
STEPS = (10e-3, 5e-3, 2.5e-3, 1e-3, 0.5e-3, 0.25e-3)
BAR = 1e-3  # deg | mm, bench_sim.py's accuracy bar


def _mr_actuators(tau: float) -> str:
    """One filter actuator per joint: activation = the MR coefficient, force −c·q̇."""
    return "".join(
        f'\n    <general name="mr_{n}" joint="{n}" dyntype="filter" dynprm="{tau!r}" '
        'gaintype="affine" gainprm="0 0 -1" biastype="none" ctrllimited="false" '
        'forcelimited="false" actlimited="false"/>'
        for n in JOINT_NAMES
    )


class MujocoClosedLoop:
    """The peer: :meth:`run` integrates ``duration`` seconds and returns the peaks."""

    def __init__(self, timestep: float) -> None:
        self.h = float(timestep)
        for span, what in ((TICK, "the 10 ms tick"), (PULSE, "the pulse")):
            n = round(span / self.h) if 0 < self.h < math.inf else 0
            if not (n >= 1 and abs(n * self.h - span) <= 1e-9 * span):
                raise ValueError(f"peer step {self.h:g} s must divide {what} ({span:g} s)")
        tau = P.MR_TIME_CONSTANT
        xml = build_mjcf(
            P.STIFFNESS_TABLE6,
            np.zeros(4),  # the joints' damping is the MR actuators'
            self.h,
            "RK4",
            load=np.concatenate([FORCE, TORQUE]),
        ).replace("\n  </actuator>", _mr_actuators(tau) + "\n  </actuator>")
        self.model = m = mujoco.MjModel.from_xml_string(xml)
        jnt = [m.joint(n).id for n in JOINT_NAMES]
        self.qadr = np.array([int(m.jnt_qposadr[j]) for j in jnt])
        self.dadr = np.array([int(m.jnt_dofadr[j]) for j in jnt])
        self.mr = np.array([m.actuator(f"mr_{n}").id for n in JOINT_NAMES])
        self.mr_act = np.array([int(m.actuator_actadr[a]) for a in self.mr])
        self.data = mujoco.MjData(m)
        self.p12, self.p22 = lyapunov_weights(3.0)
        self.c_off, self.c_max = P.MR_DAMPING_OFF, P.MR_DAMPING_MAX

    def run(self, duration: float) -> np.ndarray:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        n_steps = int(round(duration / self.h))
        per_tick = int(round(TICK / self.h))
        n_pulse = int(round(PULSE / self.h))
        n_off = int(round((BUFFER + TICK) / TICK))  # ticks with the off-state (to t = 60 ms)
        qs = np.empty((n_steps + 1, 4))
        vs = np.empty((n_steps + 1, 4))
        d.act[self.mr_act] = self.c_off  # the lag starts at rest in the off-state
        d.ctrl[self.mr] = self.c_off
        qs[0], vs[0] = d.qpos[self.qadr], d.qvel[self.dadr]
        for i in range(n_steps):
            if i % per_tick == 0 and i > 0:  # the controller's tick
                q = np.rint(d.qpos[self.qadr] / RES) * RES
                qd = d.qvel[self.dadr]
                if i // per_tick <= n_off:  # by tick index: t = i·h rounds either way
                    law = self.c_off
                else:
                    law = np.where(
                        qd * (self.p12 * q + self.p22 * qd) > 0.0, self.c_max, self.c_off
                    )
                d.ctrl[self.mr] = np.clip(law, self.c_off, self.c_max)
            d.ctrl[0] = 1.0 if i < n_pulse else 0.0
            mujoco.mj_step(m, d)
            qs[i + 1], vs[i + 1] = d.qpos[self.qadr], d.qvel[self.dadr]
        return hermite_peaks(qs[None], vs[None], self.h)[0]


def _deg_mm(peaks: np.ndarray) -> np.ndarray:
    return np.concatenate([np.degrees(peaks[:3]), [peaks[3] * 1e3]])


def step_error(
    timestep: float, duration: float, refine: int = 10, cache: dict | None = None
) -> np.ndarray:
    """|peaks at ``timestep`` − peaks at timestep/refine| (4,) in deg x3 and mm: how
    far the peer's step is from converged, judged as bench_sim.py judges a step (the
    1e-3 deg | mm bar). ``cache``: peaks by step, shared between calls."""
    runs = {} if cache is None else cache
    coarse, fine = (round(h, 12) for h in (timestep, timestep / refine))  # cache keys
    for h in (coarse, fine):
        if h not in runs:
            runs[h] = MujocoClosedLoop(h).run(duration)
    return _deg_mm(np.abs(runs[coarse] - runs[fine]))


def choose_step(
    duration: float, steps: tuple[float, ...] = STEPS
) -> tuple[float | None, list[tuple[float, np.ndarray]]]:
    """(the largest of ``steps`` whose step error is within :data:`BAR` on every
    joint, or None; every (step, error) evaluated). All of the list is evaluated, so
    that the convergence shows."""
    cache: dict[float, np.ndarray] = {}
    errors = [(h, step_error(h, duration, cache=cache)) for h in steps]
    ok = [h for h, e in errors if e.max() <= BAR]
    return (max(ok) if ok else None), errors

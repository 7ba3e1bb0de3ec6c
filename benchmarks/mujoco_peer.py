"""MuJoCo as the speed peer: its fastest batched path, judged like the Kane model.

Both engines are judged the same way (see bench_sim.py):

* trajectories on the same 10 ms sample grid (MuJoCo's fixed step divides it);
* joint peaks interpolated inside every step with the cubic Hermite interpolant of
  the joint positions and rates at both step ends (:func:`hermite_peaks`); the Kane
  integrator interpolates inside its steps too (with its dense output).

Stepping goes through ``mujoco.rollout`` (``Rollout`` thread pool; one ``MjModel``
per stiffness set, since stiffness is a model field), MuJoCo's documented path for
many open-loop trajectories in one call: the pulse on the loaded model twin of
tests/reference/mujoco_dock.py, then the free motion on the actuator-free twin, in
chunks so that memory stays bounded. The time inside the timer is stepping, the
recorded states and the peak interpolation: nothing else (no energy, momentum or
Euler angles, which the Kane side does not compute inside its timer either).
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout as mjrollout

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference.mujoco_dock import JOINT_NAMES, build_model  # noqa: E402

FORCE = np.array([100.0, 100.0, 100.0])
TORQUE = np.array([100.0, 100.0, 100.0])
PULSE = 0.01


def hermite_peaks(q: np.ndarray, qd: np.ndarray, h: float) -> np.ndarray:
    """Max |q| over every step, interior extrema by cubic Hermite interpolation.

    q, qd: (B, N, 4) joint positions and rates at N consecutive step ends, step h.
    Returns (B, 4).
    """
    p0, p1 = q[:, :-1], q[:, 1:]
    v0, v1 = qd[:, :-1] * h, qd[:, 1:] * h
    c = 3.0 * (p1 - p0) - 2.0 * v0 - v1
    e = 2.0 * (p0 - p1) + v0 + v1
    qa, qb, qc = 3.0 * e, 2.0 * c, v0
    best = np.abs(q).max(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = qb * qb - 4.0 * qa * qc
        sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        roots = [(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa), -qc / qb]
    for s in roots:
        ok = np.isfinite(s) & (s > 0.0) & (s < 1.0)
        s = np.where(ok, s, 0.0)
        val = np.where(ok, np.abs(p0 + s * (v0 + s * (c + s * e))), 0.0)
        np.maximum(best, val.max(axis=1), out=best)
    return best


class RolloutPeer:
    """B stiffness sets of the Section 5.1 case through ``mujoco.rollout`` (RK4, step dt).

    Model compilation happens in the constructor (outside any timer); :meth:`run`
    integrates and returns what the Kane side returns.
    """

    def __init__(
        self,
        stiffness: np.ndarray,
        damping: np.ndarray,
        timestep: float,
        nthread: int = 2,
        chunk_steps: int = 2000,
    ) -> None:
        k = np.atleast_2d(np.asarray(stiffness, dtype=float))
        b = np.broadcast_to(np.asarray(damping, dtype=float), k.shape)
        self.dt = float(timestep)
        self.nthread = int(nthread)
        self.chunk = int(chunk_steps)
        wrench = np.concatenate([FORCE, TORQUE])
        self.loaded = [
            build_model(k[i], b[i], self.dt, "RK4", load=wrench) for i in range(k.shape[0])
        ]
        self.free = [build_model(k[i], b[i], self.dt, "RK4") for i in range(k.shape[0])]
        m = self.free[0]
        jnt = [m.joint(n).id for n in JOINT_NAMES]
        self.qadr = 1 + np.array([int(m.jnt_qposadr[j]) for j in jnt])  # time first
        self.vadr = 1 + m.nq + np.array([int(m.jnt_dofadr[j]) for j in jnt])
        nd = max(self.nthread, 1)
        self.data_loaded = [mujoco.MjData(self.loaded[0]) for _ in range(nd)]
        self.data_free = [mujoco.MjData(m) for _ in range(nd)]
        self.spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(m, self.spec))
        mujoco.mj_resetData(m, self.data_free[0])
        mujoco.mj_getState(m, self.data_free[0], state0, self.spec)
        self.state0 = np.tile(state0, (k.shape[0], 1))
        self.pool = mjrollout.Rollout(nthread=self.nthread if self.nthread > 1 else 0)

    def close(self) -> None:
        self.pool.close()

    def run(
        self, duration: float, sample: float | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """(B, 4) Hermite-interpolated joint peaks, and (B, S, 4) joint positions every
        ``sample`` seconds from t = 0 (None without sampling)."""
        n_total = int(round(duration / self.dt))
        n_pulse = int(round(PULSE / self.dt))
        n_sub = 0 if sample is None else int(round(sample / self.dt))
        state = self.state0.copy()
        nb = state.shape[0]
        q_prev = state[:, self.qadr][:, None, :]
        v_prev = state[:, self.vadr][:, None, :]
        peaks = np.abs(q_prev[:, 0, :]).copy()
        samples = [q_prev] if n_sub else []
        done = 0
        control = np.ones((1, 1, 1))
        while done < n_total:
            loaded = done < n_pulse
            n = min(self.chunk, (n_pulse if loaded else n_total) - done)
            if loaded:
                out, _ = self.pool.rollout(self.loaded, self.data_loaded, state, control, nstep=n)
            else:
                out, _ = self.pool.rollout(self.free, self.data_free, state, nstep=n)
            q = np.concatenate([q_prev, out[:, :, self.qadr]], axis=1)
            v = np.concatenate([v_prev, out[:, :, self.vadr]], axis=1)
            np.maximum(peaks, hermite_peaks(q, v, self.dt), out=peaks)
            if n_sub:
                # rows of out are the states after steps done+1 .. done+n
                idx = np.arange(n_sub - 1 - (done % n_sub), n, n_sub)
                if idx.size:
                    samples.append(out[:, idx][:, :, self.qadr])
            q_prev, v_prev = q[:, -1:], v[:, -1:]
            state = np.ascontiguousarray(out[:, -1, :])
            done += n
        if not n_sub:
            return peaks, None
        s = np.concatenate(samples, axis=1)
        assert s.shape[1] == n_total // n_sub + 1 and nb == s.shape[0]
        return peaks, s

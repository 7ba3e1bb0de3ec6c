"""The MR dampers and locks stepped in Python: dock_sim.devices as it was before issue 20.

The oracle of tests/unit/test_device_kernel.py: the same lock steps, written with
numpy per 1 ms step around ``Simulator.advance`` (one ``integrate_one`` per step),
that dock_sim.device_kernel now runs compiled in one call per control tick.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_sim.devices import DeviceSimulator
from dock_sim.integrator import KIND_DOCKING, lock_reactions
from dock_sim.kane_model import mass_matrix
from dock_sim.packed import Joints, Model, body_of

_RATE = np.array([14, 15, 16, 20])
_POS = np.array([4, 5, 6, 10])
_DOF = np.array([3, 4, 5, 9])


class PythonDeviceSimulator(DeviceSimulator):
    """A DeviceSimulator whose lock steps run in Python (the pre-issue-20 code)."""

    def _reactions(self, stuck: NDArray[np.bool_]) -> NDArray[np.float64]:
        s = self.sim
        extra = s.extra.copy()
        off = 17 if s.kind == KIND_DOCKING else 0
        extra[off : off + 4] = stuck.astype(float)
        extra[off + 4 : off + 8] = 0.0
        return lock_reactions(
            Model(body_of(s.mechanism), s.kind, extra),
            Joints(s.stiffness, s.damping),
            s.t,
            s.state,
            s.load.at(s.t),
        )

    def _stick(self, j: int) -> None:
        s = self.sim
        minv = np.linalg.inv(mass_matrix(s.state, body_of(s.mechanism)))
        self.stuck[j] = True
        dofs = _DOF[self.stuck]
        y = s.state[11:21].copy()
        a = minv[np.ix_(dofs, dofs)]
        lam = np.linalg.solve(a, -y[dofs])
        self.impulse_energy += 0.5 * float(lam @ a @ lam)
        y = y + minv[:, dofs] @ lam
        y[dofs] = 0.0
        s.state[11:21] = y

    def advance(self, t_end: float, sample_times: ArrayLike | None = None) -> NDArray[np.float64]:
        s = self.sim
        ts = np.empty(0) if sample_times is None else np.asarray(sample_times, dtype=float)
        out = np.zeros((ts.size, s.n_state))
        filled = 0
        while s.t < t_end - 1e-12:
            t1 = min(s.t + self.params.step, t_end)
            self._apply_block()
            inside = ts[(ts > s.t - 1e-12) & (ts <= t1 + 1e-12)] if ts.size else ts
            x0 = s.state[_POS].copy()
            rate0 = s.state[_RATE].copy()
            got = s.advance(t1, sample_times=inside)
            out[filled : filled + got.shape[0]] = got
            filled += got.shape[0]
            if not s.ok:
                break
            self.slip_energy += float(np.sum(self._slip * np.abs(s.state[_POS] - x0)))
            self._update_locks(rate0)
        return out

    def _update_locks(self, rate0: NDArray[np.float64]) -> None:
        rate = self.sim.state[_RATE]
        cap = self.capacity()
        slipping = self.engaged & ~self.stuck
        if slipping.any():
            candidates = slipping & (
                (np.abs(rate) < self.params.stick_velocity) | (np.sign(rate) != np.sign(rate0))
            )
            for j in np.nonzero(candidates)[0]:
                trial = self.stuck.copy()
                trial[j] = True
                if abs(self._reactions(trial)[j]) <= cap[j]:
                    self._stick(int(j))
        if self.stuck.any():
            lam = self._reactions(self.stuck)
            self.lock_effort = np.where(self.stuck, lam, 0.0)
            self.stuck[self.stuck & (np.abs(lam) > cap)] = False
        else:
            self.lock_effort = np.zeros(4)
        ramp = np.clip(rate / self.params.stick_velocity, -1.0, 1.0)
        self.lock_effort = np.where(
            self.engaged & ~self.stuck, -self._slip * ramp, self.lock_effort
        )

"""MR dampers, electromagnetic clutches and the brake slide as devices in the simulation.

MR damper (one per joint). A controller commands a damping coefficient c_cmd (SI);
the driver turns it into a coil current, and the coefficient follows with a
first-order lag, as in the phenomenological model of Spencer, Dyke, Sain and
Carlson (1997, J. Eng. Mech. 123(3)), where the damper's parameters are linear in
a filtered input u with u̇ = −η(u − v). The viscous (Bingham post-yield) part is
kept, c(u) = c_off + (c_max − c_off)·u/I_max, because the paper's dampers are
specified by viscous coefficients (Tables 3, 9); the yield force and hysteresis of
the full Bouc-Wen model are left out: they need identification data the paper does
not give. Hence:

* target = clip(c_cmd, c_off, c_max) (saturation; an MR damper cannot go below its
  zero-current coefficient nor above its saturated one), coil current
  I = I_max·(target − c_off)/(c_max − c_off);
* c(t) = target + (c(t_cmd) − target)·exp(−(t − t_cmd)/τ), τ = 15 ms by default
  (measured MR dampers: 10 to 20 ms); the kernel evaluates this law at every
  integrator stage, so the lag is exact for piecewise-constant commands.

Locks (electromagnetic clutch on each gyro joint, brake slide on Slide-Z): after
an engage command the holding capacity builds up linearly over ``engage_time``
(the electromagnet's current rise). While the joint still moves, the lock slips
with a kinetic torque (``kinetic_ratio`` × capacity) opposing the joint rate; once
the rate falls below ``stick_velocity`` (0.02 rad/s, 5 mm/s; below it the slip
torque is ramped linearly to zero, which keeps the integration non-stiff) and the
torque needed to hold
the joint is within the capacity, the joint sticks: it is held exactly (its row
is removed from J, see kane_model.solve_accelerations) and the small remaining
rate is removed by a momentum-conserving impulse. A stuck joint whose required
torque (the constraint reaction λ) exceeds the rated holding value slips again.
Released, the joint is free. Mode changes are resolved every ``step`` (1 ms).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common import paper_tables as P
from dock_sim.integrator import KIND_DOCKING, lock_reactions
from dock_sim.kane_model import DEVICE_BLOCK, mass_matrix
from dock_sim.packed import Joints, Model, body_of
from dock_sim.simulation import Simulator

LOCK_RELEASED = 0
LOCK_ENGAGING = 1
LOCK_ENGAGED = 2
LOCK_SLIPPING = 3
_RATE = np.array([14, 15, 16, 20])  # state indices of y4, y5, y6, y10
_POS = np.array([4, 5, 6, 10])
_DOF = np.array([3, 4, 5, 9])


@dataclass(frozen=True)
class DeviceParameters:
    """MR damper and lock parameters (defaults in dock_common.paper_tables), SI."""

    damping_off: NDArray[np.float64] = field(default_factory=lambda: P.MR_DAMPING_OFF.copy())
    damping_max: NDArray[np.float64] = field(default_factory=lambda: P.MR_DAMPING_MAX.copy())
    time_constant: float = P.MR_TIME_CONSTANT
    current_max: float = P.MR_CURRENT_MAX
    holding: NDArray[np.float64] = field(default_factory=lambda: P.LOCK_HOLDING.copy())
    kinetic_ratio: float = P.LOCK_KINETIC_RATIO
    engage_time: float = P.LOCK_ENGAGE_TIME
    stick_velocity: NDArray[np.float64] = field(
        default_factory=lambda: np.array([0.02, 0.02, 0.02, 0.005])
    )
    step: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("damping_off", "damping_max", "holding", "stick_velocity"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (4,) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be 4 finite non-negative values")
            object.__setattr__(self, name, v)
        if np.any(self.damping_max < self.damping_off):
            raise ValueError("damping_max must not be below damping_off")
        if not (self.time_constant > 0 and self.engage_time >= 0 and self.step > 0):
            raise ValueError("time_constant and step must be positive, engage_time >= 0")
        if not 0 < self.kinetic_ratio <= 1:
            raise ValueError("kinetic_ratio must be in (0, 1]")


class MRDampers:
    """The four MR dampers: commanded coefficient → current → lagged coefficient."""

    def __init__(self, params: DeviceParameters, t: float = 0.0) -> None:
        self.params = params
        self.commanded = params.damping_off.copy()
        self._start = params.damping_off.copy()
        self._target = params.damping_off.copy()
        self._t = float(t)

    def command(self, coefficients: ArrayLike, t: float) -> None:
        c = np.asarray(coefficients, dtype=float)
        if c.shape != (4,) or not np.all(np.isfinite(c)) or np.any(c < 0):
            raise ValueError("damping command must be 4 finite non-negative values")
        self._start = self.coefficient(t)
        self.commanded = c.copy()
        self._target = np.clip(c, self.params.damping_off, self.params.damping_max)
        self._t = float(t)

    def set_now(self, coefficients: ArrayLike, t: float) -> None:
        """Start at these coefficients with no transient (initial condition)."""
        self.command(coefficients, t)
        self._start = self._target.copy()

    def coefficient(self, t: float) -> NDArray[np.float64]:
        """Coefficients reached at time t (4,) [N·m·s/rad ×3, N·s/m]."""
        decay = np.exp(-(t - self._t) / self.params.time_constant)
        return self._target + (self._start - self._target) * decay

    def current(self, t: float) -> NDArray[np.float64]:
        """Coil currents (4,) [A] behind the coefficients at time t."""
        p = self.params
        span = np.where(p.damping_max > p.damping_off, p.damping_max - p.damping_off, 1.0)
        return p.current_max * (self.coefficient(t) - p.damping_off) / span

    def block(self) -> NDArray[np.float64]:
        """c0, c_target, τ, t0 part of the kernel's device block (13,)."""
        return np.concatenate(
            [self._start, self._target, np.full(4, self.params.time_constant), [self._t]]
        )


class DeviceSimulator:
    """A :class:`Simulator` whose joints carry the MR dampers and the locks.

    Same stepping interface (advance, state, t, ok, message, peaks); damping and
    locks are set with :meth:`command`. ``base_extra`` is the model's own parameter
    vector (docking: DockingScenario.extra, whose lock flags the devices then own).
    """

    def __init__(
        self,
        sim: Simulator,
        params: DeviceParameters | None = None,
        base_extra: ArrayLike | None = None,
    ) -> None:
        self.sim = sim
        self.params = params or DeviceParameters()
        self.dampers = MRDampers(self.params, sim.t)
        base = np.asarray(sim.extra if base_extra is None else base_extra, dtype=float)
        self._base = base[:17].copy() if sim.kind == KIND_DOCKING else np.empty(0)
        self.engaged = np.zeros(4, dtype=bool)
        self.stuck = np.zeros(4, dtype=bool)
        self._t_engage = np.zeros(4)
        self.slip_energy = 0.0
        self.impulse_energy = 0.0
        self.lock_effort = np.zeros(4)
        self._slip = np.zeros(4)
        self._apply_block()

    # ------------------------------------------------------------ commands
    def command(
        self,
        damping: ArrayLike | None = None,
        lock: ArrayLike | None = None,
        t: float | None = None,
    ) -> None:
        """Apply a damper command (4 coefficients) and/or lock engagement (4 bools)."""
        t = self.sim.t if t is None else float(t)
        if damping is not None:
            self.dampers.command(damping, t)
        if lock is not None:
            want = np.asarray(lock, dtype=bool)
            if want.shape != (4,):
                raise ValueError("lock command must have 4 values")
            newly = want & ~self.engaged
            self._t_engage[newly] = t
            released = ~want & self.engaged
            self.stuck[released] = False
            self.engaged = want.copy()
        self._apply_block()

    def capacity(self, t: float | None = None) -> NDArray[np.float64]:
        """Holding capacity (4,) of each lock at time t [N·m | N]."""
        t = self.sim.t if t is None else t
        if self.params.engage_time == 0:
            ramp = np.ones(4)
        else:
            ramp = np.clip((t - self._t_engage) / self.params.engage_time, 0.0, 1.0)
        return np.where(self.engaged, self.params.holding * ramp, 0.0)

    def lock_state(self) -> NDArray[np.int64]:
        """DamperState lock codes (4,)."""
        full = self.capacity() >= self.params.holding - 1e-12
        out = np.full(4, LOCK_RELEASED)
        out[self.engaged & ~full] = LOCK_ENGAGING
        out[self.engaged & full & self.stuck] = LOCK_ENGAGED
        out[self.engaged & full & ~self.stuck] = LOCK_SLIPPING
        return out

    # ------------------------------------------------------------ stepping
    def _apply_block(self, t: float | None = None) -> None:
        t = self.sim.t if t is None else t
        cap = self.capacity(t + 0.5 * self.params.step)
        self._slip = np.where(self.engaged & ~self.stuck, self.params.kinetic_ratio * cap, 0.0)
        block = np.concatenate(
            [self.stuck.astype(float), self._slip, self.dampers.block(), self.params.stick_velocity]
        )
        assert block.size == DEVICE_BLOCK
        self.sim.extra = np.concatenate([self._base, block])

    def _reactions(self, stuck: NDArray[np.bool_]) -> NDArray[np.float64]:
        s = self.sim
        m = s.mechanism
        extra = s.extra.copy()
        off = 17 if s.kind == KIND_DOCKING else 0
        extra[off : off + 4] = stuck.astype(float)
        extra[off + 4 : off + 8] = 0.0
        return lock_reactions(
            Model(body_of(m), s.kind, extra),
            Joints(s.stiffness, s.damping),
            s.t,
            s.state,
            s.load.at(s.t),
        )

    def _stick(self, j: int) -> None:
        """Hold joint j: remove its rate with a momentum-conserving impulse.

        The impulse acts along the held joints' coordinates only (those already
        stuck and j), Δy = M⁻¹E (EᵀM⁻¹E)⁻¹(−Eᵀy), so it zeroes all their rates at
        once and leaves the total linear and angular momentum unchanged.
        """
        s = self.sim
        m = s.mechanism
        Minv = np.linalg.inv(mass_matrix(s.state, body_of(m)))
        self.stuck[j] = True
        dofs = _DOF[self.stuck]
        y = s.state[11:21].copy()
        A = Minv[np.ix_(dofs, dofs)]
        lam = np.linalg.solve(A, -y[dofs])
        dy = Minv[:, dofs] @ lam
        self.impulse_energy += 0.5 * float(lam @ A @ lam)
        y = y + dy
        y[dofs] = 0.0
        s.state[11:21] = y

    def advance(self, t_end: float, sample_times: ArrayLike | None = None) -> NDArray[np.float64]:
        """Integrate to t_end in device steps; returns states at sample_times."""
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
                lam = self._reactions(trial)
                if abs(lam[j]) <= cap[j]:
                    self._stick(int(j))
        if self.stuck.any():
            lam = self._reactions(self.stuck)
            self.lock_effort = np.where(self.stuck, lam, 0.0)
            over = self.stuck & (np.abs(lam) > cap)
            self.stuck[over] = False
        else:
            self.lock_effort = np.zeros(4)
        ramp = np.clip(rate / self.params.stick_velocity, -1.0, 1.0)
        self.lock_effort = np.where(
            self.engaged & ~self.stuck, -self._slip * ramp, self.lock_effort
        )

    # ------------------------------------------------------------ reporting
    def damper_effort(self) -> NDArray[np.float64]:
        """Damper torques/forces (4,) now: −c·ẋ [N·m | N]."""
        return -self.dampers.coefficient(self.sim.t) * self.sim.state[_RATE]

    def report(self) -> dict[str, NDArray[np.float64] | float]:
        t = self.sim.t
        return {
            "commanded_damping": self.dampers.commanded.copy(),
            "damping": self.dampers.coefficient(t),
            "coil_current": self.dampers.current(t),
            "effort": self.damper_effort(),
            "lock_state": self.lock_state(),
            "lock_effort": self.lock_effort.copy(),
            # state[21] integrates damper and lock-slip power; sticking impulses add theirs
            "dissipated_energy": float(self.sim.state[21] + self.impulse_energy),
            "lock_energy": float(self.slip_energy + self.impulse_energy),
        }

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

The lock steps between two commands run compiled, in one call
(:func:`dock_sim.device_kernel.advance_devices`); :meth:`DeviceSimulator.measure`
reads the encoders and the Slide-Z sensor the same way (docs/compiled-tick.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common import paper_tables as P
from dock_sim.device_kernel import (
    Devices,
    LockWork,
    advance_devices,
    make_lock_work,
    measure_joints,
)
from dock_sim.integrator import INFO_ACCEPTED, INFO_SIZE, INFO_STEP, INFO_TIME, KIND_DOCKING
from dock_sim.kane_model import DEVICE_BLOCK
from dock_sim.packed import Joints, Model, Record, body_of, load_of
from dock_sim.sensors import Encoder, LinearDisplacementSensor
from dock_sim.simulation import Simulator

LOCK_RELEASED = 0
LOCK_ENGAGING = 1
LOCK_ENGAGED = 2
LOCK_SLIPPING = 3
_RATE = np.array([14, 15, 16, 20])  # state indices of y4, y5, y6, y10
_POS = np.array([4, 5, 6, 10])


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
    #: Integrate a span in which no lock slips at once (dock_sim.device_kernel: the
    #: lock update still checks the stuck locks at every lock-step bound); False: one
    #: integration per lock step, the pre-issue-20 step sequence bit for bit (the
    #: reference tests/unit/test_device_kernel.py holds the spans to).
    steady_spans: bool = True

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


def _finite_non_negative(v: NDArray[np.float64]) -> bool:
    """True when every value of v is finite and ≥ 0 (a NaN fails both tests)."""
    return bool(v.min() >= 0.0 and v.max() <= _FLOAT_MAX)


_FLOAT_MAX = float(np.finfo(float).max)


class MRDampers:
    """The four MR dampers: commanded coefficient → current → lagged coefficient."""

    def __init__(self, params: DeviceParameters, t: float = 0.0) -> None:
        self.params = params
        self.commanded = params.damping_off.copy()
        self._start = params.damping_off.copy()
        self._target = params.damping_off.copy()
        self._t = float(t)
        p = params
        #: (c_max − c_off), 1 where c_max = c_off: the current's denominator, once
        self._span = np.where(p.damping_max > p.damping_off, p.damping_max - p.damping_off, 1.0)
        self._tau = np.full(4, p.time_constant)
        self._block_of: tuple[object, object, float] | None = None
        self._block = np.empty(13)

    def command(self, coefficients: ArrayLike, t: float) -> None:
        c = np.array(coefficients, dtype=float)  # a copy: the caller keeps its own
        if c.shape != (4,) or not _finite_non_negative(c):
            raise ValueError("damping command must be 4 finite non-negative values")
        self._start = self.coefficient(t)
        self.commanded = c
        # clip(c, c_off, c_max): the same values for finite c, without np.clip's overhead
        self._target = np.minimum(np.maximum(c, self.params.damping_off), self.params.damping_max)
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
        return self.current_of(self.coefficient(t))

    def current_of(self, coefficient: NDArray[np.float64]) -> NDArray[np.float64]:
        """Coil currents (4,) [A] behind these coefficients (4,)."""
        p = self.params
        return p.current_max * (coefficient - p.damping_off) / self._span

    def block(self) -> NDArray[np.float64]:
        """c0, c_target, τ, t0 part of the kernel's device block (13,), built again only
        when the lag law changed (a command, or a kernel's law stored back)."""
        key = self._block_of
        if (
            key is None
            or key[0] is not self._start
            or key[1] is not self._target
            or key[2] != self._t
        ):
            self._block = np.concatenate([self._start, self._target, self._tau, [self._t]])
            self._block_of = (self._start, self._target, self._t)
        return self._block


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
        self._energy = np.zeros(2)  # slip, sticking impulses [J]
        self._packed_of: tuple[object, object] | None = None
        self._work: tuple[tuple[int, int, int, int], LockWork, int] | None = None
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
        return np.array(self._capacity(self.sim.t if t is None else t))

    def _capacity(self, t: float) -> list[float]:
        """:meth:`capacity` as 4 floats: the ramp clip((t − t_engage)/engage_time, 0, 1)
        times the holding value where engaged, else 0, in scalar IEEE arithmetic (the
        same values as numpy's, a fraction of its cost on 4 elements)."""
        p = self.params
        holding = p.holding.tolist()
        engaged = self.engaged.tolist()
        if p.engage_time == 0:
            return [h * 1.0 if e else 0.0 for h, e in zip(holding, engaged, strict=True)]
        et = p.engage_time
        return [
            h * min(max((t - te) / et, 0.0), 1.0) if e else 0.0
            for h, e, te in zip(holding, engaged, self._t_engage.tolist(), strict=True)
        ]

    def lock_state(self) -> NDArray[np.int64]:
        """DamperState lock codes (4,)."""
        return np.array(self.lock_codes())

    def lock_codes(self) -> list[int]:
        """:meth:`lock_state` as 4 ints: released, engaging (capacity below the holding
        value), engaged (stuck) or slipping."""
        out = []
        for cap, h, e, st in zip(
            self._capacity(self.sim.t),
            self.params.holding.tolist(),
            self.engaged.tolist(),
            self.stuck.tolist(),
            strict=True,
        ):
            if not e:
                out.append(LOCK_RELEASED)
            elif not cap >= h - 1e-12:
                out.append(LOCK_ENGAGING)
            else:
                out.append(LOCK_ENGAGED if st else LOCK_SLIPPING)
        return out

    # ------------------------------------------------------------ stepping
    def _apply_block(self, t: float | None = None) -> None:
        t = self.sim.t if t is None else t
        p = self.params
        kr = p.kinetic_ratio
        stuck = self.stuck.tolist()
        cap = self._capacity(t + 0.5 * p.step)
        self._slip = np.array(
            [
                kr * c if e and not st else 0.0
                for c, e, st in zip(cap, self.engaged.tolist(), stuck, strict=True)
            ]
        )
        extra = np.concatenate(
            [
                self._base,
                np.array(stuck, dtype=float),
                self._slip,
                self.dampers.block(),
                p.stick_velocity,
            ]
        )
        assert extra.size == self._base.size + DEVICE_BLOCK
        self.sim.extra = extra

    def _devices(self) -> Devices:
        """The kernel's view of the devices (arrays shared, updated in place)."""
        p = self.params
        return Devices(
            p.holding,
            p.stick_velocity,
            float(p.kinetic_ratio),
            float(p.engage_time),
            float(p.step),
            bool(p.steady_spans),
            np.ascontiguousarray(self.dampers.block(), dtype=float),
            self.engaged,
            self.stuck,
            self._t_engage,
            self._slip,
            self.lock_effort,
            self._energy,
        )

    def advance(self, t_end: float, sample_times: ArrayLike | None = None) -> NDArray[np.float64]:
        """Integrate to t_end in device steps; returns states at sample_times.

        One compiled call (dock_sim.device_kernel.advance_devices) runs every lock step
        up to t_end: the integration with the MR lag and the slipping locks, then the
        lock update."""
        s = self.sim
        ts = np.empty(0) if sample_times is None else np.asarray(sample_times, dtype=float)
        ts = np.ascontiguousarray(ts, dtype=float).reshape(-1)
        out = np.zeros((ts.size, s.n_state))
        if not s.t < t_end - 1e-12:
            return out
        if not s.ok:
            raise RuntimeError(f"simulation stopped at t={s.t:.6g} s: {s.message}")
        for name in ("engaged", "stuck"):  # the kernel updates them in place
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=np.bool_))
        for name in ("_t_engage", "_slip", "lock_effort"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))
        extra = np.array(s.extra, dtype=float)
        info = np.zeros(INFO_SIZE)
        key = self._packed_of
        if key is None or key[0] is not s.mechanism or key[1] is not s.load:
            self._packed_of = (s.mechanism, s.load)  # packed once per mechanism and load
            self._packed = body_of(s.mechanism), load_of(s.load)
        body, load = self._packed
        s.status = advance_devices(
            s.state,
            s.t,
            float(t_end),
            Model(body, s.kind, extra),
            Joints(s.stiffness, s.damping),
            load,
            s.options.packed(s._h, s.h_max),
            Record(ts, out, s.peaks, s.peak_times, info),
            self._devices(),
            self._lock_work(extra.size, load, ts.size),
        )
        s.steps += int(info[INFO_ACCEPTED])
        s._h = float(info[INFO_STEP])
        s.t = float(info[INFO_TIME])
        s.extra = extra
        return out

    def _lock_work(self, n_extra: int, load: object, n_samples: int) -> LockWork:
        """The kernel's scratch, allocated once and reused while the state size,
        ``extra`` size, number of load segments and method stay (and it holds n_samples)."""
        s = self.sim
        method = s.options.method_code
        key = (s.n_state, n_extra, load.t0.shape[0], method)  # type: ignore[attr-defined]
        if self._work is None or self._work[0] != key or self._work[2] < n_samples:
            work = make_lock_work(s.n_state, n_extra, load, max(n_samples, 16), method)
            self._work = (key, work, max(n_samples, 16))
        return self._work[1]

    def measure(
        self, encoder: Encoder, slide: LinearDisplacementSensor
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The Gyro-X/Y/Z encoders and the Slide-Z sensor read now: (counts (4,), values
        (4,) [rad ×3, m]), in one compiled call (dock_sim.device_kernel.measure_joints):
        the same noise draws from the sensors' generators and the same counts as
        ``encoder.measure(x4..x6)`` followed by ``slide.measure(x10)``."""
        state = self.sim.state
        if not np.all(np.isfinite(state[_POS])):
            raise ValueError("sensor input must be finite")
        counts = measure_joints(
            state,
            encoder.rng,
            encoder.noise_std,
            1.0 / encoder.resolution,
            encoder.counts_per_revolution,
            encoder.wrap,
            slide.rng,
            slide.noise_std,
            1.0 / slide.resolution,
        )
        values = counts * np.array([encoder.resolution] * 3 + [slide.resolution])
        return counts, values

    @property
    def slip_energy(self) -> float:
        """Energy the slipping locks dissipated [J]."""
        return float(self._energy[0])

    @slip_energy.setter
    def slip_energy(self, value: float) -> None:
        self._energy[0] = value

    @property
    def impulse_energy(self) -> float:
        """Energy the sticking impulses removed [J]."""
        return float(self._energy[1])

    @impulse_energy.setter
    def impulse_energy(self, value: float) -> None:
        self._energy[1] = value

    # ------------------------------------------------------------ reporting
    def damper_effort(self) -> NDArray[np.float64]:
        """Damper torques/forces (4,) now: −c·ẋ [N·m | N]."""
        return -self.dampers.coefficient(self.sim.t) * self.sim.state[_RATE]

    def report(self) -> dict[str, NDArray[np.float64] | float]:
        damping = self.dampers.coefficient(self.sim.t)
        return {
            "commanded_damping": self.dampers.commanded.copy(),
            "damping": damping,
            "coil_current": self.dampers.current_of(damping),
            "effort": -damping * self.sim.state[_RATE],
            "lock_state": self.lock_state(),
            "lock_effort": self.lock_effort.copy(),
            # state[21] integrates damper and lock-slip power; sticking impulses add theirs
            "dissipated_energy": float(self.sim.state[21] + self.impulse_energy),
            "lock_energy": float(self.slip_energy + self.impulse_energy),
        }

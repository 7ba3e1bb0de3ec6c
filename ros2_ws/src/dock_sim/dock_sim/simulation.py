"""Running the Kane model: one trajectory, a batch of parameter sets, or a live stepper.

* :func:`simulate` integrates one system and returns a sampled :class:`Trajectory`
  in the paper's coordinates (x1..x10, y1..y10 of eq. 1) with the joint peaks.
* :func:`simulate_batch` integrates B stiffness/damping sets at once on both cores
  (the optimiser's path) and returns their peaks.
* :class:`Simulator` keeps a state and advances it in steps, as sim_node does,
  with stiffness, damping and load changeable between steps.

Errors are reported, never hidden: a non-finite state or a failed step stops the
system with a status code and message, and samples near the Euler-angle
singularity (|x2| > 85°) are flagged.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from numba import parallel_chunksize
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import (
    DAMPING_TABLE3,
    TABLE2,
    MechanismParameters,
)
from dock_sim import layout as L
from dock_sim.attitude import euler_xyz
from dock_sim.integrator import (
    INFO_ACCEPTED,
    INFO_DENSE_STEPS,
    INFO_EVALUATIONS,
    INFO_REJECTED,
    INFO_SIZE,
    INFO_STEP,
    INFO_TIME,
    KIND_MECHANISM,
    METHOD_DOP853,
    METHOD_DOPRI5,
    METHOD_RK4,
    STATUS_OK,
    STATUS_TEXT,
    integrate_batch,
    integrate_one,
)
from dock_sim.kane_model import invariants_many, tip_positions
from dock_sim.layout import JOINT_X, N_STATE, N_STATE_DOCKING
from dock_sim.loads import LoadSchedule
from dock_sim.packed import Joints, Model, Options, Record, body_of, load_of, options

NO_EXTRA = np.empty(0)
METHOD_CODES = {"dop853": METHOD_DOP853, "dopri5": METHOD_DOPRI5, "rk4": METHOD_RK4}


@dataclass(frozen=True)
class IntegratorOptions:
    """Integration settings.

    method "dop853": adaptive Runge–Kutta 8(5,3) (Hairer) with dense output, tolerances
    rtol/atol; "dopri5": adaptive Dormand–Prince 5(4); "rk4": fixed-step RK4 with step
    dt. max_steps bounds the work per call.
    """

    method: Literal["dop853", "dopri5", "rk4"] = "dopri5"
    rtol: float = 1e-8
    atol: float = 1e-10
    dt: float = 1e-3
    max_steps: int = 2_000_000

    def __post_init__(self) -> None:
        if self.method not in METHOD_CODES:
            raise ValueError(
                f"method must be one of {', '.join(METHOD_CODES)}, got {self.method!r}"
            )
        for name in ("rtol", "atol", "dt"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive and finite, got {v}")
        if self.max_steps < 1:
            raise ValueError("max_steps must be at least 1")

    @property
    def method_code(self) -> int:
        return METHOD_CODES[self.method]

    def packed(self, h_init: float = -1.0, h_max: float = np.inf) -> Options:
        """The kernel's :class:`dock_sim.packed.Options`."""
        return options(
            self.method_code, self.rtol, self.atol, self.dt, self.max_steps, h_init, h_max
        )


ACCURATE = IntegratorOptions(method="dop853", rtol=1e-9, atol=1e-11)
"""Default of :func:`simulate`: reference accuracy (DOP853 rtol 1e-9: joint samples of
the 50 s Section 5.1 case within about 3e-6 deg | mm of rtol 1e-12; momentum constant to
about 1e-12 relative at every dense-output sample)."""

LIVE = IntegratorOptions(method="dopri5", rtol=1e-8, atol=1e-10)
"""Default of :class:`Simulator` (many short advances, as sim_node makes: DOPRI5's 7
stages per step cost less than DOP853's 12 when a control period bounds the step)."""

FAST = IntegratorOptions(method="dop853", rtol=1e-6, atol=1e-8)
"""Screening accuracy (default of :func:`simulate_batch`): joint peaks within 4.5e-5
relative of rtol 1e-11 over 128 stiffness sets of the optimiser's box."""


def zero_state(batch: int | None = None) -> NDArray[np.float64]:
    """The paper's initial state (all zero, identity attitude): (23,) or (B, 23)."""
    shape = (N_STATE,) if batch is None else (batch, N_STATE)
    s = np.zeros(shape)
    s[..., L.I_QUAT] = 1.0
    return s


def _joint_vector(name: str, value: ArrayLike, batch: int | None) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if batch is None:
        if arr.shape != (4,):
            raise ValueError(f"{name} must have 4 values (Gyro-X, Gyro-Y, Gyro-Z, Slide-Z)")
    else:
        # a writable copy: numba compiles read-only arrays (broadcast views) separately
        arr = np.array(np.broadcast_to(arr, (batch, 4))) if arr.shape == (4,) else arr
        if arr.shape != (batch, 4):
            raise ValueError(f"{name} must have shape (4,) or ({batch}, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative")
    return np.ascontiguousarray(arr, dtype=float)


@dataclass
class Trajectory:
    """A sampled run of one system.

    Attributes:
        t: (S,) sample times [s].
        state: (S, 23) raw model states (layout in :mod:`dock_sim.layout`).
        stiffness, damping: (4,) the joint parameters used.
        peaks, peak_times: (4,) max |x4|, |x5|, |x6| [rad], |x10| [m] over the whole
            run (between samples too) and when they occurred [s].
        status: integrator status code; message its text.
        mechanism: Table 2 parameters used.
    """

    t: NDArray[np.float64]
    state: NDArray[np.float64]
    stiffness: NDArray[np.float64]
    damping: NDArray[np.float64]
    peaks: NDArray[np.float64]
    peak_times: NDArray[np.float64]
    status: int
    steps: int
    mechanism: MechanismParameters = field(default_factory=lambda: TABLE2)

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK

    @property
    def message(self) -> str:
        return STATUS_TEXT[self.status]

    @property
    def euler(self) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """(S, 3) x1..x3 and (S,) near-singular flags."""
        return euler_xyz(self.state[:, L.QUAT])

    @property
    def x(self) -> NDArray[np.float64]:
        """(S, 10) generalised coordinates x1..x10 of eq. (1)."""
        angles, _ = self.euler
        return np.concatenate([angles, self.state[:, L.X]], axis=1)

    @property
    def y(self) -> NDArray[np.float64]:
        """(S, 10) generalised speeds y1..y10 of eq. (1)."""
        return self.state[:, L.Y]

    @property
    def joints(self) -> NDArray[np.float64]:
        """(S, 4) x4, x5, x6 [rad], x10 [m]."""
        return self.state[:, JOINT_X]

    @property
    def dissipated_energy(self) -> NDArray[np.float64]:
        return self.state[:, L.I_DISSIPATED]

    @property
    def load_work(self) -> NDArray[np.float64]:
        return self.state[:, L.I_WORK]

    def invariants(self) -> dict[str, NDArray[np.float64]]:
        """Linear momentum (S, 3), angular momentum about the origin (S, 3), energies (S,)."""
        inv = invariants_many(self.state, body_of(self.mechanism), self.stiffness)
        return {
            "linear_momentum": inv[:, 0:3],
            "angular_momentum": inv[:, 3:6],
            "kinetic_energy": inv[:, 6],
            "potential_energy": inv[:, 7],
            "energy": inv[:, 6] + inv[:, 7],
        }

    def tip(self) -> NDArray[np.float64]:
        """(S, 3) inertial position of the tip of segment 5 [m]."""
        return tip_positions(self.state, body_of(self.mechanism))

    def summary(self) -> dict[str, object]:
        """JSON-ready summary: joint peaks and their times, status, Euler warning."""
        _, singular = self.euler
        names = ("x4", "x5", "x6", "x10")
        out: dict[str, object] = {
            "status": self.message,
            "ok": self.ok,
            "duration_s": float(self.t[-1] - self.t[0]) if self.t.size else 0.0,
            "steps": int(self.steps),
        }
        for i, n in enumerate(names):
            out[f"peak_{n}"] = float(self.peaks[i])
            out[f"peak_{n}_time_s"] = float(self.peak_times[i])
        out["peak_units"] = "rad (x4, x5, x6), m (x10)"
        out["euler_singular"] = bool(singular.any())
        if singular.any():
            out["euler_singular_from_s"] = float(self.t[np.argmax(singular)])
        return out

    def to_csv(self, path: str | Path) -> None:
        """Columns t, x1..x10, y1..y10 (SI, radians)."""
        x = self.x
        header = ["t"] + [f"x{i}" for i in range(1, 11)] + [f"y{i}" for i in range(1, 11)]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            data = np.column_stack([self.t, x, self.y])
            w.writerows(np.char.mod("%.12g", data).tolist())


@dataclass
class BatchResult:
    """Peaks of B systems integrated together.

    Attributes:
        peaks, peak_times: (B, 4) as in :class:`Trajectory`.
        status: (B,) integrator status codes.
        final_state: (B, 23) states at the end of the horizon.
        steps, rejected: (B,) accepted and rejected steps.
        t: (S,) sample times and samples (B, S, 23) when sampling was requested.
        evaluations: (B,) right-hand-side evaluations.
        dense_steps: (B,) steps that computed DOP853's extra dense-output stages.
        last_step: (B,) the step size each system would take next [s] (pass it as
            ``step0`` to continue from final_state without restarting the step size).
    """

    peaks: NDArray[np.float64]
    peak_times: NDArray[np.float64]
    status: NDArray[np.int64]
    final_state: NDArray[np.float64]
    steps: NDArray[np.int64]
    rejected: NDArray[np.int64]
    t: NDArray[np.float64]
    samples: NDArray[np.float64] | None
    evaluations: NDArray[np.int64]
    dense_steps: NDArray[np.int64]
    last_step: NDArray[np.float64]

    def messages(self) -> list[str]:
        return [STATUS_TEXT[int(s)] for s in self.status]


def _sample_times(t0: float, duration: float, sample: float | None) -> NDArray[np.float64]:
    if sample is None:
        return np.empty(0)
    if not (np.isfinite(sample) and sample > 0):
        raise ValueError(f"sample interval must be positive, got {sample}")
    n = int(np.floor(duration / sample + 1e-9))
    ts = t0 + sample * np.arange(n + 1)
    if ts[-1] < t0 + duration - 1e-12:
        ts = np.append(ts, t0 + duration)
    return ts


def _check_duration(duration: float) -> None:
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive and finite, got {duration}")


def simulate_batch(
    stiffness: ArrayLike,
    damping: ArrayLike = DAMPING_TABLE3,
    load: LoadSchedule | None = None,
    duration: float = 50.0,
    *,
    mechanism: MechanismParameters = TABLE2,
    options: IntegratorOptions = FAST,
    sample: float | None = None,
    state0: ArrayLike | None = None,
    step0: ArrayLike | None = None,
) -> BatchResult:
    """Integrate B parameter sets at once (both cores, no Python loop per system).

    Args:
        stiffness: (B, 4) K per system [N·m/rad ×3, N/m].
        damping: (4,) shared or (B, 4) per system [N·m·s/rad ×3, N·s/m].
        load: external load (default: the Section 5.1 pulse).
        duration: horizon [s], from t = 0.
        options: integrator settings (default :data:`FAST`).
        sample: output interval [s], or None for peaks only.
        state0: (23,) or (B, 23) initial states (default zero).
        step0: (B,) first step of each system [s] (≤ 0 or None: automatic), e.g. the
            ``last_step`` of the batch that ended at state0.
    """
    _check_duration(duration)
    k = np.asarray(stiffness, dtype=float)
    if k.ndim != 2 or k.shape[1] != 4:
        raise ValueError(f"stiffness must have shape (B, 4), got {k.shape}")
    batch = k.shape[0]
    k = _joint_vector("stiffness", k, batch)
    b = _joint_vector("damping", damping, batch)
    load = LoadSchedule.pulse() if load is None else load
    states = (
        zero_state(batch)
        if state0 is None
        else np.array(np.broadcast_to(np.asarray(state0, dtype=float), (batch, N_STATE)))
    )
    ts = _sample_times(0.0, duration, sample)
    samples = np.zeros((batch, ts.size, N_STATE))
    # C order whatever the batch size (column indexing can return F order): numba
    # compiles each array layout separately, and the warm-up caches only one
    peaks = np.ascontiguousarray(np.abs(states[:, JOINT_X]))
    peak_times = np.zeros((batch, 4))
    info = np.zeros((batch, INFO_SIZE))
    if step0 is not None:
        h0 = np.asarray(step0, dtype=float)
        if h0.shape != (batch,) or not np.all(np.isfinite(h0)):
            raise ValueError(f"step0 must have {batch} finite values, got shape {h0.shape}")
        info[:, INFO_STEP] = h0
    status = np.zeros(batch, dtype=np.int64)
    with parallel_chunksize(1):  # one system at a time per thread (load balance)
        integrate_batch(
            states,
            0.0,
            float(duration),
            Model(body_of(mechanism), KIND_MECHANISM, NO_EXTRA),
            Joints(k, b),
            load_of(load),
            options.packed(),
            Record(ts, samples, peaks, peak_times, info),
            status,
        )
    return BatchResult(
        peaks=peaks,
        peak_times=peak_times,
        status=status,
        final_state=states,
        steps=info[:, INFO_ACCEPTED].astype(np.int64),
        rejected=info[:, INFO_REJECTED].astype(np.int64),
        t=ts,
        samples=samples if sample is not None else None,
        evaluations=info[:, INFO_EVALUATIONS].astype(np.int64),
        dense_steps=info[:, INFO_DENSE_STEPS].astype(np.int64),
        last_step=info[:, INFO_STEP].copy(),
    )


def simulate(
    stiffness: ArrayLike,
    damping: ArrayLike = DAMPING_TABLE3,
    load: LoadSchedule | None = None,
    duration: float = 50.0,
    *,
    sample: float = 0.01,
    mechanism: MechanismParameters = TABLE2,
    options: IntegratorOptions = ACCURATE,
    state0: ArrayLike | None = None,
) -> Trajectory:
    """Integrate one system and sample it every ``sample`` seconds (default 0.01 s)."""
    sim = Simulator(stiffness, damping, mechanism=mechanism, options=options, state0=state0)
    sim.load = LoadSchedule.pulse() if load is None else load
    _check_duration(duration)
    ts = _sample_times(0.0, duration, sample)
    samples = sim.advance(duration, sample_times=ts)
    return Trajectory(
        t=ts,
        state=samples,
        stiffness=sim.stiffness.copy(),
        damping=sim.damping.copy(),
        peaks=sim.peaks.copy(),
        peak_times=sim.peak_times.copy(),
        status=sim.status,
        steps=sim.steps,
        mechanism=mechanism,
    )


class Simulator:
    """A live system advanced step by step (sim_node's core).

    Stiffness, damping and load may be changed between calls to :meth:`advance`;
    they apply from the next step. Once a step fails (status not ok) the state is
    frozen and :meth:`advance` raises until :meth:`reset`.
    """

    def __init__(
        self,
        stiffness: ArrayLike,
        damping: ArrayLike = DAMPING_TABLE3,
        *,
        mechanism: MechanismParameters = TABLE2,
        options: IntegratorOptions = LIVE,
        state0: ArrayLike | None = None,
        kind: int = KIND_MECHANISM,
        extra: ArrayLike = NO_EXTRA,
        h_max: float = np.inf,
    ) -> None:
        self.mechanism = mechanism
        self.options = options
        self.stiffness = _joint_vector("stiffness", stiffness, None)
        self.damping = _joint_vector("damping", damping, None)
        self.load = LoadSchedule.none()
        self.kind = int(kind)
        self.extra = np.ascontiguousarray(extra, dtype=float)
        self.h_max = float(h_max)
        self.n_state = N_STATE if self.kind == KIND_MECHANISM else N_STATE_DOCKING
        self.reset(state0)

    def reset(self, state0: ArrayLike | None = None, t: float = 0.0) -> None:
        """Back to the zero state (or state0) at time t; peaks cleared."""
        self.state = zero_state() if state0 is None else np.array(state0, dtype=float)
        if self.state.shape != (self.n_state,):
            raise ValueError(f"state must have {self.n_state} values")
        self.t = float(t)
        self.peaks = np.abs(self.state[JOINT_X])
        self.peak_times = np.zeros(4)
        self.status = STATUS_OK
        self.steps = 0
        self._h = -1.0

    def set_stiffness(self, value: ArrayLike) -> None:
        self.stiffness = _joint_vector("stiffness", value, None)

    def set_damping(self, value: ArrayLike) -> None:
        self.damping = _joint_vector("damping", value, None)

    def advance(self, t_end: float, sample_times: ArrayLike | None = None) -> NDArray[np.float64]:
        """Integrate to t_end; returns states at sample_times (S, 23) (empty if none)."""
        if self.status != STATUS_OK:
            raise RuntimeError(
                f"simulation stopped at t={self.t:.6g} s: {STATUS_TEXT[self.status]}"
            )
        ts = np.empty(0) if sample_times is None else np.asarray(sample_times, dtype=float)
        samples = np.zeros((ts.size, self.n_state))
        if t_end <= self.t:
            samples[:] = self.state
            return samples
        info = np.zeros(INFO_SIZE)
        self.status = integrate_one(
            self.state,
            self.t,
            float(t_end),
            self.model(),
            Joints(self.stiffness, self.damping),
            load_of(self.load),
            self.options.packed(self._h, self.h_max),
            Record(ts, samples, self.peaks, self.peak_times, info),
        )
        self.steps += int(info[INFO_ACCEPTED])
        self._h = float(info[INFO_STEP])
        self.t = float(info[INFO_TIME])
        return samples

    def model(self) -> Model:
        """The kernel's packed model of this simulator (body, kind, extra)."""
        return Model(
            body_of(self.mechanism), self.kind, np.ascontiguousarray(self.extra, dtype=float)
        )

    @property
    def ok(self) -> bool:
        return self.status == STATUS_OK

    @property
    def message(self) -> str:
        return STATUS_TEXT[self.status]

    @property
    def x(self) -> NDArray[np.float64]:
        """(10,) current x1..x10."""
        angles, _ = euler_xyz(self.state[None, L.QUAT], unwrap=False)
        return np.concatenate([angles[0], self.state[L.X]])

    @property
    def euler_singular(self) -> bool:
        _, singular = euler_xyz(self.state[None, L.QUAT], unwrap=False)
        return bool(singular[0])

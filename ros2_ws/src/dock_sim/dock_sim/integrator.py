"""Time integration of the Kane model, one system or a whole batch at once.

Two methods, the user's choice:

* ``METHOD_DOPRI5``: Dormand–Prince 5(4) with error control (rtol/atol per state
  component, FSAL, step-size controller with safety factor 0.9, growth limited to
  [0.2, 5]). Local error per step is below ``atol + rtol·|x|``; see README for the
  measured global accuracy.
* ``METHOD_RK4``: classical fixed-step Runge–Kutta 4 with step ``dt``.

Both integrate each interval between *breakpoints* separately: the start and end of
every load segment (so a pulse's discontinuity is never stepped over: the
integrator stops exactly at it and restarts on the other side) and every output
sample time. Within an interval the load is one linear function of time.

While stepping, the peaks of |x4|, |x5|, |x6|, |x10| are tracked, including the
extremum inside a step (cubic Hermite interpolation with the joint rates at both
ends), and the state is checked for non-finite values.

The batch entry point runs systems in parallel (numba ``prange``, both cores),
each system with its own stiffness and damping: the shape of MuJoCo's
``rollout``, without a Python loop per system.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from dock_sim.docking_model import docking_derivative
from dock_sim.kane_model import (
    apply_slip,
    derivative,
    device_damping,
    generalised_forces,
    make_workspace,
    solve_accelerations,
)
from dock_sim.layout import (
    D_LOCK,
    DEVICE_BLOCK,
    E_DEVICE_DOCKING,
    I_QUAT,
    I_TARGET_QUAT,
    JOINT_X,
    JOINT_Y,
)
from dock_sim.packed import Body, Joints, Load, Model, Options, Record

METHOD_DOPRI5 = 0
METHOD_RK4 = 1

KIND_MECHANISM = 0  # the 23-value state of dock_sim.kane_model
KIND_DOCKING = 1  # the 37-value state of dock_sim.docking_model

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_STEP_UNDERFLOW = 2
STATUS_MAX_STEPS = 3
STATUS_SINGULAR_MASS_MATRIX = 4
STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_NONFINITE: "non-finite state",
    STATUS_STEP_UNDERFLOW: "step size underflow",
    STATUS_MAX_STEPS: "maximum number of steps reached",
    STATUS_SINGULAR_MASS_MATRIX: "mass matrix J(x) not positive definite",
}

# Dormand–Prince 5(4) tableau.
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = np.array(
    [
        [0, 0, 0, 0, 0, 0],
        [1 / 5, 0, 0, 0, 0, 0],
        [3 / 40, 9 / 40, 0, 0, 0, 0],
        [44 / 45, -56 / 15, 32 / 9, 0, 0, 0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0],
        [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
    ]
)
_E = np.array(
    [71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40]
)

#: sin(85°): beyond it the Euler angles x1..x3 are flagged as near-singular.
EULER_WARN_SIN = float(np.sin(np.deg2rad(85.0)))


@njit(cache=True, inline="always")
def _load_at(t, seg, load, out):  # noqa: ANN001, ANN202
    """Wrench of load segment ``seg`` at time t (zero if seg < 0)."""
    if seg < 0:
        out[:] = 0.0
        return
    span = load.t1[seg] - load.t0[seg]
    a = 0.0 if span <= 0.0 else (t - load.t0[seg]) / span
    for i in range(6):
        out[i] = load.w0[seg, i] + a * (load.w1[seg, i] - load.w0[seg, i])


@njit(cache=True)
def _segment_of(tm, seg_t0, seg_t1):  # noqa: ANN001, ANN202
    """Index of the load segment containing time tm (interval midpoint), or -1."""
    for i in range(seg_t0.shape[0]):
        if seg_t0[i] <= tm < seg_t1[i]:
            return i
    return -1


@njit(cache=True)
def _track_peaks(t, h, x0, x1, peaks, peak_times):  # noqa: ANN001, ANN202
    """Update joint peaks over one step [t, t+h] with a cubic Hermite interpolant."""
    for j in range(4):
        p0 = x0[JOINT_X[j]]
        p1 = x1[JOINT_X[j]]
        v0 = x0[JOINT_Y[j]] * h
        v1 = x1[JOINT_Y[j]] * h
        if abs(p1) > peaks[j]:
            peaks[j] = abs(p1)
            peak_times[j] = t + h
        # p(s) = p0 + v0 s + c s^2 + e s^3 on s in [0, 1]
        c = 3.0 * (p1 - p0) - 2.0 * v0 - v1
        e = 2.0 * (p0 - p1) + v0 + v1
        # p'(s) = v0 + 2 c s + 3 e s^2
        qa, qb, qc = 3.0 * e, 2.0 * c, v0
        roots = np.empty(2)
        n = 0
        if abs(qa) < 1e-300:
            if abs(qb) > 1e-300:
                roots[0] = -qc / qb
                n = 1
        else:
            disc = qb * qb - 4.0 * qa * qc
            if disc >= 0.0:
                sq = np.sqrt(disc)
                roots[0] = (-qb - sq) / (2.0 * qa)
                roots[1] = (-qb + sq) / (2.0 * qa)
                n = 2
        for i in range(n):
            s = roots[i]
            if 0.0 < s < 1.0:
                val = abs(p0 + s * (v0 + s * (c + s * e)))
                if val > peaks[j]:
                    peaks[j] = val
                    peak_times[j] = t + s * h


@njit(cache=True)
def _all_finite(x):  # noqa: ANN001, ANN202
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def _normalise_quaternions(x, kind):  # noqa: ANN001, ANN202
    for start in (I_QUAT, I_TARGET_QUAT):
        if start == I_TARGET_QUAT and kind != KIND_DOCKING:
            break
        n = np.sqrt(x[start] ** 2 + x[start + 1] ** 2 + x[start + 2] ** 2 + x[start + 3] ** 2)
        for i in range(4):
            x[start + i] /= n


@njit(cache=True)
def _rhs(model, joints, t, x, wrench, out, ws):  # noqa: ANN001, ANN202
    """Derivative of the model selected by ``model.kind``: KIND_MECHANISM or KIND_DOCKING.

    With a device block in ``model.extra`` (:data:`dock_sim.layout.DEVICE_BLOCK` values,
    after the docking parameters for KIND_DOCKING) the MR damping follows its lag law
    in time and the locks hold or slip (see dock_sim.devices).
    """
    kind = model.kind
    extra = model.extra
    body = model.body
    offset = E_DEVICE_DOCKING if kind == KIND_DOCKING else 0
    if extra.shape[0] >= offset + DEVICE_BLOCK:
        block = extra[offset:offset + DEVICE_BLOCK]
        c = np.empty(4)
        device_damping(block, t, c)
        if kind == KIND_DOCKING:
            return docking_derivative(x, wrench, body, joints.stiffness, c, extra, out, ws)
        dissipation, power = generalised_forces(x, wrench, body, joints.stiffness, c, ws)
        dissipation += apply_slip(x, block, ws)
        lock = np.empty(4, dtype=np.bool_)
        for j in range(4):
            lock[j] = block[D_LOCK + j] > 0.5
        return solve_accelerations(x, lock, ws, out, dissipation, power)
    if kind == KIND_DOCKING:
        return docking_derivative(x, wrench, body, joints.stiffness, joints.damping, extra,
                                  out, ws)  # fmt: skip
    return derivative(x, wrench, body, joints.stiffness, joints.damping, out, ws)


@njit(cache=True)
def lock_reactions(model: Model, joints: Joints, t: float, state: np.ndarray,
                   wrench: np.ndarray) -> np.ndarray:
    """Torque/force (4,) each held joint's lock transmits at this state (0 if free).

    λ_j = (J ẏ)_j − f_j of the unconstrained row j, with every force of the model
    (springs, dampers, load, contact) in f.
    """
    ws = make_workspace()
    out = np.empty(state.shape[0])
    _rhs(model, joints, t, state, wrench, out, ws)
    return ws.lam.copy()


@njit(cache=True)
def integrate_one(
    state: np.ndarray,
    t_start: float,
    t_end: float,
    model: Model,
    joints: Joints,
    load: Load,
    opts: Options,
    rec: Record,
) -> int:
    """Integrate one system in place from t_start to t_end.

    Args:
        state: (n,) in/out (n = 23 for KIND_MECHANISM, 37 for KIND_DOCKING).
        model: body, kind and parameter vector (:class:`dock_sim.packed.Model`).
        joints: (4,) stiffness and damping (SI).
        load: load segments (linear in time within each, zero outside every segment).
        opts: method, tolerances, RK4 step, first step (≤ 0: automatic), step limit
            (accepted + rejected steps) and largest step (np.inf for none).
        rec: sample_times (S,) increasing within [t_start, t_end]; samples (S, n) out,
            the state at each sample time; peaks, peak_times (4,) in/out running peaks
            of |x4|, |x5|, |x6|, |x10|; info (4,) out: accepted steps, rejected steps,
            last step size, time reached.

    Returns:
        A STATUS_* code.
    """
    seg_t0, seg_t1 = load.t0, load.t1
    sample_times, samples = rec.sample_times, rec.samples
    peaks, peak_times, info = rec.peaks, rec.peak_times, rec.info
    method, rtol, atol, dt = opts.method, opts.rtol, opts.atol, opts.dt
    max_steps, h_max = opts.max_steps, opts.h_max
    n = state.shape[0]
    # breakpoints: t_start, t_end, every load segment bound and sample time inside
    nb = 2 + 2 * seg_t0.shape[0] + sample_times.shape[0]
    bp = np.empty(nb)
    bp[0] = t_start
    bp[1] = t_end
    m = 2
    for i in range(seg_t0.shape[0]):
        for tb in (seg_t0[i], seg_t1[i]):
            if t_start < tb < t_end:
                bp[m] = tb
                m += 1
    for i in range(sample_times.shape[0]):
        if t_start < sample_times[i] < t_end:
            bp[m] = sample_times[i]
            m += 1
    bp = np.unique(bp[:m])

    k = np.empty((7, n))
    x_new = np.empty(n)
    x_tmp = np.empty(n)
    wrench = np.empty(6)
    ws = make_workspace()
    accepted = 0
    rejected = 0
    h = opts.h_init
    status = STATUS_OK
    si = 0
    # samples at exactly t_start
    while si < sample_times.shape[0] and sample_times[si] <= t_start:
        samples[si, :] = state
        si += 1
    t = t_start
    if not _all_finite(state):
        info[3] = t
        return STATUS_NONFINITE
    for ib in range(bp.shape[0] - 1):
        a, b = bp[ib], bp[ib + 1]
        seg = _segment_of(0.5 * (a + b), seg_t0, seg_t1)
        t = a
        if method == METHOD_RK4:
            nsteps = int(np.ceil((b - a) / dt - 1e-9))
            if nsteps < 1:
                nsteps = 1
            hs = (b - a) / nsteps
            for _ in range(nsteps):
                for stage in range(4):
                    cs = 0.0 if stage == 0 else (0.5 if stage < 3 else 1.0)
                    for i in range(n):
                        if stage == 0:
                            x_tmp[i] = state[i]
                        elif stage < 3:
                            x_tmp[i] = state[i] + 0.5 * hs * k[stage - 1, i]
                        else:
                            x_tmp[i] = state[i] + hs * k[2, i]
                    _load_at(t + cs * hs, seg, load, wrench)
                    if not _rhs(model, joints, t + cs * hs, x_tmp, wrench, k[stage], ws):
                        status = STATUS_SINGULAR_MASS_MATRIX
                        break
                if status != 0:
                    break
                for i in range(n):
                    x_new[i] = state[i] + hs / 6.0 * (
                        k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i]
                    )
                _normalise_quaternions(x_new, model.kind)
                if not _all_finite(x_new):
                    status = STATUS_NONFINITE
                    break
                _track_peaks(t, hs, state, x_new, peaks, peak_times)
                state[:] = x_new
                t += hs
                accepted += 1
                if accepted >= max_steps:
                    status = STATUS_MAX_STEPS
                    break
            h = hs
        else:
            _load_at(a, seg, load, wrench)
            if not _rhs(model, joints, a, state, wrench, k[0], ws):
                status = STATUS_SINGULAR_MASS_MATRIX
                break
            if h <= 0.0:
                # Hairer's starting step heuristic (simplified)
                d0 = 0.0
                d1 = 0.0
                for i in range(n):
                    sc = atol + rtol * abs(state[i])
                    d0 += (state[i] / sc) ** 2
                    d1 += (k[0, i] / sc) ** 2
                d0 = np.sqrt(d0 / n)
                d1 = np.sqrt(d1 / n)
                h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
                h = min(h, 1e-3)
            if not (np.isfinite(h) and h > 0.0):
                status = STATUS_STEP_UNDERFLOW
                break
            while t < b:
                if accepted + rejected >= max_steps:
                    status = STATUS_MAX_STEPS
                    break
                last = False
                h = min(h, h_max)
                if t + h >= b - 1e-12 * max(1.0, abs(b)):
                    h_step = b - t
                    last = True
                else:
                    h_step = h
                bad = False
                for stage in range(1, 7):
                    for i in range(n):
                        acc = 0.0
                        for j in range(stage):
                            acc += _A[stage, j] * k[j, i]
                        x_tmp[i] = state[i] + h_step * acc
                    _load_at(t + _C[stage] * h_step, seg, load, wrench)
                    if not _rhs(model, joints, t + _C[stage] * h_step, x_tmp, wrench,
                                k[stage], ws):
                        bad = True
                        break
                # the last stage point is the 5th-order solution (FSAL)
                x_new[:] = x_tmp
                err = 1e10
                if not bad:
                    err = 0.0
                    for i in range(n):
                        e = 0.0
                        for j in range(7):
                            e += _E[j] * k[j, i]
                        e *= h_step
                        sc = atol + rtol * max(abs(state[i]), abs(x_new[i]))
                        err += (e / sc) ** 2
                    err = np.sqrt(err / n)
                    if not np.isfinite(err):
                        err = 1e10
                if err <= 1.0:
                    _normalise_quaternions(x_new, model.kind)
                    if not _all_finite(x_new):
                        status = STATUS_NONFINITE
                        break
                    _track_peaks(t, h_step, state, x_new, peaks, peak_times)
                    state[:] = x_new
                    k[0, :] = k[6, :]
                    t = b if last else t + h_step
                    accepted += 1
                    fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
                    if not last or fac < 1.0:
                        h = h_step * fac
                else:
                    rejected += 1
                    h = h_step * max(0.2, 0.9 * err ** -0.2)
                    if h < 1e-14 * max(1.0, abs(t)):
                        status = STATUS_STEP_UNDERFLOW
                        break
            if status != 0:
                break
        while si < sample_times.shape[0] and sample_times[si] <= t + 1e-12 * max(1.0, abs(t)):
            samples[si, :] = state
            si += 1
    info[0] = accepted
    info[1] = rejected
    info[2] = h
    info[3] = t
    return status


@njit(cache=True, parallel=True)
def integrate_batch(
    states: np.ndarray,
    t_start: float,
    t_end: float,
    model: Model,
    joints: Joints,
    load: Load,
    opts: Options,
    rec: Record,
    status: np.ndarray,
) -> None:
    """Integrate B systems in parallel; every array has the batch axis first.

    states (B, n) in/out; joints (B, 4) stiffness and damping; rec: sample_times (S,)
    shared, samples (B, S, n) out, peaks and peak_times (B, 4) in/out, info (B, 4) out;
    status (B,) out. opts.h_init is ignored (automatic first step).
    """
    # numba's parallel loop takes arrays and scalars, not tuples of arrays: unpack the
    # packed model here and rebuild it per system inside the loop
    mass, inertia, d, r = model.body.mass, model.body.inertia, model.body.d, model.body.r
    kind, extra = model.kind, model.extra
    t0, t1, w0, w1 = load.t0, load.t1, load.w0, load.w1
    method, rtol, atol, dt = opts.method, opts.rtol, opts.atol, opts.dt
    max_steps, h_max = opts.max_steps, opts.h_max
    stiffness, damping = joints.stiffness, joints.damping
    sample_times, samples = rec.sample_times, rec.samples
    peaks, peak_times, info = rec.peaks, rec.peak_times, rec.info
    for b in prange(states.shape[0]):
        status[b] = integrate_one(
            states[b], t_start, t_end, Model(Body(mass, inertia, d, r), kind, extra),
            Joints(stiffness[b], damping[b]), Load(t0, t1, w0, w1),
            Options(method, rtol, atol, dt, -1.0, max_steps, h_max),
            Record(sample_times, samples[b], peaks[b], peak_times[b], info[b]),
        )  # fmt: skip

"""Time integration of the Kane model, one system or a whole batch at once.

Three methods, the user's choice:

* ``METHOD_DOP853``: Hairer's explicit Runge–Kutta 8(5,3) pair (12 stages, FSAL)
  with its 7th-order dense output (3 more stages, computed only for a step that
  needs it), error norm as in Hairer's DOP853 / scipy's ``DOP853``, PI step-size
  control as in Hairer's code (see :data:`SAFETY`; growth in [1/3, 6]). Tableau from
  ``scipy.integrate``.
* ``METHOD_DOPRI5``: Dormand–Prince 5(4) (7 stages, FSAL) with its free 4th-order
  dense output, PI step-size control, growth in [0.2, 10]. Tableau from scipy's
  ``RK45``.
* ``METHOD_RK4``: classical fixed-step Runge–Kutta 4 with step ``dt``.

Local error per step is below ``atol + rtol·|x|`` per state component (scaled RMS);
see docs/model.md for the measured global accuracy. Every method integrates each interval
between *breakpoints* separately: the start and end of every load segment (so a
pulse's discontinuity is never stepped over: the integrator stops exactly at it and
restarts on the other side). Within an interval the load is one linear function of
time. The adaptive methods step freely across output sample times and evaluate
their dense output there; RK4 also stops at every sample time.

While stepping, the peaks of |x4|, |x5|, |x6|, |x10| are tracked, including the
extremum inside a step: a cubic Hermite estimate (joint positions and rates at both
ends) tells which steps may hold a new peak, and the adaptive methods locate it on
their dense output (RK4 keeps the Hermite value). The state is checked for
non-finite values.

The batch entry point runs systems in parallel (numba ``prange``, both cores),
each system with its own stiffness and damping: the shape of MuJoCo's
``rollout``, without a Python loop per system.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange
from scipy.integrate._ivp import dop853_coefficients as _dop853
from scipy.integrate._ivp.rk import RK45

from dock_sim.docking_model import contact_forces, target_derivative
from dock_sim.kane_model import (
    apply_slip,
    device_damping,
    generalised_forces,
    make_workspace,
    solve_accelerations,
)
from dock_sim.layout import (
    D_LOCK,
    DEVICE_BLOCK,
    E_DEVICE_DOCKING,
    E_LOCKS,
    I_CONTACT_WORK,
    I_QUAT,
    I_TARGET_QUAT,
    JOINT_X,
    JOINT_Y,
)
from dock_sim.packed import Body, Joints, Load, Model, Options, Record, Workspace

METHOD_DOPRI5 = 0
METHOD_RK4 = 1
METHOD_DOP853 = 2

#: A step whose interpolated joint extremum comes within this fraction of the running
#: peak is refined with the dense output (cheaper steps are bounded by the cubic
#: Hermite estimate, whose error is far below 5 % at the accepted step sizes).
PEAK_MARGIN = 0.05

#: Step-size control of the adaptive pairs: Gustafsson's PI controller as in Hairer's
#: DOPRI5 and DOP853 codes (Hairer, Nørsett & Wanner, Solving ODEs I, Section IV.2):
#: on an accepted step h ← h·SAFETY·err^(−EXPO)·err_old^BETA within [FAC_MIN, FAC_MAX]
#: (no growth right after a rejected step), on a rejected one h ← h·max(FAC_MIN,
#: SAFETY·err^(−EXPO)). EXPO = 1/q − c·BETA with q the error estimate's order + 1
#: (8 for DOP853, 5 for DOPRI5) and Hairer's c (0.2 for DOP853, 0.75 for DOPRI5).
SAFETY = 0.9
BETA_DOP853 = 0.04
EXPO_DOP853 = 1.0 / 8.0 - 0.2 * BETA_DOP853
FAC_MIN_DOP853 = 1.0 / 3.0
FAC_MAX_DOP853 = 6.0
BETA_DOPRI5 = 0.04
EXPO_DOPRI5 = 0.2 - 0.75 * BETA_DOPRI5
FAC_MIN_DOPRI5 = 0.2
FAC_MAX_DOPRI5 = 10.0
ERR_OLD_MIN = 1e-4  # the first step's err_old, and the smallest one (Hairer's facold)

#: Indices of an integration's ``info`` record (see :func:`integrate_one`).
INFO_ACCEPTED = 0
INFO_REJECTED = 1
INFO_STEP = 2
INFO_TIME = 3
INFO_EVALUATIONS = 4
INFO_DENSE_STEPS = 5
INFO_SIZE = 6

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

# Tableaux (from scipy.integrate, the reference implementations of both pairs).
_RK45 = RK45
_C5 = np.concatenate((_RK45.C, [1.0]))  # 7 nodes, the last for the FSAL stage
_A5 = np.zeros((7, 6))
_A5[:6, :5] = _RK45.A
_A5[6, :] = _RK45.B
_E5 = np.ascontiguousarray(_RK45.E)  # (7,)
_P5 = np.ascontiguousarray(_RK45.P)  # (7, 4) dense output, eq. of scipy's RK45
# 12 stages, the FSAL stage (row 12 = the weights B), 3 stages for the interpolant
_C8 = np.ascontiguousarray(_dop853.C[:16])
_A8 = np.ascontiguousarray(_dop853.A[:16, :16])
_E8_5 = np.ascontiguousarray(_dop853.E5)  # (13,)
_E8_3 = np.ascontiguousarray(_dop853.E3)
_E8_NONZERO = np.flatnonzero((_E8_5 != 0.0) | (_E8_3 != 0.0))  # stages in the estimate
_D8 = np.ascontiguousarray(_dop853.D)  # (4, 16)

#: sin(85°): beyond it the Euler angles x1..x3 are flagged as near-singular.
EULER_WARN_SIN = float(np.sin(np.deg2rad(85.0)))


@njit(cache=True, inline="always")
def _load_at(t, seg, load, out):
    """Wrench of load segment ``seg`` at time t (zero if seg < 0)."""
    if seg < 0:
        out[:] = 0.0
        return
    span = load.t1[seg] - load.t0[seg]
    a = 0.0 if span <= 0.0 else (t - load.t0[seg]) / span
    for i in range(6):
        out[i] = load.w0[seg, i] + a * (load.w1[seg, i] - load.w0[seg, i])


@njit(cache=True)
def _segment_of(tm, seg_t0, seg_t1):
    """Index of the load segment containing time tm (interval midpoint), or -1."""
    for i in range(seg_t0.shape[0]):
        if seg_t0[i] <= tm < seg_t1[i]:
            return i
    return -1


@njit(cache=True)
def _all_finite(x):
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True)
def _normalise_quaternions(x, kind):
    for start in (I_QUAT, I_TARGET_QUAT):
        if start == I_TARGET_QUAT and kind != KIND_DOCKING:
            break
        n = np.sqrt(x[start] ** 2 + x[start + 1] ** 2 + x[start + 2] ** 2 + x[start + 3] ** 2)
        for i in range(4):
            x[start + i] /= n


@njit(cache=True)
def _rhs(model, joints, t, x, wrench, out, ws, damp, lock):
    """Derivative of the model selected by ``model.kind``: KIND_MECHANISM or KIND_DOCKING.

    With a device block in ``model.extra`` (:data:`dock_sim.layout.DEVICE_BLOCK` values,
    after the docking parameters for KIND_DOCKING) the MR damping follows its lag law
    in time and the locks hold or slip (see dock_sim.devices); ``damp`` (4,) float and
    ``lock`` (4,) bool are their scratch, allocated once per integration.

    One path for every kind, the operations of :func:`dock_sim.kane_model.derivative`
    and :func:`dock_sim.docking_model.docking_derivative` in their order: so the
    compiled right-hand side holds one copy of J, f and the solve (each compiled
    function that reaches it, every integrator entry point, optimises and generates
    the whole of it again).
    """
    kind = model.kind
    extra = model.extra
    docking = kind == KIND_DOCKING
    offset = E_DEVICE_DOCKING if docking else 0
    devices = extra.shape[0] >= offset + DEVICE_BLOCK
    damping = joints.damping
    if devices:
        device_damping(extra[offset : offset + DEVICE_BLOCK], t, damp)
        damping = damp
    dissipation, power = generalised_forces(x, wrench, model.body, joints.stiffness, damping, ws)
    if docking:
        force = np.empty(3)
        point = np.empty(3)
        depth, contact_power = contact_forces(x, extra, ws, force, point)
        for j in range(4):
            lock[j] = extra[E_LOCKS + j] > 0.5
    elif devices:
        for j in range(4):
            lock[j] = extra[D_LOCK + j] > 0.5
    else:
        lock[:] = False
    if devices:
        dissipation += apply_slip(x, extra[offset : offset + DEVICE_BLOCK], ws)
    ok = solve_accelerations(x, lock, ws, out, dissipation, power)
    if docking:
        target_derivative(x, extra, force, point, depth, out)
        out[I_CONTACT_WORK] = contact_power
    return ok


@njit(cache=True)
def lock_reactions(
    model: Model, joints: Joints, t: float, state: np.ndarray, wrench: np.ndarray
) -> np.ndarray:
    """Torque/force (4,) each held joint's lock transmits at this state (0 if free).

    λ_j = (J ẏ)_j − f_j of the unconstrained row j, with every force of the model
    (springs, dampers, load, contact) in f.
    """
    sc = make_scratch(state.shape[0], 0)
    return lock_reactions_into(model, joints, t, state, wrench, sc).copy()


@njit(cache=True, inline="always")
def lock_reactions_into(model, joints, t, state, wrench, sc):
    """:func:`lock_reactions` in the scratch ``sc`` (:func:`make_scratch`): returns
    ``sc.ws.lam``, valid until the scratch is used again."""
    _rhs(model, joints, t, state, wrench, sc.x_new, sc.ws, sc.damp, sc.lock)
    return sc.ws.lam


class Scratch(NamedTuple):
    """Everything an integration writes besides its outputs, allocated once
    (:func:`make_scratch`) and reused by every :func:`integrate_span` call: stage
    derivatives k (16, n), the stage point x_tmp (n,), the wrench (6,), the right-hand
    side's workspace, the device scratch damp (4,) and lock (4,) bool, the new state
    x_new (n,), one component's dense-output coefficients coef (7,), every component's
    dense (n, 7), the breakpoint buffer bp (2 + 2·segments (+ samples for RK4)) and
    lam_max (4,): the largest |λ_j| (the lock reactions the right-hand side leaves in
    ``ws.lam``, zero for a free joint) over the interval starts and the accepted step
    ends of the last adaptive integration (see :func:`integrate_span`)."""

    k: np.ndarray
    x_tmp: np.ndarray
    wrench: np.ndarray
    ws: Workspace
    damp: np.ndarray
    lock: np.ndarray
    x_new: np.ndarray
    coef: np.ndarray
    dense: np.ndarray
    bp: np.ndarray
    lam_max: np.ndarray


@njit(cache=True)
def make_scratch(n: int, n_breakpoints: int) -> Scratch:
    """A :class:`Scratch` for states of n values and up to n_breakpoints interval
    bounds (:func:`breakpoint_capacity`; a span that needs more allocates its own)."""
    return Scratch(
        np.empty((16, n)),
        np.empty(n),
        np.empty(6),
        make_workspace(),
        np.empty(4),
        np.empty(4, dtype=np.bool_),
        np.empty(n),
        np.empty(7),
        np.empty((n, 7)),
        np.empty(n_breakpoints),
        np.zeros(4),
    )


@njit(cache=True)
def breakpoint_capacity(load: Load, n_samples: int, method: int) -> int:
    """Interval bounds an integration may need: start, end, every load segment bound
    and, for RK4, every sample time."""
    return 2 + 2 * load.t0.shape[0] + (n_samples if method == METHOD_RK4 else 0)


@njit(cache=True, inline="always")
def _stages(model, joints, load, seg, t, h, x, first, last, A, C, sc):
    """Stage derivatives k[first..last-1] of an explicit RK step from (t, x); False if J
    is singular. On return sc.x_tmp holds the last stage point. Zero coefficients of A
    are skipped (DOP853's rows are sparse)."""
    n = x.shape[0]
    # unpacked once per step: every tuple field read is a reference-count update
    k, x_tmp, wrench, ws, damp, lock = sc.k, sc.x_tmp, sc.wrench, sc.ws, sc.damp, sc.lock
    for s in range(first, last):
        for i in range(n):
            x_tmp[i] = x[i]
        for j in range(s):
            a = h * A[s, j]
            if a != 0.0:
                for i in range(n):
                    x_tmp[i] += a * k[j, i]
        ts = t + C[s] * h
        _load_at(ts, seg, load, wrench)
        if not _rhs(model, joints, ts, x_tmp, wrench, k[s], ws, damp, lock):
            return False
    return True


@njit(cache=True, inline="always")
def _dense_stages(model, joints, load, seg, t, h, x, sc):
    """DOP853's three extra stages k[13:16] for its 7th-order interpolant."""
    return _stages(model, joints, load, seg, t, h, x, 13, 16, _A8, _C8, sc)


@njit(cache=True)
def _error_norm(method, h, x0, x1, k, rtol, atol):
    """Scaled RMS norm of the embedded error estimate (≤ 1: accept)."""
    n = x0.shape[0]
    if method == METHOD_DOP853:
        e5n = 0.0
        e3n = 0.0
        for i in range(n):
            e5 = 0.0
            e3 = 0.0
            for j in _E8_NONZERO:
                e5 += _E8_5[j] * k[j, i]
                e3 += _E8_3[j] * k[j, i]
            sc = atol + rtol * max(abs(x0[i]), abs(x1[i]))
            e5n += (e5 / sc) ** 2
            e3n += (e3 / sc) ** 2
        if e5n == 0.0 and e3n == 0.0:
            return 0.0
        return h * e5n / np.sqrt((e5n + 0.01 * e3n) * n)
    err = 0.0
    for i in range(n):
        e = 0.0
        for j in range(7):
            e += _E5[j] * k[j, i]
        sc = atol + rtol * max(abs(x0[i]), abs(x1[i]))
        err += (h * e / sc) ** 2
    return np.sqrt(err / n)


@njit(cache=True)
def _dense_coefficients(method, h, x0, x1, k, i, coef):
    """Dense-output coefficients of component i over the last step (into coef[0:7]).

    DOP853: the 7th-order interpolant of Hairer's DOP853 (k[13:16] must hold the three
    extra stages); DOPRI5: the 4th-order interpolant of scipy's RK45 (no extra stage).
    """
    if method == METHOD_DOP853:
        dy = x1[i] - x0[i]
        coef[0] = dy
        coef[1] = h * k[0, i] - dy
        coef[2] = 2.0 * dy - h * (k[12, i] + k[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(16):
                acc += _D8[r, j] * k[j, i]
            coef[3 + r] = h * acc
    else:
        for m in range(4):
            acc = 0.0
            for j in range(7):
                acc += k[j, i] * _P5[j, m]
            coef[m] = h * acc


@njit(cache=True, inline="always")
def _dense_value(method, coef, x0i, s):
    """Value at the fraction s ∈ [0, 1] of the last step of a component (see above)."""
    if method == METHOD_DOP853:
        r = 1.0 - s
        return x0i + s * (
            coef[0]
            + r
            * (
                coef[1]
                + s * (coef[2] + r * (coef[3] + s * (coef[4] + r * (coef[5] + s * coef[6]))))
            )
        )
    return x0i + s * (coef[0] + s * (coef[1] + s * (coef[2] + s * coef[3])))


@njit(cache=True)
def _dense_peak(method, coef, x0i):
    """(max |x(s)|, s) of a dense-output component over s ∈ [0, 1]: a 16-point scan,
    then golden-section refinement around the best point."""
    best, sb = -1.0, 0.0
    for m in range(17):
        s = m / 16.0
        v = abs(_dense_value(method, coef, x0i, s))
        if v > best:
            best, sb = v, s
    lo = max(0.0, sb - 1.0 / 16.0)
    hi = min(1.0, sb + 1.0 / 16.0)
    g = 0.6180339887498949
    a = hi - g * (hi - lo)
    b = lo + g * (hi - lo)
    fa = abs(_dense_value(method, coef, x0i, a))
    fb = abs(_dense_value(method, coef, x0i, b))
    for _ in range(40):
        if fa > fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = abs(_dense_value(method, coef, x0i, a))
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = abs(_dense_value(method, coef, x0i, b))
    if fa > best:
        best, sb = fa, a
    if fb > best:
        best, sb = fb, b
    return best, sb


@njit(cache=True)
def _hermite_extremum(p0, p1, v0, v1):
    """Largest |p(s)| at an interior stationary point s ∈ (0, 1) of the cubic Hermite
    interpolant with values p0, p1 and scaled slopes v0, v1 (−1 if there is none)."""
    c = 3.0 * (p1 - p0) - 2.0 * v0 - v1
    e = 2.0 * (p0 - p1) + v0 + v1
    qa, qb, qc = 3.0 * e, 2.0 * c, v0
    best = -1.0
    sbest = -1.0
    if abs(qa) < 1e-300:
        if abs(qb) > 1e-300:
            s = -qc / qb
            if 0.0 < s < 1.0:
                best = abs(p0 + s * (v0 + s * (c + s * e)))
                sbest = s
        return best, sbest
    disc = qb * qb - 4.0 * qa * qc
    if disc >= 0.0:
        sq = np.sqrt(disc)
        for s in ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)):
            if 0.0 < s < 1.0:
                val = abs(p0 + s * (v0 + s * (c + s * e)))
                if val > best:
                    best = val
                    sbest = s
    return best, sbest


@njit(cache=True)
def _track_peaks(t, h, x0, x1, peaks, peak_times):
    """Update joint peaks over one step [t, t+h] with a cubic Hermite interpolant (RK4)."""
    for j in range(4):
        p0 = x0[JOINT_X[j]]
        p1 = x1[JOINT_X[j]]
        if abs(p1) > peaks[j]:
            peaks[j] = abs(p1)
            peak_times[j] = t + h
        val, s = _hermite_extremum(p0, p1, x0[JOINT_Y[j]] * h, x1[JOINT_Y[j]] * h)
        if val > peaks[j]:
            peaks[j] = val
            peak_times[j] = t + s * h


@njit(cache=True)
def _initial_step(state, f, rtol, atol):
    """First step of an interval (Hairer's starting step heuristic, simplified)."""
    n = state.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sc = atol + rtol * abs(state[i])
        d0 += (state[i] / sc) ** 2
        d1 += (f[i] / sc) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    h = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    return min(h, 1e-3)


@njit(cache=True)
def _breakpoints(t_start, t_end, load, sample_times, s_lo, s_hi, with_samples, bp):
    """Sorted distinct interval bounds into bp[:m], returns m: t_start, t_end, every
    load segment bound inside and, for the fixed-step RK4 (``with_samples``), every
    sample time of sample_times[s_lo:s_hi] (the values np.unique gives, sorted by
    insertion: a handful of bounds)."""
    seg_t0, seg_t1 = load.t0, load.t1
    bp[0] = t_start
    bp[1] = t_end
    m = 2
    for i in range(seg_t0.shape[0]):
        for tb in (seg_t0[i], seg_t1[i]):
            if t_start < tb < t_end:
                bp[m] = tb
                m += 1
    if with_samples:
        for i in range(s_lo, s_hi):
            if t_start < sample_times[i] < t_end:
                bp[m] = sample_times[i]
                m += 1
    for i in range(1, m):  # insertion sort (already sorted but for the first values)
        v = bp[i]
        j = i - 1
        while j >= 0 and bp[j] > v:
            bp[j + 1] = bp[j]
            j -= 1
        bp[j + 1] = v
    u = 0
    for i in range(m):
        if i == 0 or bp[i] != bp[u - 1]:
            bp[u] = bp[i]
            u += 1
    return u


@njit(cache=True, inline="always")
def _rk4_interval(model, joints, load, seg, a, b, dt, limit, state, x_new, peaks, peak_times, sc):
    """Fixed-step RK4 from a to b (equal steps of at most dt), at most ``limit`` steps;
    (status, steps taken, step, time reached)."""
    n = state.shape[0]
    k, x_tmp = sc.k, sc.x_tmp
    nsteps = max(1, int(np.ceil((b - a) / dt - 1e-9)))
    hs = (b - a) / nsteps
    t = a
    for step in range(nsteps):
        for stage in range(4):
            cs = 0.0 if stage == 0 else (0.5 if stage < 3 else 1.0)
            for i in range(n):
                if stage == 0:
                    x_tmp[i] = state[i]
                elif stage < 3:
                    x_tmp[i] = state[i] + 0.5 * hs * k[stage - 1, i]
                else:
                    x_tmp[i] = state[i] + hs * k[2, i]
            ts = t + cs * hs
            _load_at(ts, seg, load, sc.wrench)
            if not _rhs(model, joints, ts, x_tmp, sc.wrench, k[stage], sc.ws, sc.damp, sc.lock):
                return STATUS_SINGULAR_MASS_MATRIX, step, hs, t
        for i in range(n):
            x_new[i] = state[i] + hs / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
        _normalise_quaternions(x_new, model.kind)
        if not _all_finite(x_new):
            return STATUS_NONFINITE, step, hs, t
        _track_peaks(t, hs, state, x_new, peaks, peak_times)
        state[:] = x_new
        t += hs
        if step + 1 >= limit:
            return STATUS_MAX_STEPS, step + 1, hs, t
    return STATUS_OK, nsteps, hs, t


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
            of |x4|, |x5|, |x6|, |x10|; info (INFO_SIZE,) out: accepted steps,
            rejected steps, last step size, time reached, right-hand-side evaluations,
            steps that used the dense output (see the INFO_* indices).

    Returns:
        A STATUS_* code.
    """
    n_samples = rec.sample_times.shape[0]
    sc = make_scratch(state.shape[0], breakpoint_capacity(load, n_samples, opts.method))
    return integrate_span(state, t_start, t_end, model, joints, load, opts, rec, 0, n_samples, sc)


@njit(cache=True)
def integrate_span(
    state: np.ndarray,
    t_start: float,
    t_end: float,
    model: Model,
    joints: Joints,
    load: Load,
    opts: Options,
    rec: Record,
    s_lo: int,
    s_hi: int,
    sc: Scratch,
) -> int:
    """:func:`integrate_one` without an allocation: the samples are rows s_lo..s_hi-1
    of rec.sample_times and rec.samples (the others untouched), the scratch is ``sc``
    (:func:`make_scratch`). The same operations in the same order, so the same result
    to the last bit; what a loop of short integrations (the lock steps of
    dock_sim.device_kernel) calls.

    It also leaves in ``sc.lam_max`` the largest |λ_j| the right-hand side computed at
    the start of each interval and at each accepted step's end (the FSAL stage at
    (t + h, x_new): DOPRI5's and DOP853's last stage is the new solution), at no extra
    evaluation: the held locks' reactions at the step ends (dock_sim.device_kernel's
    steady spans test them against the capacity). RK4 leaves it zero."""
    sample_times, samples = rec.sample_times, rec.samples
    peaks, peak_times, info = rec.peaks, rec.peak_times, rec.info
    method, rtol, atol = opts.method, opts.rtol, opts.atol
    max_steps, h_max = opts.max_steps, opts.h_max
    kind = model.kind
    n = state.shape[0]
    n_samples = s_hi
    rk4 = method == METHOD_RK4
    bp = sc.bp
    if bp.shape[0] < breakpoint_capacity(load, s_hi - s_lo, method):
        bp = np.empty(breakpoint_capacity(load, s_hi - s_lo, method))
    n_bp = _breakpoints(t_start, t_end, load, sample_times, s_lo, s_hi, rk4, bp)
    if method == METHOD_DOP853:
        A, C, n_k = _A8, _C8, 13
        beta, expo, fac_min, fac_max = BETA_DOP853, EXPO_DOP853, FAC_MIN_DOP853, FAC_MAX_DOP853
    else:
        A, C, n_k = _A5, _C5, 7
        beta, expo, fac_min, fac_max = BETA_DOPRI5, EXPO_DOPRI5, FAC_MIN_DOPRI5, FAC_MAX_DOPRI5
    k = sc.k
    x_new = sc.x_new
    coef = sc.coef
    lam, lam_max = sc.ws.lam, sc.lam_max
    for j in range(4):
        lam_max[j] = 0.0
    dense = sc.dense  # every component's interpolant of the current step
    accepted = 0
    rejected = 0
    evaluations = 0
    dense_steps = 0
    h = opts.h_init
    err_old = ERR_OLD_MIN  # the PI controller's previous error (Hairer's facold)
    status = STATUS_OK
    si = s_lo
    # samples at exactly t_start
    while si < n_samples and sample_times[si] <= t_start:
        samples[si, :] = state
        si += 1
    t = t_start
    if not _all_finite(state):
        info[INFO_TIME] = t
        return STATUS_NONFINITE
    for ib in range(n_bp - 1):
        a, b = bp[ib], bp[ib + 1]
        seg = _segment_of(0.5 * (a + b), load.t0, load.t1)
        t = a
        if rk4:
            status, steps, h, t = _rk4_interval(
                model,
                joints,
                load,
                seg,
                a,
                b,
                opts.dt,
                max_steps - accepted,
                state,
                x_new,
                peaks,
                peak_times,
                sc,
            )
            accepted += steps
            evaluations += 4 * steps
            while si < n_samples and sample_times[si] <= t + 1e-12 * max(1.0, abs(t)):
                samples[si, :] = state
                si += 1
            if status != 0:
                break
            continue

        # adaptive embedded pair (DOPRI5 or DOP853) with dense output
        _load_at(a, seg, load, sc.wrench)
        evaluations += 1
        if not _rhs(model, joints, a, state, sc.wrench, k[0], sc.ws, sc.damp, sc.lock):
            status = STATUS_SINGULAR_MASS_MATRIX
            break
        for j in range(4):
            lam_max[j] = max(lam_max[j], abs(lam[j]))
        if h <= 0.0:
            h = _initial_step(state, k[0], rtol, atol)
        if not (np.isfinite(h) and h > 0.0):
            status = STATUS_STEP_UNDERFLOW
            break
        after_reject = False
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
            err = 1e10
            evaluations += n_k - 1
            if _stages(model, joints, load, seg, t, h_step, state, 1, n_k, A, C, sc):
                # the last stage point is the new solution (FSAL)
                x_new[:] = sc.x_tmp
                err = _error_norm(method, h_step, state, x_new, k, rtol, atol)
                if not np.isfinite(err):
                    err = 1e10
            if err > 1.0:
                rejected += 1
                after_reject = True
                h = h_step * max(fac_min, SAFETY * err ** (-expo))
                if h < 1e-14 * max(1.0, abs(t)):
                    status = STATUS_STEP_UNDERFLOW
                    break
                continue
            for j in range(4):  # the FSAL stage's reactions, at the step's end
                lam_max[j] = max(lam_max[j], abs(lam[j]))
            _normalise_quaternions(x_new, kind)
            if not _all_finite(x_new):
                status = STATUS_NONFINITE
                break
            t_new = b if last else t + h_step
            # DOP853's interpolant needs three more stages; computed once, when needed
            extra_done = method != METHOD_DOP853
            for j in range(4):
                ix = JOINT_X[j]
                p0 = state[ix]
                p1 = x_new[ix]
                if abs(p1) > peaks[j]:
                    peaks[j] = abs(p1)
                    peak_times[j] = t_new
                v0 = state[JOINT_Y[j]] * h_step
                v1 = x_new[JOINT_Y[j]] * h_step
                guess, _ = _hermite_extremum(p0, p1, v0, v1)
                if not (v0 * v1 < 0.0 or guess >= 0.0):
                    continue  # monotonic over the step: the end values bound it
                if max(guess, abs(p0), abs(p1)) < (1.0 - PEAK_MARGIN) * peaks[j]:
                    continue  # cannot reach the running peak
                if not extra_done:
                    extra_done = True
                    dense_steps += 1
                    evaluations += 3
                    if not _dense_stages(model, joints, load, seg, t, h_step, state, sc):
                        status = STATUS_SINGULAR_MASS_MATRIX
                        break
                _dense_coefficients(method, h_step, state, x_new, k, ix, coef)
                val, s = _dense_peak(method, coef, p0)
                if val > peaks[j]:
                    peaks[j] = val
                    peak_times[j] = t + s * h_step
            if status != 0:
                break
            tol_t = 1e-12 * max(1.0, abs(t_new))
            dense_done = False
            while si < n_samples and sample_times[si] <= t_new + tol_t:
                if sample_times[si] >= t_new - tol_t:
                    samples[si, :] = x_new
                else:
                    if not extra_done:
                        extra_done = True
                        dense_steps += 1
                        evaluations += 3
                        if not _dense_stages(model, joints, load, seg, t, h_step, state, sc):
                            status = STATUS_SINGULAR_MASS_MATRIX
                            break
                    if not dense_done:
                        dense_done = True
                        for i in range(n):
                            _dense_coefficients(method, h_step, state, x_new, k, i, dense[i])
                    s = (sample_times[si] - t) / h_step
                    for i in range(n):
                        samples[si, i] = _dense_value(method, dense[i], state[i], s)
                    _normalise_quaternions(samples[si], kind)
                si += 1
            if status != 0:
                break
            state[:] = x_new
            k[0, :] = k[n_k - 1, :]
            t = t_new
            accepted += 1
            # PI step-size control (see SAFETY); no growth right after a rejection
            if err == 0.0:
                fac = fac_max
            else:
                fac = min(fac_max, max(fac_min, SAFETY * err ** (-expo) * err_old**beta))
            if after_reject:
                fac = min(fac, 1.0)
                after_reject = False
            err_old = max(err, ERR_OLD_MIN)
            if not last or fac < 1.0:
                h = h_step * fac
        if status != 0:
            break
    info[INFO_ACCEPTED] = accepted
    info[INFO_REJECTED] = rejected
    info[INFO_STEP] = h
    info[INFO_TIME] = t
    info[INFO_EVALUATIONS] = evaluations
    info[INFO_DENSE_STEPS] = dense_steps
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
    shared, samples (B, S, n) out, peaks and peak_times (B, 4) in/out, info
    (B, INFO_SIZE) out, and in: info[:, INFO_STEP] is each system's first step (≤ 0:
    automatic; opts.h_init is ignored); status (B,) out.

    Call it within ``numba.parallel_chunksize(1)`` (as simulate_batch does): the
    systems are then handed to the threads one at a time, so a stiffer system that
    needs more steps does not leave the other core idle (numba's default splits the
    batch into one contiguous block per thread).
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
            states[b],
            t_start,
            t_end,
            Model(Body(mass, inertia, d, r), kind, extra),
            Joints(stiffness[b], damping[b]),
            Load(t0, t1, w0, w1),
            Options(method, rtol, atol, dt, info[b, INFO_STEP], max_steps, h_max),
            Record(sample_times, samples[b], peaks[b], peak_times[b], info[b]),
        )

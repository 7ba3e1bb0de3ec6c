"""The MR dampers and the locks between two control ticks, compiled (numba).

One call of :func:`advance_devices` advances the plant from one control tick to the
next: the lock steps of ``Devices.step`` (1 ms) that :mod:`dock_sim.devices`
describes, each an integration of the Kane model (``integrator.integrate_one``)
with the device block in ``model.extra`` (the MR lag law evaluated at every stage,
the slipping locks' torque), followed by the lock update: a slipping lock whose
joint rate fell below ``stick_velocity`` (or changed sign) sticks when the reaction
that holds it is within the capacity (a momentum-conserving impulse removes the
rest of the rate); a stuck lock whose reaction exceeds the capacity slips again.

Every operation is the one :class:`dock_sim.devices.DeviceSimulator` did per lock
step in Python until issue 20, in the same order with the same arithmetic, so a run
gives the same states (the sticking impulse's linear solves go through LAPACK
``gesv`` as numpy's ``inv`` and ``solve`` do). A lock step allocates nothing: its
scratch (:class:`LockWork`) is allocated once per run and passed down, and the
integration is :func:`dock_sim.integrator.integrate_span` on it.

Steady spans (``Devices.steady_spans``, the default): while no lock slips (each is
released or stuck) nothing of the device block changes until the next command
(lock flags, zero slip torque, the MR lag law c0, c_target, τ, t0, which the
right-hand side evaluates in time), so the rest of the period is one integration
instead of one per lock step. The lock update's one possible event in such a span, a
stuck lock whose reaction exceeds its capacity (it slips), is tested first at the
integrator's own points, the start of each interval and each accepted step's end,
where the right-hand side has just computed the held locks' reactions (the FSAL
stage: no extra evaluation). While every one stays within :data:`NEAR_LIMIT` of its
capacity the span stands; nearer, the span is integrated again with the lock-step
bounds as dense-output samples and the test made at each, as the lock steps do. If it
fails anywhere, the span is undone and the period taken in lock steps from its start.
The lock decisions are the same; the states differ from one integration per lock
step by the integrator's different step sequence (within its tolerance:
tests/unit/test_device_kernel.py), and not at all from testing on the grid only
(``Devices.near_limit`` 0).

:func:`measure_joints` is the sensor side of the same tick: the three encoders and
the Slide-Z sensor of :mod:`dock_sim.sensors` (noise from the sensors' numpy
Generators, drawn in the order and with the algorithm numpy uses, then rounding
to counts), so one compiled call can advance the plant and read its sensors.

The lock step's helpers are inlined into :func:`advance_devices` (numba
``inline="always"``): every separately compiled function that reaches the model's
right-hand side costs a full optimisation and code generation of it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from dock_sim.integrator import (
    INFO_ACCEPTED,
    INFO_SIZE,
    INFO_STEP,
    INFO_TIME,
    KIND_DOCKING,
    METHOD_RK4,
    STATUS_OK,
    Scratch,
    _load_at,
    _segment_of,
    breakpoint_capacity,
    integrate_span,
    lock_reactions_into,
    make_scratch,
)
from dock_sim.kane_model import mass_matrix
from dock_sim.layout import (
    D_C0,
    D_LOCK,
    D_SLIP,
    D_STICK_RATE,
    DEVICE_BLOCK,
    E_DEVICE_DOCKING,
    I_Y,
    JOINT_DOF,
    JOINT_X,
    JOINT_Y,
    N_DOF,
)
from dock_sim.packed import Joints, Load, Model, Options, Record

#: A steady span whose held locks' reactions at the integrator's points (interval
#: starts, step ends) stay at most this fraction of their capacity stands without the
#: 1 ms grid of tests (:func:`_steady_span`): a lock can only be missed if its reaction
#: more than doubles between two step ends and comes back, within one step of at most
#: a period. Above it the span is tested on the lock steps' grid as before.
NEAR_LIMIT = 0.5


class Devices(NamedTuple):
    """The MR dampers and locks as :func:`advance_devices` takes them
    (:class:`dock_sim.devices.DeviceSimulator` builds it; a packed tuple as those of
    :mod:`dock_sim.packed`, kept here so that the kernels built on packed.py do not
    depend on it). Parameters: holding, stick_velocity (4,), kinetic_ratio,
    engage_time, step [s] (the lock step), steady_spans (a span where no lock slips
    in one integration, see :func:`advance_devices`); dampers (13,): c0, c_target, τ (4,) each
    and t0 of the lag law (the device block's layout, :mod:`dock_sim.layout`). State,
    updated in place: engaged, stuck (4,) bool; t_engage (4,) [s]; slip (4,) the
    slipping locks' torque/force in the current lock step; lock_effort (4,); energy (2,)
    slip and sticking-impulse energy [J]; near_limit: a steady span's reactions are
    tested at the integrator's points while below this fraction of the capacity
    (:data:`NEAR_LIMIT`; 0: always on the lock steps' 1 ms grid, as before issue 20's
    step-end tests)."""

    holding: np.ndarray
    stick_velocity: np.ndarray
    kinetic_ratio: float
    engage_time: float
    step: float
    steady_spans: bool
    dampers: np.ndarray
    engaged: np.ndarray
    stuck: np.ndarray
    t_engage: np.ndarray
    slip: np.ndarray
    lock_effort: np.ndarray
    energy: np.ndarray
    near_limit: float = NEAR_LIMIT


class LockWork(NamedTuple):
    """The scratch of :func:`advance_devices`, allocated once per run
    (:func:`make_lock_work`) so that a lock step allocates nothing: the integrator's
    scratch (:class:`dock_sim.integrator.Scratch`), its info record (INFO_SIZE,), the
    joint positions and rates at the step's start x0, rate0 (4,), the rates at its end
    and the capacity rate, cap (4,), the stick candidates and a trial lock set
    candidate, trial (4,) bool, the reactions' copy of the model's ``extra`` and their
    wrench (6,); for a steady span (:func:`_steady_span`) the sample times, states
    and sources (the caller's sample index, or −1 − m for lock-step bound m) of its
    integration and the state, peaks and peak times saved at its start (n + 8,)."""

    sc: Scratch
    info: np.ndarray
    x0: np.ndarray
    rate0: np.ndarray
    rate: np.ndarray
    cap: np.ndarray
    candidate: np.ndarray
    trial: np.ndarray
    extra: np.ndarray
    wrench: np.ndarray
    times: np.ndarray
    states: np.ndarray
    source: np.ndarray
    saved: np.ndarray


#: Lock-step bounds and caller's samples a steady span holds without allocating.
STEADY_SAMPLES = 64


@njit(cache=True)
def make_lock_work(n: int, n_extra: int, load: Load, n_samples: int, method: int) -> LockWork:
    """A :class:`LockWork` for states of n values, ``extra`` of n_extra, this load and
    up to n_samples sample times per call (breakpoints of the RK4 method)."""
    m = n_samples + STEADY_SAMPLES
    return LockWork(
        make_scratch(n, breakpoint_capacity(load, m, method)),
        np.zeros(INFO_SIZE),
        np.empty(4),
        np.empty(4),
        np.empty(4),
        np.empty(4),
        np.zeros(4, dtype=np.bool_),
        np.zeros(4, dtype=np.bool_),
        np.empty(n_extra),
        np.empty(6),
        np.empty(m),
        np.empty((m, n)),
        np.empty(m, dtype=np.int64),
        np.empty(n + 8),
    )


@njit(cache=True, inline="always")
def capacity(dev: Devices, t: float, out: np.ndarray) -> None:
    """Holding capacity (4,) of each lock at time t [N·m | N] (linear build-up over
    ``engage_time`` after the engage command, zero when released)."""
    for j in range(4):
        if not dev.engaged[j]:
            out[j] = 0.0
        elif dev.engage_time == 0.0:
            out[j] = dev.holding[j]
        else:
            ramp = min(1.0, max(0.0, (t - dev.t_engage[j]) / dev.engage_time))
            out[j] = dev.holding[j] * ramp


@njit(cache=True, inline="always")
def write_block(dev: Devices, t: float, extra: np.ndarray, offset: int, cap: np.ndarray) -> None:
    """The device block for the lock step starting at t into extra[offset:]: lock
    flags, the slip torque of each slipping lock at the step's midpoint capacity, the
    damper lag law and the stick rates (layout: :mod:`dock_sim.layout`); cap (4,) is
    scratch."""
    capacity(dev, t + 0.5 * dev.step, cap)
    for j in range(4):
        slipping = dev.engaged[j] and not dev.stuck[j]
        dev.slip[j] = dev.kinetic_ratio * cap[j] if slipping else 0.0
        extra[offset + D_LOCK + j] = 1.0 if dev.stuck[j] else 0.0
        extra[offset + D_SLIP + j] = dev.slip[j]
        extra[offset + D_STICK_RATE + j] = dev.stick_velocity[j]
    for i in range(13):
        extra[offset + D_C0 + i] = dev.dampers[i]


@njit(cache=True, inline="always")
def _reactions(model, joints, load, t, state, stuck, offset, work):
    """λ (4,): what each lock in ``stuck`` transmits at this state (the others free);
    a view into ``work``'s scratch, valid until the scratch is used again."""
    extra = work.extra
    extra[:] = model.extra
    for j in range(4):
        extra[offset + D_LOCK + j] = 1.0 if stuck[j] else 0.0
        extra[offset + D_SLIP + j] = 0.0
    wrench = work.wrench
    _load_at(t, _segment_of(t, load.t0, load.t1), load, wrench)
    return lock_reactions_into(
        Model(model.body, model.kind, extra), joints, t, state, wrench, work.sc
    )


@njit(cache=True, inline="always")
def _stick(dev, model, state, j):
    """Hold joint j: remove the held joints' rates with a momentum-conserving impulse
    Δy = M⁻¹E (EᵀM⁻¹E)⁻¹(−Eᵀy) along the held coordinates (see dock_sim.devices)."""
    minv = np.linalg.solve(mass_matrix(state, model.body), np.eye(N_DOF))
    dev.stuck[j] = True
    m = 0
    dofs = np.empty(4, dtype=np.int64)
    for i in range(4):
        if dev.stuck[i]:
            dofs[m] = JOINT_DOF[i]
            m += 1
    y = state[I_Y : I_Y + N_DOF].copy()
    a = np.empty((m, m))
    cols = np.empty((N_DOF, m))
    rhs = np.empty(m)
    for p in range(m):
        rhs[p] = -y[dofs[p]]
        for q in range(m):
            a[p, q] = minv[dofs[p], dofs[q]]
        for r in range(N_DOF):
            cols[r, p] = minv[r, dofs[p]]
    lam = np.linalg.solve(a, rhs)
    dy = cols @ lam
    dev.energy[1] += 0.5 * ((lam @ a) @ lam)
    for r in range(N_DOF):
        y[r] = y[r] + dy[r]
    for p in range(m):
        y[dofs[p]] = 0.0
    state[I_Y : I_Y + N_DOF] = y


@njit(cache=True, inline="always")
def _sign(v):
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@njit(cache=True, inline="always")
def update_locks(dev, model, joints, load, t, state, offset, work):
    """The lock update at the end of a lock step (see the module docstring); the
    rates at the step's start in work.rate0."""
    rate, rate0, cap, candidate, trial = work.rate, work.rate0, work.cap, work.candidate, work.trial
    for j in range(4):
        rate[j] = state[JOINT_Y[j]]
    capacity(dev, t, cap)
    for j in range(4):
        candidate[j] = False
        if dev.engaged[j] and not dev.stuck[j]:
            candidate[j] = abs(rate[j]) < dev.stick_velocity[j] or _sign(rate[j]) != _sign(rate0[j])
    for j in range(4):
        if candidate[j]:
            trial[:] = dev.stuck
            trial[j] = True
            lam = _reactions(model, joints, load, t, state, trial, offset, work)
            if abs(lam[j]) <= cap[j]:
                _stick(dev, model, state, j)
    held = False
    for j in range(4):
        held = held or dev.stuck[j]
    if held:
        lam = _reactions(model, joints, load, t, state, dev.stuck, offset, work)
        for j in range(4):
            dev.lock_effort[j] = lam[j] if dev.stuck[j] else 0.0
        for j in range(4):
            if dev.stuck[j] and abs(lam[j]) > cap[j]:
                dev.stuck[j] = False
    else:
        dev.lock_effort[:] = 0.0
    for j in range(4):
        if dev.engaged[j] and not dev.stuck[j]:
            ramp = min(1.0, max(-1.0, rate[j] / dev.stick_velocity[j]))
            dev.lock_effort[j] = -dev.slip[j] * ramp


@njit(cache=True, inline="always")
def _steady(dev):
    """No lock slips: each is released or stuck, so the device block (lock flags,
    zero slip torque, the MR lag law, stick rates) stays as it is until the next
    command."""
    for j in range(4):
        if dev.engaged[j] and not dev.stuck[j]:
            return False
    return True


@njit(cache=True, inline="always")
def _steady_span(state, t, t_end, model, joints, load, opts, rec, dev, work, si, offset, grid):
    """The lock steps from t to t_end in one integration, for devices that are
    :func:`_steady`. The span ends at the last lock-step bound, as the lock steps do;
    the caller's samples in it are taken from the same integration. The stuck locks'
    reactions are tested against their capacity (the lock update's one possible
    event, a stuck lock that slips) in one of two ways:

    * ``grid`` False (tried first, DOPRI5 and DOP853; RK4 keeps no reactions): at the
      integrator's own points, the start of each interval and each accepted step's
      end, where the right-hand side has the held locks' reactions λ at no extra
      evaluation (``Scratch.lam_max``). The span stands
      if every stuck lock's largest |λ_j| there is at most ``dev.near_limit``
      (:data:`NEAR_LIMIT`) times its capacity at the span's start (the capacity only
      grows while engaged); otherwise returns −2 (a lock near its limit: the caller
      restores the saved state and calls again with ``grid``).
    * ``grid`` True: the lock-step bounds t_m (the times the lock steps would reach)
      become dense-output samples and each is tested as the lock update does.

    Returns (accepted, the integration's status, −1 when a stuck lock's reaction
    exceeded its capacity at some t_m (the caller restores the saved state and takes
    lock steps) or −2 as above)."""
    sample_times, samples = rec.sample_times, rec.samples
    n = state.shape[0]
    n_samples = sample_times.shape[0]
    held = False
    for j in range(4):
        held = held or dev.stuck[j]
    # the lock-step bounds (as advance_devices' loop computes them) and the caller's
    # samples up to the last bound, merged in time order
    n_bounds = 0
    tb = t
    while tb < t_end - 1e-12:
        tb = min(tb + dev.step, t_end)
        n_bounds += 1
    t_last = tb
    s_end = si
    while s_end < n_samples and sample_times[s_end] <= t_last + 1e-12:
        s_end += 1
    tested = held and grid  # the lock-step bounds are samples, tested one by one
    m_all = (n_bounds if tested else 0) + s_end - si
    times, states, source = work.times, work.states, work.source
    if times.shape[0] < m_all:
        times, states = np.empty(m_all), np.empty((m_all, n))
        source = np.empty(m_all, dtype=np.int64)
    m = 0
    tb = t
    s = si
    for b in range(n_bounds if tested else 0):
        tb = min(tb + dev.step, t_end)
        while s < s_end and sample_times[s] <= tb:
            times[m] = sample_times[s]
            source[m] = s
            s += 1
            m += 1
        times[m] = tb
        source[m] = -1 - b
        m += 1
    while s < s_end:
        times[m] = sample_times[s]
        source[m] = s
        s += 1
        m += 1
    write_block(dev, t, model.extra, offset, work.cap)
    info = work.info
    status = integrate_span(
        state,
        t,
        t_last,
        model,
        joints,
        load,
        opts,
        Record(times, states, rec.peaks, rec.peak_times, info),
        0,
        m,
        work.sc,
    )
    accepted = int(info[INFO_ACCEPTED])
    for i in range(m):
        if source[i] >= 0:
            samples[source[i]] = states[i]
    if status != STATUS_OK:
        return accepted, status
    if not held:
        dev.lock_effort[:] = 0.0
        return accepted, status
    cap = work.cap
    if not grid:
        capacity(dev, t, cap)  # the smallest capacity of the span
        lam_max = work.sc.lam_max
        for j in range(4):
            if dev.stuck[j] and lam_max[j] > dev.near_limit * cap[j]:
                return accepted, -2
        capacity(dev, t_last, cap)
        lam = _reactions(model, joints, load, t_last, state, dev.stuck, offset, work)
        for j in range(4):
            dev.lock_effort[j] = lam[j] if dev.stuck[j] else 0.0
        return accepted, status
    tb = t
    for i in range(m):
        if source[i] >= 0:
            continue
        tb = times[i]
        capacity(dev, tb, cap)
        lam = _reactions(model, joints, load, tb, states[i], dev.stuck, offset, work)
        for j in range(4):
            if dev.stuck[j] and abs(lam[j]) > cap[j]:
                return accepted, -1
    for j in range(4):
        dev.lock_effort[j] = lam[j] if dev.stuck[j] else 0.0
    return accepted, status


@njit(cache=True)
def advance_devices(
    state: np.ndarray,
    t_start: float,
    t_end: float,
    model: Model,
    joints: Joints,
    load: Load,
    opts: Options,
    rec: Record,
    dev: Devices,
    work: LockWork,
) -> int:
    """Advance the plant with its devices from t_start to t_end in lock steps.

    Args:
        state: (n,) in/out.
        model: body, kind and ``extra``: the model's parameters followed by a device
            block (:data:`dock_sim.layout.DEVICE_BLOCK` values), which each lock step
            rewrites in place.
        joints: (4,) stiffness and damping (the damping is replaced by the MR law).
        load: the external load.
        opts: integrator settings; h_init is the first step (≤ 0: automatic).
        rec: sample_times (S,) increasing, samples (S, n) out (each sample taken once,
            in the lock step that reaches it); peaks, peak_times (4,) in/out; info out:
            INFO_ACCEPTED the steps of all lock steps, INFO_STEP the next step size,
            INFO_TIME the time reached.
        dev: the devices (:class:`Devices`), updated in place.
        work: the scratch (:func:`make_lock_work` for this state, ``extra``, load and
            at least S sample times), reused: a lock step allocates nothing.

    Returns:
        The STATUS_* code of the last integration (the first that failed stops it).
    """
    sample_times = rec.sample_times
    n_samples = sample_times.shape[0]
    offset = E_DEVICE_DOCKING if model.kind == KIND_DOCKING else 0
    assert model.extra.shape[0] >= offset + DEVICE_BLOCK
    assert work.extra.shape[0] == model.extra.shape[0]
    assert work.sc.x_new.shape[0] == state.shape[0]
    info, x0, rate0, sc = work.info, work.x0, work.rate0, work.sc
    sub_rec = Record(sample_times, rec.samples, rec.peaks, rec.peak_times, info)
    t = t_start
    h = opts.h_init
    steps = 0
    si = 0
    status = STATUS_OK
    steady_ok = dev.steady_spans  # a steady span is tried until one fails in this call
    saved = work.saved
    n = state.shape[0]
    while t < t_end - 1e-12:
        if steady_ok and _steady(dev):
            for i in range(n):
                saved[i] = state[i]
            for j in range(4):
                saved[n + j] = rec.peaks[j]
                saved[n + 4 + j] = rec.peak_times[j]
            sub_opts = Options(
                opts.method, opts.rtol, opts.atol, opts.dt, h, opts.max_steps, opts.h_max
            )
            # the reactions tested at the step ends first (RK4 keeps no step-end
            # reactions: the grid)
            grid = opts.method == METHOD_RK4
            while True:
                accepted, status = _steady_span(
                    state, t, t_end, model, joints, load, sub_opts, rec, dev, work, si, offset, grid
                )
                if status >= 0:
                    break
                for i in range(n):  # undo the span
                    state[i] = saved[i]
                for j in range(4):
                    rec.peaks[j] = saved[n + j]
                    rec.peak_times[j] = saved[n + 4 + j]
                if status == -1 or grid:
                    break
                grid = True  # a lock near its limit: test the reactions on the lock steps' grid
            if status >= 0:
                steps += accepted
                h = info[INFO_STEP]
                t = info[INFO_TIME]
                break
            steady_ok = False  # a stuck lock slips within the span: take lock steps
        t1 = min(t + dev.step, t_end)
        write_block(dev, t, model.extra, offset, work.cap)
        s0 = si
        while si < n_samples and sample_times[si] <= t1 + 1e-12:
            si += 1
        for j in range(4):
            x0[j] = state[JOINT_X[j]]
            rate0[j] = state[JOINT_Y[j]]
        sub_opts = Options(
            opts.method, opts.rtol, opts.atol, opts.dt, h, opts.max_steps, opts.h_max
        )
        status = integrate_span(state, t, t1, model, joints, load, sub_opts, sub_rec, s0, si, sc)
        steps += int(info[INFO_ACCEPTED])
        h = info[INFO_STEP]
        t = info[INFO_TIME]
        if status != STATUS_OK:
            break
        slip_energy = 0.0
        for j in range(4):
            slip_energy += dev.slip[j] * abs(state[JOINT_X[j]] - x0[j])
        dev.energy[0] += slip_energy
        update_locks(dev, model, joints, load, t, state, offset, work)
    rec.info[INFO_ACCEPTED] = steps
    rec.info[INFO_STEP] = h
    rec.info[INFO_TIME] = t
    return status


@njit(cache=True)
def quantise(value, std, rng, inv_resolution):
    """Counts of one value: Gaussian noise of std (drawn from rng when std > 0, as
    numpy's ``Generator.normal`` draws it) added, then rounded to the nearest count."""
    v = value
    if std > 0.0:
        v = v + rng.normal(0.0, std)
    return np.int64(np.rint(v * inv_resolution))


@njit(cache=True)
def measure_joints(
    state, enc_rng, enc_std, enc_inv_res, enc_cpr, wrap, slide_rng, slide_std, slide_inv_res
):
    """Counts (4,) of the Gyro-X/Y/Z encoders and the Slide-Z sensor at this state
    (dock_sim.sensors: noise, rounding, a single-turn encoder's wrap-around)."""
    counts = np.empty(4, dtype=np.int64)
    noisy = np.empty(3)
    for j in range(3):
        noisy[j] = state[JOINT_X[j]]
    if enc_std > 0.0:
        for j in range(3):
            noisy[j] = noisy[j] + enc_rng.normal(0.0, enc_std)
    half = enc_cpr // 2
    for j in range(3):
        c = np.int64(np.rint(noisy[j] * enc_inv_res))
        counts[j] = (c + half) % enc_cpr - half if wrap else c
    counts[3] = quantise(state[JOINT_X[3]], slide_std, slide_rng, slide_inv_res)
    return counts

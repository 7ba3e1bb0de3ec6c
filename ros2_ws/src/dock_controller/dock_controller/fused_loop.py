"""The closed loop fused: plant, devices, sensors and the compiled controller in one call.

:func:`closed_loop_kernel` runs every control period k = 1..K of
:func:`dock_sim.rollout.rollout` inside one numba loop, in the order the rollout (and a
sim_node / controller_node pair in lock-step) does it:

1. advance the plant and its devices one sensor period
   (:func:`dock_sim.device_kernel.advance_devices`);
2. measure: the encoders and the Slide-Z sensor with their seeded noise
   (:func:`dock_sim.device_kernel.measure_joints`, drawing from the sensors' numpy
   Generators), the base angular velocity in base_link axes
   (dock_common.rotation.to_body), the lock codes (DeviceSimulator.lock_state);
3. the controller's period (:func:`dock_controller.controller_kernel.controller_step`,
   the kernels ControllerCore and controller_node call);
4. apply the command (DeviceSimulator.command: the MR lag law restarted from the
   coefficient reached, the locks engaged or released), scaled by the plant's
   ``damper_scale``.

It writes the arrays of :class:`dock_sim.rollout.Run` (and one phase code per period,
from which the Python side builds the phase list); the load's mean per period depends
on the schedule only and is computed in Python. :func:`fused_rollout` is what
:func:`dock_sim.rollout.rollout` calls for a :class:`FusedController` (dock_sim may
not import dock_controller: the controller carries its compiled path).

A docking run with ``refine_dt`` > 0 runs fused too: the kernel keeps a copy of the
plant and devices at the start of every period (``before``, :data:`SNAP_DEVICE` after
the state and the model's extra vector) and returns after each period with contact;
:func:`fused_rollout` replays that period from the copy with samples ``refine_dt``
apart (:func:`dock_sim.rollout.refine_period`, the per-period loop's replay) and calls
the kernel again from the next period. The main run is untouched by the replay, so
it is the run without refinement, bit for bit, plus the refined contact episodes.

Every operation is the one the Python loop did, in the same order (the damper lag's
``exp`` through ``math.exp`` as numpy's scalar path), so the run is the same to the
last bit on this machine (tests/unit/test_fused_loop.py checks it).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from dock_controller import controller_kernel as K
from dock_sim import layout as L
from dock_sim.device_kernel import advance_devices, make_lock_work, measure_joints
from dock_sim.integrator import INFO_ACCEPTED, INFO_SIZE, INFO_STEP, INFO_TIME, STATUS_OK
from dock_sim.packed import Joints, Model, Options, Record, body_of, load_of

if TYPE_CHECKING:
    from dock_controller.controller_core import ControllerCore
    from dock_sim.plant import Plant
    from dock_sim.rollout import Run

#: DamperState lock codes (dock_sim.devices).
_RELEASED, _ENGAGING, _ENGAGED, _SLIPPING = 0, 1, 2, 3
#: The devices' part of the period-start copy ``before`` (after state (n,) and extra
#: (m,)): t, h, the damper block (13,), engaged, stuck, t_engage, slip, lock_effort
#: (4,) each, energy (2,).
SNAP_T, SNAP_H, SNAP_DAMPERS, SNAP_ENGAGED, SNAP_STUCK = 0, 1, 2, 15, 19
SNAP_T_ENGAGE, SNAP_SLIP, SNAP_EFFORT, SNAP_ENERGY, SNAP_DEVICE = 23, 27, 31, 35, 37


@njit(cache=True)
def _snapshot(state, t, h, extra, dev, before):
    """The plant and devices at the start of a period into ``before`` (n + m +
    SNAP_DEVICE,): what a replay of the period starts from."""
    n, m = state.shape[0], extra.shape[0]
    before[:n] = state
    before[n : n + m] = extra
    d = before[n + m :]
    d[SNAP_T], d[SNAP_H] = t, h
    d[SNAP_DAMPERS : SNAP_DAMPERS + 13] = dev.dampers
    for j in range(4):
        d[SNAP_ENGAGED + j] = 1.0 if dev.engaged[j] else 0.0
        d[SNAP_STUCK + j] = 1.0 if dev.stuck[j] else 0.0
        d[SNAP_T_ENGAGE + j] = dev.t_engage[j]
        d[SNAP_SLIP + j] = dev.slip[j]
        d[SNAP_EFFORT + j] = dev.lock_effort[j]
    d[SNAP_ENERGY], d[SNAP_ENERGY + 1] = dev.energy[0], dev.energy[1]


@njit(cache=True)
def _to_body(q0, q1, q2, q3, vx, vy, vz, out):
    """Aᵀ·v (dock_common.rotation.to_body, the same arithmetic)."""
    n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w, x, y, z = q0 / n, q1 / n, q2 / n, q3 / n
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    out[0] = vx - 2.0 * (w * cx - dx)
    out[1] = vy - 2.0 * (w * cy - dy)
    out[2] = vz - 2.0 * (w * cz - dz)


@njit(cache=True)
def _lock_codes(dev, t, out):
    """DamperState lock codes (4,) at time t (DeviceSimulator.lock_state)."""
    for j in range(4):
        if not dev.engaged[j]:
            out[j] = _RELEASED
            continue
        if dev.engage_time == 0.0:
            cap = dev.holding[j]
        else:
            cap = dev.holding[j] * min(max((t - dev.t_engage[j]) / dev.engage_time, 0.0), 1.0)
        if not cap >= dev.holding[j] - 1e-12:
            out[j] = _ENGAGING
        elif dev.stuck[j]:
            out[j] = _ENGAGED
        else:
            out[j] = _SLIPPING


@njit(cache=True)
def _command(dev, c_off, c_max, t, damping, lock):
    """DeviceSimulator.command(damping, lock) at time t: the MR lag restarted from the
    coefficient reached (block: c0, c_target, τ (4,) each, t0), the locks."""
    b = dev.dampers
    for j in range(4):
        decay = math.exp(-(t - b[12]) / b[8 + j])
        b[j] = b[4 + j] + (b[j] - b[4 + j]) * decay
        b[4 + j] = min(max(damping[j], c_off[j]), c_max[j])
    b[12] = t
    for j in range(4):
        want = lock[j]
        if want and not dev.engaged[j]:
            dev.t_engage[j] = t
        if not want and dev.engaged[j]:
            dev.stuck[j] = False
        dev.engaged[j] = want


@njit(cache=True, nogil=True)  # the GIL released: closed_loop.Workers' threads run in parallel
def closed_loop_kernel(
    state,
    t_start,
    period,
    t_end,
    stamps,
    model,
    joints,
    load,
    opts,
    peaks,
    peak_times,
    dev,
    c_off,
    c_max,
    damper_scale,
    sensors,
    enc_rng,
    slide_rng,
    docking,
    stop_on_contact,
    before,
    law_fn,
    st,
    par,
    out_s,
    out_m,
    out_c,
    out_l,
    out_ls,
    out_e,
    out_f,
    out_phase,
    info,
):
    """Run the closed loop for the periods t_end (K,) (module docstring).

    Args:
        state: (n,) plant state at the start (time t_start), in/out.
        period: the sensor period dt [s] (the docking force is -m_t·Δv_t/dt).
        t_end: (K,) end of each period [s] ((k+1)·dt).
        stamps: (K,) the samples' stamps [s] (as the messages carry them: whole
            nanoseconds), the controller's clock.
        model, joints, load, opts: the plant's packed model (extra with its device
            block), springs, load and integrator settings (h_init: first step).
        peaks, peak_times: (4,) in/out (Record).
        dev: the devices (dock_sim.device_kernel.Devices), updated in place.
        c_off, c_max: (4,) the plant's MR range (commands are clipped to it).
        damper_scale: (4,) the plant's dampers give this times a command.
        sensors: (10,) enc_std, 1/enc_res, enc_cpr, wrap, slide_std, 1/slide_res,
            enc_res, slide_res (the values of a count), target_mass (docking), the
            encoder resolution the sample reports (2π/cpr).
        enc_rng, slide_rng: the sensors' numpy Generators (their streams advance).
        docking: the plant is the docking model (force from the target's Δv).
        stop_on_contact: (docking) keep the period-start copy in ``before`` and return
            after the first period with contact (its force non-zero), for its replay.
        before: (n + m + SNAP_DEVICE,) out: that copy (:func:`_snapshot`); any size
            when not ``stop_on_contact``.
        law_fn: the controller's law (dock_controller.laws.CompiledLaw).
        st, par: the controller's packed state (in/out) and parameters.
        out_*: (K, ...) the Run arrays: states (K, n), samples (K, 4), damping (K, 4),
            lock (K, 4) bool, lock codes (K, 4), energies (K, 2) dissipated and lock
            part, force (K, 3) (docking), phase codes (K,).
        info: (INFO_SIZE + 1,) out: steps, next step, time reached, periods done.

    Returns:
        The STATUS_* code of the last integration.
    """
    n_ticks = t_end.shape[0]
    n = state.shape[0]
    t = t_start
    h = opts.h_init
    steps = 0
    status = STATUS_OK
    rec_info = np.zeros(INFO_SIZE)
    no_t = np.empty(0)
    no_s = np.zeros((0, n))
    angles = np.empty(3)
    omega = np.empty(3)
    codes = np.empty(4, dtype=np.int64)
    scaled = np.empty(4)
    lock = np.empty(4, dtype=np.bool_)
    v_target = np.empty(3)
    enc_std, enc_inv, enc_cpr = sensors[0], sensors[1], np.int64(sensors[2])
    wrap = sensors[3] != 0.0
    slide_std, slide_inv, enc_res, slide_res = sensors[4], sensors[5], sensors[6], sensors[7]
    target_mass, enc_res_sample = sensors[8], sensors[9]
    done = 0
    work = make_lock_work(n, model.extra.shape[0], load, 0, opts.method)
    for k in range(n_ticks):
        t_k = t_end[k]
        if docking:
            for c in range(3):
                v_target[c] = state[L.I_TARGET_VEL + c]
        if stop_on_contact:
            _snapshot(state, t, h, model.extra, dev, before)
        sub = Options(opts.method, opts.rtol, opts.atol, opts.dt, h, opts.max_steps, opts.h_max)
        status = advance_devices(
            state,
            t,
            t_k,
            model,
            joints,
            load,
            sub,
            Record(no_t, no_s, peaks, peak_times, rec_info),
            dev,
            work,
        )
        steps += int(rec_info[INFO_ACCEPTED])
        h = rec_info[INFO_STEP]
        t = rec_info[INFO_TIME]
        if status != STATUS_OK:
            break
        # --- what sim_node publishes for the stamp
        counts = measure_joints(
            state, enc_rng, enc_std, enc_inv, enc_cpr, wrap, slide_rng, slide_std, slide_inv
        )
        for j in range(3):
            angles[j] = counts[j] * enc_res
        displacement = counts[3] * slide_res
        _to_body(
            state[L.I_QUAT],
            state[L.I_QUAT + 1],
            state[L.I_QUAT + 2],
            state[L.I_QUAT + 3],
            state[L.I_BASE_OMEGA],
            state[L.I_BASE_OMEGA + 1],
            state[L.I_BASE_OMEGA + 2],
            omega,
        )
        _lock_codes(dev, t, codes)
        # --- the controller's command for the stamp; it acts from t on
        K.controller_step(
            law_fn,
            st,
            par,
            stamps[k],
            angles,
            displacement,
            enc_res_sample,
            slide_res,
            omega,
            codes,
        )
        for j in range(4):
            out_c[k, j] = st[K.S_DAMPING + j]
            lock[j] = st[K.S_LOCKS + j] != 0.0
            scaled[j] = st[K.S_DAMPING + j] * damper_scale[j]
        _command(dev, c_off, c_max, t, scaled, lock)
        for j in range(4):
            out_l[k, j] = lock[j]
            out_ls[k, j] = codes[j]
        out_m[k, 0], out_m[k, 1], out_m[k, 2] = angles[0], angles[1], angles[2]
        out_m[k, 3] = displacement
        out_e[k, 0] = state[L.I_DISSIPATED] + dev.energy[1]
        out_e[k, 1] = dev.energy[0] + dev.energy[1]
        out_phase[k] = st[K.S_PHASE]
        if docking:
            for c in range(3):
                out_f[k, c] = -target_mass * (state[L.I_TARGET_VEL + c] - v_target[c]) / period
        for i in range(n):
            out_s[k, i] = state[i]
        done = k + 1
        if stop_on_contact and (out_f[k, 0] != 0.0 or out_f[k, 1] != 0.0 or out_f[k, 2] != 0.0):
            break
    info[INFO_ACCEPTED] = steps
    info[INFO_STEP] = h
    info[INFO_TIME] = t
    info[INFO_SIZE] = done
    return status


def stamps_of(t_end: np.ndarray) -> np.ndarray:
    """The stamps the messages carry for the times t_end [s]: whole nanoseconds, read
    back as sec + nanosec·1e-9 (dock_common.stamps.seconds), vectorised."""
    ns = np.rint(t_end * 1e9).astype(np.int64)
    sec, nanosec = np.divmod(ns, 1_000_000_000)
    return sec + nanosec * 1e-9


def fused_rollout(plant: Plant, core: ControllerCore, duration: float) -> tuple[Run, np.ndarray]:
    """The closed loop of ``plant`` with ``core``'s compiled controller for ``duration``
    (dock_sim.rollout.rollout's loop in compiled calls): (the run without its phase
    list, the phase code of every period). ``plant`` and ``core.st`` are advanced in
    place; the core's Python-side transition list is not kept (the run's phases are).

    One compiled call for the whole run; a docking with ``refine_dt`` > 0 one call up
    to each period with contact, whose replay gives the refined contact episodes
    (``run.contact``, as the per-period loop's)."""
    from dock_sim import contact_metrics
    from dock_sim.rollout import Run

    settings, sim = plant.settings, plant.sim
    if not sim.ok:
        raise RuntimeError(f"simulation stopped at t={sim.t:.6g} s: {sim.message}")
    refine = settings.refine_dt if plant.target is not None else 0.0
    dt = 1.0 / settings.sensor_rate
    n = int(round(duration * settings.sensor_rate))
    t_end = np.arange(1, n + 1) * dt
    stamps = stamps_of(t_end)
    m = sim.n_state
    out = _Outputs(n, m)
    out_phase = np.zeros(n)
    before = np.zeros(m + np.asarray(sim.extra).size + SNAP_DEVICE if refine > 0 else 1)
    pieces: list[tuple[np.ndarray, ...]] = []
    done = 0
    while done < n:
        k = done
        done += _segment(plant, core, dt, t_end[k:], stamps[k:], out, k, out_phase, before, refine)
        if done == k or not sim.ok:
            break
        if refine > 0 and np.any(out.force[done - 1] != 0.0):
            pieces.append(_replay(plant, before, (done - 1) * dt, float(t_end[done - 1])))
    if done:
        plant.dev.dampers.commanded = out.damping[done - 1] * plant.damper_scale
    if plant.target is None:
        _load_means(plant, dt, t_end[:done], out)
    contact = None
    if refine > 0:
        cat = [np.concatenate([p[i] for p in pieces]) for i in range(4)] if pieces else None
        contact = [] if cat is None else contact_metrics.episodes(*cat, dt=refine)
    sl = slice(0, done)
    run = Run(
        t=stamps[sl],
        state=out.state[sl],
        samples=out.samples[sl],
        damping=out.damping[sl],
        lock=out.lock[sl],
        lock_state=out.lock_state[sl],
        dissipated=out.energy[sl, 0],
        lock_energy=out.energy[sl, 1],
        force=out.force[sl],
        torque=out.torque[sl],
        status=sim.message,
        scenario=plant.spec.name,
        contact=contact,
        peaks=np.asarray(sim.peaks, dtype=float).copy(),
    )
    return run, out_phase[sl]


class _Outputs:
    """The kernel's output arrays of a run of n periods (n_state m)."""

    def __init__(self, n: int, m: int) -> None:
        self.state, self.samples = np.zeros((n, m)), np.zeros((n, 4))
        self.damping, self.lock = np.zeros((n, 4)), np.zeros((n, 4), dtype=bool)
        self.lock_state, self.energy = np.zeros((n, 4), dtype=np.int64), np.zeros((n, 2))
        self.force, self.torque = np.zeros((n, 3)), np.zeros((n, 3))


def _sensors(plant: Plant) -> np.ndarray:
    """The kernel's ``sensors`` vector of the plant (closed_loop_kernel)."""
    enc, slide = plant.encoder, plant.slide
    return np.array(
        [
            enc.noise_std,
            1.0 / enc.resolution,
            enc.counts_per_revolution,
            1.0 if enc.wrap else 0.0,
            slide.noise_std,
            1.0 / slide.resolution,
            enc.resolution,
            slide.resolution,
            plant.target.target_mass if plant.target is not None else 0.0,
            2.0 * math.pi / enc.counts_per_revolution,
        ]
    )


def _segment(
    plant: Plant,
    core: ControllerCore,
    dt: float,
    t_end: np.ndarray,
    stamps: np.ndarray,
    out: _Outputs,
    k0: int,
    out_phase: np.ndarray,
    before: np.ndarray,
    refine: float,
) -> int:
    """One kernel call from period k0 (t_end, stamps: from k0 on; the outputs written
    from row k0): the plant, its devices and the core advanced in place; returns the
    periods done (fewer than asked when it stopped after a contact period, refine > 0,
    or the integration failed)."""
    sim, dev = plant.sim, plant.dev
    for name in ("engaged", "stuck"):  # the kernel updates them in place
        setattr(dev, name, np.ascontiguousarray(getattr(dev, name), dtype=np.bool_))
    for name in ("_t_engage", "_slip", "lock_effort"):
        setattr(dev, name, np.ascontiguousarray(getattr(dev, name), dtype=float))
    extra = np.array(sim.extra, dtype=float)
    devices = dev._devices()
    p = dev.params
    info = np.zeros(INFO_SIZE + 1)
    sim.status = closed_loop_kernel(
        sim.state,
        float(sim.t),
        dt,
        t_end,
        stamps,
        Model(body_of(sim.mechanism), sim.kind, extra),
        Joints(sim.stiffness, sim.damping),
        load_of(sim.load),
        sim.options.packed(sim._h, sim.h_max),
        sim.peaks,
        sim.peak_times,
        devices,
        np.ascontiguousarray(p.damping_off, dtype=float),
        np.ascontiguousarray(p.damping_max, dtype=float),
        np.ascontiguousarray(plant.damper_scale, dtype=float),
        _sensors(plant),
        plant.encoder.rng,
        plant.slide.rng,
        plant.target is not None,
        refine > 0,
        before,
        core.law_fn,
        core.st,
        core.par,
        out.state[k0:],
        out.samples[k0:],
        out.damping[k0:],
        out.lock[k0:],
        out.lock_state[k0:],
        out.energy[k0:],
        out.force[k0:],
        out_phase[k0:],
        info,
    )
    sim.steps += int(info[INFO_ACCEPTED])
    sim._h = float(info[INFO_STEP])
    sim.t = float(info[INFO_TIME])
    sim.extra = extra
    _store_dampers(dev.dampers, devices.dampers)
    return int(info[INFO_SIZE])


def _store_dampers(dampers, block: np.ndarray) -> None:
    """The MR lag law as a kernel left it (block: c0, c_target, τ (4,) each, t0)."""
    dampers._start, dampers._target = block[0:4].copy(), block[4:8].copy()
    dampers._t = float(block[12])


def _replay(plant: Plant, before: np.ndarray, t_prev: float, t_end: float):
    """The refined contact samples of the period [t_prev, t_end] replayed from the copy
    ``before`` the kernel kept at its start (dock_sim.rollout.refine_period on a
    DeviceSimulator holding that copy; the plant is not touched)."""
    import copy

    from dock_sim.rollout import refine_period

    dev, sim = plant.dev, plant.sim
    n, m = sim.n_state, np.asarray(sim.extra).size
    d = before[n + m :]
    sim0 = copy.copy(sim)
    sim0.state = before[:n].copy()
    sim0.extra = before[n : n + m].copy()
    sim0.t, sim0._h = float(d[SNAP_T]), float(d[SNAP_H])
    sim0.peaks, sim0.peak_times = sim.peaks.copy(), sim.peak_times.copy()
    dev0 = copy.copy(dev)
    dev0.sim = sim0
    dev0.dampers = copy.copy(dev.dampers)
    _store_dampers(dev0.dampers, d[SNAP_DAMPERS : SNAP_DAMPERS + 13])
    dev0.engaged = d[SNAP_ENGAGED : SNAP_ENGAGED + 4] != 0.0
    dev0.stuck = d[SNAP_STUCK : SNAP_STUCK + 4] != 0.0
    dev0._t_engage = d[SNAP_T_ENGAGE : SNAP_T_ENGAGE + 4].copy()
    dev0._slip = d[SNAP_SLIP : SNAP_SLIP + 4].copy()
    dev0.lock_effort = d[SNAP_EFFORT : SNAP_EFFORT + 4].copy()
    dev0._energy = d[SNAP_ENERGY : SNAP_ENERGY + 2].copy()
    return refine_period(plant, dev0, t_prev, t_end, plant.settings.refine_dt)


def _load_means(plant: Plant, dt: float, t_end: np.ndarray, out: _Outputs) -> None:
    """The load's mean over each period (it depends on the schedule only)."""
    from dock_sim.loads import mean_wrench

    load_t0, load_t1 = plant.load.t0, plant.load.t1
    if not load_t0.size:
        return
    # only the periods that overlap the schedule (b > t0[0] and a < t1[-1]; t_end rises)
    first = int(np.searchsorted(t_end, load_t0[0], side="right"))
    for k in range(first, t_end.shape[0]):
        a, b = k * dt, float(t_end[k])
        if a >= load_t1[-1]:
            break
        w = mean_wrench(plant.load, a, b)
        if w is not None:
            out.force[k], out.torque[k] = w[:3], w[3:]


def phase_list(stamps: np.ndarray, codes: np.ndarray) -> list[tuple[float, str]]:
    """(stamp, phase name) of the first period and of every period whose phase differs
    from the one before (closed_loop.CoreController's list)."""
    if stamps.shape != codes.shape:
        raise ValueError(f"stamps {stamps.shape} and codes {codes.shape} differ in shape")
    if codes.size == 0:
        return []
    first = np.flatnonzero(np.concatenate(([True], codes[1:] != codes[:-1])))
    names = [K.PHASES[int(c)] for c in codes[first].tolist()]
    return list(zip(stamps[first].tolist(), names, strict=True))

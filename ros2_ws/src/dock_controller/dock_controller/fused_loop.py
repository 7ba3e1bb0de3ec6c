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
not import dock_controller: the controller carries its compiled path). Not fused: a
docking run with ``refine_dt`` > 0 (each contact period is replayed from a copy of the
devices; the Python loop does that).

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
from dock_sim.device_kernel import advance_devices, measure_joints
from dock_sim.integrator import INFO_ACCEPTED, INFO_SIZE, INFO_STEP, INFO_TIME, STATUS_OK
from dock_sim.packed import Joints, Model, Options, Record, body_of, load_of

if TYPE_CHECKING:
    from dock_controller.controller_core import ControllerCore
    from dock_sim.plant import Plant
    from dock_sim.rollout import Run

#: DamperState lock codes (dock_sim.devices).
_RELEASED, _ENGAGING, _ENGAGED, _SLIPPING = 0, 1, 2, 3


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


@njit(cache=True)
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
    for k in range(n_ticks):
        t_k = t_end[k]
        if docking:
            for c in range(3):
                v_target[c] = state[L.I_TARGET_VEL + c]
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
    (dock_sim.rollout.rollout's loop in one compiled call): (the run without its phase
    list, the phase code of every period). ``plant`` and ``core.st`` are advanced in
    place; the core's Python-side transition list is not kept (the run's phases are)."""
    from dock_sim.loads import mean_wrench
    from dock_sim.rollout import Run

    settings, sim, dev = plant.settings, plant.sim, plant.dev
    if not sim.ok:
        raise RuntimeError(f"simulation stopped at t={sim.t:.6g} s: {sim.message}")
    dt = 1.0 / settings.sensor_rate
    n = int(round(duration * settings.sensor_rate))
    t_end = np.arange(1, n + 1) * dt
    stamps = stamps_of(t_end)
    for name in ("engaged", "stuck"):  # the kernel updates them in place
        setattr(dev, name, np.ascontiguousarray(getattr(dev, name), dtype=np.bool_))
    for name in ("_t_engage", "_slip", "lock_effort"):
        setattr(dev, name, np.ascontiguousarray(getattr(dev, name), dtype=float))
    extra = np.array(sim.extra, dtype=float)
    body, load = body_of(sim.mechanism), load_of(sim.load)
    devices = dev._devices()
    p = dev.params
    enc, slide = plant.encoder, plant.slide
    sensors = np.array(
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
    m = sim.n_state
    out_s, out_m = np.zeros((n, m)), np.zeros((n, 4))
    out_c, out_l = np.zeros((n, 4)), np.zeros((n, 4), dtype=bool)
    out_ls, out_e = np.zeros((n, 4), dtype=np.int64), np.zeros((n, 2))
    out_f, out_m6 = np.zeros((n, 3)), np.zeros((n, 3))
    out_phase = np.zeros(n)
    info = np.zeros(INFO_SIZE + 1)
    sim.status = closed_loop_kernel(
        sim.state,
        float(sim.t),
        dt,
        t_end,
        stamps,
        Model(body, sim.kind, extra),
        Joints(sim.stiffness, sim.damping),
        load,
        sim.options.packed(sim._h, sim.h_max),
        sim.peaks,
        sim.peak_times,
        devices,
        np.ascontiguousarray(p.damping_off, dtype=float),
        np.ascontiguousarray(p.damping_max, dtype=float),
        np.ascontiguousarray(plant.damper_scale, dtype=float),
        sensors,
        enc.rng,
        slide.rng,
        plant.target is not None,
        core.law_fn,
        core.st,
        core.par,
        out_s,
        out_m,
        out_c,
        out_l,
        out_ls,
        out_e,
        out_f,
        out_phase,
        info,
    )
    sim.steps += int(info[INFO_ACCEPTED])
    sim._h = float(info[INFO_STEP])
    sim.t = float(info[INFO_TIME])
    sim.extra = extra
    done = int(info[INFO_SIZE])
    block = devices.dampers  # the MR lag law as the kernel left it
    dampers = dev.dampers
    dampers._start, dampers._target = block[0:4].copy(), block[4:8].copy()
    dampers._t = float(block[12])
    if done:
        dampers.commanded = out_c[done - 1] * plant.damper_scale
    if plant.target is None:
        load_t0, load_t1 = plant.load.t0, plant.load.t1
        for k in range(done):
            a, b = k * dt, float(t_end[k])
            if load_t0.size and b > load_t0[0] and a < load_t1[-1]:
                w = mean_wrench(plant.load, a, b)
                if w is not None:
                    out_f[k], out_m6[k] = w[:3], w[3:]
    sl = slice(0, done)
    run = Run(
        t=stamps[sl],
        state=out_s[sl],
        samples=out_m[sl],
        damping=out_c[sl],
        lock=out_l[sl],
        lock_state=out_ls[sl],
        dissipated=out_e[sl, 0],
        lock_energy=out_e[sl, 1],
        force=out_f[sl],
        torque=out_m6[sl],
        status=sim.message,
        scenario=plant.spec.name,
    )
    return run, out_phase[sl]


def phase_list(stamps: np.ndarray, codes: np.ndarray) -> list[tuple[float, str]]:
    """(stamp, phase name) of the first period and of every period whose phase differs
    from the one before (closed_loop.CoreController's list)."""
    out: list[tuple[float, str]] = []
    prev = -1.0
    for t, c in zip(stamps.tolist(), codes.tolist(), strict=True):
        if c != prev:
            out.append((t, K.PHASES[int(c)]))
            prev = c
    return out

"""The controller compiled: rate estimator, capture sequence and the law call (numba).

The one implementation of the controller's arithmetic and logic. The Python classes
(:class:`~dock_controller.rate_estimator.RateEstimator`,
:class:`~dock_controller.capture_sequence.CaptureSequence`,
:class:`~dock_controller.swing_capture.SwingCapture`,
:func:`~dock_controller.control_laws.command`,
:class:`~dock_controller.controller_core.ControllerCore`) keep their interfaces and
call these kernels on two packed arrays, so controller_node, the offline loop and the
fused closed-loop rollout (:mod:`dock_controller.fused_loop`) run the same code. The
control laws are registered kernels (:mod:`dock_controller.laws`), passed to
:func:`law` and the kernels above it as a first-class function ``law_fn`` of
:data:`LAW_SIGNATURE`. Two packed arrays:

* the **parameter array** ``par`` (:data:`N_PAR`,) float64: everything the settings
  and the plant's mechanism fix (the mode's index and passive flag, the MR damper range
  ``[c_off, c_max]`` and the linearised model's Lyapunov weights from the mechanism,
  the sequence's thresholds and times, the swing rule's springs and slip torques, the
  estimator's bandwidth and noise); built by :func:`dock_controller.controller_core.
  pack_parameters` from the settings, rebuilt on ``configure``;
* the **state array** ``st`` (:data:`N_STATE`,) float64: everything that changes
  from tick to tick (the Kalman filters, the base-rate history, the arrival clocks,
  the lock feedback, the sequence's phase, timers and locks, the swing phases, the
  last command). ``None`` of the Python code is NaN here; booleans are 0.0 / 1.0;
  phases and reasons are small integer codes (:data:`PHASES`, :data:`REASONS`).

Every index is a named constant below (``P_*`` scalars and ``V_*`` (4,) vectors of
``par``; ``S_*`` of ``st``), the layout in one place. The arithmetic is that of the
Python code it replaced, in the same order (powers through ``math.pow`` as CPython's
``**`` does), so the figures the suite printed stay as they were; the Python code is
kept as the test oracle (tests/reference/python_controller.py).

Kernels are small and compiled once (``cache=True``); the state machine is a few
hundred lines of scalar code, nothing of the plant's model, so the whole module costs
a few seconds of compile time (docs/compiled-tick.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

# ----------------------------------------------------------------------------- codes
#: Phase codes (dock_controller.capture_sequence.Phase, in that order).
PHASES: tuple[str, ...] = (
    "STANDBY",
    "BUFFERING",
    "STABILISING",
    "LOCKING",
    "CAPTURED",
    "RELEASED",
    "FAILSAFE",
)
STANDBY, BUFFERING, STABILISING, LOCKING, CAPTURED, RELEASED, FAILSAFE = range(7)
#: Swing joint phases (dock_controller.swing_capture.JointPhase).
FREE, BRAKE, RETURN, FINAL, HELD = range(5)
#: Reason codes of the phase changes (the texts: capture_sequence.reason_text).
REASONS: tuple[str, ...] = (
    "waiting",
    "collision",
    "buffered",
    "swing_done",
    "held",
    "locks_feedback",
    "locks_time",
    "swing_slipped",
    "rate_slipped",
    "released_rest",
    "failsafe",
    "sensors_back",
    "release",
)
(
    R_WAITING,
    R_COLLISION,
    R_BUFFERED,
    R_SWING_DONE,
    R_HELD,
    R_LOCKS_FEEDBACK,
    R_LOCKS_TIME,
    R_SWING_SLIPPED,
    R_RATE_SLIPPED,
    R_RELEASED_REST,
    R_FAILSAFE,
    R_SENSORS_BACK,
    R_RELEASE,
) = range(13)
#: DamperState.LOCK_ENGAGED (dock_msgs).
LOCK_ENGAGED_CODE = 2
#: Rate standard deviation when a filter (re)starts [rad/s | m/s] (rate_estimator).
INITIAL_RATE_VAR = 4.0
#: Length of the base-rate history (rate_estimator.SampleHistory default).
HISTORY = 64

#: The signature of a control law's kernel (dock_controller.laws.registry):
#: ``law(par (N_PAR,), q (4,), qd (4,), carrier (4,), out (4,))``, out the damping asked
#: for (clipped to the MR range by :func:`law`).
LAW_SIGNATURE = types.void(*(types.float64[::1],) * 5)

# ----------------------------------------------------------------------------- par
P_MODE = 0  #: the mode's index in the law registry (dock_controller.laws.names(); informative)
P_PASSIVE = 1  #: the mode is a passive preset (1.0 / 0.0)
P_USE_BASE_RATE = 2  #: the ``use_base_rate`` setting
P_SWING = 3  #: lock_strategy "swing" (1.0) or "rate" (0.0)
P_AUTO_LOCK = 4
P_BUFFER_TIME = 5  #: [s]
P_HOLD_TIME = 6  #: [s]
P_ENGAGE_TIME = 7  #: lock_engage_time [s]
P_TIMEOUT = 8  #: sensor_timeout [s]
P_LEAD_TIME = 9  #: swing lead_time [s]
P_MAX_CYCLES = 10  #: swing max_cycles
P_MAX_GAP = 11  #: the estimator's max_gap [s]
P_RATE_DELAY = 12  #: the rate estimate's mean delay [s] (base rate read that far back)
P_NOMINAL_DT = 13  #: the sensors' nominal period dt₀ [s]
_V0 = 16
V_C_OFF = _V0  #: (4,) MR off-state (the mechanism's damping_off)
V_C_MAX = _V0 + 4  #: (4,) MR maximum (the mechanism's damping_max)
V_PASSIVE = _V0 + 8  #: (4,) the passive mode's coefficients (preset or passive_damping)
V_SKYHOOK = _V0 + 12  #: (4,) skyhook gain
V_GROUNDHOOK = _V0 + 16  #: (4,) groundhook gain
V_P12 = _V0 + 20  #: (4,) Lyapunov weight p12 (linearised model of the mechanism)
V_P22 = _V0 + 24  #: (4,) Lyapunov weight p22
V_COLLISION = _V0 + 28  #: (4,) collision_rate
V_LOCK_RATE = _V0 + 32  #: (4,) lock_rate
V_FAILSAFE = _V0 + 36  #: (4,) failsafe_damping
V_SW_K = _V0 + 40  #: (4,) swing: springs k
V_SW_TS = _V0 + 44  #: (4,) swing: slip torques T_s
V_SW_BRAKE = _V0 + 48  #: (4,) swing: brake damping
V_SW_RETURN = _V0 + 52  #: (4,) swing: return damping
V_SW_TOL = _V0 + 56  #: (4,) swing: offset tolerance
V_BANDWIDTH = _V0 + 60  #: (4,) estimator bandwidth f_b [Hz]
V_NOISE = _V0 + 64  #: (4,) estimator sensor noise σ
N_PAR = _V0 + 68

# ----------------------------------------------------------------------------- st
S_X = 0  #: (4,) filter positions
S_V = 4  #: (4,) filter rates
S_P11 = 8
S_P12 = 12
S_P22 = 16
S_STAMP = 20  #: (4,) last sample stamp (-inf: none)
S_SAMPLES = 24  #: (4,) samples since the filter (re)started
S_RES = 28  #: (4,) sensor resolution per count
S_MVAR = 32  #: (4,) measurement variance R
S_QDENS = 36  #: (4,) process density q
S_ARRIVAL = 40  #: (4,) freshness clock of each joint's latest sample (-inf: none)
S_OMEGA_ARRIVAL = 44
S_FEEDBACK = 45  #: (4,) lock feedback (1.0 = engaged)
S_HAS_FEEDBACK = 49
S_FEEDBACK_ARRIVAL = 50
S_PHASE = 51
S_REASON = 52  #: reason code of the current phase
S_STALE = 53  #: bit mask of the stale sensors of the last FAILSAFE
S_RESUME = 54  #: phase to resume after FAILSAFE
S_LOCKS = 55  #: (4,) lock command of the current phase
S_SINCE = 59  #: t at which the phase started (NaN: none)
S_QUIET_SINCE = 60  #: t since which every rate is below lock_rate (NaN: none)
S_T = 61  #: last stamp (NaN: none)
S_START_WALL = 62  #: freshness clock at construction
S_TRANSITIONS = 63  #: number of phase changes
S_SW_PHASE = 64  #: (4,) swing joint phases
S_SW_TURN = 68  #: (4,) turning points
S_SW_CYCLES = 72  #: (4,)
S_SW_CAPTURED = 76  #: (4,) capture times (NaN: not held)
S_DAMPING = 80  #: (4,) damping of the last command
S_STAMP_OUT = 84  #: stamp the last command answers (NaN: none)
S_HIST_N = 85  #: samples in the base-rate history
S_HIST_T = 86  #: (HISTORY,) their stamps, oldest first
S_HIST_V = S_HIST_T + HISTORY  #: (HISTORY, 3) their values
N_STATE = S_HIST_V + 3 * HISTORY


def new_state(wall: float = 0.0) -> np.ndarray:
    """A fresh controller state (STANDBY, no samples), its clock started at ``wall``;
    the estimator's tuning is written by :func:`est_tune`."""
    st = np.zeros(N_STATE)
    st[S_STAMP : S_STAMP + 4] = -math.inf
    st[S_ARRIVAL : S_ARRIVAL + 4] = -math.inf
    st[S_OMEGA_ARRIVAL] = -math.inf
    st[S_FEEDBACK_ARRIVAL] = -math.inf
    st[S_SINCE] = st[S_QUIET_SINCE] = st[S_T] = st[S_STAMP_OUT] = math.nan
    st[S_START_WALL] = wall
    st[S_SW_CAPTURED : S_SW_CAPTURED + 4] = math.nan
    st[S_PHASE] = st[S_RESUME] = STANDBY
    st[S_REASON] = R_WAITING
    return st


# ----------------------------------------------------------------------------- estimator
@njit(cache=True)
def est_tune(st, par):
    """R = res²/12 + σ² and q = (2π·f_b)⁴·R·dt₀ of each joint (rate_estimator)."""
    for j in range(4):
        res = st[S_RES + j]
        noise = par[V_NOISE + j]
        mvar = res * res / 12.0 + noise * noise
        omega = 2.0 * math.pi * par[V_BANDWIDTH + j]
        st[S_MVAR + j] = mvar
        st[S_QDENS + j] = math.pow(omega, 4.0) * mvar * par[P_NOMINAL_DT]


@njit(cache=True)
def est_reset(st):
    """Forget every joint (RateEstimator.reset)."""
    for j in range(4):
        st[S_X + j] = st[S_V + j] = 0.0
        st[S_P11 + j] = st[S_P12 + j] = st[S_P22 + j] = 0.0
        st[S_STAMP + j] = -math.inf
        st[S_SAMPLES + j] = 0.0


@njit(cache=True)
def est_update(st, par, i, t, z):
    """One sample z [rad | m] of joint i stamped t: the constant-velocity Kalman step
    (RateEstimator.update_one); a first sample, a gap beyond max_gap or a jump back
    restarts the joint's filter, a stamp not after the last is ignored."""
    if not (math.isfinite(t) and math.isfinite(z)):
        return
    max_gap = par[P_MAX_GAP]
    dt = t - st[S_STAMP + i]
    if st[S_SAMPLES + i] == 0.0 or dt > max_gap or dt < -max_gap:
        st[S_X + i] = z
        st[S_V + i] = 0.0
        st[S_P11 + i] = st[S_MVAR + i]
        st[S_P12 + i] = 0.0
        st[S_P22 + i] = INITIAL_RATE_VAR
        st[S_STAMP + i] = t
        st[S_SAMPLES + i] = 1.0
        return
    if dt <= 0.0:
        return
    q = st[S_QDENS + i]
    r = st[S_MVAR + i]
    p11, p12, p22 = st[S_P11 + i], st[S_P12 + i], st[S_P22 + i]
    p11 += dt * (2.0 * p12 + dt * p22) + q * math.pow(dt, 3.0) / 3.0
    p12 += dt * p22 + q * math.pow(dt, 2.0) / 2.0
    p22 += q * dt
    x = st[S_X + i] + st[S_V + i] * dt
    s = p11 + r
    k1 = p11 / s
    k2 = p12 / s
    innov = z - x
    st[S_X + i] = x + k1 * innov
    st[S_V + i] += k2 * innov
    st[S_P11 + i] = (1.0 - k1) * p11
    st[S_P12 + i] = (1.0 - k1) * p12
    st[S_P22 + i] = p22 - k2 * p12
    st[S_STAMP + i] = t
    st[S_SAMPLES + i] += 1.0


@njit(cache=True)
def est_set_resolution(st, par, i, resolution):
    """A new resolution of joint i (retunes the filters; keeps their state)."""
    if resolution != st[S_RES + i]:
        st[S_RES + i] = resolution
        est_tune(st, par)


@njit(cache=True)
def est_predict(st, par, t, q, qd):
    """(positions, rates) at time t into q, qd (4,) (RateEstimator.predict)."""
    for j in range(4):
        dt = min(max(t - st[S_STAMP + j], 0.0), par[P_MAX_GAP])
        if not math.isfinite(dt):
            dt = 0.0
        q[j] = st[S_X + j] + st[S_V + j] * dt
        qd[j] = st[S_V + j]


# ----------------------------------------------------------------------------- history
# A history at offset ``off`` of a buffer: [n, t (cap,), v (cap, dim)], oldest first.
@njit(cache=True)
def hist_push(buf, off, cap, t, value):
    """Add a stamped sample value (dim,) (SampleHistory.push: out-of-order ignored,
    the oldest dropped beyond cap)."""
    dim = value.shape[0]
    n = int(buf[off])
    ts, vs = off + 1, off + 1 + cap
    if not math.isfinite(t) or (n > 0 and t <= buf[ts + n - 1]):
        return
    if n == cap:
        for k in range(cap - 1):
            buf[ts + k] = buf[ts + k + 1]
            for c in range(dim):
                buf[vs + dim * k + c] = buf[vs + dim * (k + 1) + c]
        n -= 1
    buf[ts + n] = t
    for c in range(dim):
        buf[vs + dim * n + c] = value[c]
    buf[off] = n + 1


@njit(cache=True)
def hist_at(buf, off, cap, t, out):
    """The signal at time t into out (dim,), interpolated between samples and clamped
    to the oldest and newest (SampleHistory.at); False when the history is empty."""
    dim = out.shape[0]
    n = int(buf[off])
    ts, vs = off + 1, off + 1 + cap
    if n == 0:
        return False
    k = -1
    if t <= buf[ts]:
        k = 0
    elif t >= buf[ts + n - 1]:
        k = n - 1
    if k >= 0:
        for c in range(dim):
            out[c] = buf[vs + dim * k + c]
        return True
    k = 1
    while buf[ts + k] < t:  # first stamp >= t (numpy.searchsorted, left)
        k += 1
    t0, t1 = buf[ts + k - 1], buf[ts + k]
    w = (t - t0) / (t1 - t0)
    for c in range(dim):
        out[c] = (1.0 - w) * buf[vs + dim * (k - 1) + c] + w * buf[vs + dim * k + c]
    return True


# ----------------------------------------------------------------------------- laws
@njit(cache=True)
def clip4(par, c, out):
    """out = c clipped to the MR range [c_off, c_max] (4,)."""
    for j in range(4):
        out[j] = min(max(c[j], par[V_C_OFF + j]), par[V_C_MAX + j])


@njit(cache=True)
def carrier_rates(q, qd, w, have_w, out):
    """Rate of each joint's parent body along the joint axis (control_laws.carrier_rates);
    w (3,) the base angular velocity in base_link axes, unused when not have_w."""
    if not have_w:
        w0 = w1 = w2 = 0.0
    else:
        w0, w1, w2 = w[0], w[1], w[2]
    c4, s4 = math.cos(q[0]), math.sin(q[0])
    c5, s5 = math.cos(q[1]), math.sin(q[1])
    out[0] = w0
    out[1] = w0 * 0.0 + w1 * c4 + w2 * s4
    out[2] = (w0 * s5 + w1 * (-s4 * c5) + w2 * (c4 * c5)) + qd[0] * s5
    out[3] = 0.0


@njit(cache=True)
def law(law_fn, par, q, qd, carrier, out):
    """The mode's law ``law_fn`` (a dock_controller.laws.CompiledLaw, numba's
    first-class function of :data:`LAW_SIGNATURE`), clipped to the MR range, into out."""
    raw = np.empty(4)
    law_fn(par, q, qd, carrier, raw)
    clip4(par, raw, out)


# ----------------------------------------------------------------------------- swing
@njit(cache=True)
def swing_reset(st):
    for j in range(4):
        st[S_SW_PHASE + j] = FREE
        st[S_SW_TURN + j] = 0.0
        st[S_SW_CYCLES + j] = 0.0
        st[S_SW_CAPTURED + j] = math.nan


@njit(cache=True)
def swing_start(st):
    for j in range(4):
        st[S_SW_PHASE + j] = BRAKE


@njit(cache=True)
def swing_locks(st, out):
    """Lock command per joint (1.0 = engage): BRAKE, FINAL, HELD."""
    for j in range(4):
        ph = st[S_SW_PHASE + j]
        out[j] = 1.0 if (ph == BRAKE or ph == FINAL or ph == HELD) else 0.0


@njit(cache=True)
def swing_damping(st, par, out):
    """MR coefficients of the swing phases: brake damping in BRAKE and HELD."""
    for j in range(4):
        ph = st[S_SW_PHASE + j]
        braking = ph == BRAKE or ph == HELD
        out[j] = par[V_SW_BRAKE + j] if braking else par[V_SW_RETURN + j]


@njit(cache=True)
def swing_done(st):
    for j in range(4):
        if st[S_SW_PHASE + j] != HELD:
            return False
    return True


@njit(cache=True)
def swing_step(st, par, t, q, qd, stuck):
    """Advance every joint's swing phase (swing_capture.SwingCapture.step)."""
    for j in range(4):
        ph = st[S_SW_PHASE + j]
        within = abs(q[j]) <= par[V_SW_TOL + j]
        if (ph == BRAKE or ph == FINAL) and stuck[j]:
            if within or st[S_SW_CYCLES + j] >= par[P_MAX_CYCLES]:
                st[S_SW_PHASE + j] = HELD
                st[S_SW_CAPTURED + j] = t
            else:
                st[S_SW_TURN + j] = q[j]
                st[S_SW_CYCLES + j] += 1.0
                st[S_SW_PHASE + j] = RETURN
        elif ph == RETURN:
            toward = q[j] * qd[j] < 0.0
            if not toward and q[j] * st[S_SW_TURN + j] < 0.0:
                st[S_SW_PHASE + j] = BRAKE
            elif toward:
                qs = st[S_SW_TURN + j]
                offset = 0.5 * par[V_SW_K + j] * (qs * qs) / par[V_SW_TS + j]
                reach = offset + abs(qd[j]) * par[P_LEAD_TIME]
                if abs(q[j]) <= reach:
                    st[S_SW_PHASE + j] = FINAL
        elif ph == HELD and not stuck[j]:
            st[S_SW_PHASE + j] = BRAKE
            st[S_SW_CAPTURED + j] = math.nan


# ----------------------------------------------------------------------------- sequence
@njit(cache=True)
def seq_enter(st, par, phase, t, reason):
    """Enter ``phase`` at t (NaN: no stamp) for ``reason`` (CaptureSequence._enter)."""
    if phase != st[S_PHASE]:
        st[S_TRANSITIONS] += 1.0
    st[S_PHASE] = phase
    st[S_REASON] = reason
    st[S_SINCE] = t
    st[S_QUIET_SINCE] = math.nan
    if phase == LOCKING or phase == CAPTURED:
        for j in range(4):
            st[S_LOCKS + j] = 1.0
    elif phase != FAILSAFE:
        for j in range(4):
            st[S_LOCKS + j] = 0.0
    swinging = par[P_SWING] != 0.0
    if phase == STABILISING and swinging:
        top = 0.0
        for j in range(4):
            top = max(top, st[S_SW_PHASE + j])
        if top == 0.0:
            swing_start(st)
        swing_locks(st, st[S_LOCKS : S_LOCKS + 4])
    elif phase == STANDBY or phase == RELEASED:
        swing_reset(st)


@njit(cache=True)
def seq_command(st, par, law_damping, out):
    """The damping of the current phase for the law's output, clipped (4,) into out
    (CaptureSequence.command; the locks are st[S_LOCKS:])."""
    ph = st[S_PHASE]
    if ph == FAILSAFE:
        clip4(par, par[V_FAILSAFE : V_FAILSAFE + 4], out)
    elif ph == LOCKING or ph == CAPTURED:
        clip4(par, par[V_C_MAX : V_C_MAX + 4], out)
    elif (ph == STANDBY or ph == BUFFERING) and par[P_PASSIVE] == 0.0:
        clip4(par, par[V_C_OFF : V_C_OFF + 4], out)
    elif ph == STABILISING and par[P_SWING] != 0.0:
        sw = np.empty(4)
        swing_damping(st, par, sw)
        clip4(par, sw, out)
    else:
        clip4(par, law_damping, out)


@njit(cache=True)
def seq_step(st, par, t, qd_signed, law_damping, has_feedback, feedback, q, out):
    """Advance the sequence to time t and write the command's damping into out (4,)
    (CaptureSequence.step). has_feedback: feedback (4,) (1.0 = holding) is known."""
    qd = np.empty(4)
    for j in range(4):
        qd[j] = abs(qd_signed[j])
    if not math.isnan(st[S_T]) and t < st[S_T]:
        st[S_SINCE] = t if not math.isnan(st[S_SINCE]) else math.nan
        st[S_QUIET_SINCE] = math.nan
    st[S_T] = t
    if math.isnan(st[S_SINCE]):
        st[S_SINCE] = t
    moving = False
    quiet = True
    for j in range(4):
        moving = moving or qd[j] > par[V_COLLISION + j]
        quiet = quiet and qd[j] < par[V_LOCK_RATE + j]
    if not quiet:
        st[S_QUIET_SINCE] = math.nan
    elif math.isnan(st[S_QUIET_SINCE]):
        st[S_QUIET_SINCE] = t
    held = (not math.isnan(st[S_QUIET_SINCE])) and t - st[S_QUIET_SINCE] >= par[P_HOLD_TIME]
    ph = st[S_PHASE]
    swinging = par[P_SWING] != 0.0
    auto = par[P_AUTO_LOCK] != 0.0
    if ph == STANDBY and moving:
        seq_enter(st, par, BUFFERING, t, R_COLLISION)
    elif ph == BUFFERING and t - st[S_SINCE] >= par[P_BUFFER_TIME]:
        seq_enter(st, par, STABILISING, t, R_BUFFERED)
    elif ph == STABILISING and swinging:
        stuck = np.zeros(4, dtype=np.bool_)
        if has_feedback:
            for j in range(4):
                stuck[j] = feedback[j] != 0.0
        swing_step(st, par, t, q, qd_signed, stuck)
        swing_locks(st, st[S_LOCKS : S_LOCKS + 4])
        if auto and swing_done(st):
            seq_enter(st, par, CAPTURED, t, R_SWING_DONE)
    elif ph == STABILISING and auto and held:
        seq_enter(st, par, LOCKING, t, R_HELD)
    elif ph == LOCKING:
        confirmed = has_feedback
        if has_feedback:
            for j in range(4):
                confirmed = confirmed and feedback[j] != 0.0
        if confirmed:
            seq_enter(st, par, CAPTURED, t, R_LOCKS_FEEDBACK)
        elif (not has_feedback) and t - st[S_SINCE] >= par[P_ENGAGE_TIME]:
            seq_enter(st, par, CAPTURED, t, R_LOCKS_TIME)
    elif ph == CAPTURED and swinging:
        if has_feedback:
            every = True
            for j in range(4):
                every = every and feedback[j] != 0.0
            if not every:
                seq_enter(st, par, STABILISING, t, R_SWING_SLIPPED)
    elif ph == CAPTURED and moving:
        seq_enter(st, par, STABILISING, t, R_RATE_SLIPPED)
    elif ph == RELEASED and held:
        seq_enter(st, par, STANDBY, t, R_RELEASED_REST)
    seq_command(st, par, law_damping, out)


@njit(cache=True)
def seq_watchdog(st, par, wall, arrival):
    """The sensor timeout on the freshness clock (CaptureSequence.watchdog); True when
    the phase changed. arrival (4,): -inf or NaN for never (counted from the start)."""
    stale = 0
    for j in range(4):
        last = arrival[j] if math.isfinite(arrival[j]) else st[S_START_WALL]
        if wall - last > par[P_TIMEOUT]:
            stale |= 1 << j
    ph = st[S_PHASE]
    if ph != FAILSAFE and stale != 0:
        st[S_RESUME] = ph
        st[S_STALE] = stale
        seq_enter(st, par, FAILSAFE, math.nan, R_FAILSAFE)
        return True
    if ph == FAILSAFE and stale == 0:
        resume = st[S_RESUME]
        if resume == BUFFERING:
            resume = STABILISING
        seq_enter(st, par, resume, math.nan, R_SENSORS_BACK)
        return True
    return False


@njit(cache=True)
def seq_release(st, par):
    """Release the locks (CaptureSequence.request_release): 0 already RELEASED, 1
    released in FAILSAFE (RELEASED when the sensors return), 2 released."""
    ph = st[S_PHASE]
    if ph == RELEASED:
        return 0
    if ph == FAILSAFE:
        for j in range(4):
            st[S_LOCKS + j] = 0.0
        st[S_RESUME] = RELEASED
        return 1
    seq_enter(st, par, RELEASED, st[S_T], R_RELEASE)
    return 2


# ----------------------------------------------------------------------------- core
@njit(cache=True)
def wants_lock_feedback(st, par):
    """The lock feedback is used in this phase (ControllerCore.wants_lock_feedback)."""
    ph = st[S_PHASE]
    swinging = par[P_SWING] != 0.0 and (ph == BUFFERING or ph == STABILISING)
    return swinging or ph == LOCKING or ph == CAPTURED


@njit(cache=True)
def fresh(par, arrival, now):
    return now - arrival <= par[P_TIMEOUT]


@njit(cache=True)
def core_base_rate(st, par, now, t, out):
    """The base rate at t - rate_delay into out (3,) (ControllerCore.base_rate); False
    when unused, empty or stale. t NaN: the latest sample."""
    if not (
        par[P_USE_BASE_RATE] != 0.0 and st[S_HIST_N] > 0 and fresh(par, st[S_OMEGA_ARRIVAL], now)
    ):
        return False
    if math.isnan(t):
        return hist_at(st, S_HIST_N, HISTORY, st[S_HIST_T + int(st[S_HIST_N]) - 1], out)
    return hist_at(st, S_HIST_N, HISTORY, t - par[P_RATE_DELAY], out)


@njit(cache=True)
def core_estimates(law_fn, st, par, now, q, qd, out):
    """(ready, t): q, qd (4,) at the newest sample and the output of the law ``law_fn``
    into out (4,) (ControllerCore._estimates); not ready before every joint has been
    measured."""
    t = -math.inf
    for j in range(4):
        if not math.isfinite(st[S_STAMP + j]):
            return False, math.nan
        t = max(t, st[S_STAMP + j])
    est_predict(st, par, t, q, qd)
    w = np.zeros(3)
    have = core_base_rate(st, par, now, t, w)
    carrier = np.empty(4)
    carrier_rates(q, qd, w, have, carrier)
    law(law_fn, par, q, qd, carrier, out)
    return True, t


@njit(cache=True)
def core_joint_sample(st, par, joint, t, value, resolution, now):
    """One encoder angle [rad] or slide displacement [m] stamped t."""
    if resolution > 0.0 and math.isfinite(resolution):
        est_set_resolution(st, par, joint, resolution)
    est_update(st, par, joint, t, value)
    st[S_ARRIVAL + joint] = now


@njit(cache=True)
def core_lock_state_sample(st, codes, now):
    """DamperState lock codes (4,) as feedback (ControllerCore.lock_state_sample)."""
    for j in range(4):
        st[S_FEEDBACK + j] = 1.0 if codes[j] == LOCK_ENGAGED_CODE else 0.0
    st[S_HAS_FEEDBACK] = 1.0
    st[S_FEEDBACK_ARRIVAL] = now


@njit(cache=True)
def core_tick(law_fn, st, par, now):
    """The control tick (ControllerCore.tick) with the law ``law_fn``: True with the
    command in st (damping S_DAMPING, locks S_LOCKS, stamp S_STAMP_OUT), False when
    nothing is measured yet or in FAILSAFE (then :func:`core_failsafe` is the command)."""
    q = np.empty(4)
    qd = np.empty(4)
    lawc = np.empty(4)
    ready, t = core_estimates(law_fn, st, par, now, q, qd, lawc)
    if st[S_PHASE] == FAILSAFE or not ready:
        return False
    use = (
        wants_lock_feedback(st, par)
        and st[S_HAS_FEEDBACK] != 0.0
        and fresh(par, st[S_FEEDBACK_ARRIVAL], now)
    )
    before = st[S_PHASE]
    seq_step(
        st, par, t, qd, lawc, use, st[S_FEEDBACK : S_FEEDBACK + 4], q, st[S_DAMPING : S_DAMPING + 4]
    )
    if st[S_PHASE] != before and not wants_lock_feedback(st, par):
        st[S_HAS_FEEDBACK] = 0.0
    st[S_STAMP_OUT] = t
    return True


@njit(cache=True)
def core_failsafe(st, par):
    """The command of FAILSAFE (no sample answered) into st."""
    off = par[V_C_OFF : V_C_OFF + 4].copy()
    seq_command(st, par, off, st[S_DAMPING : S_DAMPING + 4])
    st[S_STAMP_OUT] = math.nan


@njit(cache=True)
def core_base_rate_sample(st, t, omega, now):
    """The base angular velocity omega (3,) [rad/s] in base_link axes, stamped t."""
    hist_push(st, S_HIST_N, HISTORY, t, omega)
    st[S_OMEGA_ARRIVAL] = now


@njit(cache=True)
def controller_inputs(st, par, t, angles, displacement, enc_res, slide_res, omega, codes):
    """The samples of one stamp t in the order of controller_node's callbacks: the
    three encoder angles (3,) [rad] and the slide displacement [m], the base rate omega
    (3,), the lock codes (4,), on the sensor clock (now = t)."""
    for i in range(3):
        core_joint_sample(st, par, i, t, angles[i], enc_res, t)
    core_joint_sample(st, par, 3, t, displacement, slide_res, t)
    core_base_rate_sample(st, t, omega, t)
    core_lock_state_sample(st, codes, t)


@njit(cache=True)
def controller_step(law_fn, st, par, t, angles, displacement, enc_res, slide_res, omega, codes):
    """One control period of the offline loop (closed_loop.CoreController.step) with
    the law ``law_fn``:
    :func:`controller_inputs`, the watchdog and the tick on the sensor clock. The
    command is in st (S_DAMPING, S_LOCKS, S_PHASE)."""
    controller_inputs(st, par, t, angles, displacement, enc_res, slide_res, omega, codes)
    seq_watchdog(st, par, t, st[S_ARRIVAL : S_ARRIVAL + 4])
    if not core_tick(law_fn, st, par, t):
        core_failsafe(st, par)

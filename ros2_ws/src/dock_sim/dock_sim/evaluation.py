"""Metrics of one collision run through the real nodes (``dock evaluate``), SI inside.

Pure functions from recorded arrays to numbers, the one definition of each run metric
for every path: a bag read by ``dock_tools.evaluation.load_run``, an offline closed loop
(dock_controller.closed_loop), a campaign case. Times in the results are seconds after
the collision (the first sample with a non-zero load on ``/dock/load``, else the
scenario's start). The paper's units (deg, mm, deg/s, mm/s) appear only in
:func:`to_paper` and the table.

* joint peaks |x4|, |x5|, |x6|, |x10| against Table 1 (control, limited amplitude);
* settling time per joint (:func:`dock_sim.response_times.settling_time`, the one
  definition ``dock report`` uses too: the last time |x| falls through 2 % of its peak,
  interpolated, None if not settled), only when no lock engaged during the run
  (otherwise the joints were held, "locked");
* capture time (:func:`dock_sim.response_times.capture_time`): the first
  ``/dock/damper_state`` from which all four clutches/brake report engaged to the end of
  the run, the lock feedback the controller's LOCKING → CAPTURED transition waits for;
  the joint offsets the locks then hold; and the rest time (every joint rate below
  1 deg/s, 1 mm/s for good; JSON only);
* base disturbance: peak |ω_base|, peak |v_base(t) − v_base(t_c)| (world frame), and
  the time after which |ω_base − ω_rigid| stays below 2 % of its peak;
* energy taken by the dampers and by the locks (last ``/dock/damper_state``);
* lock jolt: the largest base angular acceleration in the 0.3 s after the first lock
  leaves LOCK_RELEASED, divided by the largest in the 0.1 s after the collision. When
  the first lock engages inside that 0.1 s (the swing capture brakes 0.08 s after the
  collision) both windows hold the same peak and the ratio reads 1.0 whatever the lock
  did; ``jolt_ratio_before_lock`` then divides by the peak before the first lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE, amplitude_marks
from dock_common.units import DEG, MM, displacement_to_paper
from dock_sim.metrics import base_relative_settling
from dock_sim.response_times import (
    SETTLING_FRACTION,
    SETTLING_HOLD_S,
    capture_time,
    rest_time,
    settling_time,
)
from dock_sim.signals import quat_rotate

Array = NDArray[np.float64]

#: Windows of the lock-jolt comparison [s].
COLLISION_WINDOW_S = 0.1
LOCK_WINDOW_S = 0.3


# ------------------------------------------------------------------ data of one run
@dataclass
class RunData:
    """The recorded topics of one run as arrays (stamps: simulated time [s])."""

    start_time: float  #: scenario start (StartScenario.start_time) [s]
    js_t: Array  #: (S,) /joint_states stamps
    q: Array  #: (S, 4) x4, x5, x6 [rad], x10 [m]
    qd: Array  #: (S, 4) joint rates [rad/s ×3, m/s]
    odom_t: Array  #: (M,) base odometry stamps
    quat: Array  #: (M, 4) base attitude w, x, y, z (base_link → world)
    pos: Array  #: (M, 3) base frame origin, world [m]
    v_body: Array  #: (M, 3) twist.linear, base_link axes [m/s]
    w_body: Array  #: (M, 3) twist.angular, base_link axes [rad/s]
    ds_t: Array = field(default_factory=lambda: np.zeros(0))  #: damper_state stamps
    lock_state: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 4), int))
    dissipated: Array = field(default_factory=lambda: np.zeros(0))  #: total [J]
    lock_energy: Array = field(default_factory=lambda: np.zeros(0))  #: locks' part [J]
    load_t: Array = field(default_factory=lambda: np.zeros(0))
    force: Array = field(default_factory=lambda: np.zeros((0, 3)))  #: /dock/load force [N]
    #: /dock/load torque [N·m] (a torque-only load is a collision too); empty: none read
    torque: Array = field(default_factory=lambda: np.zeros((0, 3)))
    phases: list[tuple[float, str]] = field(default_factory=list)  #: controller phases


def match_stamps(
    ta: Array, tb: Array, tol: float = 1e-6
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Indices (ia, ib) of the samples of two sorted stamp arrays that coincide."""
    ta, tb = np.asarray(ta, dtype=float), np.asarray(tb, dtype=float)
    if ta.size == 0 or tb.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    j = np.clip(np.searchsorted(tb, ta), 1, tb.size - 1) if tb.size > 1 else np.zeros(ta.size, int)
    if tb.size > 1:
        left = np.abs(tb[j - 1] - ta) <= np.abs(tb[j] - ta)
        j = np.where(left, j - 1, j)
    ok = np.abs(tb[j] - ta) <= tol
    return np.nonzero(ok)[0], j[ok]


def mechanism_states(
    quat: Array, pos: Array, v_body: Array, w_body: Array, q: Array, qd: Array
) -> Array:
    """The 23-value mechanism state (kane_model layout) of matched samples (S, 23)."""
    s = np.zeros((len(quat), 23))
    s[:, 0:4] = quat
    s[:, 4:7] = q[:, 0:3]
    s[:, 7:10] = pos
    s[:, 10] = q[:, 3]
    s[:, 11:14] = quat_rotate(quat, w_body)
    s[:, 14:17] = qd[:, 0:3]
    s[:, 17:20] = quat_rotate(quat, v_body)
    s[:, 20] = qd[:, 3]
    return s


def collision_time(run: RunData, threshold: float = 1e-9) -> float:
    """First load stamp at or after the scenario start with a non-zero force or torque
    (the stamp ends the step the load acted in), else the scenario start."""
    if run.load_t.size:
        mag = np.linalg.norm(run.force, axis=1)
        if run.torque.shape == run.force.shape:
            mag = mag + np.linalg.norm(run.torque, axis=1)
        hit = np.nonzero((run.load_t >= run.start_time - 1e-9) & (mag > threshold))[0]
        if hit.size:
            # the message is the mean over the step that ends at its stamp
            k = hit[0]
            prev = run.load_t[k - 1] if k > 0 else run.start_time
            return float(max(prev, run.start_time))
    return float(run.start_time)


def joint_peaks(q: Array) -> Array:
    """max |x| per joint (4,) [rad ×3, m]."""
    q = np.asarray(q, dtype=float).reshape(-1, 4)
    return np.abs(q).max(axis=0) if len(q) else np.full(4, math.nan)


def settling_times(
    t: Array, q: Array, fraction: float = SETTLING_FRACTION, hold: float = SETTLING_HOLD_S
) -> list[float | None]:
    """Per joint: :func:`dock_sim.response_times.settling_time` (None = not settled)."""
    return [settling_time(t, q[:, j], fraction, hold=hold) for j in range(q.shape[1])]


def capture(
    ds_t: Array, lock_state: NDArray[np.int64], t: Array, q: Array, after: float
) -> tuple[float | None, Array | None]:
    """Capture time (:func:`dock_sim.response_times.capture_time`: the first DamperState
    at or after ``after`` from which all four locks stay engaged) and the joint offsets
    then (the first joint sample at or after it); (None, None) if not captured."""
    tc = capture_time(ds_t, lock_state, t_from=after - 1e-9)
    if tc is None:
        return None, None
    if len(t) == 0:
        return tc, None
    k = int(np.searchsorted(t, tc - 1e-9))
    return tc, np.asarray(q[min(k, len(t) - 1)], dtype=float)


def peak_velocity_change(v_world: Array) -> float:
    """max_t |v(t) − v(0)| [m/s] of world-frame velocities (S, 3)."""
    v = np.asarray(v_world, dtype=float)
    return float(np.linalg.norm(v - v[0], axis=1).max()) if len(v) else math.nan


def angular_acceleration(t: Array, w: Array) -> tuple[Array, Array]:
    """|Δω/Δt| over each sample interval, stamped at the interval's end: (S−1,), (S−1,)."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float)
    dt = np.diff(t)
    ok = dt > 0
    acc = np.linalg.norm(np.diff(w, axis=0), axis=1)[ok] / dt[ok]
    return t[1:][ok], acc


def window_peak(t: Array, x: Array, t0: float, length: float) -> float:
    """max x over t0 < t ≤ t0 + length (nan if no sample)."""
    sel = (t > t0 + 1e-12) & (t <= t0 + length + 1e-9)
    return float(np.max(x[sel])) if np.any(sel) else math.nan


def lock_jolt(
    t: Array, w_world: Array, t_collision: float, t_lock: float | None
) -> dict[str, float | None]:
    """Peak base angular acceleration after the first lock vs. after the collision."""
    ta, acc = angular_acceleration(t, w_world)
    coll = window_peak(ta, acc, t_collision, COLLISION_WINDOW_S)
    if t_lock is None or t_lock < t_collision:
        return {
            "collision_peak": coll,
            "lock_peak": None,
            "ratio": None,
            "collision_peak_before_lock": coll,
            "ratio_before_lock": None,
        }
    lock = window_peak(ta, acc, t_lock, LOCK_WINDOW_S)
    ratio = lock / coll if coll > 0 and math.isfinite(lock) else None
    # a lock engaged inside the collision window (swing capture) sets its own reference:
    # compare with the collision's peak before the first lock instead
    pre = window_peak(ta, acc, t_collision, min(COLLISION_WINDOW_S, t_lock - t_collision))
    pre_ratio = lock / pre if pre > 0 and math.isfinite(lock) else None
    return {
        "collision_peak": coll,
        "lock_peak": lock,
        "ratio": ratio,
        "collision_peak_before_lock": pre,
        "ratio_before_lock": pre_ratio,
    }


def first_lock_time(t: Array, lock_state: NDArray[np.int64], after: float) -> float | None:
    """First stamp ≥ after at which any lock_state leaves LOCK_RELEASED (0)."""
    sel = np.nonzero((np.asarray(t) >= after - 1e-9) & np.any(lock_state != 0, axis=1))[0]
    return float(t[sel[0]]) if sel.size else None


def window_motion(t: Array, q: Array, t0: float, t1: float) -> float:
    """RMS over t0 ≤ t ≤ t1 of the joints normalised by Table 1's limited amplitude."""
    sel = (t >= t0) & (t <= t1)
    if not np.any(sel):
        return math.nan
    return float(np.sqrt(np.mean((q[sel] / LIMITED_AMPLITUDE) ** 2)))


def _opt(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# ------------------------------------------------------------------ all metrics
def phases_from_start(run: RunData, tc: float, t_end: float) -> list[tuple[float, str]]:
    """The controller's phases [s from the collision]: the first is the phase the run
    starts in, at the scenario's start (controller_node reports it with its first answered
    sample, or earlier in its 1 Hz diagnostics; the offline loop at t = 0), then every
    change up to ``t_end``."""
    out = [(p_t - tc, name) for p_t, name in run.phases if p_t <= t_end]
    if out:
        out[0] = (run.start_time - tc, out[0][1])
    return out


def evaluate_run(run: RunData, duration: float, with_rigid_rate: bool = True) -> dict[str, Any]:
    """Every metric of one run (SI, times after the collision); JSON-ready."""
    tc = collision_time(run)
    t_end = run.start_time + duration + 1e-9
    js = (run.js_t >= tc - 1e-9) & (run.js_t <= t_end)
    t, q, qd = run.js_t[js] - tc, run.q[js], run.qd[js]
    peaks = joint_peaks(q)
    lock_t = first_lock_time(run.ds_t, run.lock_state, run.start_time)
    locked = lock_t is not None and lock_t <= t_end
    # None per joint: not settled within the run (response_times.settling_time)
    settle = None if locked else settling_times(t, q)
    d_sel = run.ds_t <= t_end
    t_cap, offsets = capture(run.ds_t[d_sel] - tc, run.lock_state[d_sel], t, q, 0.0)

    om = (run.odom_t >= tc - 0.05) & (run.odom_t <= t_end)
    ot = run.odom_t[om]
    w_world = quat_rotate(run.quat[om], run.w_body[om])
    v_world = quat_rotate(run.quat[om], run.v_body[om])
    after = ot >= tc - 1e-9
    k0 = max(int(np.argmax(after)) - 1, 0) if np.any(after) else 0  # last sample before
    w_norm = np.linalg.norm(run.w_body[om], axis=1)
    peak_w = float(w_norm[after].max()) if np.any(after) else math.nan
    dv = peak_velocity_change(v_world[k0:])
    rel_settle = None
    rel_peak = None
    if with_rigid_rate:
        ia, ib = match_stamps(ot[after], t + tc)
        if ia.size > 2:
            o_idx = np.nonzero(om)[0][after][ia]
            states = mechanism_states(
                run.quat[o_idx], run.pos[o_idx], run.v_body[o_idx], run.w_body[o_idx], q[ib], qd[ib]
            )
            rel_settle, diff = base_relative_settling(t[ib], states, SETTLING_FRACTION)
            rel_peak = float(diff.max())
    jolt = lock_jolt(ot, w_world, tc, lock_t)

    total = float(run.dissipated[d_sel][-1]) if np.any(d_sel) else math.nan
    lock_e = float(run.lock_energy[d_sel][-1]) if np.any(d_sel) else math.nan
    l_sel = (run.load_t >= run.start_time - 1e-9) & (run.load_t <= t_end)
    force_peak = (
        float(np.linalg.norm(run.force[l_sel], axis=1).max()) if np.any(l_sel) else math.nan
    )
    return {
        "collision_time_s": tc,
        "samples": int(t.size),
        "simulated_s": float(t[-1]) if t.size else 0.0,
        "peaks": peaks.tolist(),
        "above_control_amplitude": (peaks > CONTROL_AMPLITUDE).tolist(),
        "above_limited_amplitude": (peaks > LIMITED_AMPLITUDE).tolist(),
        "locked": bool(locked),
        "first_lock_s": None if lock_t is None else lock_t - tc,
        "settling_s": settle,
        "capture_s": _opt(t_cap),
        "rest_s": _opt(rest_time(t, qd)),
        "capture_offsets": None if offsets is None else offsets.tolist(),
        "base_peak_rate": _opt(peak_w),
        "base_peak_dv": _opt(dv),
        "base_relative_settling_s": _opt(rel_settle),
        "base_relative_peak": _opt(rel_peak),
        "energy_total_j": _opt(total),
        "energy_lock_j": _opt(lock_e),
        "energy_damper_j": _opt(total - lock_e),
        "jolt_collision": _opt(jolt["collision_peak"]),
        "jolt_lock": _opt(jolt["lock_peak"]),
        "jolt_ratio": _opt(jolt["ratio"]),
        "jolt_ratio_before_lock": _opt(jolt["ratio_before_lock"]),
        "peak_contact_force": _opt(force_peak),
        "late_motion": _opt(window_motion(t, q, duration / 2, duration)),
        "phases": phases_from_start(run, tc, t_end),
        "failsafe_after_collision": sum(
            1 for p_t, name in run.phases if tc <= p_t <= t_end and name == "FAILSAFE"
        ),
        **coverage(
            run.js_t[(run.js_t >= run.start_time - 1e-9) & (run.js_t <= t_end)],
            run.start_time,
            run.start_time + duration,
        ),
    }


def coverage(t: Array, t0: float, t1: float, period: float | None = None) -> dict[str, float]:
    """Share of the expected samples over [t0, t1] present (period: median interval)
    and the longest gap between samples (or to the ends) [s]."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return {"data_coverage": 0.0, "largest_gap_s": float(t1 - t0)}
    period = period or float(np.median(np.diff(t)))
    expected = max((t1 - t0) / period, 1.0)
    gaps = np.diff(np.concatenate([[t0], t, [t1]]))
    return {
        "data_coverage": float(min(t.size / expected, 1.0)),
        "largest_gap_s": float(max(gaps.max() - period, 0.0)),
    }


# ------------------------------------------------------------------ table
def _f(x: float | None, fmt: str = ".2f") -> str:
    return "–" if x is None or not math.isfinite(x) else format(x, fmt)


def to_paper(result: dict[str, Any]) -> dict[str, Any]:
    """The table's values in the paper's units (deg, mm, deg/s, mm/s)."""
    peaks = displacement_to_paper(result["peaks"])
    off = result["capture_offsets"]
    return {
        "peaks": peaks.tolist(),
        "capture_offsets": None if off is None else displacement_to_paper(off).tolist(),
        "base_peak_rate_deg_s": None
        if result["base_peak_rate"] is None
        else result["base_peak_rate"] / DEG,
        "base_peak_dv_mm_s": None
        if result["base_peak_dv"] is None
        else result["base_peak_dv"] / MM,
    }


def _data_note(r: dict[str, Any]) -> str:
    note = f"{100 * r['data_coverage']:.0f} %"
    if r["largest_gap_s"] > 0.05:
        note += f", gap {r['largest_gap_s']:.2f} s"
    if r["failsafe_after_collision"]:
        note += f", FAILSAFE ×{r['failsafe_after_collision']}"
    return note


def markdown_table(results: dict[str, dict[str, Any]], docking: bool = False) -> str:
    """One row per run (label → :func:`evaluate_run` result)."""
    ctl = displacement_to_paper(CONTROL_AMPLITUDE)
    lim = displacement_to_paper(LIMITED_AMPLITUDE)
    head = [
        "run",
        "peak X/Y/Z [deg], S [mm]",
        "settling X/Y/Z/S [s]",
        "capture [s]",
        "offsets at capture [deg, mm]",
        "ω_base peak [deg/s]",
        "Δv_base peak [mm/s]",
        "base−rigid settle [s]",
        "E damper / lock [J]",
        "first lock [s]",
        "jolt ratio",
        "data",
    ]
    if docking:
        head.append("peak contact [N]")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, r in results.items():
        p = to_paper(r)
        marks = amplitude_marks(r["peaks"])
        peaks = "/".join(f"{v:.1f}{m}" for v, m in zip(p["peaks"], marks, strict=True))
        end = f">{r['simulated_s']:.0f}"
        settle = (
            "locked"
            if r["locked"]
            else "/".join(end if s is None else f"{s:.1f}" for s in r["settling_s"])
        )
        off = (
            "–"
            if p["capture_offsets"] is None
            else "/".join(f"{v:.1f}" for v in p["capture_offsets"])
        )
        cap = _f(r["capture_s"]) if r["capture_s"] is not None else f"> {r['simulated_s']:.1f}"
        row = [
            label,
            peaks,
            settle,
            cap,
            off,
            _f(p["base_peak_rate_deg_s"]),
            _f(p["base_peak_dv_mm_s"], ".1f"),
            end if r["base_relative_settling_s"] is None else _f(r["base_relative_settling_s"]),
            f"{_f(r['energy_damper_j'])} / {_f(r['energy_lock_j'])}",
            _f(r["first_lock_s"]),
            _f(r["jolt_ratio"], ".2g"),
            _data_note(r),
        ]
        if docking:
            row.append(_f(r["peak_contact_force"], ".0f"))
        lines.append("| " + " | ".join(row) + " |")
    lines.append("")
    lines.append(
        f"Table 1: control amplitude {'/'.join(f'{v:g}' for v in ctl)}, limited "
        f"amplitude {'/'.join(f'{v:g}' for v in lim)} (deg ×3, mm); a peak marked "
        "! exceeds the control amplitude, !! the limited amplitude. Times are "
        "after the collision. Capture: the first DamperState from which all four "
        "locks report engaged (the controller's LOCKING → CAPTURED). Jolt ratio: "
        "peak base angular acceleration in the "
        f"{LOCK_WINDOW_S:g} s after the first lock engages / in the "
        f"{COLLISION_WINDOW_S:g} s after the collision (goal ≤ 1). Data: share "
        "of the /joint_states samples the bag holds, longest gap, controller "
        "FAILSAFE entries (sensor timeouts) after the collision."
    )
    return "\n".join(lines)

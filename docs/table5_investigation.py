"""Reproduce the parameter, load and peak-definition rows of docs/table5_investigation.md.

Run: ``source scripts/env.sh && python docs/table5_investigation.py``.

Each row runs the project's Kane model (``dock_sim.simulation.simulate``, default
accuracy) for the two stiffness sets of Table 4 with one change to the paper's
Section 5.1 case and prints the peaks (deg ×3, mm) and the mean / largest deviation
|ours / paper − 1| over the 8 numbers, as the .md's table does. Rows reproduced here:
0, b1–b7, c2–c4, d1, d2, e1, e3, g2, h, h' (the model's parameters, the load and the
meaning of "peak"). Rows a1–a7, c1, c5, e2, f1 and g1 change the equations themselves
(the printed misprints of eqs. 4, 12–15, 17, another frame or integrator) and came
from a separate scratch model that is not part of the repository; they are not
reproduced by this script.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dock_common import paper_tables as P
from dock_sim.layout import JOINT_X
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import simulate

PAPER = np.array([[50.5, 29.5, 78.9, 21.4], [41.0, 26.2, 54.1, 16.2]])
SETS = (P.STIFFNESS_MIN_FITNESS, P.STIFFNESS_MAX_FITNESS)
F, M, TAU = P.PULSE_FORCE, P.PULSE_TORQUE, P.PULSE_DURATION
HORIZON = 50.0


def _paper_units(x: np.ndarray) -> np.ndarray:
    return np.concatenate([np.degrees(x[..., :3]), 1e3 * x[..., 3:]], axis=-1)


def _first_local_max(joints: np.ndarray) -> np.ndarray:
    """d1: the first local maximum of |x| (after it starts to move)."""
    out = np.empty(4)
    for j in range(4):
        a = np.abs(joints[:, j])
        i = np.nonzero((a[1:-1] >= a[:-2]) & (a[1:-1] > a[2:]) & (a[1:-1] > 0))[0]
        out[j] = a[i[0] + 1] if i.size else a.max()
    return out


def _half_peak_to_peak(joints: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d2: half the peak-to-peak range over the first 10 s."""
    w = joints[t <= 10.0]
    return 0.5 * (w.max(axis=0) - w.min(axis=0))


def _half_sine(peak_scale: float) -> LoadSchedule:
    """A half-sine pulse over TAU: same impulse (peak π/2) or same peak (scale 1)."""
    amp = np.concatenate([F, M]) * peak_scale
    return LoadSchedule.from_function(lambda t: amp * np.sin(np.pi * t / TAU), TAU, TAU / 50)


def _six_pulses() -> LoadSchedule:
    """c4: Fx, Fy, Fz, Mx, My, Mz one after the other, 0.01 s each."""
    w = np.concatenate([F, M])
    t0 = TAU * np.arange(6)
    ws = np.diag(w)
    return LoadSchedule(t0, t0 + TAU, ws, ws)


def _fixed_base(m: P.MechanismParameters) -> P.MechanismParameters:
    mass = m.mass.copy()
    inertia = m.inertia.copy()
    mass[0], inertia[0] = 1e8, 1e8
    return replace(m, mass=mass, inertia=inertia)


def _scaled_inertia(m: P.MechanismParameters, s: float) -> P.MechanismParameters:
    inertia = m.inertia.copy()
    inertia[1:] *= s
    return replace(m, inertia=inertia)


def _base_geometry(m: P.MechanismParameters, d1: float, r1: float) -> P.MechanismParameters:
    d, r = m.d.copy(), m.r.copy()
    d[0, 2], r[0, 2] = d1, r1
    return replace(m, d=d, r=r)


Row = tuple[str, str, dict]


def rows() -> list[Row]:
    m0 = P.TABLE2
    flip = np.array([100.0, -100.0, 100.0])
    return [
        ("0", "docs/design.md reading (= project model)", {}),
        ("b1", "gyro damping 0.2 N·m·s/rad", {"damping": np.array([0.2, 0.2, 0.2, 0.01])}),
        (
            "b2",
            "gyro damping 0.2 N·m·s/deg",
            {"damping": np.array([0.2 * 180 / np.pi] * 3 + [0.01])},
        ),
        ("b3", "damping ≈ 0", {"damping": np.array([0.2e-3] * 3 + [1e-5])}),
        (
            "b4",
            "stiffness read as N·mm/rad",
            {"stiffness_scale": np.array([np.pi / 180] * 3 + [1.0])},
        ),
        ("b5", "d1, r1 in dm", {"mechanism": _base_geometry(m0, 0.671, 0.151)}),
        ("b6", "inertias of segments 2-5 ×0.1", {"mechanism": _scaled_inertia(m0, 0.1)}),
        ("b7", "inertias of segments 2-5 ×2", {"mechanism": _scaled_inertia(m0, 2.0)}),
        ("c2", "half-sine pulse, same impulse", {"load": _half_sine(np.pi / 2)}),
        ("c3", "half-sine pulse, same peak", {"load": _half_sine(1.0)}),
        ("c4", "six 0.01 s pulses in turn", {"load": _six_pulses()}),
        ("d1", "peak = first local max of |x|", {"peak": "first"}),
        ("d2", "peak = half peak-to-peak over 10 s", {"peak": "p2p"}),
        ("e1", "base fixed (m1, I1 = 1e8)", {"mechanism": _fixed_base(m0)}),
        (
            "e3",
            "base centroid at the gyro point (r1 = d1)",
            {"mechanism": _base_geometry(m0, 6.71, 6.71)},
        ),
        ("g2", "F = [100, -100, 100]", {"load": LoadSchedule.pulse(flip, M, TAU)}),
        (
            "h",
            "g2 + base fixed",
            {"load": LoadSchedule.pulse(flip, M, TAU), "mechanism": _fixed_base(m0)},
        ),
        (
            "h'",
            "g2 + d1, r1 in dm",
            {
                "load": LoadSchedule.pulse(flip, M, TAU),
                "mechanism": _base_geometry(m0, 0.671, 0.151),
            },
        ),
    ]


def run_row(change: dict) -> np.ndarray:
    """(2, 4) peaks in deg ×3, mm for the min- and max-fitness sets."""
    out = np.empty((2, 4))
    for i, k in enumerate(SETS):
        kk = k * change.get("stiffness_scale", 1.0)
        b = np.asarray(change.get("damping", P.DAMPING_TABLE3), dtype=float)  # SI
        tr = simulate(
            kk,
            b,
            change.get("load"),
            HORIZON,
            sample=0.01,
            mechanism=change.get("mechanism", P.TABLE2),
        )
        joints = tr.state[:, JOINT_X]
        kind = change.get("peak")
        if kind == "first":
            p = _first_local_max(joints)
        elif kind == "p2p":
            p = _half_peak_to_peak(joints, tr.t)
        else:
            p = tr.peaks
        out[i] = _paper_units(p)
    return out


def main() -> int:
    print(
        f"{'#':4} {'hypothesis':42} {'min fitness X/Y/Z/slide':28} "
        f"{'max fitness X/Y/Z/slide':28} dev mean / max"
    )
    print(
        f"{'—':4} {'paper Table 5':42} {' / '.join(f'{v:.1f}' for v in PAPER[0]):28} "
        f"{' / '.join(f'{v:.1f}' for v in PAPER[1]):28}"
    )
    for tag, text, change in rows():
        peaks = run_row(change)
        dev = np.abs(peaks / PAPER - 1.0)
        print(
            f"{tag:4} {text:42} {' / '.join(f'{v:.1f}' for v in peaks[0]):28} "
            f"{' / '.join(f'{v:.1f}' for v in peaks[1]):28} "
            f"{100 * dev.mean():.0f}% / {100 * dev.max():.0f}%",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

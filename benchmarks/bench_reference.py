"""The model checks docs/model.md quotes: agreement with MuJoCo and the Fig. 16 coupling.

Run: ``source scripts/env.sh && python benchmarks/bench_reference.py`` (no timing; it
is here so that every figure of the docs has a script that prints it).

1. Ours at the default accuracy (``simulate``: DOP853 rtol 1e-9) against the
   independent MuJoCo model (tests/reference/mujoco_dock.py, RK4 at 1 ms), Section 5.1
   case, 50 s, every 10 ms: the largest differences of the joints, the slide and the
   base attitude x1..x3, for the min- and max-fitness stiffness of Table 4.
2. Fig. 16 (Section 5.2): a single-axis pulse of 1, 10 and 100 N (N·m), Table 6
   stiffness, 10 s. The named joint's peak, the other gyro joints' peaks, and the
   second-order Slide-Z coupling as a fraction of the tip arc (d4 + d5)·peak, with its
   growth per 10x load (2nd order: 100).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from dock_common import paper_tables as P
from dock_sim.layout import JOINT_X
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import mujoco_dock  # noqa: E402

NAMES = ("Gyro-X", "Gyro-Y", "Gyro-Z", "Slide-Z")
FIG16 = (("fx", 1), ("fy", 0), ("mx", 0), ("my", 1), ("mz", 2), ("fz", 3))


def main() -> int:
    print("summary")
    for name, k in (
        ("min fitness", P.STIFFNESS_MIN_FITNESS),
        ("max fitness", P.STIFFNESS_MAX_FITNESS),
    ):
        ref = mujoco_dock.simulate(k, P.DAMPING_TABLE3, duration=50.0, timestep=1e-3, sample=0.01)
        ours = simulate(k, P.DAMPING_TABLE3, None, 50.0, sample=0.01)
        n = min(len(ref["t"]), len(ours.t))
        dx = np.abs(ours.x[:n] - ref["x"][:n])
        print(
            f"  MuJoCo RK4 1 ms vs ours (DOP853 rtol 1e-9), {name}, 50 s every 10 ms: "
            f"gyro joints {np.degrees(dx[:, 3:6].max()):.1e} deg, slide "
            f"{1e3 * dx[:, 9].max():.1e} mm, base attitude "
            f"{np.degrees(dx[:, 0:3].max()):.1e} deg, base position "
            f"{1e3 * dx[:, 6:9].max():.1e} mm"
        )
    arm = P.TABLE2.d[3, 2] + P.TABLE2.d[4, 2]
    for axis, main_joint in FIG16:
        peaks = {}
        for a in (1.0, 10.0, 100.0):
            tr = simulate(
                P.STIFFNESS_TABLE6,
                P.DAMPING_TABLE3,
                LoadSchedule.unidirectional(axis, a),
                10.0,
                sample=0.01,
            )
            peaks[a] = np.abs(tr.state[:, JOINT_X]).max(axis=0)
        full = peaks[100.0]
        others = [j for j in range(3) if j != main_joint]
        line = (
            f"  Fig. 16 {axis} 100: main joint {NAMES[main_joint]} "
            f"peak {np.degrees(full[main_joint]) if main_joint < 3 else 1e3 * full[3]:.3g} "
            f"{'deg' if main_joint < 3 else 'mm'}, other gyro joints max "
            f"{np.degrees(full[others]).max():.1e} deg"
        )
        if main_joint < 3:
            coupling = {a: p[3] / (arm * p[main_joint]) for a, p in peaks.items()}
            growth = peaks[100.0][3] / peaks[10.0][3] if peaks[10.0][3] > 0 else float("nan")
            line += (
                f"; Slide-Z / tip arc {100 * coupling[100.0]:.2f} % at 100, "
                f"{100 * coupling[1.0]:.4f} % at 1; Slide-Z growth 10 -> 100: "
                f"x{growth:.1f}"
            )
        print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: the Kane model against MuJoCo on the same system, load and accuracy.

Run: ``source scripts/env.sh && python benchmarks/bench_sim.py`` (or ``make bench``).

1. One 50 s simulation of the Section 5.1 case: wall time of each integrator
   setting and its accuracy (largest joint error against a tight-tolerance
   reference, sampled every 10 ms); the ratio is taken between the fastest
   settings of each that reach the same accuracy bar.
2. A batch of 32 different stiffness sets: simulated seconds per wall second of
   our batch path against MuJoCo's best batched path (``mujoco.batch``, both
   threads), with the peak error of each against the reference.
Prints ratios (> 1 means ours is faster). Never run from tests.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from dock_sim import parameters as P
from dock_sim.simulation import IntegratorOptions, simulate, simulate_batch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from reference import mujoco_dock  # noqa: E402

K = P.STIFFNESS_MIN_FITNESS
B = P.DAMPING_TABLE3
HORIZON = 50.0


def best_of(fn, repeat: int) -> tuple[float, object]:  # noqa: ANN001
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def joint_error(x: np.ndarray, ref: np.ndarray) -> float:
    """Largest joint error in paper-comparable units: deg for gyros, mm for the slide."""
    n = min(len(x), len(ref))
    d = np.abs(x[:n] - ref[:n])
    return float(max(np.degrees(d[:, 3:6].max()), 1e3 * d[:, 9].max()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bar", type=float, default=1e-3,
                    help="accuracy bar: largest joint error [deg or mm] over 50 s")
    args = ap.parse_args()

    print("warming up (numba compile is cached after the first run) ...", flush=True)
    simulate(K, B, None, 1.0)
    simulate_batch(np.tile(K, (2, 1)), B, None, 1.0)
    ref = simulate(K, B, None, HORIZON, options=IntegratorOptions(rtol=1e-12, atol=1e-14)).x

    print(f"\n1. one {HORIZON:g} s simulation of the Section 5.1 case (sampled every 10 ms)")
    print(f"{'engine':10} {'setting':22} {'wall [s]':>9} {'max error':>10}")
    rows: list[tuple[str, str, float, float]] = []
    for rtol in (1e-6, 1e-8, 1e-10):
        opt = IntegratorOptions(rtol=rtol, atol=rtol * 1e-2)
        t, tr = best_of(lambda opt=opt: simulate(K, B, None, HORIZON, options=opt), args.repeat)
        rows.append(("kane", f"dopri5 rtol {rtol:g}", t, joint_error(tr.x, ref)))
    for dt in (1e-3,):
        opt = IntegratorOptions(method="rk4", dt=dt)
        t, tr = best_of(lambda opt=opt: simulate(K, B, None, HORIZON, options=opt), 1)
        rows.append(("kane", f"rk4 dt {dt:g}", t, joint_error(tr.x, ref)))
    for dt in (5e-3, 2e-3, 1e-3, 5e-4):
        t, r = best_of(lambda dt=dt: mujoco_dock.simulate(K, B, duration=HORIZON, timestep=dt,
                                                          sample=0.01), 1)
        rows.append(("mujoco", f"RK4 dt {dt:g}", t, joint_error(r["x"], ref)))
    for engine, setting, t, err in rows:
        print(f"{engine:10} {setting:22} {t:9.3f} {err:10.2e}")
    ok = [r for r in rows if r[3] <= args.bar]
    ours = min((r for r in ok if r[0] == "kane"), key=lambda r: r[2], default=None)
    peer = min((r for r in ok if r[0] == "mujoco"), key=lambda r: r[2], default=None)
    if ours and peer:
        print(f"ratio at error <= {args.bar:g}: mujoco {peer[1]} {peer[2]:.3f} s / "
              f"kane {ours[1]} {ours[2]:.3f} s = {peer[2] / ours[2]:.1f}x")
    else:
        print(f"no pair of settings reached the accuracy bar {args.bar:g}")

    n = args.batch
    rng = np.random.default_rng(0)
    ks = K * rng.uniform(0.6, 1.6, size=(n, 4))
    print(f"\n2. batch of {n} stiffness sets x {HORIZON:g} s, peaks only, both cores")
    ref_peaks = simulate_batch(ks, B, None, HORIZON,
                               options=IntegratorOptions(rtol=1e-11, atol=1e-13)).peaks

    def peak_error(p: np.ndarray) -> float:
        d = np.abs(p - ref_peaks)
        return float(max(np.degrees(d[:, :3].max()), 1e3 * d[:, 3].max()))

    print(f"{'engine':10} {'setting':28} {'wall [s]':>9} {'sim s/wall s':>13} {'peak err':>9}")
    batch_rows = []
    for rtol in (1e-6, 1e-8):
        opt = IntegratorOptions(rtol=rtol, atol=rtol * 1e-2)
        t, res = best_of(lambda opt=opt: simulate_batch(ks, B, None, HORIZON, options=opt),
                         args.repeat)
        batch_rows.append(("kane", f"batch dopri5 rtol {rtol:g}", t, peak_error(res.peaks)))
    for dt in (2e-3, 1e-3):
        t, peaks = best_of(lambda dt=dt: mujoco_dock.rollout_peaks(
            ks, B, duration=HORIZON, timestep=dt, nthread=2, backend="batch"), 1)
        batch_rows.append(("mujoco", f"mujoco.batch RK4 dt {dt:g}", t, peak_error(peaks)))
    for engine, setting, t, err in batch_rows:
        print(f"{engine:10} {setting:28} {t:9.3f} {n * HORIZON / t:13.0f} {err:9.2e}")
    okb = [r for r in batch_rows if r[3] <= args.bar]
    ours = min((r for r in okb if r[0] == "kane"), key=lambda r: r[2], default=None)
    peer = min((r for r in okb if r[0] == "mujoco"), key=lambda r: r[2], default=None)
    if ours and peer:
        print(f"ratio (simulated s per wall s, kane / mujoco) at peak error <= {args.bar:g}: "
              f"{peer[2] / ours[2]:.1f}x")
    else:
        print(f"no pair of batch settings reached the accuracy bar {args.bar:g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

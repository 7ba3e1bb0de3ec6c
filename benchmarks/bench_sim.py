"""Benchmark: the Kane model against MuJoCo on the same system, load, accuracy and work.

Run: ``source scripts/env.sh && python benchmarks/bench_sim.py`` (or ``make bench``).
Never run from tests.

Judged the same way for both engines:

* accuracy: the largest joint error (Gyro-X/Y/Z in deg, Slide-Z in mm) over the 50 s
  Section 5.1 case against a reference (the Kane model with DOP853 at rtol 1e-12,
  which agrees with MuJoCo at a 0.5 ms step to about 1e-6 deg, printed below); for one
  simulation on the 10 ms sample grid and on the joint peaks, for the batch on the
  peaks. Peaks are interpolated inside every step by both engines (MuJoCo: cubic
  Hermite of positions and rates at the step ends; Kane: its dense output).
* work inside the timer: stepping, the recorded samples or peaks, nothing else
  (no energy/momentum/Euler conversion on either side).
* repeats: every setting is timed ``--repeat`` times (default 3), interleaved with
  the peer; the ratio is best / best, the spread the min..max of the per-repeat ratios.
* threads: one simulation on one thread each; the batch on both cores (numba
  threads = MuJoCo rollout threads = 2). MuJoCo's peer is ``mujoco.rollout``.

For each engine the fastest setting whose error is within ``--bar`` is compared.
Prints ratios (> 1: ours faster).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numba
import numpy as np

from dock_common import paper_tables as P
from dock_sim.layout import JOINT_X
from dock_sim.simulation import IntegratorOptions, simulate, simulate_batch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mujoco_peer import RolloutPeer  # noqa: E402

K = P.STIFFNESS_MIN_FITNESS
B = P.DAMPING_TABLE3
HORIZON = 50.0
SAMPLE = 0.01
REFERENCE = IntegratorOptions(method="dop853", rtol=1e-12, atol=1e-14)


def joint_error(x: np.ndarray, ref: np.ndarray) -> float:
    """Largest |x − ref| over (..., 4) joint values: deg for the gyros, mm for the slide."""
    d = np.abs(np.asarray(x) - np.asarray(ref))
    return float(max(np.degrees(d[..., :3].max()), 1e3 * d[..., 3].max()))


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def compare(
    label: str,
    ours: dict[str, Callable[[], object]],
    peer: dict[str, Callable[[], object]],
    error: Callable[[object], float],
    repeat: int,
    bar: float,
    work: float,
) -> dict[str, object]:
    """Time every setting ``repeat`` times (interleaved); pick each engine's fastest
    setting within the bar; print the table and the ratio with its spread."""
    times: dict[str, list[float]] = {}
    errors: dict[str, float] = {}
    settings = [("kane", s, f) for s, f in ours.items()] + [
        ("mujoco", s, f) for s, f in peer.items()
    ]
    for _ in range(repeat):
        for engine, s, f in settings:
            t, out = timed(f)
            times.setdefault(f"{engine}|{s}", []).append(t)
            errors.setdefault(f"{engine}|{s}", error(out))
    print(
        f"{'engine':8} {'setting':26} {'best [s]':>9} {'median':>8} {'sim s/wall s':>12} "
        f"{'max error':>10}"
    )
    for key, ts in times.items():
        engine, s = key.split("|")
        print(
            f"{engine:8} {s:26} {min(ts):9.4f} {np.median(ts):8.4f} {work / min(ts):12.0f} "
            f"{errors[key]:10.2e}{'' if errors[key] <= bar else '  (fails the bar)'}"
        )
    best = {}
    for engine in ("kane", "mujoco"):
        ok = [k for k in times if k.startswith(engine) and errors[k] <= bar]
        best[engine] = min(ok, key=lambda k: min(times[k])) if ok else None
    if not (best["kane"] and best["mujoco"]):
        print(f"{label}: no pair of settings within the bar {bar:g}")
        return {"label": label, "ratio": float("nan")}
    tk, tm = times[best["kane"]], times[best["mujoco"]]
    per = [m / k for m, k in zip(tm, tk, strict=True)]
    ratio = min(tm) / min(tk)
    res = {
        "label": label,
        "ratio": ratio,
        "lo": min(per),
        "hi": max(per),
        "kane": best["kane"].split("|")[1],
        "mujoco": best["mujoco"].split("|")[1],
        "t_kane": min(tk),
        "t_mujoco": min(tm),
        "err_kane": errors[best["kane"]],
        "err_mujoco": errors[best["mujoco"]],
    }
    print(
        f"{label}: mujoco {res['mujoco']} {min(tm):.4f} s / kane {res['kane']} "
        f"{min(tk):.4f} s = {ratio:.2f}x (per-repeat {min(per):.2f}..{max(per):.2f}, "
        f"{repeat} repeats)"
    )
    return res


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--bar",
        type=float,
        default=1e-3,
        help="accuracy bar: largest joint error [deg or mm] over 50 s",
    )
    args = ap.parse_args()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(
        f"bench_sim: {os.cpu_count()} cores, numba threads {numba.get_num_threads()}, "
        f"load average {load} at start",
        flush=True,
    )

    print("warming up (numba compile is cached after the first run) ...", flush=True)
    for method in ("dop853", "dopri5"):
        opt = IntegratorOptions(method=method)
        simulate(K, B, None, 0.1, options=opt)
        simulate_batch(np.tile(K, (2, 1)), B, None, 0.1, options=opt)
    ref = simulate(K, B, None, HORIZON, sample=SAMPLE, options=REFERENCE)
    ref_joints, ref_peaks = ref.state[:, JOINT_X], ref.peaks
    check = RolloutPeer(K, B, 5e-4, nthread=1)
    mj_peaks, mj_joints = check.run(HORIZON, SAMPLE)
    check.close()
    print(
        f"reference (Kane DOP853 rtol 1e-12) vs MuJoCo RK4 0.5 ms: joint samples differ "
        f"by {joint_error(mj_joints[0], ref_joints):.2e}, peaks by "
        f"{joint_error(mj_peaks[0], ref_peaks):.2e} (deg | mm)"
    )

    print(
        f"\n1. one {HORIZON:g} s simulation of the Section 5.1 case, sampled every "
        f"{SAMPLE * 1e3:g} ms, one thread each"
    )
    ours: dict[str, Callable[[], object]] = {}
    for method, rtols in (("dop853", (1e-6, 3e-7, 1e-7, 1e-8)), ("dopri5", (1e-7, 1e-8))):
        for rtol in rtols:
            opt = IntegratorOptions(method=method, rtol=rtol, atol=rtol * 1e-2)
            ours[f"{method} rtol {rtol:g}"] = lambda opt=opt: simulate(
                K, B, None, HORIZON, sample=SAMPLE, options=opt
            )
    peers: dict[str, Callable[[], object]] = {}
    singles = []
    for dt in (1e-2, 5e-3, 2.5e-3):
        peer = RolloutPeer(K, B, dt, nthread=1)
        singles.append(peer)
        peers[f"rollout RK4 dt {dt * 1e3:g} ms"] = lambda p=peer: p.run(HORIZON, SAMPLE)

    def single_error(out: object) -> float:
        if isinstance(out, tuple):  # MuJoCo: (peaks (1, 4), samples (1, S, 4))
            return max(joint_error(out[1][0], ref_joints), joint_error(out[0][0], ref_peaks))
        return max(
            joint_error(out.state[:, JOINT_X], ref_joints), joint_error(out.peaks, ref_peaks)
        )

    numba.set_num_threads(1)
    single = compare("one simulation", ours, peers, single_error, args.repeat, args.bar, HORIZON)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for p in singles:
        p.close()

    n = args.batch
    rng = np.random.default_rng(0)
    ks = K * rng.uniform(0.6, 1.6, size=(n, 4))
    print(
        f"\n2. batch of {n} stiffness sets (seed 0, K_min-fitness × U(0.6, 1.6)) × "
        f"{HORIZON:g} s, peaks only, both cores"
    )
    ref_b = simulate_batch(ks, B, None, HORIZON, options=REFERENCE).peaks
    ours = {}
    for method, rtols in (("dop853", (3e-6, 2e-6, 1e-6, 1e-7)), ("dopri5", (1e-8,))):
        for rtol in rtols:
            opt = IntegratorOptions(method=method, rtol=rtol, atol=rtol * 1e-2)
            ours[f"{method} rtol {rtol:g}"] = lambda opt=opt: simulate_batch(
                ks, B, None, HORIZON, options=opt
            )
    peers = {}
    batch_peers = []
    for dt in (1e-2, 5e-3, 2.5e-3):
        peer = RolloutPeer(ks, B, dt, nthread=2)
        batch_peers.append(peer)
        peers[f"rollout RK4 dt {dt * 1e3:g} ms"] = lambda p=peer: p.run(HORIZON)

    def batch_error(out: object) -> float:
        peaks = out[0] if isinstance(out, tuple) else out.peaks
        return joint_error(peaks, ref_b)

    batch = compare(f"batch of {n}", ours, peers, batch_error, args.repeat, args.bar, n * HORIZON)
    for p in batch_peers:
        p.close()

    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"\nsummary (load average {load} at the end; ratios > 1: ours faster)")
    for res, goal in ((single, 3.0), (batch, 5.0)):
        r = res["ratio"]
        if not np.isfinite(r):
            print(f"  {res['label']}: no comparison")
            continue
        verdict = "met" if r >= goal else f"NOT met (short by {goal / r:.2f}x)"
        print(
            f"  {res['label']}: {r:.2f}x (spread {res['lo']:.2f}..{res['hi']:.2f}) — kane "
            f"{res['kane']} {res['t_kane']:.4f} s, error {res['err_kane']:.1e}; mujoco "
            f"{res['mujoco']} {res['t_mujoco']:.4f} s, error {res['err_mujoco']:.1e}; goal "
            f"{goal:g}x {verdict}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

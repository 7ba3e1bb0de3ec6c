"""Robustness of a capture setting (issue 9 item 6): 20 seeds of noise and plant spread.

Run: ``source scripts/env.sh && python docs/capture_robustness.py --controller lyapunov
--set lock_strategy=swing [--set NAME=VALUE ...] [--seeds 20] [--spread 0.1]``.

For seed s = 0..N−1 the cases of dock_controller.tuning.cases (Section 5.1 pulse,
Section 6 docking; 17-bit encoders, 1 um slide sensor, about one count rms of noise)
run with ``noise_seed = s`` and the plant's four springs and four MR dampers each
scaled by a factor drawn from U(1 − spread, 1 + spread) with numpy's generator seeded
with s (the same mechanism in both cases of a seed; the controller keeps believing the
nominal Table 6 springs and the nominal damper range). Prints per case the capture
time (rates below 1 deg/s and 1 mm/s and locks engaged, for good) and the held
offsets as median and worst case, and how many runs met the goal.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

import numpy as np

from dock_controller import tuning


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--controller", default="lyapunov", metavar="MODE")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument(
        "--spread",
        type=float,
        default=0.1,
        help="relative spread of every spring and damper (default 0.1)",
    )
    p.add_argument("--processes", type=int, default=None)
    args = p.parse_args(argv)
    from dock_tools.commands.simulate_loop import InputError, controller_settings

    try:
        if args.seeds < 1:
            raise InputError(f"--seeds: must be >= 1, got {args.seeds}")
        if not (math.isfinite(args.spread) and 0 <= args.spread < 1):
            raise InputError(f"--spread: must be in [0, 1), got {args.spread}")
        values, _ = controller_settings(args.controller, args.set)
    except InputError as err:
        print(f"capture_robustness: error: {err}", file=sys.stderr)
        return 2
    jobs = []
    for s in range(args.seeds):
        rng = np.random.default_rng(s)
        k = tuple(float(v) for v in rng.uniform(1 - args.spread, 1 + args.spread, 4))
        c = tuple(float(v) for v in rng.uniform(1 - args.spread, 1 + args.spread, 4))
        for case in tuning.cases(noise_seed=s):
            jobs.append(
                (
                    args.controller,
                    values,
                    replace(case, plant=replace(case.plant, stiffness_scale=k, damper_scale=c)),
                )
            )
    outs = tuning.run_all(jobs, args.processes)
    print(
        f"# capture robustness: --controller {args.controller} "
        f"{' '.join('--set ' + s for s in args.set) or '(defaults)'}; seeds 0..{args.seeds - 1} "
        f"(noise_seed = s, springs and dampers x U(1 -/+ {args.spread:g}) from "
        f"default_rng(s)); encoder noise {tuning.ENCODER_NOISE_STD:g} rad, slide noise "
        f"{tuning.DISPLACEMENT_NOISE_STD:g} m, 17-bit encoders"
    )
    print(
        "| case | captured | goal met | capture median [s] | capture worst [s] | "
        "held gyro median [deg] | worst | held slide median [mm] | worst |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name in dict.fromkeys(o.case for o in outs):
        sel = [o for o in outs if o.case == name]
        goal = tuning.GOAL_TIME[name]
        caps = [o.capture_s if o.captured else math.inf for o in sel]
        gy = [math.degrees(max(abs(v) for v in o.offsets[:3])) for o in sel]
        sl = [abs(o.offsets[3]) * 1e3 for o in sel]
        met = sum(
            1
            for o, t in zip(sel, caps, strict=True)
            if t <= goal
            and np.all(np.abs(o.offsets) <= tuning.OFFSET_GOAL)
            and not o.peaks_over_limited
        )
        n_cap = sum(1 for o in sel if o.captured)
        print(
            f"| {name} | {n_cap}/{len(sel)} | {met}/{len(sel)} | {np.median(caps):.2f} | "
            f"{max(caps):.2f} | {np.median(gy):.3f} | {max(gy):.3f} | {np.median(sl):.4f} | "
            f"{max(sl):.4f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

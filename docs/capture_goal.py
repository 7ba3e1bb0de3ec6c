"""The capture goal table of issue 9: rate vs swing locking, Section 5.1 pulse and docking.

Run: ``source scripts/env.sh && python docs/capture_goal.py [--modes lyapunov ...]
[--seed 0] [--set NAME=VALUE ...]``.

Every row is one run of the in-process closed loop (dock_controller.closed_loop: the
controller core of controller_node, the simulator, the 17-bit encoders and the 1 um
Slide-Z sensor with about one count rms of Gaussian noise, seeded) judged with the
``dock evaluate`` metrics (dock_sim.evaluation). Cases: dock_controller.tuning.cases
(the pulse with Table 6 springs and the MR dampers starting at Damping 1, 4 s; the
Section 6 docking in mode damping1, 3 s). Deterministic: the same seed prints the same
table. Columns:

* captured: every joint rate below 1 deg/s and 1 mm/s and every lock engaged, both
  for good, seconds after the collision (goal: 2 s pulse, 1 s docking);
* held: the largest held offset on the gyros [deg] and on Slide-Z [mm] (goal 2 deg,
  1 mm);
* peak/limit: the largest joint peak over Table 1's limited amplitude (< 1: none past);
* base: peak base angular rate [deg/s];
* jolt: ``jolt_ratio`` as dock evaluate defines it (peak base angular acceleration in
  the 0.3 s after the first lock over the peak in the 0.1 s after the collision) and
  ``jolt_ratio_before_lock`` (the same over the collision's peak before the first lock;
  it differs when the first lock engages inside the 0.1 s, as the swing capture does);
* energy: dissipated by the dampers and the locks [J].
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from dock_common.paper_tables import LIMITED_AMPLITUDE
from dock_controller import tuning
from dock_controller.control_laws import MODES


def _f(x: float | None, fmt: str = ".2f") -> str:
    return "—" if x is None or not math.isfinite(x) else format(x, fmt)


def row(mode: str, strategy: str, o: tuning.Outcome, goal: float) -> str:
    off = np.abs(np.asarray(o.offsets))
    peak = float(np.max(np.asarray(o.peaks) / LIMITED_AMPLITUDE))
    ok = (
        o.captured
        and o.capture_s <= goal
        and np.all(off <= tuning.OFFSET_GOAL)
        and not o.peaks_over_limited
    )
    cap = _f(o.capture_s) if o.captured else "not captured"
    return (
        f"| {o.case} | {mode} | {strategy} | {cap} | {math.degrees(off[:3].max()):.2f} | "
        f"{off[3] * 1e3:.3f} | {peak:.2f} | {math.degrees(o.base_peak_rate):.2f} | "
        f"{_f(o.jolt_ratio)} | {_f(o.jolt_ratio_before_lock)} | {_f(o.energy_j, '.3f')} | "
        f"{'yes' if ok else 'no'} |"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--strategies", nargs="+", default=["rate", "swing"], choices=["rate", "swing"])
    p.add_argument("--seed", type=int, default=0, help="sensor noise seed (default 0)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a controller parameter for every row (dock simulate --help)",
    )
    p.add_argument("--processes", type=int, default=None)
    args = p.parse_args(argv)
    from dock_tools.commands.simulate_loop import InputError, controller_settings

    case_list = tuning.cases(noise_seed=args.seed)
    jobs, labels = [], []
    try:
        for mode in args.modes:
            for strategy in args.strategies:
                values, _ = controller_settings(mode, [f"lock_strategy={strategy}", *args.set])
                for c in case_list:
                    jobs.append((mode, values, c))
                    labels.append((mode, strategy, c))
    except InputError as err:
        print(f"capture_goal: error: {err}", file=sys.stderr)
        return 2
    outs = tuning.run_all(jobs, args.processes)
    print(
        f"# capture goal: seed {args.seed}, encoder noise {tuning.ENCODER_NOISE_STD:g} rad, "
        f"slide noise {tuning.DISPLACEMENT_NOISE_STD:g} m, 17-bit encoders, 1 um slide; "
        f"durations {tuning.DURATION}; settings: defaults"
        + (f" + {' '.join(args.set)}" if args.set else "")
    )
    print(
        "| case | mode | locking | captured [s] | held gyro [deg] | held slide [mm] | "
        "peak/limit | base peak [deg/s] | jolt | jolt before lock | energy [J] | goal |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for c in case_list:
        for (mode, strategy, cc), o in zip(labels, outs, strict=True):
            if cc is c:
                print(row(mode, strategy, o, c.goal_time))
    return 0


if __name__ == "__main__":
    sys.exit(main())

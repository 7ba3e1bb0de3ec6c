"""``dock tune``: the Pareto front of a controller mode's capture settings, offline.

Searches ``dock_controller.tuning.SPACES[--strategy]`` (swing: brake damping scale,
lead time, buffer time; rate: lock-rate threshold scale, hold time, buffer time) with
optuna's NSGA-II sampler (seeded), each setting run through the in-process closed loop
(dock_controller.closed_loop) on the Section 5.1 pulse and the Section 6 docking with
sensor noise and quantisation, the cases of a generation on one process pool kept for
the whole search; prints the budget with its wall and CPU time. Writes
``trials.csv`` (every setting), ``pareto.csv`` (the non-dominated ones, the settings
as ``--set`` arguments a user can pass to ``dock simulate --controller`` or
controller_node) and ``pareto.png``; prints the front.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import resource
import sys
import time
from pathlib import Path
from typing import Any

from dock_tools.commands.options import SEED, add_mechanism, count, fail, mechanism

#: Most settings one ``dock tune`` evaluates (each costs about 0.15 CPU s: a 4 s pulse
#: and a 3 s docking through the fused closed loop; 1000 about 2.5 CPU min).
MAX_TRIALS = 1000
#: The default budget: 200 settings, 25 generations of 8 (the front of the swing
#: search then has about 25 distinct points; 30 CPU s, about 15 s on 2 free cores).
DEFAULT_TRIALS = 200

OBJECTIVE_HELP = (
    "objectives (worst over the cases, minimised): capture = capture time / "
    "goal (2 s pulse, 1 s docking), offset = held offset / goal (2 deg, 1 mm), "
    "base_rate = peak base angular rate [rad/s], jolt = lock jolt over the "
    "collision's peak before the first lock. The printed front gives them in s, "
    "deg and mm, and 'pick' names the setting that meets the goal with the most "
    "margin (1 - the larger of the capture and offset ratios)"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--controller",
        metavar="MODE",
        default="lyapunov",
        help="controller mode (default lyapunov)",
    )
    p.add_argument(
        "--strategy",
        default="swing",
        help="lock_strategy whose settings are searched: swing | rate",
    )
    p.add_argument(
        "--trials",
        type=count(1, MAX_TRIALS),
        default=DEFAULT_TRIALS,
        help=f"settings evaluated (default {DEFAULT_TRIALS}: about 30 CPU s, 15 s on 2 free "
        f"cores; at most {MAX_TRIALS})",
    )
    p.add_argument(
        "--population",
        type=count(2, MAX_TRIALS),
        default=8,
        help="NSGA-II population per generation (default 8)",
    )
    p.add_argument("--seed", type=SEED, default=0, help="sampler seed (default 0)")
    p.add_argument("--noise-seed", type=SEED, default=0, help="sensor noise seed (default 0)")
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=["pulse_6d", "docking"],
        help="cases (default pulse_6d docking): any scenario of the registry "
        "(docs/scenarios.md) by name, or unidirectional:<axis>, wrench_csv:<file>, "
        "docking:<mode>; a pulse takes the pulse's goal time, a docking the docking's",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a fixed controller parameter (dock simulate --help), repeatable",
    )
    p.add_argument(
        "--processes",
        type=count(1, 256),
        default=None,
        help="worker processes (default: one per core)",
    )
    p.add_argument("--output", default="tune_out", help="output directory (default tune_out)")
    add_mechanism(p)
    p.epilog = OBJECTIVE_HELP


def _check(args: argparse.Namespace) -> None:
    from dock_controller import tuning
    from dock_tools.commands.simulate_loop import InputError

    if args.strategy not in tuning.SPACES:
        raise InputError(
            f"--strategy: unknown {args.strategy!r}; expected one of {', '.join(tuning.SPACES)}"
        )
    for sc in args.scenarios:
        if (problem := tuning.check_scenario(sc)) is not None:
            raise InputError(f"--scenarios: {sc!r}: {problem}")
    for item in args.set:
        name = item.split("=", 1)[0].strip()
        if name == "lock_strategy":
            raise InputError("--set: give lock_strategy with --strategy")
        if name == "mechanism_file":
            raise InputError("--set: give mechanism_file with --mechanism")


def set_args(x: dict[str, float], strategy: str, base: dict[str, Any]) -> str:
    """The ``--set`` arguments of a searched point (what it changes in ``base``)."""
    from dock_controller import tuning

    v = tuning.settings_of(base, strategy, x)
    out = [f"lock_strategy={strategy}"]
    for k in sorted(v):
        if k != "lock_strategy" and v[k] != base.get(k):
            val = v[k]
            text = (
                "[" + ",".join(f"{e:.6g}" for e in val) + "]"
                if isinstance(val, list)
                else f"{val:.6g}"
            )
            out.append(f"{k}={text}")
    return " ".join(out)


def write_csv(
    path: Path,
    trials: list[Any],
    dims: list[str],
    case_names: list[str],
    strategy: str,
    base: dict[str, Any],
) -> None:
    from dock_controller import tuning

    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            [
                "trial",
                *dims,
                *tuning.OBJECTIVES,
                *[f"{c}_capture_s" for c in case_names],
                *[f"{c}_held_gyro_deg" for c in case_names],
                *[f"{c}_held_slide_mm" for c in case_names],
                "set",
            ]
        )
        for t in trials:
            caps = ["" if o.capture_s is None else f"{o.capture_s:.3f}" for o in t.outcomes]
            gy = [f"{math.degrees(max(abs(v) for v in o.offsets[:3])):.4f}" for o in t.outcomes]
            sl = [f"{abs(o.offsets[3]) * 1e3:.4f}" for o in t.outcomes]
            w.writerow(
                [
                    t.number,
                    *[f"{t.x[d]:.6g}" for d in dims],
                    *[f"{v:.6g}" for v in t.values],
                    *caps,
                    *gy,
                    *sl,
                    set_args(t.x, strategy, base),
                ]
            )


def plot(path: Path, trials: list[Any], title: str) -> None:
    from dock_tools.figures.common import pyplot

    plt = pyplot()
    front = [t for t in trials if t.front]
    rest = [t for t in trials if not t.front]
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.4), dpi=80)
    panels = [
        (0, 1, "capture time / goal", "held offset / goal"),
        (2, 3, "peak base rate [rad/s]", "jolt / collision before lock"),
    ]
    for ax, (i, j, xl, yl) in zip(axes, panels, strict=True):
        ax.scatter(
            [t.values[i] for t in rest],
            [t.values[j] for t in rest],
            s=12,
            c="0.75",
            label="dominated",
        )
        sc = ax.scatter(
            [t.values[i] for t in front],
            [t.values[j] for t in front],
            s=28,
            c=[t.values[0] for t in front],
            cmap="viridis",
            label="Pareto front",
        )
        for t in front:
            ax.annotate(
                str(t.number),
                (t.values[i], t.values[j]),
                fontsize=7,
                xytext=(3, 3),
                textcoords="offset points",
            )
        if i == 0:
            ax.axvline(1.0, color="r", lw=0.8, ls="--")
            ax.axhline(1.0, color="r", lw=0.8, ls="--")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=axes[1], label="capture / goal")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    from dock_controller import tuning
    from dock_sim.description import MechanismError
    from dock_tools.commands.simulate_loop import InputError, controller_settings

    try:
        mech = mechanism(args)
    except MechanismError as err:
        return fail("tune", f"--mechanism: {err}")
    try:
        _check(args)
        base, _ = controller_settings(args.controller, args.set, mech)
        case_list = tuning.cases(
            noise_seed=args.noise_seed, scenarios=args.scenarios, mechanism=mech
        )
        out = Path(args.output)
        out.mkdir(parents=True, exist_ok=True)

        def progress(done: int, total: int) -> None:
            print(f"dock tune: {done}/{total} settings", file=sys.stderr, flush=True)

        wall, cpu = time.monotonic(), _cpu_seconds()
        trials = tuning.search(
            args.controller,
            base,
            args.strategy,
            args.trials,
            args.population,
            args.seed,
            case_list,
            args.processes,
            progress,
        )
    except (InputError, ValueError, OSError) as err:
        return fail("tune", str(err))
    wall, cpu = time.monotonic() - wall, _cpu_seconds() - cpu
    dims = [d.name for d in tuning.SPACES[args.strategy]]
    names = [c.name for c in case_list]
    write_csv(out / "trials.csv", trials, dims, names, args.strategy, base)
    unique: dict[tuple[float, ...], Any] = {}  # a repeated point: its first trial
    for t in trials:
        if t.front:
            unique.setdefault(tuple(t.x.values()), t)
    front = sorted(unique.values(), key=lambda t: t.values)
    write_csv(out / "pareto.csv", front, dims, names, args.strategy, base)
    title = (
        f"dock tune --controller {args.controller} --strategy {args.strategy} "
        f"--trials {args.trials} --population {args.population} --seed {args.seed} "
        f"--noise-seed {args.noise_seed}"
        + (f" --mechanism {args.mechanism}" if args.mechanism is not None else "")
    )
    plot(out / "pareto.png", trials, title)
    print(
        f"# {title}: {len(front)} distinct settings of {len(trials)} trials on the Pareto "
        "front (trial 0: the starting setting)"
    )
    for line in front_table(front, dims, names):
        print(line)
    generations = -(-args.trials // args.population)
    print(
        f"budget: {args.trials} trials ({generations} generation{'s' * (generations != 1)} "
        f"of {args.population}) x "
        f"{len(names)} cases in {wall:.1f} s wall, {cpu:.1f} CPU s (this process and its "
        f"workers; load average {os.getloadavg()[0]:.2f})"
    )
    best, met = pick(front)
    if best is not None:
        what = "meets the goal with the most margin" if met else "comes closest to the goal"
        print(
            f"pick: trial {best.number} {what} ({goal_margin(best):+.0%} of the goal to "
            f"spare; goal: capture within {_goal_text(names)}, held offsets within 2 deg "
            f"and 1 mm){'' if met else '; no setting meets the goal'}"
        )
        print(
            f"  dock simulate --controller {args.controller} "
            + (f"--mechanism {args.mechanism} " if args.mechanism is not None else "")
            + " ".join(f"--set {item}" for item in set_args(best.x, args.strategy, base).split())
        )
    print(f"wrote {out / 'pareto.csv'}, {out / 'trials.csv'}, {out / 'pareto.png'}")
    return 0


def _cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its finished children (the
    search's worker pool, waited for when the search ends)."""
    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _goal_text(case_names: list[str]) -> str:
    from dock_controller import tuning

    return ", ".join(f"{tuning.GOAL_TIME[c]:g} s ({c})" for c in case_names)


def goal_margin(trial: Any) -> float:
    """How much of the goal a setting leaves unused: 1 − the larger of its capture and
    offset objectives (each a ratio to its goal; > 0: the goal is met)."""
    return 1.0 - max(trial.values[0], trial.values[1])


def pick(front: list[Any]) -> tuple[Any | None, bool]:
    """(the setting of ``front`` that meets the goal with the most margin, True), or the
    one closest to it and False when none meets it; (None, False) for an empty front."""
    if not front:
        return None, False
    best = max(front, key=lambda t: (goal_margin(t), -t.number))
    return best, goal_margin(best) > 0.0


def front_table(front: list[Any], dims: list[str], case_names: list[str]) -> list[str]:
    """The front as a Markdown table in seconds, degrees and millimetres: per case the
    capture time and held offsets, then the peak base rate and the lock jolt."""
    cols = (
        ["trial", *dims]
        + [f"{c} capture [s]" for c in case_names]
        + [f"{c} held gyro [deg]" for c in case_names]
        + [f"{c} held slide [mm]" for c in case_names]
        + ["base rate [deg/s]", "jolt", "goal margin"]
    )
    lines = ["| " + " | ".join(cols) + " |", "|" + "---:|" * len(cols)]
    for t in front:
        caps = ["–" if o.capture_s is None else f"{o.capture_s:.3f}" for o in t.outcomes]
        gyro = [f"{math.degrees(max(abs(v) for v in o.offsets[:3])):.2f}" for o in t.outcomes]
        slide = [f"{abs(o.offsets[3]) * 1e3:.3f}" for o in t.outcomes]
        rate = math.degrees(max(o.base_peak_rate for o in t.outcomes))
        cells = (
            [str(t.number), *(f"{t.x[d]:.4g}" for d in dims)]
            + caps
            + gyro
            + slide
            + [f"{rate:.3g}", f"{t.values[3]:.3g}", f"{goal_margin(t):+.0%}"]
        )
        lines.append("| " + " | ".join(cells) + " |")
    return lines

"""Up-front checks of ``dock simulate``'s arguments: refused before any work is done.

Limits (also in ``dock simulate --help`` and the README):

* ``--duration`` in (0, MAX_DURATION] (1 h of simulated time);
* ``--sample`` > 0 and at most MAX_SAMPLES (1e6) output samples (duration / sample);
* ``--output``: its folder exists and it is not itself a folder;
* ``--method rk4``: ``--dt`` at most the fastest joint time scale / RK4_DT_REFUSE_FRACTION
  (the natural period 2π·sqrt(I/K) or the damping time I/B of :mod:`dock_sim.limits`;
  beyond it the fixed step cannot follow the motion: ω·dt > 2 and RK4 blows up or lies);
  above / RK4_DT_WARN_FRACTION (20 steps per period) a warning; in docking runs at most
  DOCKING_MAX_STEP (1 ms, the contact's maximum step);
* loads: :func:`dock_sim.limits.check_load` (forces and torques within 10 kN, 10 kN·m,
  pulses from 10 µs to 1 h); springs and dampers: :func:`dock_sim.limits.check_joints`;
* options that a scenario does not use are refused (``--force``/``--torque``/``--pulse``
  with docking, ``--mode`` without it, ...: commands.scenario_options, from the registry).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import warnings
from collections.abc import Iterator, Sequence

import numpy as np

from dock_sim.limits import check_joints, check_load, fastest_time_scale

MAX_DURATION = 3600.0
MAX_SAMPLES = 1_000_000
RK4_DT_REFUSE_FRACTION = math.pi
RK4_DT_WARN_FRACTION = 20.0
DOCKING_MAX_STEP = 1e-3

#: argparse's own pattern plus exponents, so that ``--torque -1e12 0 0`` reads numbers.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$")


def allow_negative_numbers(parser: argparse.ArgumentParser) -> None:
    """Let ``parser`` take '-1e12' as a value, not as an option (argparse knows no
    exponents in its negative-number test; no public switch exists)."""
    parser._negative_number_matcher = NEGATIVE_NUMBER  # type: ignore[attr-defined]


def _output_problem(path: str) -> str | None:
    if os.path.isdir(path):
        return f"--output: {path} is a folder; give a file name like {path}/run.csv"
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        return f"--output: folder {folder} does not exist"
    if not os.access(folder, os.W_OK):
        return f"--output: folder {folder} is not writable"
    return None


def check_run(
    args: argparse.Namespace,
    stiffness: Sequence[float] | None,
    damping: Sequence[float] | None,
    duration: float,
) -> tuple[str | None, list[str]]:
    """(the first reason to refuse the run or None, warnings) for ``dock simulate``.

    ``stiffness``/``damping`` are the SI values the run will use (None: the scenario's
    defaults, not checked here).
    """
    notes: list[str] = []
    docking = args.scenario == "docking"
    if not (math.isfinite(duration) and 0.0 < duration <= MAX_DURATION):
        return f"--duration: must be in (0, {MAX_DURATION:g}] s, got {duration:g}", notes
    if not (math.isfinite(args.sample) and args.sample > 0.0):
        return f"--sample: must be > 0 s, got {args.sample:g}", notes
    if duration / args.sample > MAX_SAMPLES:
        return (
            f"--sample: {args.sample:g} s over {duration:g} s is "
            f"{duration / args.sample:.3g} samples, above the limit {MAX_SAMPLES:g}; "
            f"use --sample {duration / MAX_SAMPLES:.3g} or more"
        ), notes
    if args.output and (problem := _output_problem(args.output)):
        return problem, notes
    # the scenario options (--axis, --force, --mode, ...) are checked against the
    # scenario registry by commands.scenario_options before this
    for name, values, other in (
        ("stiffness", stiffness, {"damping": damping}),
        ("damping", damping, {"stiffness": stiffness}),
    ):
        if values is not None:
            given = {k: v for k, v in other.items() if v is not None}
            if problem := check_joints(name, values, **given):
                return f"--{problem}", notes
    if args.method == "rk4":
        if not (math.isfinite(args.dt) and args.dt > 0.0):
            return f"--dt: must be > 0 s, got {args.dt:g}", notes
        if docking and args.dt > DOCKING_MAX_STEP:
            return (
                f"--dt: {args.dt:g} s is above the docking contact's maximum step "
                f"{DOCKING_MAX_STEP:g} s"
            ), notes
        if stiffness is not None and damping is not None:
            fastest = fastest_time_scale(stiffness, damping)
            if args.dt > fastest / RK4_DT_REFUSE_FRACTION:
                return (
                    f"--dt: {args.dt:g} s is too long for the fastest joint time scale "
                    f"{fastest:.3g} s (rk4 needs dt <= {fastest / RK4_DT_REFUSE_FRACTION:.3g}"
                    f" s; use --method dopri5 or a smaller --dt)"
                ), notes
            if args.dt > fastest / RK4_DT_WARN_FRACTION:
                notes.append(
                    f"--dt {args.dt:g} s is fewer than {RK4_DT_WARN_FRACTION:g} steps per "
                    f"fastest joint time scale ({fastest:.3g} s): expect rk4 errors"
                )
    return None, notes


def check_pulse(force: Sequence[float], torque: Sequence[float], pulse: float) -> str | None:
    """The load limits as a ``dock simulate`` message (option names)."""
    problem = check_load(force, torque, pulse)
    if problem is None:
        return None
    return "--" + problem.replace("duration:", "pulse:", 1)


@contextlib.contextmanager
def quiet_numpy() -> Iterator[None]:
    """No numpy RuntimeWarning (overflow, invalid value) on stderr: a failed integration
    is reported by the run's status and message instead."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield

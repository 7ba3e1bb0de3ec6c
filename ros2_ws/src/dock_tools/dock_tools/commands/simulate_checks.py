"""Up-front checks of ``dock simulate``'s arguments: refused before any work is done.

Limits (also in ``dock simulate --help`` and docs/limits.md):

* ``--duration`` and ``--sample``: :func:`dock_sim.limits.check_run_length` (10 µs to 1 h
  of simulated time, the sample interval at most the duration and at most 1e6 samples);
* every number finite (the option types of :mod:`dock_tools.commands.options`);
* ``--output`` and ``--animate``: the folder exists (none is created) and the path is
  not itself a folder;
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

from dock_common.paper_tables import TABLE2, MechanismParameters
from dock_sim.limits import (
    MAX_FORCE,
    MAX_RUN_DURATION,
    MAX_RUN_SAMPLES,
    MAX_TORQUE,
    check_joints,
    check_load,
    check_run_length,
    fastest_time_scale,
)

MAX_DURATION = MAX_RUN_DURATION
MAX_SAMPLES = MAX_RUN_SAMPLES
RK4_DT_REFUSE_FRACTION = math.pi
RK4_DT_WARN_FRACTION = 20.0
DOCKING_MAX_STEP = 1e-3

#: argparse's own pattern plus exponents, so that ``--torque -1e12 0 0`` reads numbers.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$")


def allow_negative_numbers(parser: argparse.ArgumentParser) -> None:
    """Let ``parser`` take '-1e12' as a value, not as an option (argparse knows no
    exponents in its negative-number test; no public switch exists)."""
    parser._negative_number_matcher = NEGATIVE_NUMBER  # type: ignore[attr-defined]


def output_problem(path: str, flag: str = "--output", example: str = "run.csv") -> str | None:
    """Why ``path`` cannot be written by option ``flag``: it is a folder, or its folder
    does not exist (none is created) or is not writable; None if it can."""
    if os.path.isdir(path):
        return f"{flag}: {path} is a folder; give a file name like {path}/{example}"
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        return f"{flag}: folder {folder} does not exist"
    if not os.access(folder, os.W_OK):
        return f"{flag}: folder {folder} is not writable"
    return None


def check_run(
    args: argparse.Namespace,
    stiffness: Sequence[float] | None,
    damping: Sequence[float] | None,
    duration: float,
    *,
    mechanism: MechanismParameters = TABLE2,
) -> tuple[str | None, list[str]]:
    """(the first reason to refuse the run or None, warnings) for ``dock simulate``.

    ``stiffness``/``damping`` are the SI values the run will use (None: the scenario's
    defaults, not checked here); ``mechanism`` the Table 2 body they act on.
    """
    notes: list[str] = []
    docking = args.scenario == "docking"
    if problem := check_run_length(duration, args.sample, ("--duration", "--sample")):
        return problem, notes
    if args.output and (problem := output_problem(args.output)):
        return problem, notes
    animate = getattr(args, "animate", None)
    if animate and (problem := output_problem(animate, "--animate", "run.gif")):
        return problem, notes
    # the scenario options (--axis, --force, --mode, ...) are checked against the
    # scenario registry by commands.scenario_options before this
    for name, values, other in (
        ("stiffness", stiffness, {"damping": damping}),
        ("damping", damping, {"stiffness": stiffness}),
    ):
        if values is not None:
            given = {k: v for k, v in other.items() if v is not None}
            if problem := check_joints(name, values, mechanism=mechanism, **given):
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
            fastest = fastest_time_scale(stiffness, damping, mechanism)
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


def check_pulse(
    force: Sequence[float],
    torque: Sequence[float],
    pulse: float,
    magnitude: float | None = None,
) -> str | None:
    """The load limits as a ``dock simulate`` message (option names). ``magnitude``: the
    load is ``--magnitude`` along one axis, so a bad force or torque is that option's."""
    problem = check_load(force, torque, pulse)
    if problem is None:
        return None
    problem = problem.replace("duration:", "pulse:", 1)
    if magnitude is not None and problem.startswith(("force:", "torque:")):
        field = problem.split(":", 1)[0]
        limit, unit = (MAX_FORCE, "N") if field == "force" else (MAX_TORQUE, "N*m")
        return (
            f"--magnitude: must be finite and within +-{limit:g} {unit} (a {field} "
            f"along --axis), got {magnitude:g}"
        )
    return "--" + problem


@contextlib.contextmanager
def quiet_numpy() -> Iterator[None]:
    """No numpy RuntimeWarning (overflow, invalid value) on stderr: a failed integration
    is reported by the run's status and message instead."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield

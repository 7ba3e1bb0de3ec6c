"""The scenario options of ``dock simulate`` (open and closed loop): the registry's set.

``--scenario`` offers every registered scenario (dock_sim.scenarios); the load options
map onto the registry's request fields (``--pulse`` is the pulse ``duration``). An option
the chosen scenario does not use is refused naming the option (exit 2), never dropped.
"""

from __future__ import annotations

import argparse

from dock_sim.scenarios import (
    SCENARIOS,
    ScenarioError,
    ScenarioRequest,
    ScenarioSpec,
    get,
    make,
    unused,
)

#: request field -> the ``dock simulate`` option that sets it
OPTION = {
    "axis": "--axis",
    "magnitude": "--magnitude",
    "force": "--force",
    "torque": "--torque",
    "duration": "--pulse",
    "start": "--start",
    "mode": "--mode",
    "file": "--file",
}


def scenario_help() -> str:
    """One line per registered scenario, for ``--scenario``'s help."""
    return "; ".join(f"{name}: {get(name).summary}" for name in SCENARIOS)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--start`` and ``--file`` (the other load options are dock simulate's own)."""
    p.add_argument(
        "--start",
        type=float,
        default=None,
        metavar="S",
        help="delay of the load after t = 0 [s] (pulses and wrench_csv; default 0)",
    )
    p.add_argument(
        "--file",
        metavar="FILE.csv",
        default=None,
        help="wrench_csv: the wrench series (header t,Fx,Fy,Fz,Mx,My,Mz; SI units)",
    )


def scenario_name(args: argparse.Namespace) -> str:
    """The scenario asked for: ``--scenario``, else "custom" when --force or --torque
    is given (the pulse of any force and torque), else "pulse_6d"."""
    if args.scenario is not None:
        if args.scenario == "pulse_6d" and (args.force is not None or args.torque is not None):
            return "custom"  # dock simulate has always read --force with pulse_6d so
        return args.scenario
    if args.force is not None or args.torque is not None:
        return "custom"
    return "pulse_6d"


def spec_from_args(args: argparse.Namespace) -> ScenarioSpec:
    """The spec of the scenario options.

    Raises:
        ScenarioError: the text starts with the option (``--axis: not used by ...``).
    """
    name = scenario_name(args)
    axis = args.axis
    if name == "unidirectional" and axis is None:
        axis = "fx"  # dock simulate's default axis (Section 5.2's first case)
    request = ScenarioRequest(
        axis=axis,
        magnitude=args.magnitude,
        force=None if args.force is None else tuple(args.force),
        torque=None if args.torque is None else tuple(args.torque),
        duration=args.pulse,
        start=args.start,
        mode=args.mode,
        file=args.file,
    )
    extra = unused(name, request)
    if extra:
        uses = [OPTION[f] for f in get(name).uses if f in OPTION]
        raise ScenarioError(
            f"{OPTION[extra[0]]}: not used by scenario {name!r} "
            f"({'it uses ' + ', '.join(uses) if uses else 'it takes no load option'})"
        )
    try:
        return make(name, request)
    except ScenarioError as err:
        text = str(err)
        field, sep, rest = text.partition(":")
        if sep and field in OPTION:
            text = f"{OPTION[field]}:{rest}"
        raise ScenarioError(text) from None

"""``dock simulate --controller MODE``: the closed loop offline (dock_controller.closed_loop).

The controller core of controller_node runs in process against the simulator and
the sensor models (quantised, noisy when asked, seeded), one command per sensor
period as in a lock-step node run. Prints one JSON line with the ``dock evaluate``
metrics (SI; ``paper_units`` for deg, mm). ``--set NAME=VALUE`` takes
controller_node's parameters (listed with units by ``dock simulate --help``).
"""

from __future__ import annotations

import argparse
import difflib
import json
import textwrap
from dataclasses import replace
from typing import Any

import yaml

from dock_tools.commands.options import SEED, Number, count, fail


def _specs() -> tuple[Any, ...]:
    from dock_controller.controller_settings import PARAMETERS

    return PARAMETERS


def _modes() -> tuple[str, ...]:
    """The registered control modes (dock_controller.laws)."""
    from dock_controller.control_laws import MODES

    return MODES


#: Parameters of controller_node that a host sets, not a user of the offline loop
#: (the mode is --controller).
HOST_ONLY = ("rate", "step_mode", "mode")


def parameter_help() -> str:
    """The epilog of ``dock simulate --help``: every control parameter, units, default."""
    lines = [
        "controller parameters for --set NAME=VALUE (SI units; vectors in the order "
        "Gyro-X, Gyro-Y, Gyro-Z, Slide-Z, e.g. --set hold_time=0.2 --set "
        "lock_rate_threshold=[0.05,0.05,0.05,0.01]):"
    ]
    for p in _specs():
        if p.name in HOST_ONLY:
            continue
        default = (
            p.default
            if not isinstance(p.default, list)
            else ("[" + ", ".join(f"{v:.4g}" for v in p.default) + "]")
        )
        lines.append(f"  {p.name} (default {default})")
        lines.extend(
            textwrap.wrap(p.description, 88, initial_indent="      ", subsequent_indent="      ")
        )
    return "\n".join(lines)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The closed-loop options of ``dock simulate`` (called from commands.simulate)."""
    g = p.add_argument_group("closed loop (--controller)")
    g.add_argument(
        "--controller",
        metavar="MODE",
        default=None,
        help="run the closed loop offline with this controller mode: "
        f"{', '.join(_modes())} (every --scenario; docking: "
        "the dampers start at --mode damping1 or damping2; default duration 10 s)",
    )
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a controller parameter (see the list below), repeatable",
    )
    g.add_argument(
        "--noise-seed",
        type=SEED,
        default=0,
        metavar="SEED",
        help="seed of the sensor noise generators (default 0)",
    )
    g.add_argument(
        "--encoder-noise-std",
        type=Number(0.0),
        default=0.0,
        metavar="RAD",
        help="encoder noise before quantisation [rad] (default 0)",
    )
    g.add_argument(
        "--displacement-noise-std",
        type=Number(0.0),
        default=0.0,
        metavar="M",
        help="Slide-Z sensor noise before quantisation [m] (default 0)",
    )
    g.add_argument(
        "--encoder-counts-per-revolution",
        type=count(1),
        default=None,
        metavar="N",
        help="gyro encoder resolution [counts/rev] (default 2^17)",
    )
    g.add_argument(
        "--sensor-rate",
        type=Number(0.0, 1e6, low_open=True, unit="Hz"),
        default=100.0,
        metavar="HZ",
        help="sensor and control rate [Hz] (default 100)",
    )
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = parameter_help()


class InputError(ValueError):
    """Bad command-line input; the text names the field."""


def _value(spec: Any, text: str) -> Any:
    """The typed value of ``--set NAME=TEXT`` for a parameter of the given spec."""
    name, default = spec.name, spec.default
    text = text.strip()
    try:
        if isinstance(default, bool):
            v = yaml.safe_load(text)
            if not isinstance(v, bool):
                raise InputError(f"{name}: must be true or false, got {text!r}")
            return v
        if isinstance(default, list):
            items = [x for x in text.strip("[]").replace(",", " ").split() if x]
            return [float(x) for x in items]
        if isinstance(default, float):
            return float(text)
        if isinstance(default, int):
            return int(text)
        return text
    except ValueError as err:
        if isinstance(err, InputError):
            raise
        raise InputError(f"{name}: not a number in {text!r}") from None


def controller_settings(
    mode: str, items: list[str], mechanism: Any = None
) -> tuple[dict[str, Any], list[str]]:
    """Every controller setting (defaults + ``--set``), validated; (values, the items).

    ``mechanism``: the dock_sim.description.Mechanism controlled (None: the paper's):
    its file is the settings' ``mechanism_file`` and it gives the defaults of
    controller_settings.MECHANISM_DEFAULTS, as controller_node's start-up does."""
    from dock_controller.control_laws import MODES
    from dock_controller.controller_settings import PARAMETERS, mechanism_defaults

    if mode not in MODES:
        raise InputError(f"--controller: unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    values = {p.name: p.default for p in _specs()}
    if mechanism is not None and mechanism.source:
        values.update(mechanism_defaults(mechanism), mechanism_file=mechanism.source)
    changed: dict[str, Any] = {"mode": mode}
    for item in items:
        if "=" not in item:
            raise InputError(f"--set: needs NAME=VALUE, got {item!r}")
        name, text = item.split("=", 1)
        name = name.strip()
        spec = PARAMETERS.by_name.get(name)
        if name == "mode":
            raise InputError("--set: give the mode with --controller")
        if name == "mechanism_file":
            raise InputError("--set: give mechanism_file with --mechanism")
        if spec is None or name in HOST_ONLY:
            close = difflib.get_close_matches(name, list(PARAMETERS.by_name), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise InputError(
                f"--set: unknown controller parameter {name!r}{hint}; see dock simulate --help"
            )
        changed[name] = _value(spec, text)
    problem = PARAMETERS.validate(changed, PARAMETERS.settings(values))
    if problem is not None:
        raise InputError(problem)
    values.update(changed)
    return values, items


#: dock simulate's open-loop options and their defaults: refused with --controller
#: when set (the closed loop's plant is sim_node's: Table 6 springs, MR dampers).
OPEN_LOOP_ONLY = {
    "stiffness": None,
    "stiffness_set": None,
    "damping": None,
    "damping_set": "table3",
    "paper_units": False,
    "sample": 0.01,
    "animate": None,
    "method": "dopri5",
    "atol": 1e-10,
    "dt": 1e-3,
}
#: the closed loop's options and their defaults: refused without --controller.
CLOSED_LOOP_ONLY = {
    "set": [],
    "noise_seed": 0,
    "encoder_noise_std": 0.0,
    "displacement_noise_std": 0.0,
    "encoder_counts_per_revolution": None,
    "sensor_rate": 100.0,
}


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def unused_option(args: argparse.Namespace) -> str | None:
    """Why an option of ``dock simulate`` is not used by the path chosen (open loop or
    ``--controller``), naming it; None when every option given is used."""
    closed = args.controller is not None
    for name, default in (OPEN_LOOP_ONLY if closed else CLOSED_LOOP_ONLY).items():
        if getattr(args, name, default) != default:
            path = "the closed loop (--controller)" if closed else "the open loop (no --controller)"
            return f"{_option(name)}: not used by {path}"
    return None


def main(args: argparse.Namespace, spec: Any, mechanism: Any = None) -> int:
    """The closed loop offline for ``spec`` (a dock_sim.scenarios.ScenarioSpec built
    from the scenario options by commands.scenario_options) on ``mechanism`` (a
    dock_sim.description.Mechanism, ``--mechanism``; None: the paper's), plant and
    controller alike."""
    from dock_controller import closed_loop
    from dock_sim.limits import check_run_length
    from dock_tools.commands.simulate_checks import output_problem

    try:
        if (problem := unused_option(args)) is not None:
            raise InputError(problem)
        given = [item.split("=", 1)[0].strip() for item in args.set]
        defaults = [] if "sensor_period" in given else [f"sensor_period={1 / args.sensor_rate}"]
        values, _ = controller_settings(args.controller, defaults + args.set, mechanism)
        items = list(args.set)
        duration = 10.0 if args.duration is None else args.duration
        if problem := check_run_length(duration, duration, ("--duration", "--sample")):
            raise InputError(problem)
        if getattr(args, "animate", None):
            raise InputError("--animate: not used with --controller (offline docking runs only)")
        if args.output and (problem := output_problem(args.output)):
            raise InputError(problem)
        if spec.docking:
            if args.mode == "rigid":
                raise InputError(
                    "--mode: rigid holds every joint with ideal locks; the closed loop "
                    "commands the MR dampers (damping1 or damping2)"
                )
            spec = replace(spec, mode=args.mode or "damping1")  # the dampers' start
        plant_kw: dict[str, Any] = {
            "scenario": spec,
            "sensor_rate": args.sensor_rate,
            "encoder_noise_std": args.encoder_noise_std,
            "displacement_noise_std": args.displacement_noise_std,
            "noise_seed": args.noise_seed,
            "rtol": args.rtol,
            "refine_dt": 1e-6 if spec.docking else 0.0,
        }
        if mechanism is not None:
            plant_kw["mechanism"] = mechanism
        if args.encoder_counts_per_revolution is not None:
            plant_kw["encoder_counts_per_revolution"] = args.encoder_counts_per_revolution
        try:
            plant = closed_loop.PlantSettings(**plant_kw)
            result = closed_loop.run(args.controller, values, duration, plant)
        except ValueError as err:
            raise InputError(str(err)) from None
    except InputError as err:
        return fail("simulate", str(err))
    summary = closed_loop.evaluate(result, duration)
    summary.update(
        mode=args.controller,
        scenario=spec.name,
        parameters=items,
        noise_seed=args.noise_seed,
        encoder_noise_std=args.encoder_noise_std,
        displacement_noise_std=args.displacement_noise_std,
    )
    if mechanism is not None and mechanism.source:
        summary["mechanism"] = mechanism.source
    if args.output:
        _write_csv(args.output, result)
        summary["output"] = args.output
    print(json.dumps(summary, default=str))
    return 0 if result.status == "ok" else 1


def _write_csv(path: str, result: Any) -> None:
    import numpy as np

    from dock_sim import layout as L

    s = result.state
    header = [
        "t",
        "x4",
        "x5",
        "x6",
        "x10",
        "y4",
        "y5",
        "y6",
        "y10",
        "c_x",
        "c_y",
        "c_z",
        "c_s",
        "lock_x",
        "lock_y",
        "lock_z",
        "lock_s",
    ]
    data = np.column_stack(
        [result.t, s[:, L.JOINT_X], s[:, L.JOINT_Y], result.damping, result.lock.astype(int)]
    )
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")

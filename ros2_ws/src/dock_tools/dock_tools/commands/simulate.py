"""``dock simulate``: one collision scenario integrated offline, no ROS graph.

Defaults are the paper's Section 5.1 case: Table 6 stiffness, Table 3 damping,
F = M = [100, 100, 100] (N, N·m, inertial frame) for 0.01 s, 50 s. Prints a JSON
summary (peaks of |x4|, |x5|, |x6| [rad] and |x10| [m] with their times, plus the
same peaks in the paper's units) and optionally writes the sampled trajectory as
CSV with columns t, x1..x10, y1..y10 (SI, radians).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from dock_common import paper_tables as P
from dock_common.units import (
    damping_from_paper,
    displacement_to_paper,
    stiffness_from_paper,
)
from dock_sim.limits import MAX_PULSE_DURATION, MAX_RUN_DURATION
from dock_sim.loads import AXES
from dock_sim.scenarios import SCENARIOS, ScenarioError
from dock_sim.simulation import IntegratorOptions, simulate
from dock_tools.commands import scenario_options
from dock_tools.commands.options import (
    DAMPING,
    FORCE,
    REAL,
    STIFFNESS,
    TORQUE,
    Number,
    add_mechanism,
    add_seconds,
    add_target,
    add_vector,
    count,
    fail,
    mechanism,
    seconds,
    target,
)
from dock_tools.commands.scenario_options import scenario_help
from dock_tools.commands.simulate_checks import (
    allow_negative_numbers,
    check_run,
    quiet_numpy,
)

STIFFNESS_SETS = {
    "table6": P.STIFFNESS_TABLE6,
    "min_fitness": P.STIFFNESS_MIN_FITNESS,
    "max_fitness": P.STIFFNESS_MAX_FITNESS,
}
DAMPING_SETS = {"table3": P.DAMPING_TABLE3, "damping1": P.DAMPING_1, "damping2": P.DAMPING_2}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``dock simulate``, in the order of its help: the scenario, the
    plant, the pulse and its timing, the output, the integrator, a campaign case, the
    closed loop (dock_tools.commands.simulate_loop)."""
    _scenario_arguments(p)
    _plant_arguments(p)
    _timing_arguments(p)
    _output_arguments(p)
    _integrator_arguments(p)
    p.add_argument(
        "--campaign",
        metavar="DIR",
        help="re-run one case of a dock campaign "
        "folder (with --case; every other option comes from its config.yaml)",
    )
    p.add_argument("--case", type=count(0), metavar="ID", help="case id for --campaign")
    from dock_tools.commands import simulate_loop

    simulate_loop.add_arguments(p)  # --controller MODE: the closed loop offline


def _scenario_arguments(p: argparse.ArgumentParser) -> None:
    """--scenario, --mode, --axis, --magnitude."""
    p.add_argument(
        "--scenario",
        default=None,
        choices=SCENARIOS,
        help="the scenario registry (docs/scenarios.md; default pulse_6d, or custom when "
        f"--force/--torque is given): {scenario_help()}",
    )
    allow_negative_numbers(p)  # --torque -1e12 0 0 is three numbers
    p.add_argument(
        "--mode",
        choices=["rigid", "damping1", "damping2"],
        default=None,
        help="docking: rigid (every joint locked), damping1 or damping2 (Table 9; "
        "default damping2)",
    )
    p.add_argument(
        "--axis",
        choices=sorted(AXES),
        default=None,
        help="unidirectional pulse axis (Section 5.2, Fig. 15; default fx)",
    )
    p.add_argument(
        "--magnitude",
        type=REAL,
        default=None,
        help="pulse_6d or unidirectional pulse magnitude [N or N·m] (default 100)",
    )


def _plant_arguments(p: argparse.ArgumentParser) -> None:
    """--mechanism, --target, the springs and dampers, --paper-units, the pulse's load."""
    add_mechanism(p)
    add_target(p)
    add_vector(
        p,
        "--stiffness",
        STIFFNESS,
        "joint stiffness [N·m/rad ×3, N/m] (default: the mechanism's springs, Table 6)",
    )
    p.add_argument(
        "--stiffness-set",
        choices=sorted(STIFFNESS_SETS),
        default=None,
        help="named stiffness set when --stiffness is not given (default table6)",
    )
    add_vector(p, "--damping", DAMPING, "joint damping [N·m·s/rad ×3, N·s/m] (default: Table 3)")
    p.add_argument(
        "--damping-set",
        choices=sorted(DAMPING_SETS),
        default="table3",
        help="named damping set when --damping is not given",
    )
    p.add_argument(
        "--paper-units",
        action="store_true",
        help="read --stiffness in N·mm/deg, N/mm and --damping in N·mm·s/deg, N·s/mm",
    )
    add_vector(
        p,
        "--force",
        FORCE,
        "pulse force at the tip [N], inertial (default 100 each; within +-1e4 N)",
    )
    add_vector(
        p,
        "--torque",
        TORQUE,
        "pulse torque on segment 5 [N·m] (default 100 each; within +-1e4 N·m)",
    )


def _timing_arguments(p: argparse.ArgumentParser) -> None:
    """--pulse, --start, --file, --duration, --sample."""
    add_seconds(
        p,
        "--pulse",
        None,
        "pulse duration [s] (default 0.01; 1e-5 to 3600)",
        high=MAX_PULSE_DURATION,
    )
    scenario_options.add_arguments(p)  # --start, --file
    add_seconds(
        p,
        "--duration",
        None,
        "simulated time [s] (default 50; docking: 10 as in Section 6; 1e-5 to 3600)",
        high=MAX_RUN_DURATION,
    )
    add_seconds(
        p,
        "--sample",
        0.01,
        "output sample interval [s] (default 0.01; at most --duration and 1e6 samples)",
    )


def _output_arguments(p: argparse.ArgumentParser) -> None:
    """--output, --animate."""
    p.add_argument(
        "--output",
        metavar="FILE.csv",
        help="write t,x1..x10,y1..y10 (SI) here (its folder must exist)",
    )
    p.add_argument(
        "--animate",
        metavar="FILE.gif",
        help="docking: write the 3-D motion here (.gif, or .mp4 where ffmpeg is "
        "installed) and FILE_film_strip.png beside it",
    )


def _integrator_arguments(p: argparse.ArgumentParser) -> None:
    """--method, --rtol, --atol, --dt."""
    p.add_argument(
        "--method",
        choices=["dop853", "dopri5", "rk4"],
        default="dopri5",
        help="dop853 | dopri5: adaptive with error control; rk4: fixed step --dt",
    )
    tolerance = Number(0.0, 1.0, low_open=True)
    p.add_argument("--rtol", type=tolerance, default=1e-8, help="dopri5 relative tolerance")
    p.add_argument("--atol", type=tolerance, default=1e-10, help="dopri5 absolute tolerance")
    p.add_argument(
        "--dt",
        type=seconds(),
        default=1e-3,
        help="rk4 step [s]; refused above the fastest joint time scale / pi "
        "(natural period or damping time), warned above / 20; docking: at "
        "most 1e-3",
    )


def _mechanism_and_target(args: argparse.Namespace) -> tuple[Any, Any]:
    """The mechanism and docking target of ``--mechanism`` and ``--target``; ValueError
    with the line to print for a file the model refuses or an option not used."""
    from dock_sim.description import MechanismError

    try:
        mech = mechanism(args)
    except MechanismError as err:
        raise ValueError(f"--mechanism: {err}") from None
    try:
        scenario = target(args)
    except MechanismError as err:
        raise ValueError(f"--target: {err}") from None
    if scenario is not None and (args.scenario != "docking" or args.controller is not None):
        raise ValueError("--target: only used by --scenario docking (without --controller)")
    if args.mechanism is not None and args.campaign is not None:
        raise ValueError("--mechanism: not used with --campaign (its config.yaml names the run)")
    return mech, scenario


def _springs(args: argparse.Namespace) -> np.ndarray | None:
    """--stiffness (SI, or the paper's units) or --stiffness-set; None: not given."""
    if args.stiffness is not None:
        k = np.array(args.stiffness)
        return stiffness_from_paper(k) if args.paper_units else k
    if args.stiffness_set is not None:
        return STIFFNESS_SETS[args.stiffness_set]
    return None


def _dampers(args: argparse.Namespace) -> np.ndarray | None:
    """--damping (SI, or the paper's units); None: not given."""
    if args.damping is None:
        return None
    b = np.array(args.damping)
    return damping_from_paper(b) if args.paper_units else b


def main(args: argparse.Namespace) -> int:
    """``dock simulate``: a campaign case again, the closed loop (--controller), the
    docking (Section 6) or a pulse's open loop (:func:`_pulse`)."""
    try:
        mech, scenario = _mechanism_and_target(args)
    except ValueError as err:
        return fail("simulate", str(err))
    if args.campaign is not None or args.case is not None:
        from dock_tools.campaign.rerun import simulate_case

        return simulate_case(args.campaign, args.case, args.output)
    try:  # the registry's scenario; an option it does not use is refused
        spec = scenario_options.spec_from_args(args)
    except ScenarioError as err:
        return fail("simulate", str(err))
    from dock_tools.commands import simulate_loop

    if args.controller is not None:
        return simulate_loop.main(args, spec, mech)
    if (problem := simulate_loop.unused_option(args)) is not None:
        return fail("simulate", problem)
    if spec.docking:
        return _docking(args, mech, scenario)
    if args.animate:
        return fail("simulate", "--animate needs --scenario docking")
    return _pulse(args, mech, spec)


def _pulse(args: argparse.Namespace, mech: Any, spec: Any) -> int:
    """The open loop of a pulse scenario (dock_sim.simulation.simulate): its summary as
    JSON, the samples to --output."""
    k = _springs(args)
    k = mech.stiffness if k is None else k
    b = _dampers(args)
    b = DAMPING_SETS[args.damping_set] if b is None else b
    duration = P.HORIZON_SECTION_51 if args.duration is None else args.duration
    refused, warnings = check_run(args, k, b, duration, mechanism=mech.body)
    if refused:
        return fail("simulate", refused)
    for warning in warnings:
        print(f"dock simulate: warning: {warning}", file=sys.stderr)
    try:
        load = spec.schedule(0.0)
        options = IntegratorOptions(method=args.method, rtol=args.rtol, atol=args.atol, dt=args.dt)
        if np.any(k <= 0):
            raise ValueError("stiffness must be positive")
        with quiet_numpy():  # a failed integration is reported in status and message
            traj = simulate(
                k, b, load, duration, sample=args.sample, options=options, mechanism=mech.body
            )
    except ValueError as exc:
        return fail("simulate", str(exc))
    with quiet_numpy():
        summary = traj.summary()
    summary["scenario"] = spec.name
    summary["stiffness"] = k.tolist()
    summary["damping"] = b.tolist()
    summary["peaks_paper_units"] = dict(
        zip(
            ("x4_deg", "x5_deg", "x6_deg", "x10_mm"),
            displacement_to_paper(traj.peaks).round(4).tolist(),
            strict=True,
        )
    )
    summary["exceeds_limited_amplitude"] = bool(np.any(traj.peaks > mech.limited_amplitude))
    if args.mechanism is not None:
        summary["mechanism"] = mech.source
    if args.output:
        traj.to_csv(args.output)
        summary["output"] = args.output
    print(json.dumps(summary))
    return 0 if traj.ok else 1


def _docking(args: argparse.Namespace, mech: Any, scenario: Any) -> int:
    """Section 6: the free target against the docking plate (dock_sim.docking_experiment)."""
    from dock_sim.docking_experiment import simulate_docking

    k = _springs(args)
    b = _dampers(args)  # None: the mode's on the mechanism (docking_experiment.mode_settings)
    if args.animate and not args.animate.lower().endswith((".gif", ".mp4")):
        return fail(
            "simulate", f"--animate {args.animate}: the animation must be a .gif or .mp4 file"
        )
    duration = 10.0 if args.duration is None else args.duration
    refused, warnings = check_run(args, k, b, duration, mechanism=mech.body)
    if refused:
        return fail("simulate", refused)
    for warning in warnings:
        print(f"dock simulate: warning: {warning}", file=sys.stderr)
    try:
        options = IntegratorOptions(method=args.method, rtol=args.rtol, atol=args.atol, dt=args.dt)
        with quiet_numpy():  # a failed integration is reported in status and message
            run = simulate_docking(
                args.mode or "damping2",
                duration,
                stiffness=k,
                damping=b,
                options=options,
                sample=args.sample,
                mechanism=mech,
                scenario=scenario,
            )
    except ValueError as exc:
        return fail("simulate", str(exc))
    summary = run.summary()
    if args.animate:
        from dock_tools.animation import AnimationError, animate_docking_run

        try:
            summary["animation"] = [str(p) for p in animate_docking_run(run, args.animate)]
        except AnimationError as exc:
            return fail("simulate", str(exc))
    summary["stiffness"] = run.stiffness.tolist()
    summary["damping"] = run.damping.tolist()
    if args.output:
        _write_docking_csv(args.output, run)
        summary["output"] = args.output
        summary["output_columns"] = (
            "SI; contact force and torque act on the plate (tip of "
            "segment 5), torque about the tip, inertial frame"
        )
    print(json.dumps(summary))
    return 0 if run.status == 0 else 1


def _write_docking_csv(path: str, run: Any) -> None:
    """The docking run's samples as CSV: t, x1..x10, y1..y10, the target's position and
    velocity, the contact force and torque on the plate (SI, inertial frame)."""
    from dock_sim.attitude import euler_xyz

    angles, _ = euler_xyz(run.state[:, 0:4])
    header = (
        ["t"]
        + [f"x{i}" for i in range(1, 11)]
        + [f"y{i}" for i in range(1, 11)]
        + [
            "target_x",
            "target_y",
            "target_z",
            "target_vx",
            "target_vy",
            "target_vz",
            "contact_fx",
            "contact_fy",
            "contact_fz",
            "contact_mx",
            "contact_my",
            "contact_mz",
        ]
    )
    data = np.column_stack(
        [
            run.t,
            angles,
            run.state[:, 4:11],
            run.state[:, 11:21],
            run.state[:, 23:26],
            run.state[:, 30:33],
            -run.force,
            run.torque,
        ]
    )
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt="%.10g")

"""``dock report BAG``: PNG plots and a summary (Markdown, JSON) of a recorded run.

Joint displacements in deg / mm against Table 1 (Figs. 11 to 14, 16, 21), the base
velocity in the inertial frame (Fig. 20), the contact wrench when there is one
(Fig. 19) and the MR dampers and clutch/brake locks; the summary gives the peaks
against Table 1, settling times and the contact duration. Written to
``<BAG>/report/`` unless ``--output`` says otherwise. The work is done by
:func:`dock_tools.report.make_report`; every file besides the summaries comes from one entry
of :data:`dock_tools.report.OUTPUTS` (add an output there).
"""

from __future__ import annotations

import argparse
import sys

from dock_tools.commands.options import Number, count, fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from dock_tools.animation import DEFAULT_MAX_FRAMES
    from dock_tools.report import CONTACT_THRESHOLD, SETTLING_FRACTION, SETTLING_HOLD_S

    parser.add_argument("bag", metavar="BAG", help="bag folder (or a single .mcap file)")
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        help="folder for the figures and summaries (default: BAG/report)",
    )
    parser.add_argument(
        "--joints-from",
        choices=("auto", "joint_states", "sensors"),
        default="auto",
        help="joint displacements from /joint_states or from the encoder and "
        "Slide-Z displacement sensors (default auto: joint_states if "
        "recorded)",
    )
    parser.add_argument(
        "--time-origin",
        choices=("scenario", "start"),
        default="scenario",
        help="t = 0 at the first collision scenario's load start (default; the "
        "first sample if there is none) or at the first sample",
    )
    parser.add_argument(
        "--settling-fraction",
        type=Number(0.0, 1.0, low_open=True),
        default=SETTLING_FRACTION,
        metavar="F",
        help="settling band as a fraction of the peak (default 0.02 = 2 %%)",
    )
    parser.add_argument(
        "--settling-hold",
        type=Number(0.0, unit="s"),
        default=SETTLING_HOLD_S,
        metavar="S",
        help="a joint still leaving the band within S seconds of the end of "
        "the record is reported as not settled (default 1)",
    )
    parser.add_argument(
        "--contact-threshold",
        type=Number(0.0),
        default=CONTACT_THRESHOLD,
        metavar="W",
        help="largest |force| [N] or |torque| [N·m] component counted as no contact "
        "(default 1e-9; >= 0)",
    )
    parser.add_argument(
        "--no-animation",
        action="store_true",
        help="skip animation.gif (the slowest output; the film strip is still drawn)",
    )
    parser.add_argument(
        "--max-frames",
        type=count(2, 10_000),
        default=None,
        metavar="N",
        help=f"at most N frames in animation.gif (default {DEFAULT_MAX_FRAMES}: a longer "
        "run is sampled more sparsely, 15 frames/s at most; about 0.1 s per frame)",
    )


def main(args: argparse.Namespace) -> int:
    from dock_bag import BagError
    from dock_tools.report import FigureOptions, ReportError, make_report

    if args.settling_fraction >= 1.0:
        return fail("report", "--settling-fraction must be in (0, 1)")
    if args.no_animation and args.max_frames is not None:
        return fail("report", "--max-frames: not used with --no-animation")
    from dock_tools.animation import DEFAULT_MAX_FRAMES

    try:
        files = make_report(
            args.bag,
            args.output,
            joints_from=args.joints_from,
            time_origin=args.time_origin,
            fraction=args.settling_fraction,
            hold=max(0.0, args.settling_hold),
            threshold=args.contact_threshold,
            figure_options=FigureOptions(
                animation=not args.no_animation,
                max_frames=args.max_frames or DEFAULT_MAX_FRAMES,
            ),
        )
    except (BagError, ReportError) as exc:
        return fail("report", str(exc))
    for warning in files.summary["warnings"]:
        print(f"dock report: warning: {warning}", file=sys.stderr)
    for path in files.paths:
        print(path)
    spent = sorted(files.seconds.items(), key=lambda kv: -kv[1])
    print(
        f"dock report: {sum(files.seconds.values()):.1f} s ("
        + ", ".join(f"{name} {sec:.1f} s" for name, sec in spent if sec >= 0.05)
        + ")",
        file=sys.stderr,
    )
    return 0

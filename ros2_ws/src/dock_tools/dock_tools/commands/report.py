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

from dock_tools.commands.options import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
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
        type=float,
        default=SETTLING_FRACTION,
        metavar="F",
        help="settling band as a fraction of the peak (default 0.02 = 2 %%)",
    )
    parser.add_argument(
        "--settling-hold",
        type=float,
        default=SETTLING_HOLD_S,
        metavar="S",
        help="a joint still leaving the band within S seconds of the end of "
        "the record is reported as not settled (default 1)",
    )
    parser.add_argument(
        "--contact-threshold",
        type=float,
        default=CONTACT_THRESHOLD,
        metavar="W",
        help="largest |force| [N] or |torque| [N·m] component counted as no contact (default 1e-9)",
    )


def main(args: argparse.Namespace) -> int:
    from dock_tools.bag import BagError
    from dock_tools.report import ReportError, make_report

    if not 0.0 < args.settling_fraction < 1.0:
        return fail("report", "--settling-fraction must be in (0, 1)")
    try:
        files = make_report(
            args.bag,
            args.output,
            joints_from=args.joints_from,
            time_origin=args.time_origin,
            fraction=args.settling_fraction,
            hold=max(0.0, args.settling_hold),
            threshold=args.contact_threshold,
        )
    except (BagError, ReportError) as exc:
        return fail("report", str(exc))
    for warning in files.summary["warnings"]:
        print(f"dock report: warning: {warning}", file=sys.stderr)
    for path in files.paths:
        print(path)
    return 0

"""Names and paper units of what a report shows (joints, axes, dampers, locks).

SI inside (docs/design.md); the paper's units (deg, mm, N·mm·s/deg, N·s/mm) only on figures and
in summaries, converted with :mod:`dock_common.units`.
"""

from __future__ import annotations

from dock_common.units import DEG, MM
from dock_sim.signals import LOCK_NAMES  # noqa: F401  (said once, in dock_sim.signals)

JOINT_LABELS = {"gyro_x": "Gyro-X", "gyro_y": "Gyro-Y", "gyro_z": "Gyro-Z", "slide_z": "Slide-Z"}
JOINT_SYMBOLS = {"gyro_x": "x4", "gyro_y": "x5", "gyro_z": "x6", "slide_z": "x10"}
#: SI → paper unit factor and unit name of each joint's displacement.
JOINT_PAPER_UNIT = {
    "gyro_x": (1 / DEG, "deg"),
    "gyro_y": (1 / DEG, "deg"),
    "gyro_z": (1 / DEG, "deg"),
    "slide_z": (1 / MM, "mm"),
}
DAMPING_UNITS = ("N·mm·s/deg", "N·mm·s/deg", "N·mm·s/deg", "N·s/mm")
EFFORT_UNITS = ("N·m", "N·m", "N·m", "N")
AXES = ("X", "Y", "Z")
WRENCH_LABELS = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")

"""The non-paper mechanism files that the MuJoCo comparisons read (test inputs, one place).

A 500 kg base with the inertia of the same box at that mass (Table 2's x 2.5), segment 5's
inertia doubled, the Slide-Z joint 50 mm further out and the gyro point 40 mm off the
base's Z axis (docs/mechanism.md). :func:`non_paper_file` writes it as a URDF; dock_sim
reads it with dock_sim.description, MuJoCo (tests/reference/mujoco_dock.py) compiles the
same text with its own URDF reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from dock_common import paper_tables as P
from dock_sim.description import PAPER, Mechanism
from dock_sim.urdf import robot_description


def non_paper_body(r: ArrayLike | None = None) -> P.MechanismParameters:
    """The 500 kg body; ``r`` (5 x 3 centroids [m]) defaults to Table 2's."""
    return P.MechanismParameters(
        mass=np.array([500.0, 1.9, 1.7, 1.7, 8.0]),
        inertia=np.array(
            [
                [137.5, 137.5, 125.0],
                [0.03, 0.005, 0.03],
                [0.015, 0.01, 0.005],
                [0.02, 0.02, 0.004],
                [1.0, 1.0, 0.5],
            ]
        ),
        d=np.array([[0.04, 0.0, 6.71], [0, 0, 0], [0, 0, 0], [0.0, 0.0, 0.26], [0, 0, 0.22]]),
        r=P.TABLE2.r if r is None else np.asarray(r, dtype=float),
    )


def non_paper_file(path: Path, body: P.MechanismParameters | None = None) -> Path:
    """Write ``body`` (default :func:`non_paper_body`) with the paper's springs to ``path``."""
    body = non_paper_body() if body is None else body
    path.write_text(robot_description(Mechanism(body=body, stiffness=PAPER.stiffness)))
    return path

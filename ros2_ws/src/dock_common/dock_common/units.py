"""Unit conversions between the paper's units and SI (the only place they are defined).

The paper (Tables 1 to 9) states stiffness in N·mm/deg and N/mm, damping in
N·mm·s/deg and N·s/mm, angles in deg and displacements in mm. Everything inside
the suite (code, topics, services) is SI with radians (REP 103); these helpers
are used only at the documented edges: reports, plots and CLI options.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: 1 N·mm/deg expressed in N·m/rad (= 1e-3 · 180/π ≈ 0.0572958).
N_MM_PER_DEG: float = 1e-3 * 180.0 / math.pi
#: 1 N·mm·s/deg expressed in N·m·s/rad (same factor as the stiffness).
N_MM_S_PER_DEG: float = N_MM_PER_DEG
#: 1 N/mm expressed in N/m.
N_PER_MM: float = 1e3
#: 1 N·s/mm expressed in N·s/m.
N_S_PER_MM: float = 1e3
#: 1 deg in rad.
DEG: float = math.pi / 180.0
#: 1 mm in m.
MM: float = 1e-3
#: 1 kg·mm² in kg·m².
KG_MM2: float = 1e-6

#: Joint order used throughout the suite: Gyro-X, Gyro-Y, Gyro-Z, Slide-Z.
JOINT_NAMES: tuple[str, str, str, str] = ("gyro_x", "gyro_y", "gyro_z", "slide_z")
#: The same order in the paper's names, for descriptions and refusals.
JOINT_ORDER = "Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"

#: Factor from SI to paper units for a joint displacement vector (deg ×3, mm).
_DISPLACEMENT_TO_PAPER = np.array([1 / DEG, 1 / DEG, 1 / DEG, 1 / MM])
#: Factor from paper units to SI for the joint stiffness vector (N·mm/deg ×3, N/mm).
_STIFFNESS_FROM_PAPER = np.array([N_MM_PER_DEG, N_MM_PER_DEG, N_MM_PER_DEG, N_PER_MM])
#: Factor from paper units to SI for the joint damping vector (N·mm·s/deg ×3, N·s/mm).
_DAMPING_FROM_PAPER = np.array([N_MM_S_PER_DEG, N_MM_S_PER_DEG, N_MM_S_PER_DEG, N_S_PER_MM])


def stiffness_from_paper(k: ArrayLike) -> NDArray[np.float64]:
    """[N·mm/deg ×3, N/mm] (..., 4) → [N·m/rad ×3, N/m]."""
    return np.asarray(k, dtype=float) * _STIFFNESS_FROM_PAPER


def stiffness_to_paper(k: ArrayLike) -> NDArray[np.float64]:
    """[N·m/rad ×3, N/m] (..., 4) → [N·mm/deg ×3, N/mm]."""
    return np.asarray(k, dtype=float) / _STIFFNESS_FROM_PAPER


def damping_from_paper(b: ArrayLike) -> NDArray[np.float64]:
    """[N·mm·s/deg ×3, N·s/mm] (..., 4) → [N·m·s/rad ×3, N·s/m]."""
    return np.asarray(b, dtype=float) * _DAMPING_FROM_PAPER


def damping_to_paper(b: ArrayLike) -> NDArray[np.float64]:
    """[N·m·s/rad ×3, N·s/m] (..., 4) → [N·mm·s/deg ×3, N·s/mm]."""
    return np.asarray(b, dtype=float) / _DAMPING_FROM_PAPER


def displacement_to_paper(x: ArrayLike) -> NDArray[np.float64]:
    """Joint displacements [rad ×3, m] (..., 4) → [deg ×3, mm]."""
    return np.asarray(x, dtype=float) * _DISPLACEMENT_TO_PAPER


def displacement_from_paper(x: ArrayLike) -> NDArray[np.float64]:
    """Joint displacements [deg ×3, mm] (..., 4) → [rad ×3, m]."""
    return np.asarray(x, dtype=float) / _DISPLACEMENT_TO_PAPER

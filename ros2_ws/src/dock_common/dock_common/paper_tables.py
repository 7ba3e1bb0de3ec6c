"""The paper's parameter tables, converted to SI once (the suite's single source of defaults).

Every default a node, CLI or test uses comes from here: Table 2 (segment masses,
inertias and geometry), Table 1 (limited and control amplitudes), Table 3 /
Table 9 (damping), Table 4 / Table 6 (stiffness) and the Section 5.1 load.
Joint vectors are ordered Gyro-X, Gyro-Y, Gyro-Z, Slide-Z and are in
[N·m/rad ×3, N/m] (stiffness), [N·m·s/rad ×3, N·s/m] (damping), [rad ×3, m]
(amplitudes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.units import (
    DEG,
    KG_MM2,
    MM,
    damping_from_paper,
    displacement_from_paper,
    stiffness_from_paper,
)

N_SEGMENTS = 5
"""Segments k = 1..5: base (with gyro frame 1), gyro frame 2, gyro frame 3,
sliding frame 1, sliding frame 2 (docs/design.md, paper Section 3)."""


def _z(values: list[float]) -> NDArray[np.float64]:
    """Vectors along each segment's local +Z axis, shape (5, 3)."""
    out = np.zeros((len(values), 3))
    out[:, 2] = values
    return out


@dataclass(frozen=True)
class MechanismParameters:
    """Rigid-body parameters of the five segments (paper Table 2), SI.

    Attributes:
        mass: (5,) segment masses m_k [kg].
        inertia: (5, 3) principal inertias about each centroid, in frame k [kg·m²].
        d: (5, 3) position of the distal joint in frame k [m] (d_k of eq. 9).
        r: (5, 3) centroid position in frame k [m] (r_k of eq. 9).
    """

    mass: NDArray[np.float64] = field(default_factory=lambda: np.array([200.0, 1.9, 1.7, 1.7, 8.0]))
    inertia: NDArray[np.float64] = field(
        default_factory=lambda: np.array(
            [
                [55.0, 55.0, 50.0],
                [0.03, 0.005, 0.03],
                [0.015, 0.01, 0.005],
                [0.02, 0.02, 0.004],
                [0.5, 0.5, 0.25],
            ]
        )
    )
    d: NDArray[np.float64] = field(default_factory=lambda: _z([6.71, 0.0, 0.0, 0.21, 0.22]))
    r: NDArray[np.float64] = field(default_factory=lambda: _z([1.51, 0.0, 0.0, 0.21, 0.13]))

    def __post_init__(self) -> None:
        shapes = {"mass": (5,), "inertia": (5, 3), "d": (5, 3), "r": (5, 3)}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite")
            object.__setattr__(self, name, value)
        if np.any(self.mass <= 0):
            raise ValueError("mass must be positive for every segment")
        if np.any(self.inertia <= 0):
            raise ValueError("inertia must be positive for every segment and axis")
        if np.any(self.d[1:3] != 0.0):
            raise ValueError("d_2 and d_3 must be zero: the three gyro joints share one point")

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())


TABLE2 = MechanismParameters()
"""Table 2: model parameters of the space-capture mechanism."""

LIMITED_AMPLITUDE: NDArray[np.float64] = displacement_from_paper([70.0, 30.0, 90.0, 25.0])
"""Table 1: limited amplitude |x_l|_L, l = 4, 5, 6, 10 [rad ×3, m]."""

CONTROL_AMPLITUDE: NDArray[np.float64] = displacement_from_paper([50.0, 20.0, 70.0, 17.0])
"""Table 1: control amplitude |x_l|_C, l = 4, 5, 6, 10 [rad ×3, m]."""


def amplitude_marks(peaks: ArrayLike) -> list[str]:
    """Table 1 marks of (4,) joint peaks [rad ×3, m]: "!!" past the limited amplitude,
    "!" past the control amplitude, "" within it (the marks of every peak table)."""
    p = np.abs(np.asarray(peaks, dtype=float).reshape(4))
    return [
        "!!" if v > lim else "!" if v > ctl else ""
        for v, ctl, lim in zip(p, CONTROL_AMPLITUDE, LIMITED_AMPLITUDE, strict=True)
    ]


DAMPING_TABLE3: NDArray[np.float64] = damping_from_paper([0.2, 0.2, 0.2, 0.00001])
"""Table 3: initial damping (also Table 6 and Table 9 "Damping 1")."""

DAMPING_1: NDArray[np.float64] = DAMPING_TABLE3
"""Table 9, Damping 1 (identical to Table 3)."""

DAMPING_2: NDArray[np.float64] = damping_from_paper([17.5, 17.5, 17.5, 0.01])
"""Table 9, Damping 2 (gyro unit read as N·mm·s/deg, see docs/design.md misprints)."""

STIFFNESS_MIN_FITNESS: NDArray[np.float64] = stiffness_from_paper([29.4, 193.0, 42.7, 0.850])
"""Table 4, stiffness at the minimum fitness of the 100 runs."""

STIFFNESS_MAX_FITNESS: NDArray[np.float64] = stiffness_from_paper([43.4, 137.0, 84.3, 0.945])
"""Table 4, stiffness at the maximum fitness of the 100 runs."""

STIFFNESS_TABLE6: NDArray[np.float64] = stiffness_from_paper([30.0, 193.0, 43.0, 0.85])
"""Table 6 (the paper's chosen optimum, Section 5.1 and Conclusion 3)."""

PEAKS_TABLE5: dict[str, NDArray[np.float64]] = {
    "min_fitness": displacement_from_paper([50.5, 29.5, 78.9, 21.4]),
    "max_fitness": displacement_from_paper([41.0, 26.2, 54.1, 16.2]),
}
"""Table 5: the paper's vibration peaks within 50 s [rad ×3, m]."""

PULSE_FORCE: NDArray[np.float64] = np.array([100.0, 100.0, 100.0])
"""Section 5.1: instantaneous force at the tip, inertial frame [N]."""

PULSE_TORQUE: NDArray[np.float64] = np.array([100.0, 100.0, 100.0])
"""Section 5.1: instantaneous torque on segment 5, inertial frame [N·m]."""

PULSE_DURATION: float = 0.01
"""Section 5.1 / 5.2: collision time [s]."""

HORIZON_SECTION_51: float = 50.0
"""Section 5.1: simulated horizon of the peak search [s]."""

HORIZON_SECTION_52: float = 10.0
"""Section 5.2: simulation time of the unidirectional collisions [s]."""

UNIDIRECTIONAL_MAGNITUDE: float = 100.0
"""Section 5.2: 100 N or 100 N·m single-axis pulses."""

# Table 7: space target (Section 6), SI.
TARGET_MASS: float = 2.0
TARGET_INERTIA: NDArray[np.float64] = np.full(3, 50_000.0 * KG_MM2)
TARGET_SPEED: NDArray[np.float64] = np.full(3, 500.0 * MM)
TARGET_ANGULAR_SPEED: NDArray[np.float64] = np.full(3, 30.0 * DEG)
TARGET_OFFSET: NDArray[np.float64] = np.full(3, 200.0 * MM)

# MR dampers and locks (the suite's device defaults; the paper gives none beyond Table 9).
MR_DAMPING_OFF: NDArray[np.float64] = DAMPING_1
"""Off-state (zero-current) coefficients of the four MR dampers = Table 9 Damping 1."""

MR_DAMPING_MAX: NDArray[np.float64] = np.array([10.0, 10.0, 10.0, 200.0])
"""Saturated (maximum-current) coefficients [N·m·s/rad ×3, N·s/m]: about 10× Damping 2
on the gyro joints and 20× on Slide-Z, above critical damping of every joint with
Table 6 springs (about 3.2, 8.1, 1.6 N·m·s/rad and 165 N·s/m)."""

MR_TIME_CONSTANT: float = 0.015
"""First-order response time of coil current and fluid [s] (published MR dampers: 10-20 ms)."""

MR_CURRENT_MAX: float = 1.0
"""Coil current at which the coefficient saturates [A]."""

LOCK_HOLDING: NDArray[np.float64] = np.array([5.0, 5.0, 5.0, 100.0])
"""Rated holding torque of the three electromagnetic clutches [N·m] and holding force of
the brake slide [N]."""

LOCK_KINETIC_RATIO: float = 0.8
"""Slipping torque/force as a fraction of the holding value."""

LOCK_ENGAGE_TIME: float = 0.03
"""Time from the engage command to full holding capacity [s] (electromagnet build-up)."""

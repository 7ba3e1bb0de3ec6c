"""The Lyapunov (maximum-decrease) law: Leitmann 1994, J. Intell. Mater. Syst. Struct.
5(6):841-846; for MR dampers as in Jansen & Dyke 2000, J. Eng. Mech. 126(8):795-803.

Per linearised joint, V = zᵀPz with P from :func:`weights` (``lyapunov_zeta``, the
linearised model's springs and inertias): c = c_max while qd·(p12·q + p22·qd) > 0,
else c_min (dock_controller.control_laws.lyapunov).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from dock_common.params import scalar
from dock_controller import controller_kernel as K
from dock_controller.laws.registry import ControlLaw, LawParameter, register

if TYPE_CHECKING:
    from dock_controller.control_laws import LawParameters

Vec = NDArray[np.float64]

LYAPUNOV_ZETA = LawParameter(
    "lyapunov_zeta",
    3.0,
    "Nominal damping ratio of the linearised joint model that sets the Lyapunov "
    "matrix P (dimensionless).",
    scalar(0.0, 1000.0, strict_lo=True),
)


def weights(zeta: float, stiffness: ArrayLike, inertia: ArrayLike) -> tuple[Vec, Vec]:
    """(p12, p22) of P solving AᵀP + PA = -Q for each linearised joint (4,) each.

    A = [[0, 1], [-ω², -2ζω]] (joint with nominal damping ratio ζ, ω = sqrt(K/I)),
    Q = diag(ω², 1) (the joint's energy per unit inertia, doubled): p12 = 1/2,
    p22 = 1/(2ζω), p11 = ω²·p22 + 2ζω·p12.
    """
    if not (math.isfinite(zeta) and zeta > 0.0):
        raise ValueError(f"zeta must be positive and finite, got {zeta}")
    omega = np.sqrt(np.asarray(stiffness, dtype=float) / np.asarray(inertia, dtype=float))
    return np.full(4, 0.5), 1.0 / (2.0 * zeta * omega)


@njit(K.LAW_SIGNATURE, cache=True)
def kernel(par, q, qd, carrier, out):
    """c = c_max while qd·(p12·q + p22·qd) > 0, else c_min."""
    for j in range(4):
        s = qd[j] * (par[K.V_P12 + j] * q[j] + par[K.V_P22 + j] * qd[j])
        out[j] = par[K.V_C_MAX + j] if s > 0.0 else par[K.V_C_OFF + j]


def pack(par: np.ndarray, mode: str, p: LawParameters) -> None:
    """V_P12, V_P22: the weights of ``lyapunov_zeta`` and the linearised model."""
    p12, p22 = weights(p.lyapunov_zeta, p.stiffness, p.inertia)
    par[K.V_P12 : K.V_P12 + 4] = p12
    par[K.V_P22 : K.V_P22 + 4] = p22


register(ControlLaw("lyapunov", "Leitmann 1994", kernel, pack, parameters=(LYAPUNOV_ZETA,)))

"""Groundhook (Valášek, Novák, Šika & Vaculín 1997, Veh. Syst. Dyn. 27(5-6):289-303).

The ideal groundhook damper of gain ``c_g`` (``groundhook_gain``, (4,)) acts between
the parent body (the spacecraft base side) and the ground: torque ``-c_g·r`` on the
parent, r = carrier rate. The MR damper puts ``+c·qd`` on the parent, so
c = -c_g·r/qd if r·qd < 0, else c_min (dock_controller.control_laws.groundhook).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from dock_common.params import vector
from dock_common.units import JOINT_ORDER
from dock_controller import controller_kernel as K
from dock_controller.laws.registry import ControlLaw, LawParameter, register

if TYPE_CHECKING:
    from dock_controller.control_laws import LawParameters

GROUNDHOOK_GAIN = LawParameter(
    "groundhook_gain",
    None,
    f"Groundhook gain c_g, order {JOINT_ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: 25 x "
    "critical (the base turns back at about 4 % of the Gyro-X/Y rates).",
    vector(4, lo=0.0, labels=JOINT_ORDER),
    critical_multiple=25.0,
)


@njit(K.LAW_SIGNATURE, cache=True)
def kernel(par, q, qd, carrier, out):
    """c = -c_g·r/qd while r·qd < 0, else 0 (clipped to c_min by the caller)."""
    for j in range(4):
        r = carrier[j]
        ratio = r / qd[j] if qd[j] != 0.0 else 0.0
        out[j] = -par[K.V_GROUNDHOOK + j] * ratio if r * qd[j] < 0.0 else 0.0


def pack(par: np.ndarray, mode: str, p: LawParameters) -> None:
    """V_GROUNDHOOK: ``groundhook_gain``."""
    par[K.V_GROUNDHOOK : K.V_GROUNDHOOK + 4] = p.groundhook_gain


register(
    ControlLaw(
        "groundhook", "Valasek 1997", kernel, pack, base_rate=True, parameters=(GROUNDHOOK_GAIN,)
    )
)

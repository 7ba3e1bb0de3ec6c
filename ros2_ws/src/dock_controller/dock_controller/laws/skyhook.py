"""Skyhook (Karnopp, Crosby & Harwood 1974, J. Eng. Ind. 96(2):619-626).

The ideal skyhook damper of gain ``c_sky`` (``skyhook_gain``, (4,)) acts between the
child body and the inertial "sky": torque ``-c_sky·v`` on the child, v = carrier + qd
its absolute rate along the axis. The MR damper can produce it when v·qd > 0:

* ``skyhook`` (continuous, clipped): c = c_sky·v/qd if v·qd > 0, else c_min;
* ``skyhook_on_off``: c = c_max if v·qd > 0, else c_min.

See dock_controller.control_laws.skyhook for its behaviour on this mechanism.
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

SKYHOOK_GAIN = LawParameter(
    "skyhook_gain",
    None,
    f"Skyhook gain c_sky, order {JOINT_ORDER}: [N*m*s/rad] x3, [N*s/m]. Default: critical damping.",
    vector(4, lo=0.0, labels=JOINT_ORDER),
    critical_multiple=1.0,
)


@njit(K.LAW_SIGNATURE, cache=True)
def continuous(par, q, qd, carrier, out):
    """c = c_sky·v/qd while v·qd > 0, else 0 (clipped to c_min by the caller)."""
    for j in range(4):
        v = carrier[j] + qd[j]
        ratio = v / qd[j] if qd[j] != 0.0 else 0.0
        out[j] = par[K.V_SKYHOOK + j] * ratio if v * qd[j] > 0.0 else 0.0


@njit(K.LAW_SIGNATURE, cache=True)
def on_off(par, q, qd, carrier, out):
    """c = c_max while v·qd > 0, else c_min."""
    for j in range(4):
        v = carrier[j] + qd[j]
        out[j] = par[K.V_C_MAX + j] if v * qd[j] > 0.0 else par[K.V_C_OFF + j]


def pack(par: np.ndarray, mode: str, p: LawParameters) -> None:
    """V_SKYHOOK: ``skyhook_gain``."""
    par[K.V_SKYHOOK : K.V_SKYHOOK + 4] = p.skyhook_gain


register(
    ControlLaw(
        "skyhook", "Karnopp 1974", continuous, pack, base_rate=True, parameters=(SKYHOOK_GAIN,)
    )
)
register(ControlLaw("skyhook_on_off", "Karnopp 1974", on_off, base_rate=True))

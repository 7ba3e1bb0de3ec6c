"""Groundhook (Valášek, Novák, Šika & Vaculín 1997, Veh. Syst. Dyn. 27(5-6):289-303).

The ideal groundhook damper of gain ``c_g`` (``groundhook_gain``, (4,)) acts between
the parent body (the spacecraft base side) and the ground: torque ``-c_g·r`` on the
parent, r = carrier rate. The MR damper puts ``+c·qd`` on the parent, so
c = -c_g·r/qd if r·qd < 0, else c_min (dock_controller.control_laws.groundhook).
"""

from __future__ import annotations

from numba import njit

from dock_controller import controller_kernel as K
from dock_controller.laws.registry import ControlLaw, register


@njit(K.LAW_SIGNATURE, cache=True)
def kernel(par, q, qd, carrier, out):
    """c = -c_g·r/qd while r·qd < 0, else 0 (clipped to c_min by the caller)."""
    for j in range(4):
        r = carrier[j]
        ratio = r / qd[j] if qd[j] != 0.0 else 0.0
        out[j] = -par[K.V_GROUNDHOOK + j] * ratio if r * qd[j] < 0.0 else 0.0


register(ControlLaw("groundhook", "Valasek 1997", kernel, base_rate=True))

"""Balance logic (Rakheja & Sankar 1985, J. Vib. Acoust. Stress Reliab. 107:398-403).

On-off on the relative displacement and rate: c_max while the joint moves away from
the spring's rest position (q·qd > 0), c_min while the spring drives it back
(dock_controller.control_laws.balance). No parameters.
"""

from __future__ import annotations

from numba import njit

from dock_controller import controller_kernel as K
from dock_controller.laws.registry import ControlLaw, register


@njit(K.LAW_SIGNATURE, cache=True)
def kernel(par, q, qd, carrier, out):
    """c = c_max while q·qd > 0, else c_min."""
    for j in range(4):
        out[j] = par[K.V_C_MAX + j] if q[j] * qd[j] > 0.0 else par[K.V_C_OFF + j]


register(ControlLaw("balance", "Rakheja & Sankar 1985", kernel))

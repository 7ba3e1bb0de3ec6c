"""Passive presets: fixed damping coefficients (paper Table 9; critical damping).

Modes ``passive_damping1`` (Table 9 Damping 1, = MR_DAMPING_OFF, the Table 3 initial
state), ``passive_damping2`` (Table 9 Damping 2) and ``passive`` (the
``passive_damping`` setting, default critical damping of the linearised joints). A
passive preset also damps in STANDBY and BUFFERING (capture_sequence).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from dock_common.paper_tables import DAMPING_1, DAMPING_2
from dock_common.params import vector
from dock_common.units import JOINT_ORDER
from dock_controller import controller_kernel as K
from dock_controller.laws.registry import ControlLaw, LawParameter, register

if TYPE_CHECKING:
    from dock_controller.control_laws import LawParameters

_PRESETS = {"passive_damping1": DAMPING_1, "passive_damping2": DAMPING_2}

PASSIVE_DAMPING = LawParameter(
    "passive_damping",
    None,
    f"Coefficients of mode 'passive', order {JOINT_ORDER}: [N*m*s/rad] x3, [N*s/m]. "
    "Default: critical damping of the linearised joints.",
    vector(4, lo=0.0, labels=JOINT_ORDER),
    critical_multiple=1.0,
    mr_range=True,
)


@njit(K.LAW_SIGNATURE, cache=True)
def kernel(par, q, qd, carrier, out):
    """c = the mode's fixed coefficients (V_PASSIVE)."""
    for j in range(4):
        out[j] = par[K.V_PASSIVE + j]


def pack(par: np.ndarray, mode: str, p: LawParameters) -> None:
    """V_PASSIVE: the preset of the mode, or ``passive_damping`` for mode passive."""
    par[K.V_PASSIVE : K.V_PASSIVE + 4] = _PRESETS.get(mode, p.passive_damping)


register(ControlLaw("passive_damping1", "Table 9 Damping 1", kernel, pack, passive=True))
register(ControlLaw("passive_damping2", "Table 9 Damping 2", kernel, pack, passive=True))
register(
    ControlLaw(
        "passive", "passive_damping", kernel, pack, passive=True, parameters=(PASSIVE_DAMPING,)
    )
)

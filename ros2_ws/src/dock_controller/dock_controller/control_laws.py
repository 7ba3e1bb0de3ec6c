"""Passive presets and semi-active laws for the four MR dampers (no rclpy).

Every law maps the joint state to the four commanded damping coefficients
``c`` [N·m·s/rad ×3, N·s/m], order Gyro-X, Gyro-Y, Gyro-Z, Slide-Z, clipped to
what the MR dampers can give, ``[MR_DAMPING_OFF, MR_DAMPING_MAX]``
(:mod:`dock_common.paper_tables`). Inputs, all (4,) arrays in SI units:

* ``q``: joint positions x4, x5, x6 [rad], x10 [m] (paper eq. 1);
* ``qd``: joint rates y4, y5, y6 [rad/s], y10 [m/s];
* ``carrier``: the rate of each joint's *parent* body along the joint axis
  (:func:`carrier_rates`): for Gyro-X the base's angular rate about the Gyro-X axis,
  and so on. The child body's absolute ("sky") rate along the axis is then
  ``carrier + qd``.

A damper on joint i exerts ``-c_i·qd_i`` on the child body and ``+c_i·qd_i`` on the
parent; a semi-active damper can only choose ``c_i`` in its range, never the sign
of the force.

Linearised joint model (used by the Lyapunov law, the critical damping and the
defaults): near the zero configuration the joints decouple (paper Fig. 16) into
four oscillators ``I_i·q̈ + c_i·q̇ + K_i·q = 0``. ``I_i`` is the *free-floating*
effective inertia of the joint, ``1/(M⁻¹)_qq`` of the linearised mass matrix over
(base translation, base rotation, the four joints) with Table 2 masses, inertias and
geometry, off-axis offsets included (:func:`dock_controller.linear_model.linearised_inertia`).
With Table 2:

=========  ====================  ==========================  ===================
joint      fixed base (about O)  free-floating ``I_i``       ω_i with Table 6 K
=========  ====================  ==========================  ===================
Gyro-X     1.565 kg·m²           0.876 kg·m²                 1.401 rad/s
Gyro-Y     1.530 kg·m²           0.844 kg·m²                 3.621 rad/s
Gyro-Z     0.254 kg·m²           0.253 kg·m²                 3.123 rad/s
Slide-Z    8.000 kg              7.700 kg                    10.51 rad/s
=========  ====================  ==========================  ===================

(O is the common point of the three gyro joints; the free base, 5.2 m from O, takes
part of the distal segments' motion, which lowers the gyro inertias by about 45 %.)
The free-floating values reproduce the Kane model's small-amplitude frequencies to
0.1 %. Critical damping ``2·sqrt(K_i·I_i)`` with Table 6 springs: 2.45, 6.11, 1.58
N·m·s/rad, 161.8 N·s/m, all inside the MR range.

Laws (see each function for source and parameters): passive presets
(:func:`passive`, Table 9 Damping 1 and 2, critical, any fixed values), skyhook
(Karnopp, Crosby & Harwood 1974; continuous and on-off), groundhook (Valášek et
al. 1997), balance logic (Rakheja & Sankar 1985) and the Lyapunov law (Leitmann
1994; in the form of Jansen & Dyke 2000). Each is one module of
:mod:`dock_controller.laws` that registers its compiled kernel; :data:`MODES` is the
registry's list (with the laws that other distributions register, docs/controller.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dock_common.paper_tables import (
    MR_DAMPING_MAX,
    MR_DAMPING_OFF,
    STIFFNESS_TABLE6,
)
from dock_controller import controller_kernel as K
from dock_controller import laws
from dock_controller.laws.lyapunov import weights as _lyapunov_weights
from dock_controller.linear_model import (
    linearised_inertia,
)  # re-exported: controller_core, settings

Vec = NDArray[np.float64]


# --------------------------------------------------------------------------- linear model
JOINT_INERTIA: Vec = linearised_inertia()
"""Free-floating linearised joint inertias from Table 2: about [0.876, 0.844, 0.253] kg·m²
and 7.700 kg."""


def natural_frequency(
    stiffness: ArrayLike = STIFFNESS_TABLE6, inertia: ArrayLike = JOINT_INERTIA
) -> Vec:
    """ω_i = sqrt(K_i / I_i) of the linearised joints [rad/s] (4,)."""
    return np.sqrt(np.asarray(stiffness, dtype=float) / np.asarray(inertia, dtype=float))


def critical_damping(
    stiffness: ArrayLike = STIFFNESS_TABLE6, inertia: ArrayLike = JOINT_INERTIA
) -> Vec:
    """2·sqrt(K_i·I_i) of the linearised joints (4,), [N·m·s/rad ×3, N·s/m]."""
    return 2.0 * np.sqrt(np.asarray(stiffness, dtype=float) * np.asarray(inertia, dtype=float))


def clip_damping(
    c: ArrayLike, c_min: ArrayLike = MR_DAMPING_OFF, c_max: ArrayLike = MR_DAMPING_MAX
) -> Vec:
    """Clip to the MR dampers' range [c_min, c_max] (4,; default the paper's
    [MR_DAMPING_OFF, MR_DAMPING_MAX], else a mechanism file's off-state and maximum)."""
    return np.clip(np.asarray(c, dtype=float), c_min, c_max)


CRITICAL_DAMPING: Vec = clip_damping(critical_damping())
"""Critical damping of the linearised joints with Table 6 springs, inside the MR range:
about [2.45, 6.11, 1.58] N·m·s/rad and 161.8 N·s/m."""


# --------------------------------------------------------------------------- kinematics
def carrier_rates(q: ArrayLike, qd: ArrayLike, omega_base: ArrayLike | None) -> Vec:
    """Angular rate of each gyro joint's parent body along the joint axis (4,).

    ``omega_base``: the base angular velocity in base_link axes (3,) [rad/s] (the
    spacecraft's gyro; sim_node's odometry twist.angular), or None (taken as zero).
    Joint axes in base axes (eq. 3): Gyro-X e_x; Gyro-Y Rot(X,x4)·e_y; Gyro-Z
    Rot(X,x4)·Rot(Y,x5)·e_z. Parents: the base (Gyro-X), gyro frame 2 (Gyro-Y, whose
    extra rate x4'·e_x is normal to the axis), gyro frame 3 (Gyro-Z, which adds
    x4'·sin x5). Slide-Z: the parent's velocity along the slide is not measured on a
    spacecraft (no linear-velocity sensor); it is taken as zero (the base, 26 times
    the slider's mass, moves 4 % as much). Compiled: controller_kernel.carrier_rates.
    """
    have = omega_base is not None
    w = np.zeros(3) if omega_base is None else np.asarray(omega_base, dtype=float).reshape(3)
    out = np.empty(4)
    K.carrier_rates(_vec4(q), _vec4(qd), np.ascontiguousarray(w), have, out)
    return out


def _vec4(v: ArrayLike) -> Vec:
    return np.array(np.broadcast_to(np.asarray(v, dtype=float), (4,)))  # a writable copy


# --------------------------------------------------------------------------- laws
# Each law below is one registered mode (dock_controller.laws); these functions run
# its compiled kernel with the given gains, clipped to the MR range of paper_tables.
def _law(mode: str, q: ArrayLike, qd: ArrayLike, carrier: ArrayLike, **gains: ArrayLike) -> Vec:
    par = np.zeros(K.N_PAR)
    values = {k: v if k == "lyapunov_zeta" else _vec4(v) for k, v in gains.items()}
    pack_law(par, mode, LawParameters(**values))  # type: ignore[arg-type]
    out = np.empty(4)
    K.law(laws.compiled(mode), par, _vec4(q), _vec4(qd), _vec4(carrier), out)
    return out


def passive(values: ArrayLike) -> Vec:
    """A passive damper: the fixed coefficients ``values`` (4,), clipped to the MR range.

    Presets: Table 9 Damping 1 (= MR_DAMPING_OFF, the paper's Table 3 initial state),
    Table 9 Damping 2, :data:`CRITICAL_DAMPING`.
    """
    return _law("passive", 0.0, 0.0, 0.0, passive_damping=values)


def skyhook(qd: ArrayLike, carrier: ArrayLike, gain: ArrayLike, *, on_off: bool = False) -> Vec:
    """Skyhook (Karnopp, Crosby & Harwood 1974, J. Eng. Ind. 96(2):619-626).

    The ideal skyhook damper of gain ``c_sky`` (4,) acts between the child body and
    the inertial "sky": torque ``-c_sky·v`` on the child, v = carrier + qd its
    absolute rate along the axis. The MR damper can produce it when v·qd > 0:

    * continuous (clipped) form: c = clip(c_sky·v/qd) if v·qd > 0, else c_min;
    * on-off form (``on_off``): c = c_max if v·qd > 0, else c_min.

    In this mechanism the free base turns back at about 3.9 % of the Gyro-X/Y rates
    and 0.5 % of the Gyro-Z rate (Kane model, small pulses), so v ≈ 0.96·qd and the
    continuous form acts like a passive damper of about c_sky (default: critical
    damping); the base's slow tumble after a collision (the angular momentum it
    keeps) makes v·qd change sign near the end of the motion, where the law then
    releases or saturates.
    """
    mode = "skyhook_on_off" if on_off else "skyhook"
    return _law(mode, 0.0, qd, carrier, skyhook_gain=gain)


def groundhook(qd: ArrayLike, carrier: ArrayLike, gain: ArrayLike) -> Vec:
    """Groundhook (Valášek, Novák, Šika & Vaculín 1997, Veh. Syst. Dyn. 27(5-6):289-303).

    The ideal groundhook damper of gain ``c_g`` (4,) acts between the *parent* body
    (here: the spacecraft base side) and the ground: torque ``-c_g·r`` on the parent,
    r = carrier rate. The MR damper puts ``+c·qd`` on the parent, so
    c = clip(-c_g·r/qd) if r·qd < 0, else c_min. It protects the base attitude
    rather than the joint. Here r ≈ -0.039·qd on Gyro-X/Y and -0.005·qd on Gyro-Z,
    so the law acts like a passive damper of about 0.039·c_g on Gyro-X/Y (the default
    c_g = 25 × critical gives about critical damping there) and much less on Gyro-Z;
    Slide-Z has no measured carrier rate (r = 0) and stays at the off-state.
    """
    return _law("groundhook", 0.0, qd, carrier, groundhook_gain=gain)


def balance(q: ArrayLike, qd: ArrayLike) -> Vec:
    """Balance logic (Rakheja & Sankar 1985, J. Vib. Acoust. Stress Reliab. 107:398-403).

    On-off on the relative displacement and rate: the damper is at c_max while the
    joint moves away from the spring's rest position (q·qd > 0: the damper force and
    the spring force act together against the motion) and at c_min while the spring
    drives it back (q·qd < 0: a damper force would only oppose the spring). No
    parameters; the limit of :func:`lyapunov` for a large nominal damping ratio.
    """
    return _law("balance", q, qd, 0.0)


def lyapunov_weights(
    zeta: float, stiffness: ArrayLike = STIFFNESS_TABLE6, inertia: ArrayLike = JOINT_INERTIA
) -> tuple[Vec, Vec]:
    """(p12, p22) of P solving AᵀP + PA = -Q for each linearised joint (4,) each.

    A = [[0, 1], [-ω², -2ζω]] (joint with nominal damping ratio ζ), Q = diag(ω², 1)
    (the joint's energy per unit inertia, doubled): p12 = 1/2, p22 = 1/(2ζω),
    p11 = ω²·p22 + 2ζω·p12.
    """
    return _lyapunov_weights(zeta, stiffness, inertia)


def lyapunov(
    q: ArrayLike,
    qd: ArrayLike,
    *,
    zeta: float,
    stiffness: ArrayLike = STIFFNESS_TABLE6,
    inertia: ArrayLike = JOINT_INERTIA,
) -> Vec:
    """Lyapunov (maximum-decrease) law: Leitmann 1994, J. Intell. Mater. Syst. Struct.
    5(6):841-846; as used for MR dampers by Jansen & Dyke 2000, J. Eng. Mech.
    126(8):795-803 (v = V_max·H(-zᵀPB·f)).

    Per linearised joint, state z = (q, qd), ż = A·z + B·f with B = (0, 1/I) and the
    damper torque f = -c·qd; V = zᵀPz with P from :func:`lyapunov_weights`. The
    damper's share of dV/dt is 2·zᵀPB·f = -2c·qd·(p12·q + p22·qd)/I, so V falls
    fastest with c = c_max when qd·(p12·q + p22·qd) > 0 and c = c_min otherwise,
    i.e. c_max unless the spring is driving the joint back with
    |qd| < ζ·ω·|q|. Parameter: the nominal damping ratio ζ (``zeta``) of A; ζ → 0
    gives constant c_max, ζ → ∞ :func:`balance`. Default ζ = 3 (best decay of the
    Section 5.1 collision in closed-loop studies with 10-50 ms delay and MR lag).
    """
    lyapunov_weights(zeta, stiffness, inertia)  # checks zeta
    return _law(
        "lyapunov", q, qd, 0.0, lyapunov_zeta=float(zeta), stiffness=stiffness, inertia=inertia
    )


# --------------------------------------------------------------------------- mode table
class LawParameters:
    """Parameters of every law (one set; each mode uses its own).

    Keyword arguments and attributes:
        every registered law's own parameters (dock_controller.laws.parameters():
            passive_damping, skyhook_gain, groundhook_gain, lyapunov_zeta and those of
            the laws of other distributions), by name; not given: the declared
            default (critical damping, or its multiple, of the linearised joints with
            Table 6 springs). Arrays as float arrays, numbers as float.
        stiffness: (4,) joint springs K of the linearised model [N·m/rad ×3, N/m].
        inertia: (4,) linearised joint inertias [kg·m² ×3, kg].
        damping_off, damping_max: (4,) the MR dampers' range every law output is
            clipped to (default dock_common.paper_tables; a mechanism file's
            ``damping_off``/``damping_max``, dock_sim.description.Mechanism).

    A name that no law declares is a TypeError naming it.
    """

    def __init__(
        self,
        *,
        stiffness: ArrayLike = STIFFNESS_TABLE6,
        inertia: ArrayLike = JOINT_INERTIA,
        damping_off: ArrayLike = MR_DAMPING_OFF,
        damping_max: ArrayLike = MR_DAMPING_MAX,
        **gains: Any,
    ) -> None:
        declared = {p.name: p for p in laws.parameters()}
        unknown = sorted(set(gains) - set(declared))
        if unknown:
            raise TypeError(
                f"LawParameters: {unknown[0]!r} is no control law's parameter "
                f"(declared: {', '.join(declared)})"
            )
        self.stiffness = np.array(stiffness, dtype=float)
        self.inertia = np.array(inertia, dtype=float)
        self.damping_off = np.array(damping_off, dtype=float)
        self.damping_max = np.array(damping_max, dtype=float)
        for name, p in declared.items():
            value = gains[name] if name in gains else default_value(p)
            setattr(self, name, _typed(p, value))

    def __repr__(self) -> str:
        return f"LawParameters({', '.join(f'{k}={v!r}' for k, v in vars(self).items())})"


def default_value(p: laws.LawParameter, critical: ArrayLike = CRITICAL_DAMPING) -> Any:
    """The default of a law's parameter: its declared default, or its multiple of
    ``critical`` (default: the paper's critical damping, :data:`CRITICAL_DAMPING`)."""
    if p.critical_multiple is not None:
        return p.critical_multiple * np.asarray(critical, dtype=float)
    return p.default


def _typed(p: laws.LawParameter, value: Any) -> Any:
    """A law parameter's value as the law's pack reads it: a float array for an array
    parameter, a float for a float one, else as it is."""
    if p.annotation is float:
        return float(value)
    if p.default is None or isinstance(p.default, list | tuple):
        return np.array(value, dtype=float)
    return value


def pack_law(par: NDArray[np.float64], mode: str, p: LawParameters) -> None:
    """Write the law of ``mode`` with parameters ``p`` into the packed parameter array
    (controller_kernel): the mode's index and passive flag, the MR range, then what the
    law's own ``pack`` writes into the law slots (dock_controller.laws.LAW_SLOTS,
    cleared first: they are the running mode's). ValueError naming ``mode`` for an
    unregistered mode."""
    law = laws.get(mode)
    par[K.P_MODE] = laws.names().index(mode)
    par[K.P_PASSIVE] = 1.0 if law.passive else 0.0
    par[K.V_C_OFF : K.V_C_OFF + 4] = p.damping_off
    par[K.V_C_MAX : K.V_C_MAX + 4] = p.damping_max
    par[laws.LAW_SLOTS] = 0.0
    if law.pack is not None:
        law.pack(par, mode, p)


MODES: tuple[str, ...] = laws.names()
"""The control modes: the registered laws (dock_controller.laws: passive presets,
skyhook, skyhook_on_off, groundhook, balance, lyapunov, then any plug-in's)."""
PASSIVE_MODES: frozenset[str] = frozenset(m for m in MODES if laws.get(m).passive)
BASE_RATE_MODES: frozenset[str] = frozenset(m for m in MODES if laws.get(m).base_rate)
"""Modes that use the carrier (base) rate."""


def command(
    mode: str, q: ArrayLike, qd: ArrayLike, carrier: ArrayLike, params: LawParameters | None = None
) -> Vec:
    """The law ``mode`` (one of :data:`MODES`) evaluated and clipped to the MR range (4,)."""
    par = np.zeros(K.N_PAR)
    pack_law(par, mode, LawParameters() if params is None else params)
    out = np.empty(4)
    K.law(laws.compiled(mode), par, _vec4(q), _vec4(qd), _vec4(carrier), out)
    return out

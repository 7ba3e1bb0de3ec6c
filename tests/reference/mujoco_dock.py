"""Independent MuJoCo formulation of the bionic soft-docking mechanism.

This is a *reference* model: it is derived only from the paper
(``paper/bionic-docking-mechanism.txt``, Sections 3 and 5, Tables 1-6) and the
conventions of ``docs/design.md``, and it shares no code with the project's Kane
model (``ros2_ws/src/dock_sim``).  Tests use it to cross-check trajectories and
invariants; the benchmark uses :func:`rollout_peaks` as the speed peer.

The system (paper Fig. 5, eq. (1)-(3), (9); Table 2)
----------------------------------------------------
Five rigid segments, no gravity, free-floating:

* segment 1 -- the base with gyro frame 1 -- hangs on a MuJoCo free joint.  Its
  body frame origin is the paper's frame origin O1 (x7..x9), *not* its centroid,
  which sits at ``r1`` along the local +Z axis;
* segment 2 (gyro frame 2) rotates about segment 1's local X (Gyro-X, x4),
  segment 3 (gyro frame 3) about segment 2's local Y (Gyro-Y, x5), segment 4
  (sliding frame 1) about segment 3's local Z (Gyro-Z, x6).  All three hinges sit
  at the gyro point ``O1 + A1 d1`` (``d2 = d3 = 0``), which is also the origin of
  frames 2, 3 and 4;
* segment 5 (sliding frame 2) slides along segment 4's local Z (Slide-Z, x10);
  its frame origin is ``gyro point + A4 (d4 + x10 ez)``, its centroid is ``r5``
  and its tip (where the collision force acts) ``d5`` beyond that origin.

Every joint carries a linear spring ``K x`` and a viscous damper ``B xdot``
between the adjacent segments (MuJoCo joint ``stiffness``/``damping``, rest at
``x = 0``).  The collision load (Section 5.1, Fig. 8) is a rectangular pulse of a
force ``F`` (inertial frame) at the tip and a torque ``M`` (inertial frame) on
segment 5.

From a robot description (URDF)
-------------------------------
With ``urdf=`` (the text of a mechanism file, docs/mechanism.md) the model is compiled
by MuJoCo's own URDF reader instead of from the Table 2 copy below: :func:`build_spec`
lets ``mujoco.MjSpec`` parse the file (links -> bodies with the URDF ``<inertial>``,
joint origins and axes as written; MuJoCo fuses the massless fixed tip link into
segment 5 and discards the visuals), then adds what URDF has no element for: the
free joint of the base, the joint springs and dampers of the run (MJCF ``stiffness``
and ``damping``; the URDF joint limits are switched off, as the paper's model has
none, and so is URDF's effort bound, with no actuator to act on), the tip site on the
tip link, the world ``load_ref`` site and the load actuator, and the paper's options
(no gravity, no contacts).  Bodies are renamed seg1..seg5 so that everything below
works on either model.  This path shares no code with dock_sim's reader
(dock_sim.description): the two read the file independently.

MuJoCo modelling notes
----------------------
* Free-joint velocities: ``qvel[0:3]`` is the world-frame velocity of the body
  frame origin (here O1, i.e. the paper's y7..y9) and ``qvel[3:6]`` is the
  angular velocity in the *body* frame; the paper's y1..y3 are inertial, so they
  are ``A1 @ qvel[3:6]``.  ``align="false"`` keeps the free joint at O1.
* The load is applied, by default, through one ``general`` actuator with a
  ``site`` transmission on the tip site and a world-fixed ``refsite``: its gear
  vector is then expressed in world axes, so ``gear = [F, M]``, ``ctrl = 1`` is
  exactly a world-frame force at the material tip point plus a world-frame
  torque on segment 5, re-evaluated at every RK4 stage (checked against
  ``mj_applyFT`` in the tests).  The pulse runs on this loaded model and the
  state is then handed to an actuator-free twin (an idle site actuator still
  costs ~12 % per step).  ``xfrc_applied`` (option ``load="xfrc"``) acts at the
  body *centroid*, so the torque needs the lever arm ``(tip - centroid) x F``,
  which can only be refreshed once per step (an O(dt) error in the lever arm).
* MuJoCo's ``energy`` flag is off (it costs ~40 % per step); energy is computed
  only at the samples by calling ``mj_energyPos``/``mj_energyVel``.
* The attitude is integrated as a quaternion by MuJoCo (no singularity); the
  paper's Euler angles (eq. (2): ``A1 = Rot(X,x1) Rot(Y,x2) Rot(Z,x3)``) are
  derived for output only, on the branch continuous with the previous sample,
  so that they stay continuous even through ``x2 = +-90 deg``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import mujoco
import numpy as np

ArrayLike = Sequence[float] | np.ndarray

# --------------------------------------------------------------------------------------
# Parameters (own copy: this is an independent reference)
# --------------------------------------------------------------------------------------

#: Table 2 of the paper: masses [kg], principal inertias about each centroid in
#: frame k [kg m^2], distal joint position d_k and centroid r_k along local +Z [m].
TABLE2: dict[str, np.ndarray] = {
    "mass": np.array([200.0, 1.9, 1.7, 1.7, 8.0]),
    "inertia": np.array(
        [
            [55.0, 55.0, 50.0],
            [0.03, 0.005, 0.03],
            [0.015, 0.01, 0.005],
            [0.02, 0.02, 0.004],
            [0.5, 0.5, 0.25],
        ]
    ),
    "d": np.array([6.71, 0.0, 0.0, 0.21, 0.22]),
    "r": np.array([1.51, 0.0, 0.0, 0.21, 0.13]),
}

#: 1 N·mm/deg (and 1 N·mm·s/deg) in N·m/rad (N·m·s/rad): 0.0572958 (docs/design.md "Conventions").
N_M_PER_RAD_PER_N_MM_PER_DEG: float = 1e-3 * 180.0 / math.pi
#: 1 N/mm in N/m (and 1 N·s/mm in N·s/m).
N_PER_M_PER_N_PER_MM: float = 1000.0


def joint_coefficients_si(gyro_per_deg: ArrayLike, slide_per_mm: float) -> np.ndarray:
    """Convert paper units to SI for the four joints [Gyro-X, Gyro-Y, Gyro-Z, Slide-Z].

    ``gyro_per_deg`` in N·mm/deg (stiffness) or N·mm·s/deg (damping),
    ``slide_per_mm`` in N/mm or N·s/mm; returns N·m/rad (N·m·s/rad) for the gyro
    joints and N/m (N·s/m) for the slide.
    """
    g = np.asarray(gyro_per_deg, dtype=float) * N_M_PER_RAD_PER_N_MM_PER_DEG
    return np.array([g[0], g[1], g[2], float(slide_per_mm) * N_PER_M_PER_N_PER_MM])


#: Table 4, stiffness of the min-fitness particle (SI: N·m/rad x3, N/m).
STIFFNESS_MIN_FITNESS: np.ndarray = joint_coefficients_si([29.4, 193.0, 42.7], 0.850)
#: Table 4, stiffness of the max-fitness particle (SI).
STIFFNESS_MAX_FITNESS: np.ndarray = joint_coefficients_si([43.4, 137.0, 84.3], 0.945)
#: Table 6 (rounded optimum used in Section 5.2), SI.
STIFFNESS_TABLE6: np.ndarray = joint_coefficients_si([30.0, 193.0, 43.0], 0.85)
#: Table 3 / Table 6 initial damping: 0.2 N·mm·s/deg per gyro, 0.00001 N·s/mm slide (SI).
DAMPING_TABLE3: np.ndarray = joint_coefficients_si([0.2, 0.2, 0.2], 0.00001)

#: Table 5 peaks (deg, deg, deg, mm) of the paper for the Table 4 sets, for reports.
TABLE5_PEAKS_MIN_FITNESS: tuple[float, ...] = (50.5, 29.5, 78.9, 21.4)
TABLE5_PEAKS_MAX_FITNESS: tuple[float, ...] = (41.0, 26.2, 54.1, 16.2)

#: MuJoCo joint names of [Gyro-X, Gyro-Y, Gyro-Z, Slide-Z] and body names of segments 1..5.
JOINT_NAMES: tuple[str, ...] = ("gyro_x", "gyro_y", "gyro_z", "slide_z")
BODY_NAMES: tuple[str, ...] = ("seg1", "seg2", "seg3", "seg4", "seg5")

_INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")


def _fmt(v: float) -> str:
    return repr(float(v))


def _vec(v: ArrayLike) -> str:
    return " ".join(_fmt(x) for x in v)


def _coefficients(values: ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.shape != (4,):
        raise ValueError(
            f"{name} must have shape (4,) [Gyro-X, Gyro-Y, Gyro-Z, Slide-Z], got {a.shape}"
        )
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"{name} must be finite and non-negative, got {a}")
    return a


def _steps(length: float, timestep: float, what: str) -> int:
    """Number of steps in ``length``; asserts that ``timestep`` divides it exactly."""
    n = int(round(length / timestep))
    assert n >= 0 and abs(n * timestep - length) <= 1e-9 * max(length, timestep), (
        f"timestep {timestep} must divide the {what} {length} exactly"
    )
    return n


def _wrench(force: ArrayLike, torque: ArrayLike) -> np.ndarray:
    f = np.asarray(force, dtype=float).reshape(3)
    m = np.asarray(torque, dtype=float).reshape(3)
    w = np.concatenate([f, m])
    if not np.all(np.isfinite(w)):
        raise ValueError(f"force and torque must be finite, got {w}")
    return w


# --------------------------------------------------------------------------------------
# Model
# --------------------------------------------------------------------------------------


def build_mjcf(
    stiffness: np.ndarray,
    damping: np.ndarray,
    timestep: float,
    integrator: str = "RK4",
    load: ArrayLike | None = None,
) -> str:
    """MJCF text of the five-segment mechanism (paper Fig. 5, eq. (1)-(3), Table 2).

    Args:
        stiffness: (4,) joint stiffness [Gyro-X, Gyro-Y, Gyro-Z in N·m/rad, Slide-Z in N/m].
        damping: (4,) joint damping [N·m·s/rad x3, N·s/m].
        timestep: integration step [s].
        integrator: MuJoCo integrator name ("RK4", "Euler", "implicit", "implicitfast").
        load: optional (6,) collision load [Fx, Fy, Fz (N, at the tip), Mx, My, Mz
            (N·m, on segment 5)], inertial frame.  If given, the model gets one
            actuator ``load`` (site transmission on ``tip``, ``refsite`` =
            world-fixed ``load_ref``, gear = load): ``ctrl = 1`` applies exactly
            that world-frame force at the material tip point plus that torque,
            re-evaluated at every integrator stage; ``ctrl = 0`` applies nothing.
            Without it the model has no actuators (cheaper to step: use it for the
            free motion after the pulse).

    The model has no gravity, no contacts (no geoms at all), zero armature,
    explicit ``inertial`` elements (``pos`` = r_k, ``diaginertia`` = Table 2),
    a ``tip`` site at d5 on segment 5 and a world ``load_ref`` site.  The energy
    flag is off; :func:`momentum_and_energy` calls ``mj_energyPos``/``mj_energyVel``.
    """
    k = _coefficients(stiffness, "stiffness")
    b = _coefficients(damping, "damping")
    if integrator not in _INTEGRATORS:
        raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {integrator!r}")
    if not (timestep > 0 and math.isfinite(timestep)):
        raise ValueError(f"timestep must be positive, got {timestep}")
    m, inertia, d, r = TABLE2["mass"], TABLE2["inertia"], TABLE2["d"], TABLE2["r"]

    def inertial(i: int) -> str:
        return (
            f'<inertial pos="0 0 {_fmt(r[i])}" mass="{_fmt(m[i])}" '
            f'diaginertia="{_vec(inertia[i])}"/>'
        )

    def joint(name: str, kind: str, axis: str, i: int) -> str:
        return (
            f'<joint name="{name}" type="{kind}" axis="{axis}" pos="0 0 0" '
            f'stiffness="{_fmt(k[i])}" damping="{_fmt(b[i])}" springref="0" '
            f'armature="0" frictionloss="0" limited="false"/>'
        )

    actuators = ""
    if load is not None:
        gear = np.asarray(load, dtype=float).reshape(6)
        if not np.all(np.isfinite(gear)):
            raise ValueError(f"load must be finite, got {gear}")
        actuators = (
            "<actuator>\n    "
            f'<general name="load" site="tip" refsite="load_ref" gear="{_vec(gear)}" '
            'gainprm="1" biasprm="0 0 0" ctrllimited="false" forcelimited="false"/>'
            "\n  </actuator>"
        )
    return f"""<mujoco model="dock_reference">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" autolimits="false"/>
  <option timestep="{_fmt(timestep)}" integrator="{integrator}" gravity="0 0 0" wind="0 0 0"
          density="0" viscosity="0">
    <flag contact="disable" energy="disable"/>
  </option>
  <worldbody>
    <site name="load_ref" pos="0 0 0" size="0.01"/>
    <body name="seg1" pos="0 0 0">
      <freejoint name="base" align="false"/>
      {inertial(0)}
      <body name="seg2" pos="0 0 {_fmt(d[0])}">
        {joint(JOINT_NAMES[0], "hinge", "1 0 0", 0)}
        {inertial(1)}
        <body name="seg3" pos="0 0 {_fmt(d[1])}">
          {joint(JOINT_NAMES[1], "hinge", "0 1 0", 1)}
          {inertial(2)}
          <body name="seg4" pos="0 0 {_fmt(d[2])}">
            {joint(JOINT_NAMES[2], "hinge", "0 0 1", 2)}
            {inertial(3)}
            <body name="seg5" pos="0 0 {_fmt(d[3])}">
              {joint(JOINT_NAMES[3], "slide", "0 0 1", 3)}
              {inertial(4)}
              <site name="tip" pos="0 0 {_fmt(d[4])}" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  {actuators}
</mujoco>
"""


#: URDF link names of segments 1..5 and of the tip (the mechanism file's, docs/mechanism.md).
URDF_LINKS: tuple[str, ...] = (
    "base_link",
    "gyro_frame_2",
    "gyro_frame_3",
    "sliding_frame_1",
    "sliding_frame_2",
)
URDF_TIP_LINK = "docking_plate"


def build_spec(
    urdf: str,
    stiffness: np.ndarray,
    damping: np.ndarray,
    timestep: float,
    integrator: str = "RK4",
    load: ArrayLike | None = None,
) -> mujoco.MjSpec:
    """The mechanism of a URDF text as an ``MjSpec`` (module doc, "From a robot
    description"); arguments as :func:`build_mjcf`."""
    k = _coefficients(stiffness, "stiffness")
    b = _coefficients(damping, "damping")
    if integrator not in _INTEGRATORS:
        raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {integrator!r}")
    if not (timestep > 0 and math.isfinite(timestep)):
        raise ValueError(f"timestep must be positive, got {timestep}")
    spec = mujoco.MjSpec.from_string(urdf)
    spec.option.timestep = timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    for i, name in enumerate(URDF_LINKS):
        body = spec.body(name)
        if body is None:
            raise ValueError(f"the URDF has no link {name!r}")
        body.name = BODY_NAMES[i]
    base = spec.body(BODY_NAMES[0])
    base.add_freejoint(name="base")
    for i, name in enumerate(JOINT_NAMES):
        joint = spec.joint(name)
        joint.stiffness = [float(k[i]), 0.0, 0.0]  # MuJoCo 4: linear term first
        joint.springref = 0.0
        joint.damping = [float(b[i]), 0.0, 0.0]
        joint.armature = 0.0
        joint.frictionloss = 0.0
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE  # the paper's model has no stops
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE  # URDF effort: no actuator
    tip = spec.body(URDF_TIP_LINK)
    if tip is None:
        raise ValueError(f"the URDF has no link {URDF_TIP_LINK!r}")
    tip.add_site(name="tip", pos=[0.0, 0.0, 0.0], size=[0.01, 0.01, 0.01])
    spec.worldbody.add_site(name="load_ref", pos=[0.0, 0.0, 0.0], size=[0.01, 0.01, 0.01])
    if load is not None:
        gear = np.asarray(load, dtype=float).reshape(6)
        if not np.all(np.isfinite(gear)):
            raise ValueError(f"load must be finite, got {gear}")
        spec.add_actuator(
            name="load",
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            target="tip",
            refsite="load_ref",
            gear=list(gear),
            gainprm=[1.0] + [0.0] * 9,
            biasprm=[0.0] * 10,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
    return spec


def build_model(
    stiffness: np.ndarray,
    damping: np.ndarray,
    timestep: float,
    integrator: str = "RK4",
    load: ArrayLike | None = None,
    urdf: str | None = None,
) -> mujoco.MjModel:
    """Compile :func:`build_mjcf` (or, with ``urdf``, :func:`build_spec`) into an ``MjModel``."""
    if urdf is not None:
        return build_spec(urdf, stiffness, damping, timestep, integrator, load).compile()
    xml = build_mjcf(stiffness, damping, timestep, integrator, load)
    return mujoco.MjModel.from_xml_string(xml)


# --------------------------------------------------------------------------------------
# Paper coordinates and invariants
# --------------------------------------------------------------------------------------


def rot_x(a: float) -> np.ndarray:
    """Rot(X, a) of eq. (2)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rot(Y, a) of eq. (2)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rot(Z, a) of eq. (2)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _nearest(angle: float, reference: float) -> float:
    """``angle + 2 pi n`` closest to ``reference``."""
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


def euler_xyz_from_matrix(R: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Euler angles (x1, x2, x3) with ``R = Rot(X,x1) Rot(Y,x2) Rot(Z,x3)`` (eq. (2)).

    Without ``previous`` the principal branch (|x2| <= 90 deg, x1, x3 in (-pi, pi])
    is returned.  With ``previous`` the branch -- (x1, x2, x3) or
    (x1 + pi, pi - x2, x3 + pi), each shifted by multiples of 2 pi -- closest to
    ``previous`` is returned, so that a sampled trajectory is continuous
    (unwrapped) and passes through the x2 = +-90 deg singularity of eq. (5).
    """
    x2 = math.asin(min(1.0, max(-1.0, float(R[0, 2]))))
    x1 = math.atan2(-R[1, 2], R[2, 2])
    x3 = math.atan2(-R[0, 1], R[0, 0])
    if previous is None:
        return np.array([x1, x2, x3])
    p0, p1, p2 = (float(v) for v in previous)
    best, best_dist = (x1, x2, x3), math.inf
    for a0, a1, a2 in ((x1, x2, x3), (x1 + math.pi, math.pi - x2, x3 + math.pi)):
        c = (_nearest(a0, p0), _nearest(a1, p1), _nearest(a2, p2))
        dist = (c[0] - p0) ** 2 + (c[1] - p1) ** 2 + (c[2] - p2) ** 2
        if dist < best_dist:
            best, best_dist = c, dist
    return np.array(best)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) in MuJoCo's (w, x, y, z) order.

    Written here again rather than imported from dock_sim.attitude: the reference shares
    no code with the model it checks."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def paper_coordinates(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's (x, y) of eq. (1) for MuJoCo samples qpos (S, 11), qvel (S, 10).

    x = [x1..x3 Euler angles of the base (eq. (2)), on the branch continuous
    along the samples, x4..x6 gyro angles, x7..x9 base frame origin O1
    (inertial), x10 slide]; y = [y1..y3 base angular velocity in the INERTIAL
    frame (MuJoCo's free-joint angular velocity is body-local, so it is rotated
    by A1), y4..y6 joint rates, y7..y9 inertial velocity of O1 (MuJoCo's
    free-joint linear velocity as is), y10 slide rate].  Returns (S, 10), (S, 10).
    """
    qpos = np.atleast_2d(qpos)
    qvel = np.atleast_2d(qvel)
    R1 = quat_to_matrix(qpos[:, 3:7])
    x = np.empty((qpos.shape[0], 10))
    y = np.empty((qpos.shape[0], 10))
    previous = None
    for i in range(qpos.shape[0]):
        previous = euler_xyz_from_matrix(R1[i], previous)
        x[i, 0:3] = previous
    x[:, 3:6] = qpos[:, 7:10]
    x[:, 6:9] = qpos[:, 0:3]
    x[:, 9] = qpos[:, 10]
    y[:, 0:3] = np.einsum("sij,sj->si", R1, qvel[:, 3:6])
    y[:, 3:6] = qvel[:, 6:9]
    y[:, 6:9] = qvel[:, 0:3]
    y[:, 9] = qvel[:, 9]
    return x, y


def momentum_and_energy(
    model: mujoco.MjModel, data: mujoco.MjData
) -> tuple[np.ndarray, np.ndarray, float]:
    """Total linear momentum, angular momentum about the inertial origin, and energy.

    Uses MuJoCo's own quantities after the position and velocity stages:
    ``subtree_linvel``, ``subtree_angmom`` (about the subtree centroid) and
    ``subtree_com`` of the root segment from ``mj_subtreeVel``, and
    ``data.energy`` = (joint-spring potential, kinetic ½ qvelᵀ M(q) qvel) from
    ``mj_energyPos``/``mj_energyVel``.  Leaves the kinematics of ``data`` current.
    """
    mujoco.mj_fwdPosition(model, data)
    mujoco.mj_fwdVelocity(model, data)
    mujoco.mj_subtreeVel(model, data)
    mujoco.mj_energyPos(model, data)
    mujoco.mj_energyVel(model, data)
    p = model.body_subtreemass[1] * data.subtree_linvel[1]
    c, h = data.subtree_com[1], data.subtree_angmom[1]
    L = np.array(
        [
            h[0] + c[1] * p[2] - c[2] * p[1],
            h[1] + c[2] * p[0] - c[0] * p[2],
            h[2] + c[0] * p[1] - c[1] * p[0],
        ]
    )
    return p, L, float(data.energy[0] + data.energy[1])


# --------------------------------------------------------------------------------------
# Single simulation
# --------------------------------------------------------------------------------------


def apply_xfrc(
    model: mujoco.MjModel, data: mujoco.MjData, force: np.ndarray, torque: np.ndarray
) -> None:
    """Tip force + torque on segment 5 through ``xfrc_applied``.

    ``xfrc_applied`` is a world-frame wrench acting at the body's centroid
    (``xipos``), so the tip force needs the extra torque ``(tip - centroid) x F``.
    It is evaluated at the current state, i.e. held over the whole next step.
    """
    mujoco.mj_kinematics(model, data)
    bid = model.body("seg5").id
    tip = data.site("tip").xpos
    data.xfrc_applied[bid, 0:3] = force
    data.xfrc_applied[bid, 3:6] = torque + np.cross(tip - data.xipos[bid], force)


def _copy_state(model: mujoco.MjModel, src: mujoco.MjData, dst: mujoco.MjData) -> None:
    """Copy time, qpos, qvel, act between two MjData of equal layout."""
    spec = mujoco.mjtState.mjSTATE_PHYSICS | mujoco.mjtState.mjSTATE_TIME
    buf = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, src, buf, spec)
    mujoco.mj_setState(model, dst, buf, spec)


def simulate(
    stiffness: np.ndarray,
    damping: np.ndarray,
    force: ArrayLike = (100.0, 100.0, 100.0),
    torque: ArrayLike = (100.0, 100.0, 100.0),
    pulse: float = 0.01,
    duration: float = 50.0,
    timestep: float = 1e-3,
    sample: float = 0.01,
    integrator: str = "RK4",
    load: str = "site",
    urdf: str | None = None,
) -> dict[str, np.ndarray]:
    """Simulate one collision pulse (Section 5.1 / 5.2) from the all-zero state.

    Args:
        stiffness, damping: (4,) SI joint coefficients [Gyro-X, Gyro-Y, Gyro-Z, Slide-Z].
        force: inertial-frame force at the tip of segment 5 [N] during the pulse.
        torque: inertial-frame torque on segment 5 [N·m] during the pulse.
        pulse: pulse length [s] (Section 5.1: 0.01 s); ``timestep`` must divide it.
        duration: simulated time [s]; ``sample`` must divide it.
        timestep: integration step [s].
        sample: output spacing [s], a multiple of ``timestep``.
        integrator: MuJoCo integrator name.
        load: "site" (default: the ``load`` actuator of :func:`build_mjcf`, exact
            tip point at every RK stage) or "xfrc" (:func:`apply_xfrc`, lever arm
            refreshed once per step).
        urdf: a mechanism file's text (module doc, "From a robot description");
            None: the Table 2 copy of this module.

    Returns:
        dict with ``t (S,)``, ``x (S,10)``, ``y (S,10)`` (paper eq. (1)
        coordinates, see :func:`paper_coordinates`), ``linear_momentum (S,3)``,
        ``angular_momentum (S,3)`` (about the inertial origin), ``energy (S,)``
        (kinetic + spring potential) and ``tip (S,3)`` (inertial tip position),
        sampled at ``t = 0, sample, 2 sample, ...`` (S = duration/sample + 1).
    """
    if load not in ("site", "xfrc"):
        raise ValueError(f"load must be 'site' or 'xfrc', got {load!r}")
    wrench = _wrench(force, torque)
    n_pulse = _steps(pulse, timestep, "pulse")
    n_total = _steps(duration, timestep, "duration")
    n_sub = _steps(sample, timestep, "sample")
    assert n_sub >= 1 and n_total % n_sub == 0, "sample must divide duration"
    n_samples = n_total // n_sub + 1

    # free model for the motion after the pulse; a loaded twin for the pulse
    free = build_model(stiffness, damping, timestep, integrator, urdf=urdf)
    free_data = mujoco.MjData(free)
    if load == "site":
        loaded = build_model(stiffness, damping, timestep, integrator, load=wrench, urdf=urdf)
        loaded_data = mujoco.MjData(loaded)
        loaded_data.ctrl[:] = 1.0
    else:
        loaded, loaded_data = free, free_data
    model, data = (loaded, loaded_data) if n_pulse > 0 else (free, free_data)
    tip_site = free.site("tip").id

    raw_qpos = np.empty((n_samples, free.nq))
    raw_qvel = np.empty((n_samples, free.nv))
    linear = np.empty((n_samples, 3))
    angular = np.empty((n_samples, 3))
    energy = np.empty(n_samples)
    tip = np.empty((n_samples, 3))

    def record(i: int) -> None:
        p, L, e = momentum_and_energy(model, data)  # forward stages at the current state
        raw_qpos[i], raw_qvel[i], linear[i], angular[i], energy[i] = (data.qpos, data.qvel, p, L, e)
        tip[i] = data.site_xpos[tip_site]

    record(0)
    step = 0
    for i in range(1, n_samples):
        target = i * n_sub
        while step < target:
            if step < n_pulse:
                if load == "site":
                    n = min(target, n_pulse) - step
                else:
                    apply_xfrc(free, free_data, wrench[:3], wrench[3:])
                    n = 1
            else:
                if model is not free:  # pulse over: continue on the actuator-free twin
                    _copy_state(free, data, free_data)
                    model, data = free, free_data
                free_data.xfrc_applied[:] = 0.0
                n = target - step
            mujoco.mj_step(model, data, nstep=n)
            step += n
        record(i)

    x, y = paper_coordinates(raw_qpos, raw_qvel)
    return {
        "t": np.arange(n_samples) * (n_sub * timestep),
        "x": x,
        "y": y,
        "linear_momentum": linear,
        "angular_momentum": angular,
        "energy": energy,
        "tip": tip,
    }


# --------------------------------------------------------------------------------------
# Batched peaks (the benchmark's speed peer)
# --------------------------------------------------------------------------------------


def _batch_coefficients(
    stiffness: np.ndarray, damping: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(stiffness, dtype=float)
    if k.ndim != 2 or k.shape[1] != 4 or k.shape[0] < 1:
        raise ValueError(f"stiffness must have shape (B, 4), got {k.shape}")
    b = np.broadcast_to(np.asarray(damping, dtype=float), k.shape).copy()
    for name, a in (("stiffness", k), ("damping", b)):
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"{name} must be finite and non-negative")
    return k, b


def _chunks(n_pulse: int, n_total: int, chunk_steps: int) -> Iterator[tuple[bool, int]]:
    """(loaded, nstep) pieces covering [0, n_total): the pulse first, then the free motion."""
    done = 0
    while done < n_total:
        loaded = done < n_pulse
        n = min(chunk_steps, (n_pulse if loaded else n_total) - done)
        yield loaded, n
        done += n


def rollout_peaks(
    stiffness: np.ndarray,
    damping: np.ndarray,
    force: ArrayLike = (100.0, 100.0, 100.0),
    torque: ArrayLike = (100.0, 100.0, 100.0),
    pulse: float = 0.01,
    duration: float = 50.0,
    timestep: float = 1e-3,
    nthread: int = 2,
    integrator: str = "RK4",
    backend: str = "batch",
    chunk_steps: int = 2500,
) -> np.ndarray:
    """Peaks |x4|, |x5|, |x6| [rad] and |x10| [m] (Table 5, eq. (21)) for B stiffness sets.

    Every set starts from the all-zero state and receives the same pulse; the
    peak is the maximum over every integration step of ``[0, duration]``.

    Args:
        stiffness: (B, 4) SI stiffness per set [Gyro-X, Gyro-Y, Gyro-Z, Slide-Z].
        damping: (B, 4) or (4,) SI damping.
        force, torque, pulse, duration, timestep, integrator: as :func:`simulate`.
        nthread: threads used by MuJoCo (including the calling thread).
        backend: "batch" (default) -- ``mujoco.batch.Batch`` (MuJoCo >= 4.0) with
            per-simulation ``jnt_stiffness``/``dof_damping`` (``expand``), only
            ``qpos`` recorded; or "rollout" -- ``mujoco.rollout.Rollout`` over
            one ``MjModel`` per set, full physics state recorded.  Both step the
            pulse on the loaded model twin (``ctrl = 1``), hand the state over to
            the actuator-free twin, and run the horizon in chunks of
            ``chunk_steps`` steps, so memory stays O(B * chunk_steps).

    Returns:
        (B, 4) peaks.
    """
    k, b = _batch_coefficients(stiffness, damping)
    nbatch = k.shape[0]
    wrench = _wrench(force, torque)
    n_total = _steps(duration, timestep, "duration")
    n_pulse = min(_steps(pulse, timestep, "pulse"), n_total)
    chunk_steps = max(1, int(chunk_steps))
    nthread = max(1, int(nthread))
    free = build_model(k[0], b[0], timestep, integrator)
    loaded = build_model(k[0], b[0], timestep, integrator, load=wrench)
    jnt = [free.joint(n).id for n in JOINT_NAMES]
    dof = [int(free.jnt_dofadr[j]) for j in jnt]
    qadr = [int(free.jnt_qposadr[j]) for j in jnt]
    peaks = np.zeros((nbatch, 4))

    if backend == "batch":
        from mujoco import batch as mjbatch

        sims = {}
        for name, m in (("loaded", loaded), ("free", free)):
            s = mjbatch.Batch(m, nsim=nbatch, nthread=nthread)
            s.expand("jnt_stiffness")[:, jnt] = k
            s.expand("dof_damping")[:, dof] = b
            s.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
            sims[name] = s
        sims["loaded"].ctrl = 1.0
        current = "loaded" if n_pulse > 0 else "free"
        for is_loaded, n in _chunks(n_pulse, n_total, chunk_steps):
            if not is_loaded and current == "loaded":  # hand the state to the free twin
                for field in ("time", "qpos", "qvel"):
                    setattr(sims["free"], field, sims["loaded"].bind(field))
                current = "free"
            rec = sims[current].rollout(n, record=("qpos",))["qpos"]
            np.maximum(peaks, np.abs(rec[:, :, qadr]).max(axis=1), out=peaks)
        return peaks

    if backend != "rollout":
        raise ValueError(f"backend must be 'batch' or 'rollout', got {backend!r}")
    from mujoco import rollout as mjrollout

    twins: dict[str, list[mujoco.MjModel]] = {"loaded": [], "free": []}
    for i in range(nbatch):
        twins["loaded"].append(build_model(k[i], b[i], timestep, integrator, load=wrench))
        twins["free"].append(build_model(k[i], b[i], timestep, integrator))
    datas = {
        "loaded": [mujoco.MjData(loaded) for _ in range(nthread)],
        "free": [mujoco.MjData(free) for _ in range(nthread)],
    }
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(free, spec)
    assert nstate == mujoco.mj_stateSize(loaded, spec), "twins must share the state layout"
    state0 = np.empty(nstate)
    mujoco.mj_resetData(free, datas["free"][0])
    mujoco.mj_getState(free, datas["free"][0], state0, spec)
    state = np.tile(state0, (nbatch, 1))
    qoff = 1 + np.array(qadr)  # the time precedes qpos in the state vector
    controls = {"loaded": np.ones((1, 1, 1)), "free": None}
    with mjrollout.Rollout(nthread=nthread if nthread > 1 else 0) as pool:
        for is_loaded, n in _chunks(n_pulse, n_total, chunk_steps):
            name = "loaded" if is_loaded else "free"
            out, _ = pool.rollout(twins[name], datas[name], state, controls[name], nstep=n)
            np.maximum(peaks, np.abs(out[:, :, qoff]).max(axis=1), out=peaks)
            state = np.ascontiguousarray(out[:, -1, :])
    return peaks

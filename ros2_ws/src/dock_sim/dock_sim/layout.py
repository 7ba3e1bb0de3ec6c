"""Named indices of every flat vector the kernel uses: one place for the layouts.

The kernel (numba) works on flat float arrays; this module is the only place that
says which value sits where. Each block has an integer start (``I_*``, usable inside
``@njit`` code as a compile-time constant) and, for Python callers, a ``slice``.

Mechanism state (``N_STATE`` = 23 values, paper eq. 1; the base attitude is a
quaternion instead of the Euler angles x1..x3, see docs/design.md)::

    0..3    base attitude quaternion (w, x, y, z), frame 1 → inertial
    4..6    x4, x5, x6   Gyro-X, Gyro-Y, Gyro-Z joint angles [rad]
    7..9    x7, x8, x9   base frame origin position, inertial [m]
    10      x10          Slide-Z displacement [m]
    11..20  y1..y10      generalised speeds [rad/s | m/s]
                         (11..13 base angular velocity, inertial; 14..16 gyro rates;
                         17..19 base origin velocity; 20 slide rate)
    21      energy dissipated by the joint dampers and slipping locks [J]
    22      work done by the external load [J]

Docking state (``N_STATE_DOCKING`` = 37): the mechanism's 23 values, then the target::

    23..25  target centroid position, inertial [m]
    26..29  target attitude quaternion (w, x, y, z), body → inertial
    30..32  target centroid velocity, inertial [m/s]
    33..35  target angular velocity, inertial [rad/s]
    36      work of the contact forces on the two bodies together [J] (≤ 0: dissipated)

Docking parameter vector ``extra`` (``N_EXTRA`` = 21, optionally followed by a
device block)::

    0       target mass [kg]
    1..3    target principal inertias [kg·m²]
    4       probe radius [m]
    5       plate radius [m]
    6..8    probe centre in the target frame [m]
    9..16   ContactParameters.as_array()
    17..20  lock flags of Gyro-X, Gyro-Y, Gyro-Z, Slide-Z (1 = held)

Device block (``DEVICE_BLOCK`` = 25; MR dampers and locks, :mod:`dock_sim.devices`)::

    0..3    lock flags (1 = held)
    4..7    slip torque/force of each lock, opposing the joint rate [N·m | N]
    8..11   c0: MR damping at t0          } c(t) = c_target + (c0 − c_target)
    12..15  c_target                       }        · exp(−(t − t0)/τ)
    16..19  τ [s]                          }
    20      t0 [s]
    21..24  rate below which a slipping lock's torque ramps linearly to zero
            (regularised Coulomb friction) [rad/s | m/s]

Joint vectors (stiffness, damping, peaks) are always ordered Gyro-X, Gyro-Y,
Gyro-Z, Slide-Z.
"""

from __future__ import annotations

import numpy as np

# ---- mechanism state --------------------------------------------------------------
N_STATE = 23
N_DOF = 10
I_QUAT = 0
I_GYRO = 4  # x4..x6
I_BASE_POS = 7  # x7..x9
I_SLIDE = 10  # x10
I_X = 4  # x4..x10 (7 values)
I_Y = 11  # y1..y10 (10 values)
I_BASE_OMEGA = 11  # y1..y3
I_GYRO_RATE = 14  # y4..y6
I_BASE_VEL = 17  # y7..y9
I_SLIDE_RATE = 20  # y10
I_DISSIPATED = 21
I_WORK = 22

QUAT = slice(I_QUAT, I_QUAT + 4)
GYRO = slice(I_GYRO, I_GYRO + 3)
BASE_POS = slice(I_BASE_POS, I_BASE_POS + 3)
X = slice(I_X, I_X + 7)
Y = slice(I_Y, I_Y + N_DOF)
BASE_OMEGA = slice(I_BASE_OMEGA, I_BASE_OMEGA + 3)
GYRO_RATE = slice(I_GYRO_RATE, I_GYRO_RATE + 3)
BASE_VEL = slice(I_BASE_VEL, I_BASE_VEL + 3)
MECHANISM = slice(0, N_STATE)

#: State positions of the four joints x4, x5, x6, x10 and of their rates y4, y5, y6, y10.
JOINT_X = np.array([4, 5, 6, 10])
JOINT_Y = np.array([14, 15, 16, 20])
#: Positions of y4, y5, y6, y10 within the generalised-speed vector y (0-based).
JOINT_DOF = np.array([3, 4, 5, 9])

# ---- docking state ----------------------------------------------------------------
N_STATE_DOCKING = 37
I_TARGET_POS = 23
I_TARGET_QUAT = 26
I_TARGET_VEL = 30
I_TARGET_OMEGA = 33
I_CONTACT_WORK = 36
TARGET_POS = slice(I_TARGET_POS, I_TARGET_POS + 3)
TARGET_QUAT = slice(I_TARGET_QUAT, I_TARGET_QUAT + 4)
TARGET_VEL = slice(I_TARGET_VEL, I_TARGET_VEL + 3)
TARGET_OMEGA = slice(I_TARGET_OMEGA, I_TARGET_OMEGA + 3)

# ---- docking parameter vector -----------------------------------------------------
N_EXTRA = 21
E_TARGET_MASS = 0
E_TARGET_INERTIA = 1
E_PROBE_RADIUS = 4
E_PLATE_RADIUS = 5
E_PROBE_CENTRE = 6
E_CONTACT = 9
N_CONTACT = 8
E_LOCKS = 17
#: Offset of the device block inside ``extra``: after the docking parameters for a
#: docking model (the block's lock flags then replace E_LOCKS), at 0 for the mechanism.
E_DEVICE_DOCKING = E_LOCKS
TARGET_INERTIA = slice(E_TARGET_INERTIA, E_TARGET_INERTIA + 3)
PROBE_CENTRE = slice(E_PROBE_CENTRE, E_PROBE_CENTRE + 3)
CONTACT = slice(E_CONTACT, E_CONTACT + N_CONTACT)
LOCKS = slice(E_LOCKS, E_LOCKS + 4)

# ---- device block -----------------------------------------------------------------
DEVICE_BLOCK = 25
D_LOCK = 0
D_SLIP = 4
D_C0 = 8
D_CTARGET = 12
D_TAU = 16
D_T0 = 20
D_STICK_RATE = 21

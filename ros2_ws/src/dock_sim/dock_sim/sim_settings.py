"""sim_node's parameters, declared once (pure, no rclpy): defaults from the paper's tables.

:data:`PARAMETERS` gives the descriptors, the checks, the typed :class:`SimSettings`
the node reads and the default parameter file ``config/sim_node.yaml``
(``python -m dock_sim.sim_node --print-params-yaml``); :func:`mechanism` and
:func:`integrator_options` turn settings into the Simulator's inputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dock_common.paper_tables import DAMPING_TABLE3, STIFFNESS_TABLE6, TABLE2, MechanismParameters
from dock_common.params import (
    ParameterSet,
    custom,
    every,
    floats,
    integer,
    one_of,
    param,
    scalar,
    vector,
    zero_or,
)
from dock_sim.description import mechanism_file_param, read_mechanism
from dock_sim.limits import MAX_INERTIA, MAX_LENGTH, MAX_MASS, check_joints, check_mass_matrix
from dock_sim.markers import MARKER_RATE_DEFAULT
from dock_sim.scenarios import check_autostart, text_forms
from dock_sim.sensors import COUNTS_PER_REVOLUTION_DEFAULT, DISPLACEMENT_RESOLUTION_DEFAULT
from dock_sim.simulation import IntegratorOptions

NODE_NAME = "sim_node"
#: Integration steps allowed per tick; beyond it the integrator stops with an error
#: rather than block the node (a physical setting needs a few steps per 10 ms).
MAX_STEPS_PER_TICK = 100_000
JOINT_ORDER = "order Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"
MECHANISM_PARAMETERS = frozenset({"mass", "inertia", "d", "r"})
INTEGRATOR_PARAMETERS = frozenset({"integrator", "rtol", "rk4_dt"})
SENSOR_PARAMETERS = frozenset(
    {
        "encoder_counts_per_revolution",
        "displacement_resolution",
        "encoder_noise_std",
        "displacement_noise_std",
        "noise_seed",
    }
)
#: Smallest real_time_factor but 0: with sensor_rate 1 Hz a tick then comes every 1000 s
#: of wall time; below it the tick timer's period overflows rcl's nanosecond clock
#: (1e-17 asked for a 1e24 ns period) or is too long to mean anything.
MIN_REAL_TIME_FACTOR = 1e-3
#: Smallest marker_rate but 0 [Hz]: a marker array every 100 s of simulated time.
MIN_MARKER_RATE = 0.01
_OPTIONS = IntegratorOptions()
_U32 = 2**32 - 1


def _gyro_axes_cross(d: Sequence[float]) -> str | None:
    """d_2 = d_3 = 0: the three gyro joints share one point (paper Table 2; the check of
    dock_common.paper_tables.MechanismParameters, stated for the parameter)."""
    v = list(d)
    if len(v) == 5 and (v[1] != 0 or v[2] != 0):
        return "d_2 and d_3 must be zero: the three gyro joints share one point"
    return None


@dataclass(frozen=True)
class SimSettings:
    """Every sim_node parameter (SI units, radians; REP 103)."""

    stiffness: tuple[float, ...] = param(
        floats(STIFFNESS_TABLE6),
        f"Joint stiffness K, {JOINT_ORDER}: [N*m/rad] x3, [N/m]. Default Table 6.",
        vector(4, lo=0.0),
    )
    damping: tuple[float, ...] = param(
        floats(DAMPING_TABLE3),
        f"Joint viscous damping B, {JOINT_ORDER}: [N*m*s/rad] x3, [N*s/m]. "
        "Default Table 3. A DamperCommand overrides it until the next change.",
        vector(4, lo=0.0),
    )
    mechanism_file: str = mechanism_file_param(read_only=False)
    mass: tuple[float, ...] = param(
        floats(TABLE2.mass),
        "Table 2 segment masses m_1..m_5 [kg] (base, gyro frame 2, gyro frame 3, "
        "sliding frame 1, sliding frame 2).",
        vector(5, 0.0, MAX_MASS, strict_lo=True),
    )
    inertia: tuple[float, ...] = param(
        floats(TABLE2.inertia),
        "Table 2 principal inertias about each centroid in frame k [kg*m^2], "
        "row-major (5 segments x (Ixx, Iyy, Izz)).",
        vector(15, 0.0, MAX_INERTIA, strict_lo=True),
    )
    d: tuple[float, ...] = param(
        floats(TABLE2.d[:, 2]),
        "Table 2 lever arms d_k [m], k = 1..5 (base, gyro frame 2, gyro frame 3, "
        "sliding frame 1, sliding frame 2): how far segment k's next joint lies from its "
        "own frame origin (its joint), along its local +Z axis; d_5 reaches the docking "
        "plate, where the collision load acts. d_2 = d_3 = 0: the gyro axes cross. The "
        "mass matrix must stay well conditioned (dock_sim.limits). Z components only: "
        "offsets off the Z axis are given in a mechanism_file (docs/mechanism.md).",
        every(vector(5, -MAX_LENGTH, MAX_LENGTH), custom(_gyro_axes_cross, "d_2 = d_3 = 0")),
    )
    r: tuple[float, ...] = param(
        floats(TABLE2.r[:, 2]),
        "Table 2 centre-of-mass offsets r_k [m], k = 1..5 (same segments as d): how far "
        "segment k's centre of mass lies from its own frame origin (its joint), along its "
        "local +Z axis. Z components only: offsets off the Z axis are given in a "
        "mechanism_file (docs/mechanism.md).",
        vector(5, -MAX_LENGTH, MAX_LENGTH),
    )
    sensor_rate: float = param(
        100.0,
        "Tick rate [Hz] in simulated time: each tick advances the model by "
        "1/sensor_rate and publishes every sensor once.",
        scalar(1.0, 10_000.0),
    )
    real_time_factor: float = param(
        1.0,
        "Simulated seconds per wall-clock second: 1 = real time, 0 = as fast as possible. "
        f"At least {MIN_REAL_TIME_FACTOR:g} otherwise: the tick timer's period is "
        "1/(sensor_rate * real_time_factor), at most 1000 s at the lowest sensor_rate.",
        zero_or(MIN_REAL_TIME_FACTOR, 1000.0, "as fast as possible"),
    )
    encoder_counts_per_revolution: int = param(
        COUNTS_PER_REVOLUTION_DEFAULT,
        "Gyro joint encoder resolution [counts per revolution] (default 17 bit).",
        integer(4, _U32),
    )
    displacement_resolution: float = param(
        DISPLACEMENT_RESOLUTION_DEFAULT,
        "Slide-Z linear displacement sensor resolution [m per count] (default 1 um).",
        scalar(1e-9, 1e-2),
    )
    encoder_noise_std: float = param(
        0.0,
        "Standard deviation of the Gaussian encoder noise [rad], added before "
        "quantisation (0 = ideal).",
        scalar(0.0, 1.0),
    )
    displacement_noise_std: float = param(
        0.0,
        "Standard deviation of the Gaussian displacement noise [m], added before "
        "quantisation (0 = ideal).",
        scalar(0.0, 0.1),
    )
    noise_seed: int = param(
        0, "Seed of the sensor noise generators (same seed, same noise).", integer(0, _U32)
    )
    integrator: str = param(
        _OPTIONS.method,
        "'dopri5' (adaptive Dormand-Prince 5(4), tolerance rtol, atol = rtol/100) or "
        "'rk4' (fixed step rk4_dt).",
        one_of("dopri5", "rk4"),
    )
    rtol: float = param(
        _OPTIONS.rtol, "Relative tolerance of dopri5 (atol = rtol/100).", scalar(1e-13, 1e-2)
    )
    rk4_dt: float = param(
        _OPTIONS.dt, "Step of the fixed-step rk4 integrator [s].", scalar(1e-7, 0.1)
    )
    step_mode: str = param(
        "free",
        "free: ticks paced by real_time_factor, commands applied when they arrive; "
        "lockstep: each tick waits for the DamperCommand that answers the samples just "
        "published (its sensor_stamp), so a closed-loop run is the same whatever the "
        "load; the simulation starts with the first scenario. Fixed at start-up.",
        one_of("free", "lockstep"),
        read_only=True,
    )
    lockstep_timeout: float = param(
        1.0,
        "lockstep: wall seconds to wait for the command of a tick; then the tick goes "
        "ahead with the last command held and a WARN on /diagnostics.",
        scalar(1e-3, 3600.0),
    )
    marker_rate: float = param(
        MARKER_RATE_DEFAULT,
        "Rate [Hz] of simulated time of /dock/markers and /tf (0 = off). At least "
        f"{MIN_MARKER_RATE:g} otherwise: one marker array per {1 / MIN_MARKER_RATE:g} s "
        "of simulated time at the most.",
        zero_or(MIN_MARKER_RATE, 1000.0, "off"),
    )
    autostart_scenario: str = param(
        "",
        "Scenario started at t = 0 (demos): '' (none), 'pulse_6d', 'custom' "
        "(= the Section 5.1 pulse), 'unidirectional:<axis>' with axis fx..mz or "
        "'wrench_csv:<file>' (docs/scenarios.md).",
        custom(check_autostart, " | ".join(["''", *text_forms(autostart=True)])),
    )


def mechanism(settings: SimSettings) -> MechanismParameters:
    """Table 2 from ``mechanism_file``, or without one from mass, inertia, d, r
    (MechanismParameters checks the values: ValueError)."""
    if settings.mechanism_file:
        return read_mechanism(settings.mechanism_file).body

    def z(v: tuple[float, ...]) -> NDArray[np.float64]:
        out = np.zeros((5, 3))
        out[:, 2] = list(v)
        return out

    return MechanismParameters(
        mass=np.array(settings.mass, dtype=float),
        inertia=np.array(settings.inertia, dtype=float).reshape(5, 3),
        d=z(settings.d),
        r=z(settings.r),
    )


def integrator_options(settings: SimSettings) -> IntegratorOptions:
    """The Simulator's integrator options (atol = rtol/100; steps bounded per tick)."""
    return tick_options(settings.integrator, settings.rtol, settings.rk4_dt)


def tick_options(method: str, rtol: float, dt: float) -> IntegratorOptions:
    """sim_node's integrator options for ``method``: atol = rtol/100, at most
    MAX_STEPS_PER_TICK steps per tick (also the offline closed loop's)."""
    rtol = float(rtol)
    return IntegratorOptions(
        method=method, rtol=rtol, atol=rtol * 1e-2, dt=float(dt), max_steps=MAX_STEPS_PER_TICK
    )


_DEFAULTS = SimSettings()


def _check_mechanism(settings: SimSettings) -> str | None:
    if settings.mechanism_file:
        for name in sorted(MECHANISM_PARAMETERS):
            if getattr(settings, name) != getattr(_DEFAULTS, name):
                return (
                    f"{name}: not used while mechanism_file is set (the file gives Table 2); "
                    "set mechanism_file to '' to use the parameters"
                )
    try:
        body = mechanism(settings)
    except ValueError as err:
        return f"Table 2 parameters (mass, inertia, d, r): {err}"
    problem = check_mass_matrix(body)
    if problem is not None:
        return f"Table 2 parameters (mass, inertia, d, r): {problem}"
    # springs and dampers slow enough to integrate (dock_sim.limits.MIN_TIME_SCALE)
    return check_joints(
        "stiffness", settings.stiffness, damping=(0.0,) * 4, mechanism=body
    ) or check_joints("damping", settings.damping, stiffness=(0.0,) * 4, mechanism=body)


PARAMETERS: ParameterSet[SimSettings] = ParameterSet(
    SimSettings,
    node=NODE_NAME,
    check=_check_mechanism,
    yaml_header=(
        "sim_node parameters: the paper's defaults (SI units, radians; REP 103).",
        "Generated by `python -m dock_sim.sim_node --print-params-yaml` from",
        "dock_common/paper_tables.py; tests/unit/test_sim_settings.py checks that it is current.",
    ),
)


_DAMPING_COMMAND = vector(4, lo=0.0)


def damper_command_problem(damping: Sequence[float], lock: Sequence[bool]) -> str | None:
    """Why a DamperCommand is refused ("field: reason"), or None: 4 finite coefficients
    >= 0 and 0 or 4 lock flags."""
    problem = _DAMPING_COMMAND(list(damping))
    if problem is not None:
        return f"damping: {problem}"
    if len(lock) not in (0, 4):
        return f"lock: needs 0 or 4 values, got {len(lock)}"
    return None

"""sim_node: integrates the Kane model in simulated time and publishes the sensors.

A thin rclpy shell around :class:`dock_sim.simulation.Simulator` (paper Section 3)
and :mod:`dock_sim.sensors` (Section 2). Every tick advances the model by
1/``sensor_rate`` of simulated time and publishes, stamped with the simulated time
(``use_sim_time``-friendly; the node itself is the ``/clock`` source):

* ``/clock`` (rosgraph_msgs/Clock);
* the Gyro-X/Y/Z encoders (dock_msgs/EncoderReading) and the Slide-Z linear
  displacement sensor (dock_msgs/LinearDisplacement), quantised and optionally noisy;
* ``/joint_states`` (sensor_msgs/JointState): ground-truth x4, x5, x6, x10 and their
  rates y4, y5, y6, y10;
* the base odometry (nav_msgs/Odometry): pose of the base frame origin (x7..x9) and
  the base attitude in frame "world"; twist (REP 105 / nav_msgs convention) in the
  child frame "base_link": linear = A_1ᵀ·(y7, y8, y9), the velocity of the base frame
  origin, and angular = A_1ᵀ·(y1, y2, y3), the base angular velocity, both resolved
  in base_link axes. Covariances are zero: this is ground truth;
* ``/dock/load`` (geometry_msgs/WrenchStamped, frame "world"): the external load on
  segment 5, averaged over the step that ends at the stamp (a 0.01 s pulse and
  0.01 s ticks would otherwise fall between two samples; the average keeps the
  impulse: Σ wrench·dt over the messages equals the applied impulse). During a
  docking run: the contact wrench on the plate, see below;
* ``/dock/damper_state`` (dock_msgs/DamperState): the MR dampers and locks of
  dock_sim.devices: commanded and reached coefficients (15 ms lag, saturation),
  coil currents, damper efforts, lock states (released, engaging, engaged,
  slipping), lock torques/forces and the energy dissipated since the scenario
  started. DamperCommands go to these devices; the ``damping`` parameter is a
  command too. In the rigid docking mode the joints are held by ideal locks
  (the paper's rigid condition), reported engaged, and commands are ignored;
* ``/dock/target/odom`` (nav_msgs/Odometry, docking runs only): the target's centroid
  and attitude in "world", twist in the child frame "target" (its body axes), the
  same conventions as the base odometry;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, about 1 Hz wall time): OK;
  WARN near the x2 = ±90° Euler singularity (reporting only: the model integrates
  a quaternion); ERROR with the integrator's message when it stopped. The node
  stays alive; a StartScenario request with ``reset`` true recovers.

Docking (Section 6, ``StartScenario`` scenario "docking", field ``mode``): "rigid",
"damping1" or "damping2" (Table 9; empty = "damping2"). The request always resets:
the mechanism at rest in the zero state and the target (Table 7) 200 mm off the tip
on every axis, at the current simulated time (``start_time``); the node's Simulator
switches to the coupled mechanism + target model (dock_sim.docking, maximum step
1 ms) with the mode's stiffness (Table 6) and damping, holding every joint in
"rigid". The mode's values are written to the ``stiffness`` and ``damping``
parameters (visible with ``ros2 param get``); when the node returns to the
mechanism-only model (any later StartScenario with reset, or "" + reset) the values
from before the run come back, unless the parameters were changed meanwhile. A pulse
scenario without reset is refused during a docking run. ``/dock/load`` then carries
the contact wrench on the docking plate (the reaction of the force on the target),
*the mean over the step that ends at the stamp*, like the pulse load, and obtained
from the target's momentum change over the step (the contact is the only load on
the target), so Σ force·dt over the messages equals the contact impulse exactly:
force = −m_t·Δv_t/dt; torque = −ΔH_Q/dt, the mean moment of that force about Q, the
tip of segment 5 at the middle of the step (the mean of its positions at both ends;
H_Q the target's angular momentum about Q). It differs from the mean moment about
the moving tip by at most max|tip − Q| over the step times the mean |force| (about
|Δtip|/2·|force|). Messages between contacts are exact zeros. The 1 ms maximum step
applies to "dopri5"; with "rk4" choose ``rk4_dt`` well below the contact's time scale
(about 1e-5 s).

Pacing: ``real_time_factor`` 1 runs at wall-clock pace, k > 0 k times faster,
0 as fast as possible. The ticks are paced on the steady clock, so the node is
not affected by ``use_sim_time`` (it is the clock source itself).

Run: ``ros2 run dock_sim sim_node --ros-args --params-file config/sim_node.yaml``,
here ``ros2_ws/install/dock_sim/lib/dock_sim/sim_node`` or
``python -m dock_sim.sim_node``. ``python -m dock_sim.sim_node --print-params-yaml``
prints the default parameter file (config/sim_node.yaml is that output).
"""

from __future__ import annotations

import math
import signal
import sys
import textwrap
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from numpy.typing import NDArray
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_services_default
from rclpy.service_introspection import ServiceIntrospectionState
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState

from dock_msgs.msg import (
    DamperCommand,
    DamperState,
    EncoderReading,
    LinearDisplacement,
    ScenarioEvent,
)
from dock_msgs.srv import StartScenario
from dock_sim import layout as L
from dock_sim import topics
from dock_sim.devices import DeviceSimulator
from dock_sim.docking import MODES, DockingScenario
from dock_sim.integrator import EULER_WARN_SIN, KIND_DOCKING
from dock_sim.kane_model import tip_positions
from dock_sim.loads import AXES, LoadSchedule
from dock_sim.packed import body_of
from dock_sim.parameters import (
    DAMPING_TABLE3,
    PULSE_DURATION,
    PULSE_FORCE,
    PULSE_TORQUE,
    STIFFNESS_TABLE6,
    TABLE2,
    UNIDIRECTIONAL_MAGNITUDE,
    MechanismParameters,
)
from dock_sim.sensors import (
    COUNTS_PER_REVOLUTION_DEFAULT,
    DISPLACEMENT_RESOLUTION_DEFAULT,
    Encoder,
    LinearDisplacementSensor,
)
from dock_sim.simulation import IntegratorOptions, Simulator
from dock_sim.units import JOINT_NAMES

NODE_NAME = "sim_node"

#: Integration steps allowed per tick; beyond it the integrator stops with an error
#: rather than block the node (a physical setting needs a few steps per 10 ms).
MAX_STEPS_PER_TICK = 100_000
#: With real_time_factor 0, ticks run back to back for this long [s] of wall time
#: before control returns to the executor (services and subscriptions).
FAST_BATCH_WALL_S = 0.005
#: With real_time_factor > 0, at most this many ticks are caught up in one callback;
#: beyond it the pace is re-anchored (the node cannot keep up) and a warning logged.
#: Small, so that damper commands arriving meanwhile apply within 50 ms of sim time
#: even when the machine is loaded (a closed loop degrades more from late commands
#: than from a slower pace).
MAX_CATCH_UP_TICKS = 5
DIAGNOSTICS_PERIOD_S = 1.0
MIN_TIMER_PERIOD_S = 1e-3

SENSOR_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
STATE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
EVENT_QOS = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)

SCENARIOS = ("pulse_6d", "unidirectional", "custom", "docking")
DOCKING_MODES = tuple(MODES)  # "rigid", "damping1", "damping2" (Table 9)
DOCKING_DEFAULT_MODE = "damping2"
#: Largest integration step of the docking model [s] (as dock_sim.docking.simulate_docking):
#: the stiff contact must not be stepped over.
DOCKING_H_MAX = 1e-3
#: Until topics.py has them (lead's file): the target odometry topic and frame.
TARGET_ODOM = getattr(topics, "TARGET_ODOM", "/dock/target/odom")
FRAME_TARGET = getattr(topics, "FRAME_TARGET", "target")
_DEFAULT_OPTIONS = IntegratorOptions()


# --------------------------------------------------------------------------- parameters
Check = Callable[[Any], str | None]


def _vector(n: int, *, minimum: float | None = None) -> Check:
    """Exactly n finite values, each ≥ minimum when given."""

    def check(value: Any) -> str | None:
        v = list(value)
        if len(v) != n:
            return f"needs exactly {n} values, got {len(v)}"
        if not all(math.isfinite(x) for x in v):
            return f"values must be finite, got {v}"
        if minimum is not None and any(x < minimum for x in v):
            return f"values must be >= {minimum:g}, got {v}"
        return None

    return check


def _scalar(lo: float, hi: float) -> Check:
    def check(value: Any) -> str | None:
        if not (math.isfinite(value) and lo <= value <= hi):
            return f"must be in [{lo:g}, {hi:g}], got {value}"
        return None

    return check


def _one_of(*choices: str) -> Check:
    def check(value: Any) -> str | None:
        return None if value in choices else f"must be one of {list(choices)}, got {value!r}"

    return check


def _check_autostart(value: Any) -> str | None:
    if value == "":
        return None
    try:
        _autostart_spec(value)
    except ScenarioError as err:
        return str(err)
    return None


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: declared once with its default, description and check."""

    name: str
    default: float | int | str | list[float]
    description: str
    check: Check
    float_range: tuple[float, float] | None = None
    int_range: tuple[int, int] | None = None
    constraints: str = ""

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(
            description=self.description, additional_constraints=self.constraints
        )
        if self.float_range is not None:
            d.floating_point_range = [
                FloatingPointRange(from_value=self.float_range[0], to_value=self.float_range[1])
            ]
        if self.int_range is not None:
            d.integer_range = [
                IntegerRange(from_value=self.int_range[0], to_value=self.int_range[1], step=1)
            ]
        return d


def _floats(a: NDArray[np.float64]) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=float).reshape(-1)]


JOINT_ORDER = "order Gyro-X, Gyro-Y, Gyro-Z, Slide-Z"

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("stiffness", _floats(STIFFNESS_TABLE6),
              f"Joint stiffness K, {JOINT_ORDER}: [N*m/rad] x3, [N/m]. Default Table 6.",
              _vector(4, minimum=0.0), constraints="4 finite values >= 0"),
    ParamSpec("damping", _floats(DAMPING_TABLE3),
              f"Joint viscous damping B, {JOINT_ORDER}: [N*m*s/rad] x3, [N*s/m]. "
              "Default Table 3. A DamperCommand overrides it until the next change.",
              _vector(4, minimum=0.0), constraints="4 finite values >= 0"),
    ParamSpec("mass", _floats(TABLE2.mass),
              "Table 2 segment masses m_1..m_5 [kg] (base, gyro frame 2, gyro frame 3, "
              "sliding frame 1, sliding frame 2).",
              _vector(5), constraints="5 finite values > 0"),
    ParamSpec("inertia", _floats(TABLE2.inertia),
              "Table 2 principal inertias about each centroid in frame k [kg*m^2], "
              "row-major (5 segments x (Ixx, Iyy, Izz)).",
              _vector(15), constraints="15 finite values > 0"),
    ParamSpec("d", _floats(TABLE2.d[:, 2]),
              "Table 2 distal joint position d_k along the local +Z axis of frame k [m].",
              _vector(5), constraints="5 finite values; d_2 = d_3 = 0"),
    ParamSpec("r", _floats(TABLE2.r[:, 2]),
              "Table 2 centroid position r_k along the local +Z axis of frame k [m].",
              _vector(5), constraints="5 finite values"),
    ParamSpec("sensor_rate", 100.0,
              "Tick rate [Hz] in simulated time: each tick advances the model by "
              "1/sensor_rate and publishes every sensor once.",
              _scalar(1.0, 10_000.0), float_range=(1.0, 10_000.0)),
    ParamSpec("real_time_factor", 1.0,
              "Simulated seconds per wall-clock second: 1 = real time, 0 = as fast as possible.",
              _scalar(0.0, 1000.0), float_range=(0.0, 1000.0)),
    ParamSpec("encoder_counts_per_revolution", COUNTS_PER_REVOLUTION_DEFAULT,
              "Gyro joint encoder resolution [counts per revolution] (default 17 bit).",
              lambda v: None if 4 <= v <= 2**32 - 1 else f"must be in [4, {2**32 - 1}], got {v}",
              int_range=(4, 2**32 - 1)),
    ParamSpec("displacement_resolution", DISPLACEMENT_RESOLUTION_DEFAULT,
              "Slide-Z linear displacement sensor resolution [m per count] (default 1 um).",
              _scalar(1e-9, 1e-2), float_range=(1e-9, 1e-2)),
    ParamSpec("encoder_noise_std", 0.0,
              "Standard deviation of the Gaussian encoder noise [rad], added before "
              "quantisation (0 = ideal).",
              _scalar(0.0, 1.0), float_range=(0.0, 1.0)),
    ParamSpec("displacement_noise_std", 0.0,
              "Standard deviation of the Gaussian displacement noise [m], added before "
              "quantisation (0 = ideal).",
              _scalar(0.0, 0.1), float_range=(0.0, 0.1)),
    ParamSpec("noise_seed", 0,
              "Seed of the sensor noise generators (same seed, same noise).",
              lambda v: None if 0 <= v <= 2**32 - 1 else f"must be in [0, {2**32 - 1}], got {v}",
              int_range=(0, 2**32 - 1)),
    ParamSpec("integrator", _DEFAULT_OPTIONS.method,
              "'dopri5' (adaptive Dormand-Prince 5(4), tolerance rtol, atol = rtol/100) or "
              "'rk4' (fixed step rk4_dt).",
              _one_of("dopri5", "rk4"), constraints="'dopri5' | 'rk4'"),
    ParamSpec("rtol", _DEFAULT_OPTIONS.rtol,
              "Relative tolerance of dopri5 (atol = rtol/100).",
              _scalar(1e-13, 1e-2), float_range=(1e-13, 1e-2)),
    ParamSpec("rk4_dt", _DEFAULT_OPTIONS.dt,
              "Step of the fixed-step rk4 integrator [s].",
              _scalar(1e-7, 0.1), float_range=(1e-7, 0.1)),
    ParamSpec("autostart_scenario", "",
              "Scenario started at t = 0 (demos): '' (none), 'pulse_6d', 'custom' "
              "(= the Section 5.1 pulse) or 'unidirectional:<axis>' with axis fx..mz.",
              _check_autostart, constraints="'' | pulse_6d | custom | unidirectional:<axis>"),
)
PARAMETER_SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMETERS}
MECHANISM_PARAMETERS = ("mass", "inertia", "d", "r")
INTEGRATOR_PARAMETERS = ("integrator", "rtol", "rk4_dt")
SENSOR_PARAMETERS = (
    "encoder_counts_per_revolution",
    "displacement_resolution",
    "encoder_noise_std",
    "displacement_noise_std",
    "noise_seed",
)


def default_parameters() -> dict[str, Any]:
    """Name → default value of every sim_node parameter (all from parameters.py)."""
    return {p.name: p.default for p in PARAMETERS}


def _mechanism(values: dict[str, Any]) -> MechanismParameters:
    def z(v: Sequence[float]) -> NDArray[np.float64]:
        out = np.zeros((5, 3))
        out[:, 2] = list(v)
        return out

    return MechanismParameters(
        mass=np.array(values["mass"], dtype=float),
        inertia=np.array(values["inertia"], dtype=float).reshape(5, 3),
        d=z(values["d"]),
        r=z(values["r"]),
    )


def _options(values: dict[str, Any]) -> IntegratorOptions:
    rtol = float(values["rtol"])
    return IntegratorOptions(
        method=values["integrator"],
        rtol=rtol,
        atol=rtol * 1e-2,
        dt=float(values["rk4_dt"]),
        max_steps=MAX_STEPS_PER_TICK,
    )


def validate_parameters(changed: dict[str, Any], current: dict[str, Any]) -> str | None:
    """Reason why the changed values cannot be applied on top of current, or None."""
    for name, value in changed.items():
        spec = PARAMETER_SPECS.get(name)
        if spec is None:
            continue  # e.g. use_sim_time: rclpy's own
        problem = spec.check(value)
        if problem is not None:
            return f"{name}: {problem}"
    merged = {**current, **changed}
    if any(name in changed for name in MECHANISM_PARAMETERS):
        try:
            _mechanism(merged)
        except ValueError as err:
            return f"Table 2 parameters (mass, inertia, d, r): {err}"
    return None


def _yaml_value(value: Any) -> str:
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        mantissa, _, exponent = text.partition("e")
        if "." not in mantissa:  # YAML 1.1 reads "1e-06" as a string
            mantissa += ".0"
        return mantissa + ("e" + exponent if exponent else "")
    return "[" + ", ".join(_yaml_value(v) for v in value) + "]"


def parameters_yaml() -> str:
    """The default parameter file (``--ros-args --params-file``) for node ``sim_node``."""
    lines = [
        "# sim_node parameters: the paper's defaults (SI units, radians; REP 103).",
        "# Generated by `python -m dock_sim.sim_node --print-params-yaml` from",
        "# dock_sim/parameters.py; tests/test_sim_node.py checks that it is current.",
        f"{NODE_NAME}:",
        "  ros__parameters:",
    ]
    for p in PARAMETERS:
        lines.extend(f"    # {line}" for line in textwrap.wrap(p.description, 90))
        lines.append(f"    {p.name}: {_yaml_value(p.default)}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- scenarios
class ScenarioError(ValueError):
    """A StartScenario request that cannot be served; the text names the field."""


@dataclass(frozen=True)
class ScenarioSpec:
    """A collision to apply: a rectangular pulse (Section 5.1 / 5.2), or the Section 6
    docking contact (``mode`` set, no external load)."""

    name: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    duration: float
    mode: str = ""  # docking only: a key of dock_sim.docking.MODES

    @property
    def docking(self) -> bool:
        return bool(self.mode)

    def schedule(self, start: float) -> LoadSchedule:
        if self.docking:
            return LoadSchedule.none()
        return LoadSchedule.pulse(self.force, self.torque, self.duration, start)


def _triple(v: Sequence[float]) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def scenario_spec(
    scenario: str,
    axis: str = "",
    magnitude: float = 0.0,
    force: Sequence[float] = (0.0, 0.0, 0.0),
    torque: Sequence[float] = (0.0, 0.0, 0.0),
    duration: float = 0.0,
    *,
    mode: str = "",
) -> ScenarioSpec:
    """The load of a StartScenario request; zero/empty fields take the paper's defaults.

    * "pulse_6d": Section 5.1, F = M = (m, m, m) with m = magnitude (0 → the paper's
      100 N and 100 N·m);
    * "unidirectional": Section 5.2, one component ``axis`` (fx..mz) of ``magnitude``;
    * "custom": ``force`` and ``torque`` as given; both all-zero → the Section 5.1 pulse;
    * "docking": Section 6 contact with the target in ``mode`` "rigid", "damping1" or
      "damping2" (Table 9; "" → "damping2"); no load field may be set.

    Raises:
        ScenarioError: naming the offending field.
    """
    if scenario not in SCENARIOS:
        raise ScenarioError(f"scenario: unknown {scenario!r}; expected one of {list(SCENARIOS)}")
    if scenario != "docking" and mode:
        raise ScenarioError(f"mode: only used by scenario 'docking', not {scenario!r}")
    if scenario == "docking":
        return _docking_spec(mode, axis, magnitude, force, torque, duration)
    for field_name, values in (("force", force), ("torque", torque),
                               ("magnitude", [magnitude]), ("duration", [duration])):
        if not all(math.isfinite(v) for v in values):
            raise ScenarioError(f"{field_name}: must be finite, got {list(values)}")
    if duration < 0.0:
        raise ScenarioError(f"duration: must be >= 0 (0 = the paper's {PULSE_DURATION} s), "
                            f"got {duration}")
    dur = duration if duration > 0.0 else PULSE_DURATION
    mag = magnitude if magnitude != 0.0 else UNIDIRECTIONAL_MAGNITUDE
    given_load = any(v != 0.0 for v in (*force, *torque))
    if scenario != "custom" and given_load:
        raise ScenarioError(f"force/torque: only used by scenario 'custom', not {scenario!r}")
    if scenario != "unidirectional" and axis:
        raise ScenarioError(f"axis: only used by scenario 'unidirectional', not {scenario!r}")
    if scenario == "pulse_6d":
        if magnitude == 0.0:
            return ScenarioSpec(scenario, _triple(PULSE_FORCE), _triple(PULSE_TORQUE), dur)
        return ScenarioSpec(scenario, (magnitude,) * 3, (magnitude,) * 3, dur)
    if scenario == "unidirectional":
        if axis not in AXES:
            raise ScenarioError(f"axis: must be one of {list(AXES)} for 'unidirectional', "
                                f"got {axis!r}")
        w = [0.0] * 6
        w[AXES[axis]] = mag
        return ScenarioSpec(scenario, _triple(w[:3]), _triple(w[3:]), dur)
    if magnitude != 0.0:
        raise ScenarioError("magnitude: not used by scenario 'custom' (give force/torque)")
    if not given_load:
        return ScenarioSpec(scenario, _triple(PULSE_FORCE), _triple(PULSE_TORQUE), dur)
    return ScenarioSpec(scenario, _triple(force), _triple(torque), dur)


def _docking_spec(
    mode: str,
    axis: str,
    magnitude: float,
    force: Sequence[float],
    torque: Sequence[float],
    duration: float,
) -> ScenarioSpec:
    mode = mode or DOCKING_DEFAULT_MODE
    if mode not in MODES:
        raise ScenarioError(f"mode: unknown {mode!r} for scenario 'docking'; expected one of "
                            f"{list(DOCKING_MODES)} (Table 9) or '' (= {DOCKING_DEFAULT_MODE!r})")
    unused = "not used by scenario 'docking' (the load is the contact with the target)"
    if axis:
        raise ScenarioError(f"axis: {unused}")
    if magnitude != 0.0:
        raise ScenarioError(f"magnitude: {unused}")
    if any(v != 0.0 for v in (*force, *torque)):
        raise ScenarioError(f"force/torque: {unused}")
    if duration != 0.0:
        raise ScenarioError("duration: not used by scenario 'docking' (the run goes on until "
                            "the next StartScenario)")
    return ScenarioSpec("docking", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, mode=mode)


def _autostart_spec(value: str) -> ScenarioSpec:
    name, _, axis = value.partition(":")
    if name == "docking":
        raise ScenarioError("'docking' cannot be autostarted; start it with the "
                            f"{topics.START_SCENARIO} service")
    if name == "unidirectional" and not axis:
        raise ScenarioError("write 'unidirectional:<axis>' with axis one of fx..mz")
    return scenario_spec(name, axis=axis)


# --------------------------------------------------------------------------- helpers
def stamp_of(t: float) -> Time:
    """builtin_interfaces/Time of a simulated time t ≥ 0 [s] (nearest nanosecond)."""
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def mean_wrench(load: LoadSchedule, a: float, b: float) -> NDArray[np.float64] | None:
    """Mean of the piecewise-linear load over [a, b] (6,), or None where it is zero.

    Overlaps shorter than 1e-9 of the interval are ignored: they come from rounding
    (a pulse that ends at start + duration, one ulp past the tick k·dt).
    """
    if load.t0.size == 0 or b <= load.t0[0] or a >= load.t1[-1] or b <= a:
        return None
    lo = np.maximum(load.t0, a)
    hi = np.minimum(load.t1, b)
    keep = hi - lo > 1e-9 * (b - a)
    if not keep.any():
        return None
    t0, span = load.t0[keep], (load.t1 - load.t0)[keep]
    lo, hi = lo[keep], hi[keep]
    slope = (load.w1 - load.w0)[keep] / span[:, None]
    w_lo = load.w0[keep] + slope * (lo - t0)[:, None]
    w_hi = load.w0[keep] + slope * (hi - t0)[:, None]
    return np.sum(0.5 * (w_lo + w_hi) * (hi - lo)[:, None], axis=0) / (b - a)


def _to_body(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """A_1ᵀ·v: an inertial vector in base_link axes, A_1 the rotation of quaternion q.

    q = (w, x, y, z) maps base_link to the inertial frame; plain floats (cheaper than
    numpy for one 3-vector). v' = v − 2w(u×v) + 2u×(u×v) with u = (x, y, z), |q| = 1.
    """
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    vx, vy, vz = v
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx  # u × v
    dx, dy, dz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx  # u × (u × v)
    return (vx - 2.0 * (w * cx - dx), vy - 2.0 * (w * cy - dy), vz - 2.0 * (w * cz - dz))


def _to_world(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """A·v: a body-axes vector in the inertial frame, A the rotation of quaternion q."""
    w, x, y, z = q
    return _to_body((w, -x, -y, -z), v)


def _set_vector3(v: Any, values: Sequence[float]) -> None:
    v.x, v.y, v.z = float(values[0]), float(values[1]), float(values[2])


def target_momenta(
    state: NDArray[np.float64], scenario: DockingScenario, about: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Linear momentum (3,) and angular momentum about the fixed point ``about`` (3,) of
    the docking target in a (37,) state (layout of dock_sim.docking_model), inertial."""
    q = state[L.TARGET_QUAT].tolist()
    w_body = _to_body(q, state[L.TARGET_OMEGA].tolist())
    h_c = np.array(_to_world(q, (scenario.target_inertia * w_body).tolist()))
    p = scenario.target_mass * state[L.TARGET_VEL]
    return p, h_c + np.cross(state[L.TARGET_POS] - about, p)


def contact_wrench(
    s0: NDArray[np.float64],
    s1: NDArray[np.float64],
    dt: float,
    scenario: DockingScenario,
    mechanism: MechanismParameters,
) -> NDArray[np.float64] | None:
    """Mean contact wrench on the docking plate over a step from state s0 to s1 (37,).

    (6,) force [N] and torque [N·m] about Q, the tip of segment 5 at mid-step (mean of
    its positions at both ends), inertial; None when there was no contact in the step
    (the target's velocity did not change). From the target's momentum change: the
    contact is the only load on the target, so force·dt is the contact impulse on the
    plate exactly and torque·dt the angular impulse about Q.
    """
    if np.array_equal(s0[L.TARGET_VEL], s1[L.TARGET_VEL]):
        return None
    pair = np.ascontiguousarray(np.stack((s0[L.MECHANISM], s1[L.MECHANISM])))
    tips = tip_positions(pair, body_of(mechanism))
    q = 0.5 * (tips[0] + tips[1])
    p0, h0 = target_momenta(s0, scenario, q)
    p1, h1 = target_momenta(s1, scenario, q)
    return np.concatenate((-(p1 - p0) / dt, -(h1 - h0) / dt))


def _warm_up(sim: Simulator) -> None:
    """Load the compiled integrator (numba cache) before the first paced tick."""
    probe = Simulator(sim.stiffness, sim.damping, mechanism=sim.mechanism, options=sim.options)
    probe.load = LoadSchedule.pulse(duration=1e-3)
    probe.advance(2e-3)
    tip_positions(np.ascontiguousarray(probe.state[None]), body_of(sim.mechanism))


@dataclass
class _DockingRun:
    """The docking run in progress (node side)."""

    mode: str
    locks: tuple[bool, ...]  # Gyro-X, Gyro-Y, Gyro-Z, Slide-Z held
    scenario: DockingScenario
    saved: dict[str, list[float]]  # stiffness/damping parameters from before the run
    applied: dict[str, list[float]]  # the mode's values written into them


# --------------------------------------------------------------------------- node
class SimNode(Node):
    """Integrates the docking mechanism in simulated time and publishes its sensors."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        for p in PARAMETERS:
            self.declare_parameter(p.name, p.default, p.descriptor())
        self._p: dict[str, Any] = {p.name: self.get_parameter(p.name).value for p in PARAMETERS}
        problem = validate_parameters(self._p, default_parameters())
        if problem is not None:
            raise ValueError(f"invalid parameter {problem}")

        self._sim = Simulator(self._p["stiffness"], self._p["damping"],
                              mechanism=_mechanism(self._p), options=_options(self._p))
        _warm_up(self._sim)
        self._dev: DeviceSimulator | None = None  # MR dampers and locks on the joints
        self._attach_devices(self._p["damping"])
        self._make_sensors()
        self._t = 0.0  # simulated time of the last tick [s]
        self._rate_epoch = 0.0  # simulated time of tick 0 at the current sensor_rate
        self._tick = 0
        self._energy_offset = 0.0
        self._failure_logged = False
        self._lock_logged = False
        self._max_sin_x2 = 0.0  # max |sin x2| since the last diagnostics report
        self._docking: _DockingRun | None = None  # set while the docking model runs
        self._build_messages()

        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, SENSOR_QOS)
        self._pub_enc = [self.create_publisher(EncoderReading, name, SENSOR_QOS)
                         for name in topics.ENCODERS]
        self._pub_disp = self.create_publisher(LinearDisplacement, topics.SLIDE_DISPLACEMENT,
                                               SENSOR_QOS)
        self._pub_joints = self.create_publisher(JointState, topics.JOINT_STATES, SENSOR_QOS)
        self._pub_odom = self.create_publisher(Odometry, topics.BASE_ODOM, SENSOR_QOS)
        self._pub_target = self.create_publisher(Odometry, TARGET_ODOM, SENSOR_QOS)
        self._pub_load = self.create_publisher(WrenchStamped, topics.LOAD, SENSOR_QOS)
        self._pub_damper = self.create_publisher(DamperState, topics.DAMPER_STATE, SENSOR_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, STATE_QOS)
        self._pub_event = self.create_publisher(ScenarioEvent, topics.SCENARIO_EVENT, EVENT_QOS)
        self.create_subscription(DamperCommand, topics.DAMPER_COMMAND, self._on_damper_command,
                                 STATE_QOS)
        srv = self.create_service(StartScenario, topics.START_SCENARIO, self._on_start_scenario)
        # requests and responses on /dock/start_scenario/_service_event, for the recorder
        srv.configure_introspection(self.get_clock(), qos_profile_services_default,
                                    ServiceIntrospectionState.CONTENTS)

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._tick_timer = None
        self._schedule_ticks()
        self._diag_t = (time.monotonic(), 0.0)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics, clock=self._steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        if self._p["autostart_scenario"]:
            self._start(_autostart_spec(self._p["autostart_scenario"]))
        rtf = self._p["real_time_factor"]
        self.get_logger().info(
            f"sim_node ready: {self._p['sensor_rate']:g} Hz, real_time_factor "
            f"{rtf:g}{' (as fast as possible)' if rtf == 0 else ''}, "
            f"integrator {self._p['integrator']}")

    # ----------------------------------------------------------------- set-up helpers
    def _make_sensors(self) -> None:
        seeds = np.random.SeedSequence(int(self._p["noise_seed"])).spawn(2)
        self._encoder = Encoder(self._p["encoder_counts_per_revolution"],
                                self._p["encoder_noise_std"], seed=seeds[0])
        self._slide = LinearDisplacementSensor(self._p["displacement_resolution"],
                                               self._p["displacement_noise_std"], seed=seeds[1])

    def _build_messages(self) -> None:
        """Message objects reused every tick (publish serialises them at once)."""
        self._msg_clock = ClockMsg()
        self._msg_enc = []
        for name, frame in zip(JOINT_NAMES[:3], topics.JOINT_FRAMES[:3], strict=True):
            m = EncoderReading(joint_name=name)
            m.header.frame_id = frame
            self._msg_enc.append(m)
        self._msg_disp = LinearDisplacement(joint_name=JOINT_NAMES[3])
        self._msg_disp.header.frame_id = topics.JOINT_FRAMES[3]
        self._msg_joints = JointState(name=list(JOINT_NAMES))
        self._msg_odom = Odometry(child_frame_id=topics.FRAME_BASE)
        self._msg_odom.header.frame_id = topics.FRAME_INERTIAL
        self._msg_target = Odometry(child_frame_id=FRAME_TARGET)
        self._msg_target.header.frame_id = topics.FRAME_INERTIAL
        self._msg_load = WrenchStamped()
        self._msg_load.header.frame_id = topics.FRAME_INERTIAL
        self._msg_damper = DamperState(
            joint_names=list(JOINT_NAMES),
            coil_current=[0.0] * 4,
            lock_state=[DamperState.LOCK_RELEASED] * 4,
            lock_effort=[0.0] * 4,
        )
        self._load_active = False

    def _schedule_ticks(self) -> None:
        """(Re)create the tick timer for the current sensor_rate and real_time_factor."""
        if self._tick_timer is not None:
            self.destroy_timer(self._tick_timer)
        rtf = self._p["real_time_factor"]
        self._dt = 1.0 / self._p["sensor_rate"]
        # rtf 0: always ready; otherwise one tick per period, at most 1 kHz of callbacks
        # (the anchor logic in _on_tick runs as many ticks as are due)
        period = 0.0 if rtf == 0 else max(self._dt / rtf, MIN_TIMER_PERIOD_S)
        self._anchor: tuple[float, float] | None = None  # (wall, sim) set at the next tick
        self._behind_warned = 0.0
        self._tick_timer = self.create_timer(period, self._on_tick, clock=self._steady)

    # ----------------------------------------------------------------- ticking
    def _on_tick(self) -> None:
        if not self._sim.ok:
            return
        rtf = self._p["real_time_factor"]
        if rtf == 0:
            deadline = time.perf_counter() + FAST_BATCH_WALL_S
            while self._step() and time.perf_counter() < deadline and self.context.ok():
                pass
            return
        now = time.monotonic()
        if self._anchor is None:
            self._anchor = (now - self._dt / rtf, self._t)
        wall0, sim0 = self._anchor
        due = sim0 + (now - wall0) * rtf
        n = 0
        while self._t + 0.5 * self._dt <= due and n < MAX_CATCH_UP_TICKS:
            if not self._step():
                return
            n += 1
        if n == MAX_CATCH_UP_TICKS and self._t + self._dt <= due:
            self._anchor = (now, self._t)
            if now - self._behind_warned > 10.0:
                self._behind_warned = now
                self.get_logger().warning(
                    f"cannot keep up with real_time_factor {rtf:g}; running slower")

    def _step(self) -> bool:
        """Advance one tick and publish it; False when the integrator stopped."""
        t_prev = self._t
        t_next = self._rate_epoch + (self._tick + 1) * self._dt
        s_prev = self._sim.state.copy() if self._docking is not None else None
        (self._dev or self._sim).advance(t_next)
        if not self._sim.ok:
            self._report_failure()
            return False
        self._tick += 1
        self._t = t_next
        self._publish(t_prev, t_next, s_prev)
        return True

    def _report_failure(self) -> None:
        self._tick_timer.cancel()  # until a reset; diagnostics keep running
        if not self._failure_logged:
            self._failure_logged = True
            self.get_logger().error(
                f"integrator stopped at t = {self._sim.t:.6g} s: {self._sim.message}; "
                "the state is frozen until a StartScenario request with reset = true")

    def _publish(self, t_prev: float, t: float, s_prev: NDArray[np.float64] | None) -> None:
        """Every topic of one tick; s_prev: the state at t_prev (docking runs only)."""
        s = self._sim.state
        stamp = stamp_of(t)
        self._msg_clock.clock = stamp
        self._pub_clock.publish(self._msg_clock)

        counts, angles = self._encoder.measure(s[L.GYRO])
        cpr = self._encoder.counts_per_revolution
        for msg, pub, c, a in zip(self._msg_enc, self._pub_enc, counts.tolist(),
                                  angles.tolist(), strict=True):
            msg.header.stamp = stamp
            msg.counts = c
            msg.counts_per_revolution = cpr
            msg.angle = a
            pub.publish(msg)
        c, x = self._slide.measure(s[L.I_SLIDE])
        disp = self._msg_disp
        disp.header.stamp = stamp
        disp.counts = int(c)
        disp.resolution = self._slide.resolution
        disp.displacement = float(x)
        self._pub_disp.publish(disp)

        pos = s[L.JOINT_X].tolist()
        vel = s[L.JOINT_Y].tolist()
        js = self._msg_joints
        js.header.stamp = stamp
        js.position = pos
        js.velocity = vel
        self._pub_joints.publish(js)

        self._publish_odometry(s, stamp)
        if self._docking is not None:
            self._publish_target(s, stamp)
        self._publish_load(t_prev, t, stamp, s_prev)

        ds = self._msg_damper
        ds.header.stamp = stamp
        if self._dev is not None:
            rep = self._dev.report()
            ds.commanded_damping = rep["commanded_damping"].tolist()
            ds.damping = rep["damping"].tolist()
            ds.coil_current = rep["coil_current"].tolist()
            ds.effort = rep["effort"].tolist()
            ds.lock_state = [int(v) for v in rep["lock_state"]]
            ds.lock_effort = rep["lock_effort"].tolist()
            ds.dissipated_energy = float(rep["dissipated_energy"]) - self._energy_offset
            ds.lock_energy = float(rep["lock_energy"])
        else:  # ideal locks of the rigid docking mode; viscous damping
            b = self._sim.damping
            ds.commanded_damping = b.tolist()
            ds.damping = ds.commanded_damping
            ds.effort = [-float(b[i]) * vel[i] for i in range(4)]
            ds.dissipated_energy = float(s[L.I_DISSIPATED]) - self._energy_offset
        self._pub_damper.publish(ds)

    def _publish_odometry(self, s: NDArray[np.float64], stamp: Time) -> None:
        odom = self._msg_odom
        odom.header.stamp = stamp
        pose = odom.pose.pose
        pose.position.x, pose.position.y, pose.position.z = s[L.BASE_POS].tolist()
        w, x, y, z = s[L.QUAT].tolist()
        # sin x2 = A_1[0, 2] (eq. 2): tracked every tick so that the 1 Hz diagnostics
        # report a pass near the x2 = ±90° singularity however short it was
        sin_x2 = abs(2.0 * (x * z + w * y))
        if sin_x2 > self._max_sin_x2:
            self._max_sin_x2 = sin_x2
        q = pose.orientation
        q.w, q.x, q.y, q.z = w, x, y, z
        v = _to_body((w, x, y, z), s[L.BASE_VEL].tolist())  # y7..y9, inertial → base_link
        _set_vector3(odom.twist.twist.linear, v)
        _set_vector3(odom.twist.twist.angular, _to_body((w, x, y, z), s[L.BASE_OMEGA].tolist()))
        self._pub_odom.publish(odom)

    def _publish_target(self, s: NDArray[np.float64], stamp: Time) -> None:
        odom = self._msg_target
        odom.header.stamp = stamp
        pose = odom.pose.pose
        _set_vector3(pose.position, s[L.TARGET_POS].tolist())
        q = s[L.TARGET_QUAT].tolist()
        o = pose.orientation
        o.w, o.x, o.y, o.z = q
        _set_vector3(odom.twist.twist.linear, _to_body(q, s[L.TARGET_VEL].tolist()))
        _set_vector3(odom.twist.twist.angular, _to_body(q, s[L.TARGET_OMEGA].tolist()))
        self._pub_target.publish(odom)

    def _publish_load(
        self, t_prev: float, t: float, stamp: Time, s_prev: NDArray[np.float64] | None
    ) -> None:
        if self._docking is not None and s_prev is not None:
            w = contact_wrench(s_prev, self._sim.state, t - t_prev, self._docking.scenario,
                               self._sim.mechanism)
        else:
            w = mean_wrench(self._sim.load, t_prev, t)
        msg = self._msg_load
        msg.header.stamp = stamp
        if w is not None or self._load_active:
            values = (0.0,) * 6 if w is None else w
            _set_vector3(msg.wrench.force, values[0:3])
            _set_vector3(msg.wrench.torque, values[3:6])
            self._load_active = w is not None
        self._pub_load.publish(msg)

    # ----------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        wall0, sim0 = self._diag_t
        measured_rtf = (self._t - sim0) / max(now - wall0, 1e-9)
        self._diag_t = (now, self._t)
        max_sin_x2, self._max_sin_x2 = self._max_sin_x2, 0.0
        sim = self._sim
        status = DiagnosticStatus(name=f"{NODE_NAME}: Kane model integrator",
                                  hardware_id="dock_sim")
        x = sim.x
        if not sim.ok:
            status.level = DiagnosticStatus.ERROR
            status.message = (f"integrator stopped at t = {sim.t:.6g} s: {sim.message}; "
                              "send StartScenario with reset = true")
        elif sim.euler_singular or max_sin_x2 > EULER_WARN_SIN:
            status.level = DiagnosticStatus.WARN
            peak = math.degrees(math.asin(min(1.0, max(max_sin_x2, abs(math.sin(x[1]))))))
            status.message = (f"base Euler angle |x2| reached {peak:.1f} deg since the last "
                              "report: near the +-90 deg singularity x1 and x3 are ill-defined "
                              "(physics unaffected: the model integrates a quaternion)")
        else:
            status.level = DiagnosticStatus.OK
            status.message = "running"
        status.values = [
            KeyValue(key=k, value=v)
            for k, v in (
                ("sim_time_s", f"{self._t:.6f}"),
                ("real_time_factor_measured", f"{measured_rtf:.3f}"),
                ("integrator", self._p["integrator"]),
                ("integrator_status", sim.message),
                ("steps", str(sim.steps)),
                ("base_euler_x1_x2_x3_deg", " ".join(f"{math.degrees(v):.3f}" for v in x[:3])),
                ("damping", " ".join(f"{v:.6g}" for v in sim.damping)),
                ("stiffness", " ".join(f"{v:.6g}" for v in sim.stiffness)),
                ("model", "mechanism" if self._docking is None
                 else f"docking ({self._docking.mode})"),
            )
        ]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp_of(self._t)
        self._pub_diag.publish(msg)

    # ----------------------------------------------------------------- parameters
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        problem = validate_parameters({p.name: p.value for p in params}, self._p)
        if problem is not None:
            self.get_logger().warning(f"parameter change refused: {problem}")
            return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params: list[Parameter]) -> None:
        changed = {p.name for p in params if p.name in PARAMETER_SPECS}
        for p in params:
            if p.name in PARAMETER_SPECS:
                self._p[p.name] = p.value
        if "stiffness" in changed:
            self._sim.set_stiffness(self._p["stiffness"])
        if "damping" in changed:
            if self._dev is not None:  # a new MR command: reached with the damper's lag
                self._dev.command(damping=self._p["damping"])
            else:
                self._sim.set_damping(self._p["damping"])
        if changed & set(MECHANISM_PARAMETERS):
            self._sim.mechanism = _mechanism(self._p)
        if changed & set(INTEGRATOR_PARAMETERS):
            self._sim.options = _options(self._p)
        if changed & set(SENSOR_PARAMETERS):
            self._make_sensors()
        if changed & {"sensor_rate", "real_time_factor"}:
            if "sensor_rate" in changed:
                self._rate_epoch, self._tick = self._t, 0
            self._schedule_ticks()
        if changed:
            self.get_logger().info(f"parameters applied from the next step: {sorted(changed)}")

    # ----------------------------------------------------------------- commands
    def _on_damper_command(self, msg: DamperCommand) -> None:
        damping = list(msg.damping)
        problem = _vector(4, minimum=0.0)(damping)
        if problem is None and len(msg.lock) not in (0, 4):
            problem = f"lock: needs 0 or 4 values, got {len(msg.lock)}"
        elif problem is not None:
            problem = f"damping: {problem}"
        if problem is not None:
            self.get_logger().warning(f"DamperCommand refused ({problem}); damping unchanged")
            return
        if self._dev is None:  # rigid docking mode: ideal locks, commands do not apply
            if not self._lock_logged:
                self._lock_logged = True
                self.get_logger().info("DamperCommand ignored while the rigid docking mode "
                                       "holds every joint")
            return
        self._dev.command(damping=damping, lock=list(msg.lock) if len(msg.lock) else None)

    def _on_start_scenario(
        self, request: StartScenario.Request, response: StartScenario.Response
    ) -> StartScenario.Response:
        response.start_time = self._t
        try:
            if request.scenario == "" and request.reset:
                spec = None  # reset only
            else:
                spec = scenario_spec(
                    request.scenario, request.axis, request.magnitude,
                    (request.force.x, request.force.y, request.force.z),
                    (request.torque.x, request.torque.y, request.torque.z),
                    request.duration, mode=request.mode,
                )
        except ScenarioError as err:
            response.success, response.message = False, str(err)
            self.get_logger().warning(f"StartScenario refused: {err}")
            return response
        if spec is not None and spec.docking:  # reset implied
            response.start_time = self._start_docking(spec.mode)
            response.success = True
            response.message = self._docking_description(response.start_time)
            self.get_logger().info(response.message)
            return response
        if request.reset:
            self._reset()
        elif not self._sim.ok:
            response.success = False
            response.message = (f"simulation stopped at t = {self._sim.t:.6g} s "
                                f"({self._sim.message}); send reset = true to recover")
            return response
        elif spec is not None and self._docking is not None:
            response.success = False
            response.message = (f"reset: a docking run ({self._docking.mode}) is in progress; "
                                f"{spec.name!r} needs reset = true (back to the mechanism-only "
                                "model)")
            self.get_logger().warning(f"StartScenario refused: {response.message}")
            return response
        if spec is None:
            response.success, response.message = True, f"reset at t = {self._t:.6g} s"
            return response
        response.start_time = self._start(spec)
        response.success = True
        response.message = (f"{spec.name}: force {list(spec.force)} N, torque "
                            f"{list(spec.torque)} N*m for {spec.duration:g} s from "
                            f"t = {response.start_time:.6g} s")
        self.get_logger().info(response.message)
        return response

    def _reset(self) -> None:
        """Zero state at the current simulated time; clears an integrator failure.

        Ends a docking run: back to the mechanism-only model.
        """
        if self._docking is not None:
            self._leave_docking()
        self._sim.reset(t=self._t)
        self._sim.load = LoadSchedule.none()
        # the locks are released; the dampers keep the last command (no transient)
        keep = self._dev.dampers.commanded if self._dev is not None else self._p["damping"]
        self._attach_devices(keep)
        self._energy_offset = 0.0
        self._failure_logged = False
        self._schedule_ticks()
        self.get_logger().info(f"reset to the zero state at t = {self._t:.6g} s")

    def _attach_devices(self, damping: Sequence[float],
                        base_extra: NDArray[np.float64] | None = None) -> None:
        """Fresh MR dampers (at ``damping``, no transient) and released locks on the
        current Simulator (dock_sim.devices)."""
        self._dev = DeviceSimulator(self._sim, base_extra=base_extra)
        self._dev.dampers.set_now(damping, self._sim.t)
        self._dev.command()

    def _set_own_parameters(self, values: dict[str, list[float]]) -> None:
        """Write node parameters at once (visible to ``ros2 param``; the parameter
        callbacks apply them to the Simulator)."""
        result = self.set_parameters_atomically(
            [Parameter(k, value=v) for k, v in values.items()])
        if not result.successful:
            self.get_logger().error(f"could not set parameters {sorted(values)}: "
                                    f"{result.reason}")

    def _start_docking(self, mode: str) -> float:
        """Switch to the coupled mechanism + target model in the Section 6 initial state
        at the current simulated time (a reset) with the mode's stiffness, damping and
        locks; returns the start time."""
        stiffness, damping, lock = MODES[mode]
        locks = tuple(bool(v) for v in np.broadcast_to(lock, (4,)))
        scenario = DockingScenario()
        mechanism = _mechanism(self._p)
        saved = self._docking.saved if self._docking is not None else {
            "stiffness": _floats(self._p["stiffness"]), "damping": _floats(self._p["damping"])}
        applied = {"stiffness": _floats(stiffness), "damping": _floats(damping)}
        start = self._t
        state0 = scenario.initial_state(mechanism)
        self._sim = Simulator(stiffness, damping, mechanism=mechanism, options=_options(self._p),
                              state0=state0, kind=KIND_DOCKING,
                              extra=scenario.extra(np.array(locks)), h_max=DOCKING_H_MAX)
        self._sim.reset(state0, t=start)
        if any(locks):
            self._dev = None  # "rigid": the paper's rigid condition, ideal locks
        else:
            self._attach_devices(damping, base_extra=scenario.extra(False))
        self._docking = _DockingRun(mode, locks, scenario, saved, applied)
        self._set_own_parameters(applied)
        self._energy_offset = 0.0
        self._failure_logged = False
        self._msg_damper.lock_state = [
            DamperState.LOCK_ENGAGED if held else DamperState.LOCK_RELEASED for held in locks]
        self._schedule_ticks()
        event = ScenarioEvent(scenario="docking", start_time=start, duration=0.0)
        event.header.stamp = stamp_of(start)
        event.header.frame_id = topics.FRAME_INERTIAL
        self._pub_event.publish(event)
        return start

    def _docking_description(self, start: float) -> str:
        run = self._docking
        assert run is not None
        sc = run.scenario
        held = [name for name, h in zip(JOINT_NAMES, run.locks, strict=True) if h]
        label = {"rigid": "Damping 1", "damping1": "Damping 1", "damping2": "Damping 2"}
        return (
            f"docking ({run.mode}, Section 6): target {sc.target_mass:g} kg from "
            f"{_floats(sc.target_offset)} m off the tip at {_floats(sc.target_velocity)} m/s, "
            f"{_floats(sc.target_angular_velocity)} rad/s, from t = {start:.6g} s; "
            f"parameters set for the run: stiffness = {run.applied['stiffness']} (Table 6), "
            f"damping = {run.applied['damping']} (Table 9 {label[run.mode]}), restored at the "
            f"next reset; joints held: {held or 'none'}; contact wrench on {topics.LOAD}, "
            f"target odometry on {TARGET_ODOM}")

    def _leave_docking(self) -> None:
        """Back to the mechanism-only model; restore the parameters the run replaced
        (unless they were changed during the run)."""
        run, self._docking = self._docking, None
        assert run is not None
        restore = {name: value for name, value in run.saved.items()
                   if _floats(self._p[name]) == run.applied[name]}
        self._sim = Simulator(self._p["stiffness"], self._p["damping"],
                              mechanism=_mechanism(self._p), options=_options(self._p))
        self._attach_devices(self._p["damping"])
        if restore:
            self._set_own_parameters(restore)
        self._msg_damper.lock_state = [DamperState.LOCK_RELEASED] * 4
        self.get_logger().info(
            f"docking run ({run.mode}) ended: mechanism-only model"
            + (f", parameters {sorted(restore)} restored" if restore else ""))

    def _start(self, spec: ScenarioSpec) -> float:
        """Apply the load from the current tick boundary on (the next step); start time."""
        start = self._t
        self._sim.load = spec.schedule(start)  # replaces any load still pending
        self._energy_offset = float(self._sim.state[L.I_DISSIPATED])
        event = ScenarioEvent(scenario=spec.name, start_time=start, duration=spec.duration)
        event.header.stamp = stamp_of(start)
        event.header.frame_id = topics.FRAME_INERTIAL
        _set_vector3(event.force, spec.force)
        _set_vector3(event.torque, spec.torque)
        self._pub_event.publish(event)
        return start


def _ignore_signal(signum: int, frame: object) -> None:
    """Python-level SIGINT handler: nothing to do, rclpy has shut the context down."""


def main(args: list[str] | None = None) -> int:
    """Entry point: init, spin, clean exit on Ctrl-C or SIGTERM (exit code 0, no traceback)."""
    argv = sys.argv if args is None else args
    if "--print-params-yaml" in argv:
        sys.stdout.write(parameters_yaml())
        return 0
    # rclpy's own SIGINT/SIGTERM handler shuts the context down and spin() returns; the
    # Python-level handler it chains to must not raise KeyboardInterrupt as well, which
    # could land anywhere (even in a destructor, printing a traceback) on exit.
    signal.signal(signal.SIGINT, _ignore_signal)
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = SimNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as err:  # invalid start-up parameters (params file)
        print(f"sim_node: {err}", file=sys.stderr)
        code = 2
    except Exception:
        # A signal shuts the context down at once, possibly in the middle of a publish,
        # which then fails: that is a clean exit, anything else is a real error.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())

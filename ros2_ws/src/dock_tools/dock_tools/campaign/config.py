"""Campaign config: what is dispersed, how, and what counts as a successful capture.

A config is a YAML mapping (examples with every key documented: ``docs/campaigns/``)::

    scenario: docking          # docking (Section 6), pulse (Section 5.1),
                               # unidirectional (Section 5.2) or wrench_csv (a series)
    cases: 1000                # N (default 1000)
    seed: 2026                 # campaign seed (default 0)
    duration_s: 10.0           # simulated time of each case
    dispersions:               # any input of the scenario's catalogue (INPUTS below)
      approach_speed_m_s: {uniform: [0.2, 1.5]}
      mode: {choice: [damping1, damping2]}
    criteria:                  # success criteria (null switches one off)
      capture_within_s: 8.0    # at rest with every lock engaged (rest_within_s,
                               # lock_within_s judge the two alone)
    plots: [[target_mass_kg, target_rate_rad_s]]

The campaign scenarios cover the scenario registry (dock_sim.scenarios, every path's
set; :data:`REGISTRY_SCENARIOS`): ``pulse`` runs its ``pulse_6d`` and ``custom``
(force and torque dispersed in magnitude and direction), ``unidirectional`` one
component ``axis`` of magnitude ``pulse_magnitude``, ``wrench_csv`` the series of the
key ``file`` (a CSV, relative to the config's folder) scaled by ``wrench_scale`` in
amplitude and ``wrench_time_scale`` in time; the three loads start ``load_start_s``
after t = 0 and the criteria count from there. ``docking`` is the docking.

Every input of the scenario is recorded for every case, at its nominal value (the
paper's, ``DockingScenario``'s or the Section 5.1 load) unless the config disperses it.
A dispersion is a number (fixed), ``{uniform: [lo, hi]}``, ``{normal: [mean, std]}``,
``{truncnormal: [mean, std, lo, hi]}`` or ``{choice: [a, b, ...]}`` (optional
``weights``); a direction is ``{cone_rad: c}`` (uniform on the spherical cap of
half-angle c about the nominal axis, or about ``axis: [x, y, z]``).

Each case draws its inputs from its own generator, ``SeedSequence(seed,
spawn_key=(case_id, k))`` for the k-th input of the catalogue, so a case's inputs do
not depend on the order in which cases run, on the number of workers, or on which
other inputs the config disperses. SI units and radians throughout (names carry them).

:func:`load_config` checks the whole file (unknown keys, types, NaN, negative counts,
empty ranges, values outside an input's physical range) and raises
:class:`ConfigError` naming the key, before any case runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dock_common import paper_tables as P
from dock_sim.limits import (
    MAX_FORCE,
    MAX_PULSE_DURATION,
    MAX_TORQUE,
    MIN_PULSE_DURATION,
    check_run_length,
)
from dock_sim.loads import AXES

#: The campaign scenarios; all but docking apply an external load (the Section 5 paths).
SCENARIOS = ("docking", "pulse", "unidirectional", "wrench_csv")
LOAD_SCENARIOS = ("pulse", "unidirectional", "wrench_csv")
#: Every registered scenario (dock_sim.scenarios.names()) -> the campaign scenario that
#: runs it; tests/unit/test_campaign_scenarios.py fails for a registered one missing here.
REGISTRY_SCENARIOS = {
    "pulse_6d": "pulse",
    "custom": "pulse",
    "unidirectional": "unidirectional",
    "docking": "docking",
    "wrench_csv": "wrench_csv",
}
#: Keys of one scenario only (besides TOP_DEFAULTS): ``file`` is the wrench series, its
#: ``file_sha256`` (filled in) makes a resume or a re-run refuse a file since changed.
SCENARIO_KEYS: dict[str, tuple[str, ...]] = {"wrench_csv": ("file", "file_sha256")}
MAX_CASES = 100_000_000

# Physical ranges of the docking inputs (every real input has a finite one, so that a
# value like 1e300 is refused before any case runs rather than failing every case).
MAX_TARGET_MASS = 1000.0
"""Heaviest target [kg] (500 × Table 7's 2 kg)."""
MAX_TARGET_INERTIA = 100.0
"""Largest target principal inertia [kg·m²] (about 10⁴ × Table 7's)."""
MAX_APPROACH_SPEED = 10.0
"""Fastest approach [m/s] (about 12 × Section 6's 0.87 m/s)."""
MAX_TARGET_RATE = 10.0
"""Fastest target spin [rad/s] (about 11 × Section 6's 0.91 rad/s)."""
MAX_LATERAL_OFFSET = 1.0
"""Farthest first contact from the plate's centre [m] (the plate's radius is 0.15 m)."""
MAX_TOLERANCE = 10.0
"""Largest relative spring/damper deviation (k·(1 + δ), δ at most +1000 %)."""
MAX_WRENCH_SCALE = 100.0
"""Largest factor on a wrench series' amplitude or time axis (wrench_scale,
wrench_time_scale); the scaled series must stay within the load limits too."""
#: Ranges of the top-level settings: key → (low, high, low excluded, note); the run
#: length (duration_s, sample_s) is :func:`dock_sim.limits.check_run_length`'s.
SETTING_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "seed": (0, 2**32 - 1, False, ""),
    "worst_cases": (0, 10_000, False, ""),
    "refine_dt_s": (0.0, 1e-3, False, " (0: off; the contact is refined to at most 1 ms)"),
    "rtol": (1e-13, 1.0, False, ""),
    "atol": (0.0, 1.0, True, ""),
    "approach_time_s": (0.0, 3600.0, True, ""),
}
#: Smallest refine_dt_s other than 0 (off) [s]: a finer re-integration allocates too much.
MIN_REFINE_DT = 1e-8

#: Damping sets of dock simulate's pulse scenario and of the docking modes (Table 3, 9).
PULSE_MODES = ("table3", "damping1", "damping2")
DOCKING_PASSIVE_MODES = ("rigid", "damping1", "damping2")
STIFFNESS_SETS = ("table6", "min_fitness", "max_fitness")
JOINTS = ("gyro_x", "gyro_y", "gyro_z", "slide_z")


class ConfigError(ValueError):
    """A campaign config that cannot run; the message names the key."""


def controller_modes() -> tuple[str, ...]:
    """The controller laws (dock_controller.control_laws) a campaign could run in closed
    loop; empty if dock_controller is not importable. The passive presets driven by the
    controller (passive_damping1, passive_damping2: fixed coefficients, the capture
    sequence and the locks) are among them: beside the passive modes damping1 and
    damping2 they show what the controller's capture adds with the dampers held equal."""
    try:
        from dock_controller.control_laws import MODES
    except ImportError:
        return ()
    return tuple(m for m in MODES if m != "passive")


@dataclass(frozen=True)
class Input:
    """One input of a scenario: its name (with its SI unit), nominal value and kind.

    kind: ``real`` (a number, ``low``/``high`` its physical range), ``choice`` (one of
    ``choices``), ``direction`` (a unit vector about ``axis``, recorded as off-axis
    angle and azimuth), ``tolerance`` (a relative deviation drawn per joint) or
    ``seed`` (an integer, by default drawn per case).
    """

    name: str
    kind: str
    nominal: Any = None
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    choices: tuple[str, ...] = ()
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    doc: str = ""

    def columns(self) -> list[str]:
        """The table columns this input fills."""
        if self.kind == "direction":
            stem = self.name.removesuffix("_direction")
            return [f"{stem}_off_axis_rad", f"{stem}_azimuth_rad"]
        if self.kind == "tolerance":
            return [f"{self.name}_{j}" for j in JOINTS]
        return [self.name]


_TARGET_SPEED = float(np.linalg.norm(P.TARGET_SPEED))
_TARGET_RATE = float(np.linalg.norm(P.TARGET_ANGULAR_SPEED))
_PULSE_F = float(np.linalg.norm(P.PULSE_FORCE))
_PULSE_M = float(np.linalg.norm(P.PULSE_TORQUE))
_STIFFNESS_SET = Input(
    "stiffness_set",
    "choice",
    "table6",
    choices=STIFFNESS_SETS,
    doc="joint springs: Table 6 or Table 4's sets",
)
_COMMON_TAIL = (
    Input(
        "spring_tolerance",
        "tolerance",
        0.0,
        low=-1.0,
        low_open=True,
        high=MAX_TOLERANCE,
        doc="relative deviation of each joint spring from its set (k·(1 + δ))",
    ),
    Input(
        "damper_tolerance",
        "tolerance",
        0.0,
        low=-1.0,
        high=MAX_TOLERANCE,
        doc="relative deviation of each joint damper from its set (c·(1 + δ))",
    ),
    Input(
        "sensor_noise_seed",
        "seed",
        None,
        doc="seed of the sensor noise (used by controller modes; passive modes read no sensor)",
    ),
)

_MODE_LOAD = Input(
    "mode",
    "choice",
    "table3",
    choices=PULSE_MODES,
    doc="damping set: table3, damping1, damping2 (Tables 3, 9)",
)
_PULSE_DURATION = Input(
    "pulse_duration_s",
    "real",
    P.PULSE_DURATION,
    low=MIN_PULSE_DURATION,
    high=MAX_PULSE_DURATION,
    doc="pulse duration (Section 5.1: 0.01 s)",
)
#: Last in every load scenario (so that adding it kept the pulse inputs' seed streams).
_LOAD_START = Input(
    "load_start_s",
    "real",
    0.0,
    low=0.0,
    high=MAX_PULSE_DURATION,
    doc="delay of the load after t = 0; rest, lock and capture times count from it",
)

#: The inputs of each scenario, in a fixed order (their index k seeds their stream).
INPUTS: dict[str, tuple[Input, ...]] = {
    "docking": (
        Input(
            "mode",
            "choice",
            "damping2",
            choices=DOCKING_PASSIVE_MODES,
            doc="rigid (all joints locked), damping1, damping2 (Table 9)",
        ),
        _STIFFNESS_SET,
        Input(
            "target_mass_kg",
            "real",
            P.TARGET_MASS,
            low=0.0,
            low_open=True,
            high=MAX_TARGET_MASS,
            doc="target mass (Table 7: 2 kg)",
        ),
        Input(
            "target_inertia_kg_m2",
            "real",
            float(P.TARGET_INERTIA[0]),
            low=0.0,
            low_open=True,
            high=MAX_TARGET_INERTIA,
            doc="target principal inertia, all three axes (Table 7)",
        ),
        Input(
            "approach_speed_m_s",
            "real",
            _TARGET_SPEED,
            low=0.0,
            low_open=True,
            high=MAX_APPROACH_SPEED,
            doc="target speed towards the plate",
        ),
        Input(
            "approach_direction",
            "direction",
            axis=(-1.0, -1.0, -1.0),
            doc="direction of the target's velocity (nominal −[1, 1, 1]/√3)",
        ),
        Input(
            "target_rate_rad_s",
            "real",
            _TARGET_RATE,
            low=0.0,
            high=MAX_TARGET_RATE,
            doc="magnitude of the target's angular velocity",
        ),
        Input(
            "target_rate_direction",
            "direction",
            axis=(1.0, 1.0, 1.0),
            doc="axis of the target's angular velocity (nominal [1, 1, 1]/√3)",
        ),
        Input(
            "lateral_offset_m",
            "real",
            float(np.hypot(0.05, 0.05)),
            low=0.0,
            high=MAX_LATERAL_OFFSET,
            doc="distance of the first contact from the plate's centre",
        ),
        Input(
            "lateral_offset_azimuth_rad",
            "real",
            math.pi / 4,
            low=-2.0 * math.pi,
            high=2.0 * math.pi,
            doc="direction of that offset on the plate, from the plate's x axis",
        ),
        *_COMMON_TAIL,
    ),
    "pulse": (
        _MODE_LOAD,
        _STIFFNESS_SET,
        Input(
            "pulse_force_n",
            "real",
            _PULSE_F,
            low=0.0,
            high=MAX_FORCE,
            doc="magnitude of the pulse force at the tip (Section 5.1: |[100]·3|)",
        ),
        Input(
            "force_direction",
            "direction",
            axis=(1.0, 1.0, 1.0),
            doc="direction of the pulse force (nominal [1, 1, 1]/√3, inertial)",
        ),
        Input(
            "pulse_torque_nm",
            "real",
            _PULSE_M,
            low=0.0,
            high=MAX_TORQUE,
            doc="magnitude of the pulse torque on segment 5",
        ),
        Input(
            "torque_direction",
            "direction",
            axis=(1.0, 1.0, 1.0),
            doc="direction of the pulse torque (nominal [1, 1, 1]/√3, inertial)",
        ),
        _PULSE_DURATION,
        *_COMMON_TAIL,
        _LOAD_START,
    ),
    "unidirectional": (
        _MODE_LOAD,
        _STIFFNESS_SET,
        Input(
            "axis",
            "choice",
            "fx",
            choices=tuple(AXES),  # Section 5.2's order
            doc="the component loaded: fx, fy, fz (force at the tip) or mx, my, mz "
            "(torque on segment 5), inertial (Section 5.2, Fig. 15)",
        ),
        Input(
            "pulse_magnitude",
            "real",
            P.UNIDIRECTIONAL_MAGNITUDE,
            low=-MAX_FORCE,
            high=MAX_FORCE,
            doc="signed magnitude of that component [N for fx..fz, N·m for mx..mz] "
            "(Section 5.2: 100)",
        ),
        _PULSE_DURATION,
        *_COMMON_TAIL,
        _LOAD_START,
    ),
    "wrench_csv": (
        _MODE_LOAD,
        _STIFFNESS_SET,
        Input(
            "wrench_scale",
            "real",
            1.0,
            low=0.0,
            high=MAX_WRENCH_SCALE,
            doc="factor on every component of the series (its amplitude; the impulse "
            "scales with it)",
        ),
        Input(
            "wrench_time_scale",
            "real",
            1.0,
            low=0.0,
            low_open=True,
            high=MAX_WRENCH_SCALE,
            doc="factor on the series' time axis (a longer, softer contact of the same "
            "peak; the impulse scales with it)",
        ),
        *_COMMON_TAIL,
        _LOAD_START,
    ),
}

#: Default success criteria; ``null`` in the config switches one off.
CRITERIA_DEFAULTS: dict[str, dict[str, float | None]] = {
    "docking": {
        "joint_limit_fraction": 1.0,
        "capture_within_s": 8.0,
        "rest_within_s": None,
        "lock_within_s": None,
        "peak_base_rate_rad_s": 0.05,
        "peak_contact_force_n": 5000.0,
    },
    **{
        name: {
            "joint_limit_fraction": 1.0,
            "capture_within_s": 8.0,
            "rest_within_s": None,
            "lock_within_s": None,
            "peak_base_rate_rad_s": 0.10,
        }
        for name in LOAD_SCENARIOS
    },
}

#: Top-level keys with their defaults per scenario (None: required or scenario-set).
TOP_DEFAULTS: dict[str, dict[str, Any]] = {
    "docking": {
        "cases": 1000,
        "seed": 0,
        "duration_s": 10.0,
        "sample_s": 0.01,
        "approach_time_s": 0.3,
        "rtol": 1e-8,
        "atol": 1e-10,
        "refine_dt_s": 1e-6,
        "worst_cases": 10,
    },
    **{
        name: {
            "cases": 1000,
            "seed": 0,
            "duration_s": 10.0,
            "sample_s": 0.01,
            "rtol": 1e-8,
            "atol": 1e-10,
            "worst_cases": 10,
        }
        for name in LOAD_SCENARIOS
    },
}
DEFAULT_PLOTS = {
    "docking": [["approach_speed_m_s", "lateral_offset_m"]],
    "pulse": [["pulse_force_n", "pulse_torque_nm"]],
    "unidirectional": [["pulse_magnitude", "pulse_duration_s"]],
    "wrench_csv": [["wrench_scale", "wrench_time_scale"]],
}
ALWAYS_KEYS = (
    "scenario",
    "description",
    "mechanism",
    "hardware",
    "controller",
    "dispersions",
    "criteria",
    "plots",
)
#: Largest MR damper size relative to the paper's (hardware.damper_scale).
MAX_DAMPER_SCALE = 100.0
#: Largest spring [N·m/rad ×3, N/m] and lock rating [N·m ×3, N] a hardware key takes
#: (about 1000 × the paper's largest: a finite range, so 1e300 is refused up front).
MAX_HARDWARE = (1e4, 1e4, 1e4, 1e6)


@dataclass(frozen=True)
class Hardware:
    """The mechanism variant every case runs with (config key ``hardware``), SI.

    Attributes:
        stiffness: (4,) joint springs [N·m/rad ×3, N/m], or None: ``stiffness_set``'s.
        damper_scale: (4,) size of each MR damper against the paper's: its off-state and
            saturated coefficients, hence every coefficient it gives, times this
            (dock_sim.plant.PlantSettings.damper_scale's meaning; a passive mode's
            preset gives this times its Table 3/9 coefficients).
        lock_holding: (4,) rated holding torque of the clutches [N·m ×3] and force of the
            brake slide [N], or None: the paper's (controller modes only: a passive mode
            has no locks).
    """

    stiffness: tuple[float, ...] | None = None
    damper_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    lock_holding: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Dispersion:
    """How one input varies: ``kind`` fixed, uniform, normal, truncnormal, choice, cone."""

    kind: str
    params: tuple[Any, ...]
    weights: tuple[float, ...] | None = None
    axis: tuple[float, float, float] | None = None

    def support(self) -> tuple[float, float]:
        """Smallest and largest value the draw can take (reals only)."""
        if self.kind == "fixed":
            return float(self.params[0]), float(self.params[0])
        if self.kind == "uniform":
            return float(self.params[0]), float(self.params[1])
        if self.kind == "truncnormal":
            return float(self.params[2]), float(self.params[3])
        return -math.inf, math.inf


@dataclass(frozen=True)
class CampaignConfig:
    """A checked campaign config (``raw``: the normalised mapping, defaults filled in)."""

    scenario: str
    cases: int
    seed: int
    settings: dict[str, Any]
    dispersions: dict[str, Dispersion]
    criteria: dict[str, float | None]
    plots: list[list[str]]
    raw: dict[str, Any] = field(repr=False)
    mechanism: str = ""
    """The mechanism file of every case (docs/mechanism.md); "" = the paper's."""
    hardware: Hardware = field(default_factory=Hardware)
    """Springs, MR damper sizes and lock ratings of every case (key ``hardware``)."""
    controller: dict[str, Any] = field(default_factory=dict)
    """Controller settings of the controller modes (key ``controller``; the rest keep
    controller_node's defaults)."""
    file: str = ""
    """wrench_csv: the wrench series (full path, checked by the registry's reader)."""

    @property
    def inputs(self) -> tuple[Input, ...]:
        return INPUTS[self.scenario]

    def input_columns(self) -> list[str]:
        return [c for inp in self.inputs for c in inp.columns()]

    def axis(self, name: str) -> tuple[float, float, float]:
        """The axis about which direction input ``name`` is drawn."""
        d = self.dispersions.get(name)
        if d is not None and d.axis is not None:
            return d.axis
        return next(inp.axis for inp in self.inputs if inp.name == name)


# ------------------------------------------------------------------ checking
_SCIENTIFIC = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _number(key: str, value: Any, *, integer: bool = False) -> float:
    if isinstance(value, str) and _SCIENTIFIC.fullmatch(value.strip()):
        value = float(value)  # YAML 1.1 reads 1e-8 (no dot) as text
    if isinstance(value, bool) or not isinstance(value, int | float):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{key}: must be {kind}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{key}: must be finite, got {value!r}")
    if integer and value != int(value):
        raise ConfigError(f"{key}: must be an integer, got {value!r}")
    return int(value) if integer else float(value)


def _numbers(key: str, value: Any, n: int) -> list[float]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise ConfigError(f"{key}: must be a list of {n} numbers, got {value!r}")
    return [_number(f"{key}[{i}]", v) for i, v in enumerate(value)]


def _in_range(key: str, inp: Input, lo: float, hi: float) -> None:
    bad_low = lo <= inp.low if inp.low_open else lo < inp.low
    if bad_low or hi > inp.high:
        sign = ">" if inp.low_open else "≥"
        raise ConfigError(
            f"{key}: values must be {sign} {inp.low:g}"
            + (f" and ≤ {inp.high:g}" if math.isfinite(inp.high) else "")
            + f" (range drawn: [{lo:g}, {hi:g}])"
        )


def _std(key: str, std: float) -> float:
    """``std`` of a normal or truncnormal draw: > 0."""
    if not std > 0:
        raise ConfigError(f"{key}: std must be > 0, got {std:g}")
    return std


def _range(key: str, lo: float, hi: float) -> tuple[float, float]:
    """``[lo, hi]`` of a uniform or truncnormal draw: not empty."""
    if not lo < hi:
        raise ConfigError(f"{key}: empty range [{lo:g}, {hi:g}] (need low < high)")
    return lo, hi


def _dispersion(key: str, inp: Input, spec: Any) -> Dispersion:
    """Parse the spec of one input (see the module docstring)."""
    if inp.kind == "seed":
        if spec == "per_case":
            return Dispersion("per_case", ())
        v = _number(key, spec, integer=True)
        if v < 0:
            raise ConfigError(f"{key}: must be ≥ 0 or 'per_case', got {spec!r}")
        return Dispersion("fixed", (v,))
    if inp.kind == "choice":
        if isinstance(spec, str):
            spec = {"choice": [spec]}
        if (
            not isinstance(spec, Mapping)
            or set(spec) - {"choice", "weights"}
            or "choice" not in spec
        ):
            raise ConfigError(
                f"{key}: must be a name or {{choice: [...]}} "
                f"(one of {list(inp.choices)}), got {spec!r}"
            )
        values = spec["choice"]
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{key}.choice: must be a non-empty list, got {values!r}")
        for i, v in enumerate(values):
            _check_choice(f"{key}.choice[{i}]", inp, v)
        return Dispersion("choice", tuple(values), _weights(key, spec, len(values)))
    if inp.kind == "direction":
        if (
            not isinstance(spec, Mapping)
            or set(spec) - {"cone_rad", "axis"}
            or "cone_rad" not in spec
        ):
            raise ConfigError(
                f"{key}: must be {{cone_rad: HALF_ANGLE}} (optional axis: [x, y, z]), got {spec!r}"
            )
        cone = _number(f"{key}.cone_rad", spec["cone_rad"])
        if not 0.0 <= cone <= math.pi:
            raise ConfigError(f"{key}.cone_rad: must be in [0, π], got {cone!r}")
        axis = inp.axis
        if "axis" in spec:
            axis = tuple(_numbers(f"{key}.axis", spec["axis"], 3))
            if np.linalg.norm(axis) == 0.0:
                raise ConfigError(f"{key}.axis: must not be the zero vector")
        return Dispersion("cone", (cone,), axis=axis)  # type: ignore[arg-type]
    # real or tolerance
    if not isinstance(spec, Mapping):
        v = _number(key, spec)
        _in_range(key, inp, v, v)
        return Dispersion("fixed", (v,))
    if len(spec) != 1:
        raise ConfigError(
            f"{key}: must have exactly one of uniform, normal, truncnormal, "
            f"choice, got {sorted(spec)}"
        )
    ((kind, value),) = spec.items()
    sub = f"{key}.{kind}"
    if kind == "uniform":
        lo, hi = _numbers(sub, value, 2)
        d = Dispersion("uniform", _range(sub, lo, hi))
    elif kind == "normal":
        mean, std = _numbers(sub, value, 2)
        _std(sub, std)
        if math.isfinite(inp.low) or math.isfinite(inp.high):
            raise ConfigError(
                f"{sub}: {key} is bounded (≥ {inp.low:g}); use truncnormal: [mean, std, low, high]"
            )
        d = Dispersion("normal", (mean, std))
    elif kind == "truncnormal":
        mean, std, lo, hi = _numbers(sub, value, 4)
        d = Dispersion("truncnormal", (mean, _std(sub, std), *_range(sub, lo, hi)))
    elif kind == "choice":
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{sub}: must be a non-empty list of numbers, got {value!r}")
        vals = tuple(_number(f"{sub}[{i}]", v) for i, v in enumerate(value))
        d = Dispersion("choice", vals)
        _in_range(key, inp, min(vals), max(vals))
        return d
    else:
        raise ConfigError(
            f"{key}: unknown distribution {kind!r} (uniform, normal, truncnormal, choice)"
        )
    _in_range(key, inp, *d.support())
    return d


def _weights(key: str, spec: Mapping[str, Any], n: int) -> tuple[float, ...] | None:
    if "weights" not in spec:
        return None
    w = _numbers(f"{key}.weights", spec["weights"], n)
    if any(x < 0 for x in w) or sum(w) <= 0:
        raise ConfigError(f"{key}.weights: must be ≥ 0 with a positive sum, got {w}")
    return tuple(x / sum(w) for x in w)


def _check_choice(key: str, inp: Input, value: Any) -> None:
    if value in inp.choices:
        return
    if inp.name == "mode" and value in controller_modes():
        from dock_tools.campaign.cases import closed_loop_available

        if not closed_loop_available():
            raise ConfigError(
                f"{key}: controller mode {value!r} needs the in-process closed loop "
                "(dock_controller.closed_loop with a docking_scenario), which this checkout "
                f"does not have; passive modes: {list(inp.choices)}"
            )
        return
    raise ConfigError(
        f"{key}: unknown {inp.name} {value!r}; expected one of "
        f"{list(inp.choices) + list(controller_modes())}"
    )


def parse_config(data: Any, source: str = "config") -> CampaignConfig:
    """Check a config mapping (see the module docstring); ConfigError names the key."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: must be a YAML mapping, got {type(data).__name__}")
    scenario = data.get("scenario")
    if scenario not in SCENARIOS:
        hint = ""
        if isinstance(scenario, str) and scenario in REGISTRY_SCENARIOS:
            runs = REGISTRY_SCENARIOS[scenario]
            hint = f" (the registry's {scenario!r} is drawn by scenario: {runs})"
        raise ConfigError(f"scenario: must be one of {list(SCENARIOS)}, got {scenario!r}{hint}")
    defaults = TOP_DEFAULTS[scenario]
    own = SCENARIO_KEYS.get(scenario, ())
    unknown = sorted(set(data) - set(defaults) - set(ALWAYS_KEYS) - set(own))
    if unknown:
        users = [n for n, keys in SCENARIO_KEYS.items() if unknown[0] in keys]
        raise ConfigError(
            f"{unknown[0]}: "
            + (
                f"not used by scenario {scenario!r} (only by {users[0]!r})"
                if users
                else f"unknown key for scenario {scenario!r}"
            )
            + f" (known: {sorted(set(defaults) | set(ALWAYS_KEYS) | set(own))})"
        )
    settings: dict[str, Any] = {}
    for key, default in defaults.items():
        value = data.get(key, default)
        integer = key in ("cases", "seed", "worst_cases")
        settings[key] = _number(key, value, integer=integer)
    if not 1 <= settings["cases"] <= MAX_CASES:
        raise ConfigError(f"cases: must be in [1, {MAX_CASES}], got {settings['cases']}")
    if problem := check_run_length(
        settings["duration_s"], settings["sample_s"], ("duration_s", "sample_s")
    ):
        raise ConfigError(problem)
    for key, (low, high, low_open, note) in SETTING_RANGES.items():
        value = settings.get(key)
        if value is None:  # not a setting of this scenario
            continue
        too_low = value <= low if low_open else value < low
        if too_low or value > high:
            left = "(" if low_open else "["
            raise ConfigError(f"{key}: must be in {left}{low:g}, {high:g}]{note}, got {value:g}")
    if 0.0 < settings.get("refine_dt_s", 0.0) < MIN_REFINE_DT:
        raise ConfigError(
            f"refine_dt_s: must be 0 (off) or at least {MIN_REFINE_DT:g} s, "
            f"got {settings['refine_dt_s']:g}"
        )
    if settings.get("approach_time_s", 0.0) >= settings["duration_s"]:
        raise ConfigError(
            f"approach_time_s: {settings['approach_time_s']:g} s must be shorter than "
            f"duration_s {settings['duration_s']:g} s (the contact would come after the run)"
        )

    inputs = {inp.name: inp for inp in INPUTS[scenario]}
    disp_in = data.get("dispersions") or {}
    if not isinstance(disp_in, Mapping):
        raise ConfigError("dispersions: must be a mapping of input name → distribution")
    dispersions: dict[str, Dispersion] = {}
    for name, spec in disp_in.items():
        if name not in inputs:
            raise ConfigError(
                f"dispersions.{name}: unknown input for scenario {scenario!r} "
                f"(known: {sorted(inputs)})"
            )
        dispersions[name] = _dispersion(f"dispersions.{name}", inputs[name], spec)
    if scenario == "docking":
        _check_docking_geometry(dispersions, inputs)
    wrench = _wrench_file(data) if scenario == "wrench_csv" else None
    if scenario in LOAD_SCENARIOS:
        _check_load(scenario, dispersions, inputs, settings, wrench)

    crit_in = data.get("criteria") or {}
    if not isinstance(crit_in, Mapping):
        raise ConfigError("criteria: must be a mapping")
    criteria = dict(CRITERIA_DEFAULTS[scenario])
    for key, value in crit_in.items():
        if key not in criteria:
            raise ConfigError(
                f"criteria.{key}: unknown criterion for scenario {scenario!r} "
                f"(known: {sorted(criteria)})"
            )
        if value is not None:
            value = _number(f"criteria.{key}", value)
            if not value > 0:
                raise ConfigError(f"criteria.{key}: must be > 0 (or null), got {value:g}")
        criteria[key] = value
    for key in ("capture_within_s", "rest_within_s", "lock_within_s"):
        cap = criteria.get(key)
        if cap is not None and cap > settings["duration_s"]:
            raise ConfigError(
                f"criteria.{key}: {cap:g} s exceeds duration_s "
                f"{settings['duration_s']:g} s: the run could not tell"
            )

    columns = [c for inp in INPUTS[scenario] for c in inp.columns()]
    plots_in = data.get("plots")
    plots = [list(p) for p in DEFAULT_PLOTS[scenario]]
    if plots_in is not None:
        if not isinstance(plots_in, list):
            raise ConfigError("plots: must be a list of [x, y] input column pairs")
        for i, pair in enumerate(plots_in):
            if (
                not isinstance(pair, list | tuple)
                or len(pair) != 2
                or not all(isinstance(c, str) for c in pair)
            ):
                raise ConfigError(f"plots[{i}]: must be a pair [x, y], got {pair!r}")
            for c in pair:
                if c not in columns:
                    raise ConfigError(f"plots[{i}]: unknown input column {c!r} (known: {columns})")
            if list(pair) not in plots:
                plots.append(list(pair))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError("description: must be text")
    mechanism = data.get("mechanism", "") or ""
    if not isinstance(mechanism, str):
        raise ConfigError("mechanism: must be the path of a mechanism file (docs/mechanism.md)")
    if mechanism:
        from dock_sim.description import MechanismError, read_mechanism

        try:
            read_mechanism(mechanism)
        except MechanismError as err:
            raise ConfigError(f"mechanism: {err}") from None

    modes = _modes(dispersions, inputs["mode"])
    check_contact_refinement(scenario, settings, modes)
    hardware = _hardware(data.get("hardware"), dispersions, modes)
    controller = _controller(data.get("controller"), modes)

    raw: dict[str, Any] = {
        "scenario": scenario,
        "description": description,
        **({"mechanism": mechanism} if mechanism else {}),
        **({"hardware": _hardware_raw(hardware)} if hardware != Hardware() else {}),
        **({"controller": controller} if controller else {}),
        **({"file": wrench[0], "file_sha256": wrench[1]} if wrench else {}),
        **settings,
        "dispersions": {k: to_plain(v) for k, v in disp_in.items()},
        "criteria": criteria,
        "plots": plots,
    }
    return CampaignConfig(
        scenario=scenario,
        cases=settings["cases"],
        seed=settings["seed"],
        settings=settings,
        dispersions=dispersions,
        criteria=criteria,
        plots=plots,
        raw=raw,
        mechanism=mechanism,
        hardware=hardware,
        controller=controller,
        file=wrench[0] if wrench else "",
    )


def _wrench_file(data: Mapping[str, Any]) -> tuple[str, str, float, float, float]:
    """The ``file`` of a wrench_csv campaign, read by the scenario registry's reader
    (dock_sim.scenarios.wrench_csv): (full path, sha256, series end [s], largest |force|
    [N], largest |torque| [N·m]); a ``file_sha256`` given must match the file."""
    import hashlib

    path = data.get("file")
    if not isinstance(path, str) or not path:
        raise ConfigError(
            "file: scenario 'wrench_csv' needs the path of a CSV file "
            "(t, Fx, Fy, Fz, Mx, My, Mz; SI; relative to the config's folder)"
        )
    from dock_sim.scenarios import ScenarioError
    from dock_sim.scenarios.wrench_csv import read_wrench_csv

    try:
        t, w = read_wrench_csv(path)
    except ScenarioError as err:
        raise ConfigError(str(err)) from None  # "file: PATH: line N: ..."
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    given = data.get("file_sha256")
    if given is not None and given != digest:
        raise ConfigError(
            f"file_sha256: {path} has changed since the campaign was set up (its sha256 "
            f"is {digest}, the config holds {given})"
        )
    full = str(Path(path).resolve())
    return full, digest, float(t[-1]), float(np.abs(w[:, :3]).max()), float(np.abs(w[:, 3:]).max())


def _check_load(
    scenario: str,
    dispersions: dict[str, Dispersion],
    inputs: dict[str, Input],
    settings: Mapping[str, Any],
    wrench: tuple[str, str, float, float, float] | None,
) -> None:
    """A load scenario's load starts within the run and, scaled, stays within the load
    limits (dock_sim.limits), so that no case fails on its drawn inputs."""

    def high(name: str) -> float:
        d = dispersions.get(name)
        return d.support()[1] if d is not None else float(inputs[name].nominal)

    start = high("load_start_s")
    if start >= settings["duration_s"]:
        raise ConfigError(
            f"dispersions.load_start_s: a load starting at {start:g} s would come after "
            f"the run (duration_s {settings['duration_s']:g} s)"
        )
    if wrench is None:
        return
    _, _, t_end, f_max, m_max = wrench
    scale, stretch = high("wrench_scale"), high("wrench_time_scale")
    for what, peak, limit, unit in (
        ("force", f_max, MAX_FORCE, "N"),
        ("torque", m_max, MAX_TORQUE, "N*m"),
    ):
        if scale * peak > limit:
            raise ConfigError(
                f"dispersions.wrench_scale: up to {scale:g} × the series' largest {what} "
                f"{peak:g} {unit} exceeds the limit of {limit:g} {unit} per component"
            )
    if stretch * t_end > MAX_PULSE_DURATION:
        raise ConfigError(
            f"dispersions.wrench_time_scale: up to {stretch:g} × the series' {t_end:g} s "
            f"exceeds {MAX_PULSE_DURATION:g} s"
        )


def check_contact_refinement(
    scenario: str, settings: Mapping[str, Any], modes: Sequence[str], where: str = ""
) -> None:
    """A docking whose cases may run a controller mode needs ``refine_dt_s`` > 0: a
    passive case measures its contact from its samples, a controller case has only the
    closed loop's 10 ms means, so the contact metrics would not mean the same in every
    mode. ``where`` names the modes' key in the message (a design's variable)."""
    in_loop = [m for m in modes if m in controller_modes()]
    if scenario == "docking" and in_loop and settings["refine_dt_s"] == 0.0:
        raise ConfigError(
            f"refine_dt_s: 0 (off) leaves controller mode {in_loop[0]!r}{where} without "
            "contact metrics (the closed loop has only 10 ms means of the contact force); "
            "give refine_dt_s > 0 (default 1e-6) for a run with controller modes"
        )


def _modes(dispersions: dict[str, Dispersion], inp: Input) -> tuple[str, ...]:
    """Every mode a case of the config can run in."""
    d = dispersions.get("mode")
    return tuple(d.params) if d is not None else (str(inp.nominal),)


def _hardware_raw(h: Hardware) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if h.stiffness is not None:
        out["stiffness"] = list(h.stiffness)
    if h.damper_scale != Hardware().damper_scale:
        out["damper_scale"] = list(h.damper_scale)
    if h.lock_holding is not None:
        out["lock_holding"] = list(h.lock_holding)
    return out


def _hardware(spec: Any, dispersions: dict[str, Dispersion], modes: tuple[str, ...]) -> Hardware:
    """Check the ``hardware`` key (see :class:`Hardware`)."""
    if spec is None:
        return Hardware()
    if not isinstance(spec, Mapping):
        raise ConfigError("hardware: must be a mapping (stiffness, damper_scale, lock_holding)")
    unknown = sorted(set(spec) - {"stiffness", "damper_scale", "lock_holding"})
    if unknown:
        raise ConfigError(
            f"hardware.{unknown[0]}: unknown key (known: damper_scale, lock_holding, stiffness)"
        )
    values: dict[str, tuple[float, ...]] = {}
    for key, high in (
        ("stiffness", MAX_HARDWARE),
        ("damper_scale", (MAX_DAMPER_SCALE,) * 4),
        ("lock_holding", MAX_HARDWARE),
    ):
        if key not in spec:
            continue
        v = _numbers(f"hardware.{key}", spec[key], 4)
        for i, (x, hi) in enumerate(zip(v, high, strict=True)):
            if not 0.0 < x <= hi:
                raise ConfigError(
                    f"hardware.{key}[{i}]: must be > 0 and ≤ {hi:g} ({JOINTS[i]}), got {x:g}"
                )
        values[key] = tuple(v)
    if "stiffness" in values and "stiffness_set" in dispersions:
        raise ConfigError(
            "hardware.stiffness: the springs are given; dispersions.stiffness_set would "
            "pick others (leave one of the two out)"
        )
    passive = [m for m in modes if m not in controller_modes()]
    if "lock_holding" in values and passive:
        raise ConfigError(
            f"hardware.lock_holding: mode {passive[0]!r} has no locks (a passive mode); "
            "lock ratings are used by the controller modes only"
        )
    return Hardware(
        stiffness=values.get("stiffness"),
        damper_scale=values.get("damper_scale", Hardware().damper_scale),
        lock_holding=values.get("lock_holding"),
    )


def _controller(spec: Any, modes: tuple[str, ...]) -> dict[str, Any]:
    """Check the ``controller`` key: controller_node settings by name, validated by the
    controller's own parameter rules (dock_controller.controller_settings)."""
    if spec is None:
        return {}
    if not isinstance(spec, Mapping):
        raise ConfigError("controller: must be a mapping of controller setting → value")
    passive = [m for m in modes if m not in controller_modes()]
    if spec and passive:
        raise ConfigError(
            f"controller.{next(iter(spec))}: mode {passive[0]!r} is passive and runs no "
            "controller (controller settings are used by the controller modes only)"
        )
    if not spec:
        return {}
    from dock_controller.controller_settings import PARAMETERS
    from dock_tools.commands.simulate_loop import HOST_ONLY

    for name in spec:
        if name not in PARAMETERS.by_name or name in HOST_ONLY or name in ("mode", "stiffness"):
            raise ConfigError(
                f"controller.{name}: not a controller setting a campaign sets (the mode is "
                "dispersions.mode, the springs hardware.stiffness)"
            )
    values = {str(k): to_plain(v) for k, v in spec.items()}
    problem = PARAMETERS.validate(values, PARAMETERS.settings())
    if problem is not None:
        raise ConfigError(f"controller.{problem}")
    return values


def _check_docking_geometry(dispersions: dict[str, Dispersion], inputs: dict[str, Input]) -> None:
    """The approach must move the probe towards the plate (plate normal +Z at rest)."""
    d = dispersions.get("approach_direction")
    axis = np.asarray(d.axis if d else inputs["approach_direction"].axis, dtype=float)
    cone = float(d.params[0]) if d else 0.0
    from_down = math.acos(float(np.clip(-axis[2] / np.linalg.norm(axis), -1.0, 1.0)))
    if from_down + cone >= math.pi / 2:
        raise ConfigError(
            "dispersions.approach_direction: the cone reaches directions that do not "
            f"approach the plate (axis {math.degrees(from_down):.1f}° from −Z plus cone "
            f"{math.degrees(cone):.1f}° must stay below 90°)"
        )


def to_plain(value: Any) -> Any:
    """A YAML value with plain dict keys and lists (tuples as lists), for the config's copy."""
    if isinstance(value, Mapping):
        return {str(k): to_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_plain(v) for v in value]
    return value


def read_yaml(path: Path) -> Any:
    """A config file's YAML (campaign or design), a relative ``mechanism:`` made a full
    path from the config's folder; ConfigError (one line) if it cannot be read."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"{path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: not a text file (byte {err.start} is not UTF-8); a config is YAML text"
        ) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML ({' '.join(str(err).split())})") from None
    for key in ("mechanism", "file"):  # paths relative to the config's folder
        if isinstance(data, dict) and isinstance(data.get(key), str) and data[key]:
            data[key] = str((path.parent / data[key]).resolve())
    return data


def load_config(path: str | Path) -> CampaignConfig:
    """Read and check a YAML config file; ConfigError (naming the key) if it is bad."""
    return parse_config(read_yaml(Path(path)), str(path))


def dump_config(config: CampaignConfig) -> str:
    """The normalised config as YAML (what a campaign folder keeps)."""
    return yaml.safe_dump(config.raw, sort_keys=False, allow_unicode=True)


# ------------------------------------------------------------------ drawing
def _rng(seed: int, case_id: int, k: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(case_id, k)))


def _draw_real(d: Dispersion, rng: np.random.Generator) -> float:
    if d.kind == "fixed":
        return float(d.params[0])
    if d.kind == "uniform":
        return float(rng.uniform(d.params[0], d.params[1]))
    if d.kind == "normal":
        return float(rng.normal(d.params[0], d.params[1]))
    if d.kind == "truncnormal":
        return _truncnormal(d, rng, 1)[0]
    if d.kind == "choice":
        return float(d.params[int(rng.choice(len(d.params), p=d.weights))])
    raise AssertionError(d.kind)


def _truncnormal(d: Dispersion, rng: np.random.Generator, n: int) -> list[float]:
    """n draws of a truncnormal dispersion by inversion: n uniforms from ``rng`` in one
    call (the values of n single calls), their quantiles in one scipy call (scipy's
    per-call overhead was 0.3 ms, a docking case's 4 joints 1.1 ms)."""
    from scipy.stats import truncnorm

    mean, std, lo, hi = d.params
    u = rng.uniform(size=n)
    return [
        float(x)
        for x in truncnorm.ppf(u, (lo - mean) / std, (hi - mean) / std, loc=mean, scale=std)
    ]


def _draw_reals(d: Dispersion, rng: np.random.Generator, n: int) -> list[float]:
    """n successive draws of ``d`` from ``rng`` (a tolerance's joints)."""
    if d.kind == "truncnormal":
        return _truncnormal(d, rng, n)
    return [_draw_real(d, rng) for _ in range(n)]


def _basis(axis: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return a, e1, np.cross(a, e1)


def direction(axis: tuple[float, float, float], off_axis: float, azimuth: float) -> np.ndarray:
    """Unit vector ``off_axis`` [rad] from ``axis``, at ``azimuth`` [rad] about it."""
    a, e1, e2 = _basis(axis)
    return math.cos(off_axis) * a + math.sin(off_axis) * (
        math.cos(azimuth) * e1 + math.sin(azimuth) * e2
    )


def draw_case(config: CampaignConfig, case_id: int) -> dict[str, Any]:
    """The inputs of case ``case_id`` (a flat mapping column → value), from
    SeedSequence(seed, spawn_key=(case_id, k)) for the k-th input."""
    if not 0 <= case_id < config.cases:
        raise ValueError(f"case id must be in [0, {config.cases}), got {case_id}")
    out: dict[str, Any] = {"case_id": int(case_id)}
    for k, inp in enumerate(config.inputs):
        d = config.dispersions.get(inp.name)
        rng = _rng(config.seed, case_id, k)
        if inp.kind == "choice":
            values = d.params if d else (inp.nominal,)
            w = d.weights if d else None
            out[inp.name] = values[int(rng.choice(len(values), p=w))]
        elif inp.kind == "seed":
            fixed = d is not None and d.kind == "fixed"
            out[inp.name] = int(d.params[0]) if fixed else int(rng.integers(0, 2**31 - 1))
        elif inp.kind == "direction":
            theta = phi = 0.0
            if d is not None:
                cone = float(d.params[0])
                # uniform on the cap: cos θ uniform in [cos c, 1]
                theta = math.acos(1.0 - rng.uniform() * (1.0 - math.cos(cone)))
                phi = float(rng.uniform(0.0, 2.0 * math.pi))
            c_theta, c_phi = inp.columns()
            out[c_theta] = theta
            out[c_phi] = phi
        elif inp.kind == "tolerance":
            cols = inp.columns()
            values = _draw_reals(d, rng, len(cols)) if d else [float(inp.nominal)] * len(cols)
            out.update(zip(cols, values, strict=True))
        else:
            out[inp.name] = _draw_real(d, rng) if d else float(inp.nominal)
    return out

"""A recorded run as SI arrays on one time axis, and the warnings about its data (pure).

:func:`dock_tools.run_reader.read_run` fills a :class:`Run` from a bag; the summary and
the figures read only this.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dock_common import topics
from dock_sim.signals import find_gaps, nominal_period, quat_rotate

FloatArray = NDArray[np.float64]


@dataclass
class JointSeries:
    """One joint's displacement [rad or m] against time [s], and where it came from."""

    name: str
    t: FloatArray
    x: FloatArray
    source: str


@dataclass
class BaseOdometry:
    """The base odometry: pose in the inertial frame, twist in the child frame (base_link)."""

    t: FloatArray
    position: FloatArray  #: (N, 3) [m], inertial
    orientation: FloatArray  #: (N, 4) (w, x, y, z), base_link → inertial
    v_body: FloatArray  #: (N, 3) [m/s], base_link axes
    w_body: FloatArray  #: (N, 3) [rad/s], base_link axes
    frame_id: str = topics.FRAME_INERTIAL
    child_frame_id: str = topics.FRAME_BASE
    topic: str = topics.absolute(topics.BASE_ODOM)

    @property
    def v_inertial(self) -> FloatArray:
        """(N, 3) base frame origin velocity in inertial axes [m/s] (y7..y9)."""
        return quat_rotate(self.orientation, self.v_body)

    @property
    def w_inertial(self) -> FloatArray:
        """(N, 3) base angular velocity in inertial axes [rad/s] (y1..y3)."""
        return quat_rotate(self.orientation, self.w_body)


@dataclass
class LoadSeries:
    """The external load / contact wrench on segment 5: (N, 6) [N ×3, N·m ×3]."""

    t: FloatArray
    wrench: FloatArray
    frame_id: str = topics.FRAME_INERTIAL
    topic: str = topics.absolute(topics.LOAD)


@dataclass
class DamperStates:
    """DamperState samples, columns in :data:`JOINT_NAMES` order (NaN where not reported)."""

    t: FloatArray
    commanded: FloatArray  #: (N, 4) [N·m·s/rad ×3, N·s/m]
    damping: FloatArray  #: (N, 4) reached, same units
    effort: FloatArray  #: (N, 4) [N·m ×3, N]
    coil_current: FloatArray  #: (N, 4) [A]
    lock_state: FloatArray  #: (N, 4) LOCK_* values
    lock_effort: FloatArray  #: (N, 4) [N·m ×3, N]
    dissipated_energy: FloatArray  #: (N,) [J]


@dataclass
class DamperCommands:
    """DamperCommand samples: (N, 4) damping and (N, 4) lock (1 engage, 0 release, NaN keep)."""

    t: FloatArray
    damping: FloatArray
    lock: FloatArray


@dataclass
class ScenarioInfo:
    """A ScenarioEvent: the collision load sim_node applied (inertial frame, SI)."""

    time: float  #: start of the load on the run's time axis [s]
    name: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    duration: float


@dataclass
class Run:
    """A recorded run as arrays on one time axis (t = 0 at :attr:`origin`)."""

    bag: Path
    time_base: str  #: "header stamps (simulated time)" or "bag receive time"
    origin: float  #: absolute time of t = 0 in the time base [s]
    origin_label: str  #: what t = 0 is, for axis labels ("collision start", ...)
    joints: dict[str, JointSeries] = field(default_factory=dict)
    joint_source: str = ""
    base: BaseOdometry | None = None
    load: LoadSeries | None = None
    damper_state: DamperStates | None = None
    damper_command: DamperCommands | None = None
    scenarios: list[ScenarioInfo] = field(default_factory=list)
    topics_used: dict[str, str] = field(default_factory=dict)  #: topic → type
    gaps: dict[str, list[tuple[float, float]]] = field(default_factory=dict)  #: topic → gaps
    complete: bool = True
    warnings: list[str] = field(default_factory=list)

    @property
    def end(self) -> float:
        """Last sample time of any series [s] (0 if there is none)."""
        ends = [s.t[-1] for s in self.joints.values() if s.t.size]
        for obj in (self.base, self.load, self.damper_state, self.damper_command):
            if obj is not None and obj.t.size:
                ends.append(obj.t[-1])
        return float(max(ends)) if ends else 0.0


class ReportError(RuntimeError):
    """The bag has nothing a report can use; the message says what it has."""


def note_late_start(run: Run) -> None:
    """Warn when a series begins after the scenario's load start (the recorder was late)."""
    if not run.scenarios:
        return
    t0 = run.scenarios[0].time
    late: list[str] = []
    firsts: dict[str, FloatArray] = {s.source: s.t for s in run.joints.values()}
    for obj in (run.base, run.load):
        if obj is not None:
            firsts[obj.topic] = obj.t
    for topic, t in firsts.items():
        if t.size and t[0] > t0 + 2.0 * max(nominal_period(t), 1e-9):
            late.append(f"{topic} (from t = {t[0]:.2f} s)")
    if late:
        run.warnings.append(
            f"the recording begins after the {run.scenarios[0].name} load start (t = {t0:g} s) "
            f"on {', '.join(late)}: the start of the response is missing, so peaks may be "
            "underestimated and a short contact may not be seen at all"
        )


def note_gaps(run: Run) -> None:
    """Record the stretches without messages of every series, and warn about them."""
    series: dict[str, FloatArray] = {}
    for s in run.joints.values():
        series.setdefault(s.source, s.t)
    for obj in (run.base, run.load):
        if obj is not None:
            series[obj.topic] = obj.t
    if run.damper_state is not None:
        series[topics.absolute(topics.DAMPER_STATE)] = run.damper_state.t
    for topic, t in series.items():
        gaps = find_gaps(t)
        if gaps:
            run.gaps[topic] = gaps
    if not run.gaps:
        return
    longest = max((g for gaps in run.gaps.values() for g in gaps), key=lambda g: g[1] - g[0])
    missing = [sum(b - a for a, b in gaps) for gaps in run.gaps.values()]
    counts = [len(gaps) for gaps in run.gaps.values()]
    run.warnings.append(
        f"messages missing on {', '.join(run.gaps)}: {min(counts)}"
        + (f" to {max(counts)}" if max(counts) != min(counts) else "")
        + f" gap(s) longer than 3 sample periods, {min(missing):.2f}"
        + (f" to {max(missing):.2f}" if max(missing) - min(missing) >= 0.005 else "")
        + f" s in all (longest {longest[1] - longest[0]:.2f} s after t = {longest[0]:.2f} s; "
        "see 'gaps' in summary.json); the plots show them as breaks, and a peak or a "
        "settling time may be missed there"
    )

"""The state of a Section 6 docking run inside sim_node (pure, no rclpy).

A docking request switches sim_node to the coupled mechanism + target model with the
mode's stiffness, damping and locks (dock_sim.docking_experiment.mode_settings: Table 6
and Table 9, or a mechanism file's springs and MR range), and writes those values into
its ``stiffness`` and ``damping`` parameters; when the run ends, the values from before
the run come back unless the parameters were changed meanwhile. :class:`DockingSession`
holds what that needs and says it in words.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dock_common import topics
from dock_common.params import floats
from dock_common.units import JOINT_NAMES
from dock_sim.description import Mechanism
from dock_sim.docking_experiment import DOCKING_H_MAX, DockingScenario, mode_settings

__all__ = ["DOCKING_H_MAX", "DockingSession"]
JOINT_PARAMETERS = ("stiffness", "damping")
_TABLE9 = {"rigid": "Damping 1", "damping1": "Damping 1", "damping2": "Damping 2"}


@dataclass(frozen=True)
class DockingSession:
    """The docking run in progress (node side)."""

    mode: str
    locks: tuple[bool, ...]  # Gyro-X, Gyro-Y, Gyro-Z, Slide-Z held
    scenario: DockingScenario
    saved: dict[str, list[float]]  # stiffness/damping parameters from before the run
    applied: dict[str, list[float]]  # the mode's values written into them
    source: str = ""  # the mechanism file whose springs and MR range the mode uses ("": paper)

    @classmethod
    def begin(
        cls,
        mode: str,
        current: Mapping[str, Sequence[float]],
        previous: DockingSession | None = None,
        scenario: DockingScenario | None = None,
        mechanism: Mechanism | None = None,
    ) -> DockingSession:
        """A run in ``mode`` (a key of dock_sim.docking_experiment.MODES); ``current``: the
        stiffness and damping parameters now. A run that replaces a run keeps the first one's
        saved values (those from before any docking). ``scenario``: the target and
        geometry (None: the Section 6 default). ``mechanism``: the mechanism file's
        (its springs and MR range, mode_settings; None: the paper's)."""
        stiffness, damping, lock = mode_settings(mode, mechanism)
        locks = tuple(bool(v) for v in np.broadcast_to(lock, (4,)))
        saved = (
            previous.saved
            if previous is not None
            else {name: floats(current[name]) for name in JOINT_PARAMETERS}
        )
        applied = {"stiffness": floats(stiffness), "damping": floats(damping)}
        source = mechanism.source if mechanism is not None else ""
        return cls(mode, locks, scenario or DockingScenario(), saved, applied, source)

    @property
    def rigid(self) -> bool:
        """Joints held by ideal locks (the paper's rigid condition): no MR devices."""
        return any(self.locks)

    def to_restore(self, current: Mapping[str, Sequence[float]]) -> dict[str, list[float]]:
        """The saved parameters to write back at the end of the run: those still at the
        mode's values (a parameter changed during the run is left as it is)."""
        return {
            name: value
            for name, value in self.saved.items()
            if floats(current[name]) == self.applied[name]
        }

    def describe(self, start: float) -> str:
        """The StartScenario response message of the run started at ``start`` [s]."""
        sc = self.scenario
        held = [name for name, h in zip(JOINT_NAMES, self.locks, strict=True) if h]
        springs, dampers = "Table 6", f"Table 9 {_TABLE9[self.mode]}"
        if self.source:
            springs = f"{self.source}'s springs"
            dampers = (
                f"Table 9 Damping 2 inside {self.source}'s MR range"
                if self.mode == "damping2"
                else f"{self.source}'s MR off-state"
            )
        return (
            f"docking ({self.mode}, Section 6): target {sc.target_mass:g} kg from "
            f"{floats(sc.target_offset)} m off the tip at {floats(sc.target_velocity)} m/s, "
            f"{floats(sc.target_angular_velocity)} rad/s, from t = {start:.6g} s; "
            f"parameters set for the run: stiffness = {self.applied['stiffness']} ({springs}), "
            f"damping = {self.applied['damping']} ({dampers}), restored at "
            f"the next reset; joints held: {held or 'none'}; contact wrench on {topics.LOAD}, "
            f"target odometry on {topics.TARGET_ODOM}"
        )

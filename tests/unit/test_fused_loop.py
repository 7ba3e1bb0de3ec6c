"""The fused closed loop (dock_controller.fused_loop) against the per-period loop.

dock_sim.rollout.rollout hands a closed_loop.CoreController the whole run (one
compiled call); a controller without that path gets step() per period from the
rollout's Python loop, with the plant's DeviceSimulator, the sensors' own measure()
and the ControllerCore's per-input methods. Both must give the same run to the last
bit: states, samples, commands, lock codes, energies, loads, phases, on the pulse
with seeded sensor noise and plant scaling and on the docking, in rate and swing
capture, and the docking's refined contact episodes (refine_dt > 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_sim.plant import Plant, PlantSettings
from dock_sim.rollout import Sample, rollout
from dock_sim.scenarios import scenario_spec

FIELDS = (
    "t",
    "state",
    "samples",
    "damping",
    "lock",
    "lock_state",
    "dissipated",
    "lock_energy",
    "force",
    "torque",
)


class PerPeriod:
    """closed_loop.CoreController without its compiled path: step() every period."""

    def __init__(self, mode: str, values: dict[str, object]) -> None:
        self.inner = closed_loop.CoreController(mode, values)
        self.phases = self.inner.phases

    def step(self, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.step(sample)


def _values(**kw: object) -> dict[str, object]:
    return {p.name: p.default for p in PARAMETERS} | kw


CASES = [
    ("skyhook", "swing", PlantSettings(encoder_noise_std=2e-5, noise_seed=4), 3.0),
    (
        "lyapunov",
        "rate",
        PlantSettings(
            displacement_noise_std=1e-6,
            noise_seed=9,
            stiffness_scale=(1.1, 0.9, 1.0, 1.05),
            damper_scale=(0.8, 1.2, 1.0, 0.9),
        ),
        3.0,
    ),
    (
        "groundhook",
        "rate",
        PlantSettings(scenario=scenario_spec("unidirectional", axis="my", start=0.03)),
        1.0,
    ),
    ("lyapunov", "swing", PlantSettings(scenario="docking"), 1.5),
    # the contact periods replayed at 10 us: the fused loop stops after each, replays it
    # from its period-start copy and goes on
    ("skyhook_on_off", "swing", PlantSettings(scenario="docking", refine_dt=1e-5), 1.0),
]


@pytest.mark.parametrize(("mode", "strategy", "plant", "duration"), CASES)
def test_the_fused_loop_gives_the_per_period_loop_bit_for_bit(
    mode: str, strategy: str, plant: PlantSettings, duration: float
) -> None:
    values = _values(lock_strategy=strategy)
    fused = closed_loop.run(mode, values, duration, plant)
    python = rollout(Plant.build(plant), PerPeriod(mode, values | {"mode": mode}), duration)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(fused, name), getattr(python, name), err_msg=name)
    assert fused.phases == python.phases
    assert fused.contact == python.contact  # the refined episodes (None without refine)
    if plant.refine_dt > 0:
        assert fused.contact and len(fused.contact) >= 1
    if plant.scenario != "docking":
        assert len(fused.phases) > 2  # the sequence went past BUFFERING
    assert fused.status == python.status == "ok"

"""One plant, one rollout, one run (dock_sim.plant, dock_sim.rollout).

- a plant is built once from typed settings: the scenario's load, the devices at their
  start, the sensors seeded as sim_node seeds them (the same function);
- the open-loop rollout of a pulse agrees with the batch open-loop path
  (dock_sim.simulation.simulate: one adaptive integration, no devices) to integrator
  tolerance, the MR dampers held at the same coefficients;
- every registered scenario runs through the closed loop offline with the load it names
  (recorded on the run as the 10 ms mean, compared with the load's own mean);
- issue 22 step 3: the plant's fields that are sim_node parameters are refused by
  sim_node's own rules with sim_node's reason (values a sim_node refuses and the old
  ">0" checks let through, and one each of the plant's own factors);
- issue 21 item 19: the contact metrics of a controller mode come from the same refined
  contact integration as the passive experiment: with the dampers held equal (Damping 1,
  no locks) both give the same contact duration, episodes and peak force.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_controller import closed_loop
from dock_controller.controller_settings import PARAMETERS
from dock_sim import layout as L
from dock_sim.docking_experiment import simulate_docking
from dock_sim.loads import mean_wrench
from dock_sim.plant import SIM_NODE_FIELDS, Plant, PlantSettings, make_sensors
from dock_sim.rollout import rollout
from dock_sim.scenarios import SCENARIOS, scenario_spec
from dock_sim.sim_settings import PARAMETERS as SIM
from dock_sim.simulation import IntegratorOptions, simulate


def _values(**changes: object) -> dict[str, object]:
    values = {p.name: p.default for p in PARAMETERS}
    values.update(changes)
    return values


def test_a_plant_is_built_once_from_its_settings() -> None:
    settings = PlantSettings(encoder_noise_std=1e-4, noise_seed=3)
    plant = Plant.build(settings)
    assert plant.sim.t == 0.0 and plant.spec.name == "pulse_6d" and plant.target is None
    assert plant.load.t0.tolist() == [0.0] and plant.load.at(0.0).tolist() == [100.0] * 6
    np.testing.assert_array_equal(plant.dev.dampers.commanded, P.DAMPING_TABLE3)
    # the sensors: the function sim_node calls, with the same seed -> the same draws
    enc, _ = make_sensors(2**17, 1e-6, 1e-4, 0.0, 3)
    angles = np.array([0.1, 0.2, 0.3])
    for _ in range(3):
        np.testing.assert_array_equal(plant.encoder.measure(angles)[0], enc.measure(angles)[0])
    with pytest.raises(ValueError, match="^axis:"):  # a name alone: the scenario's defaults
        PlantSettings(scenario="unidirectional")
    with pytest.raises(ValueError, match="^docking_mode:"):
        PlantSettings(scenario="docking", docking_mode="rigid")


def test_open_loop_rollout_agrees_with_the_batch_simulation() -> None:
    spec = scenario_spec("custom", force=(60.0, -120.0, 80.0), torque=(-90.0, 40.0, 110.0))
    damping = tuple(float(v) for v in P.DAMPING_1)
    settings = PlantSettings(scenario=spec, damping=damping, rtol=1e-10)
    run = rollout(Plant.build(settings), None, 2.0)
    assert run.status == "ok" and run.t.size == 200 and run.scenario == "custom"
    ref = simulate(
        P.STIFFNESS_TABLE6,
        P.DAMPING_1,
        spec.schedule(0.0),
        2.0,
        sample=0.01,
        options=IntegratorOptions(rtol=1e-10, atol=1e-12),
    )
    # the run's samples are at t_k = k / 100, k = 1..200; ref's at 0, 0.01, ...
    np.testing.assert_allclose(run.state[:, L.JOINT_X], ref.state[1:, L.JOINT_X], atol=1e-7)
    # open loop: the commands are the dampers' start, the locks released throughout
    assert (run.damping == np.asarray(damping)).all() and not run.lock.any()
    assert (run.lock_state == 0).all()


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_scenario_runs_in_the_closed_loop(name: str, tmp_path: Path) -> None:
    csv = tmp_path / "w.csv"
    csv.write_text("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.004,90,0,0,0,0,-30\n0.02,0,0,0,0,0,0\n")
    fields = {
        "pulse_6d": {"magnitude": 50.0, "start": 0.05},
        "custom": {"force": (60.0, -120.0, 80.0), "torque": (-90.0, 40.0, 110.0)},
        "unidirectional": {"axis": "my", "duration": 0.02, "start": 0.03},
        "docking": {"mode": "damping1"},
        "wrench_csv": {"file": str(csv), "start": 0.1},
    }[name]
    spec = scenario_spec(name, **fields)
    plant = PlantSettings(scenario=spec)
    run = closed_loop.run("skyhook", _values(), 0.5, plant)
    assert run.status == "ok" and run.t.size == 50 and run.scenario == name
    if spec.docking:  # the target reaches the plate at about 0.3 s
        assert np.linalg.norm(run.force, axis=1).max() > 10.0
        return
    load = spec.schedule(0.0)
    expected = [
        np.zeros(3) if (w := mean_wrench(load, t - 0.01, t)) is None else w[:3] for t in run.t
    ]
    np.testing.assert_allclose(run.force, expected, atol=1e-9)
    assert np.abs(run.state[:, L.JOINT_X]).max() > 0.0  # the load moved the joints
    r = closed_loop.evaluate(run, 0.5)
    # the start of the first 10 ms period the load acted in
    assert r["collision_time_s"] == pytest.approx(
        np.floor((load.t0[0] + 1e-9) * 100) / 100, abs=1e-9
    )


def test_contact_metrics_agree_between_passive_and_controller_modes() -> None:
    """Issue 21 item 19: dampers held at Damping 1 and no locks in both."""
    passive = simulate_docking("damping1", 1.0).summary()
    plant = PlantSettings(scenario="docking", docking_mode="damping1", refine_dt=1e-6)
    run = closed_loop.run("passive_damping1", _values(auto_lock=False), 1.0, plant)
    controlled = closed_loop.evaluate(run, 1.0)["contact"]
    assert controlled["contact_episodes"] == passive["contact_episodes"] >= 1
    for key, rel in (
        ("first_contact_s", 1e-4),
        ("contact_duration_s", 2e-3),
        ("peak_contact_force_n", 2e-3),
        ("peak_normal_force_n", 2e-3),
    ):
        assert controlled[key] == pytest.approx(passive[key], rel=rel), key
    # the 10 ms means the run records beside them are a different, far smaller quantity
    assert np.linalg.norm(run.force, axis=1).max() < 0.5 * passive["peak_contact_force_n"]


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("sensor_rate", 0.5),  # > 0, but below sim_node's 1 Hz
        ("encoder_counts_per_revolution", 2),
        ("displacement_resolution", 1.0),
        ("encoder_noise_std", -1e-3),
        ("noise_seed", -1),
        ("stiffness", (1.0, 1.0, float("nan"), 1.0)),
        ("damping", (1.0, 1.0, 1.0)),
        ("rtol", 0.5),
    ],
)
def test_the_plant_refuses_what_sim_node_refuses(name: str, value: object) -> None:
    assert name in SIM_NODE_FIELDS
    ros = list(value) if isinstance(value, tuple) else value
    reason = SIM.validate({name: ros})
    assert reason is not None and reason.startswith(f"{name}: ")
    with pytest.raises(ValueError) as err:
        PlantSettings(**{name: value})
    assert str(err.value) == reason


def test_the_plant_sim_node_fields_are_sim_node_parameters() -> None:
    for name in SIM_NODE_FIELDS:
        assert name in SIM, name
    assert PlantSettings(sensor_rate=np.float64(200.0), noise_seed=np.int64(3)).noise_seed == 3
    with pytest.raises(ValueError, match=r"^damper_scale: values must be > 0"):
        PlantSettings(damper_scale=(1.0, 0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match=r"^refine_dt: must be finite and >= 0 \(0: off\)"):
        PlantSettings(refine_dt=-1.0)

"""A mechanism file in the Section 6 docking run: offline and sim_node's core agree.

The start settings of a docking mode come from one definition
(dock_sim.docking_experiment.mode_settings): the file's springs, its MR off-state for
Damping 1, Table 9 Damping 2 inside its MR range. The offline run
(``simulate_docking``, ``dock simulate --scenario docking``) has no MR device model; the
node path (sim_node's SimCore: DockingSession + MR dampers with the file's range and lag)
has one. Nothing commands the dampers in a passive run, so both must give the same motion:
checked here on a file whose MR maximum is below Damping 2 and whose off-state is above
Damping 1, so that the range matters.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_sim.description import PAPER, Mechanism, read_mechanism
from dock_sim.docking_experiment import MODES, mode_settings, simulate_docking
from dock_sim.docking_session import DockingSession
from dock_sim.sim_core import SimCore
from dock_sim.simulation import ACCURATE
from dock_sim.urdf import robot_description


def _user_file(tmp_path: Path) -> Path:
    """500 kg base, springs 1.5x Table 6, MR dampers with a higher off-state and a maximum
    below Table 9 Damping 2 on the gyro joints."""
    body = replace(
        P.TABLE2,
        mass=np.array([500.0, 1.9, 1.7, 1.7, 8.0]),
        inertia=np.vstack([[137.5, 137.5, 125.0], P.TABLE2.inertia[1:]]),
    )
    mech = Mechanism(
        body=body,
        stiffness=1.5 * P.STIFFNESS_TABLE6,
        damping_off=np.array([0.05, 0.05, 0.05, 1.0]),
        damping_max=np.array([0.5, 0.5, 0.5, 200.0]),
    )
    path = tmp_path / "chaser.urdf"
    path.write_text(robot_description(mech))
    return path


def test_paper_file_starts_every_mode_from_table6_and_table9_to_the_last_digit():
    for mode, (k, b, held) in MODES.items():
        for mech in (None, PAPER, read_mechanism()):
            k2, b2, held2 = mode_settings(mode, mech)
            np.testing.assert_array_equal(k2, k)
            np.testing.assert_array_equal(b2, b)
            assert held2 == held
    with pytest.raises(ValueError, match="mode must be one of"):
        mode_settings("damping3")


def test_a_files_springs_and_mr_range_set_the_docking_start(tmp_path):
    mech = read_mechanism(_user_file(tmp_path))
    k, b, held = mode_settings("damping2", mech)
    np.testing.assert_allclose(k, 1.5 * P.STIFFNESS_TABLE6, rtol=1e-15)
    np.testing.assert_allclose(b, [0.5, 0.5, 0.5, P.DAMPING_2[3]], rtol=1e-15)  # clipped
    assert not held
    _, b1, _ = mode_settings("damping1", mech)
    np.testing.assert_array_equal(b1, mech.damping_off)
    run = DockingSession.begin(
        "damping2", {"stiffness": [1.0] * 4, "damping": [1.0] * 4}, None, None, mech
    )
    assert run.applied == {"stiffness": k.tolist(), "damping": b.tolist()}
    assert f"{mech.source}'s MR range" in run.describe(0.0)


@pytest.mark.parametrize("mode", ["damping1", "damping2"])
def test_offline_docking_agrees_with_sim_nodes_core_on_a_user_file(tmp_path, mode):
    mech = read_mechanism(_user_file(tmp_path))
    duration = 0.6  # first contact at about 0.3 s
    offline = simulate_docking(
        mode, duration, mechanism=mech, options=ACCURATE, refine_dt=0.0, fine_until=0.0, sample=0.01
    )
    # sim_node's path: its core at the file's stiffness/damping with the file's devices,
    # the docking request as sim_node serves it (DockingSession with the file)
    core = SimCore(mech.stiffness, mech.damping_off, mech.body, ACCURATE, 100.0, mech.devices())
    current = {"stiffness": mech.stiffness.tolist(), "damping": mech.damping_off.tolist()}
    run = DockingSession.begin(mode, current, None, None, mech)
    core.start_docking(run, mech.body, ACCURATE)
    node_states = []
    for _ in range(60):
        assert core.step() is not None
        node_states.append(core.sim.state[:36].copy())
    node = np.array(node_states)
    off = offline.state[1:, :36]
    assert off.shape == node.shape
    np.testing.assert_allclose(offline.t[1:], np.arange(1, 61) * 0.01, atol=1e-12)
    assert offline.contact_episodes(), "the target must hit the plate in the window"
    joints = [4, 5, 6, 10]
    np.testing.assert_allclose(node[:, joints], off[:, joints], rtol=0, atol=1e-7)
    np.testing.assert_allclose(node[:, 23:26], off[:, 23:26], rtol=0, atol=1e-7)  # target
    # the file's range matters in this window: the paper's unclipped dampers move otherwise
    paper_b = simulate_docking(
        mode,
        duration,
        mechanism=mech,
        damping=MODES[mode][1],
        options=ACCURATE,
        refine_dt=0.0,
        fine_until=0.0,
        sample=0.01,
    )
    assert np.abs(paper_b.state[1:, joints] - off[:, joints]).max() > 1e-5
    # the summary judges the file's limited amplitudes
    assert offline.limited_amplitude is not None
    np.testing.assert_array_equal(offline.limited_amplitude, mech.limited_amplitude)

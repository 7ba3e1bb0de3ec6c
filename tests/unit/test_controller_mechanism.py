"""The controller's mechanism (docs/mechanism.md): one object into the core.

- the paper's mechanism gives controller_node's declared defaults to the last digit;
- another mechanism (a 500 kg base, segment 5's inertia doubled, its own MR range)
  reaches the core: the linearised inertias its Lyapunov law uses match the Kane
  model's small-pulse frequencies of that mechanism (the independent check of
  test_control_laws, on the file's body), every command lies in the file's MR range
  and the locked phases command the file's maximum;
- the settings check the damping parameters against the file's MR range, naming it;
  the defaults that follow the file do so only where they were not given.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dock_common import paper_tables as P
from dock_controller import control_laws as CL
from dock_controller import controller_kernel as K
from dock_controller.capture_sequence import Phase
from dock_controller.controller_core import ControllerCore
from dock_controller.controller_settings import (
    MECHANISM_DEFAULTS,
    PARAMETERS,
    following_mechanism,
    mechanism_defaults,
)
from dock_sim.description import PAPER, Mechanism, read_mechanism
from dock_sim.loads import LoadSchedule
from dock_sim.simulation import simulate
from dock_sim.urdf import robot_description

DAMPING_MAX = np.array([20.0, 4.0, 20.0, 400.0])
DAMPING_OFF = np.array([0.02, 0.05, 0.02, 2.0])


def _chaser(tmp_path: Path) -> Path:
    inertia = P.TABLE2.inertia.copy()
    inertia[0] = [137.5, 137.5, 125.0]  # the same box at 500 kg
    inertia[4] *= 2.0
    body = P.MechanismParameters(P.TABLE2.mass * [2.5, 1, 1, 1, 1], inertia, P.TABLE2.d, P.TABLE2.r)
    mech = Mechanism(
        body=body,
        stiffness=P.STIFFNESS_TABLE6 * [1.5, 1.0, 1.2, 1.0],
        damping_off=DAMPING_OFF,
        damping_max=DAMPING_MAX,
        lock_holding=np.array([8.0, 6.0, 4.0, 150.0]),
        lock_kinetic_ratio=0.7,
    )
    path = tmp_path / "chaser.urdf"
    path.write_text(robot_description(mech))
    return path


def test_the_paper_gives_the_declared_defaults() -> None:
    declared = {p.name: p.default for p in PARAMETERS}
    got = mechanism_defaults(PAPER)
    assert set(got) == set(MECHANISM_DEFAULTS)
    for name, value in got.items():
        assert value == declared[name], name  # exact: the same numbers as before
    assert got["passive_damping"] == [float(v) for v in CL.CRITICAL_DAMPING]
    assert got["lock_slip_torque"] == [float(v) for v in P.LOCK_HOLDING * P.LOCK_KINETIC_RATIO]
    assert declared["mechanism_file"] == ""
    core = ControllerCore(PARAMETERS.settings(declared))
    np.testing.assert_array_equal(core.law.inertia, CL.JOINT_INERTIA)
    np.testing.assert_array_equal(core.law.damping_max, P.MR_DAMPING_MAX)
    # the sequence's off-state and maximum: the packed MR range the kernels clip to
    np.testing.assert_array_equal(core.par[K.V_C_OFF : K.V_C_OFF + 4], P.MR_DAMPING_OFF)
    np.testing.assert_array_equal(core.par[K.V_C_MAX : K.V_C_MAX + 4], P.MR_DAMPING_MAX)


def test_the_core_controls_the_file_mechanism(tmp_path: Path) -> None:
    path = _chaser(tmp_path)
    mech = read_mechanism(path)
    values = {p.name: p.default for p in PARAMETERS}
    values.update(mechanism_defaults(mech), mechanism_file=str(path), mode="balance")
    assert PARAMETERS.validate(values) is None
    core = ControllerCore(PARAMETERS.settings(values), mechanism=mech)

    # independent check of the linearised model the core took from the file: the Kane
    # model's small-pulse frequencies of that mechanism with zero damping
    inertia = core.law.inertia
    assert not np.allclose(inertia, CL.JOINT_INERTIA, rtol=1e-2)
    for joint, axis in enumerate((3, 4, 5, 2)):  # Mx, My, Mz, Fz
        w = np.zeros(6)
        w[axis] = 0.1
        tr = simulate(
            mech.stiffness,
            np.zeros(4),
            LoadSchedule.pulse(w[:3], w[3:]),
            duration=8.0,
            sample=0.002,
            mechanism=mech.body,
        )
        s = tr.state[25:, (4, 5, 6, 10)[joint]]
        k = np.flatnonzero(np.sign(s[:-1]) != np.sign(s[1:]))
        tz = (k + s[k] / (s[k] - s[k + 1])) * 0.002
        omega = math.pi * (tz.size - 1) / (tz[-1] - tz[0])
        assert mech.stiffness[joint] / omega**2 == pytest.approx(inertia[joint], rel=3e-3)

    # balance logic switches between the file's off-state and maximum
    t = 0.0
    for i in range(4):
        core.joint_sample(i, t, 0.0, 0.0, t)
    assert core.tick(t).phase is Phase.STANDBY
    np.testing.assert_array_equal(core.last.damping, DAMPING_OFF)
    for n in range(1, 40):  # a joint motion away from the springs' zero
        t = 0.01 * n
        for i in range(4):
            core.joint_sample(i, t, 0.02 * n, 0.0, t)
        cmd = core.tick(t)
        assert np.all(cmd.damping >= DAMPING_OFF) and np.all(cmd.damping <= DAMPING_MAX)
    assert cmd.phase is Phase.STABILISING
    np.testing.assert_array_equal(cmd.damping, DAMPING_MAX)
    # straight into CAPTURED (the kernel's phase entry, as the sequence's own transitions)
    K.seq_enter(core.st, core.par, K.CAPTURED, t, K.R_LOCKS_TIME)
    np.testing.assert_array_equal(core.sequence.command(np.zeros(4)).damping, DAMPING_MAX)
    assert core.watchdog(t + 1.0) and core.phase is Phase.FAILSAFE  # sensors silent
    np.testing.assert_array_equal(core.failsafe_command().damping, values["failsafe_damping"])
    assert not np.allclose(values["failsafe_damping"], CL.CRITICAL_DAMPING)  # the file's
    # the swing capture's slip torque and return damping are the file's locks and off-state
    defaults = mechanism_defaults(mech)
    np.testing.assert_allclose(defaults["lock_slip_torque"], [5.6, 4.2, 2.8, 105.0])
    np.testing.assert_array_equal(core.sequence.params.swing.return_damping, DAMPING_OFF)
    np.testing.assert_allclose(core.sequence.params.swing.slip_torque, [5.6, 4.2, 2.8, 105.0])


def test_settings_check_the_file_mr_range_and_follow_the_file(tmp_path: Path) -> None:
    path = str(_chaser(tmp_path))
    base = PARAMETERS.settings()
    inside_file = [15.0, 3.0, 15.0, 300.0]  # above the paper's maximum, inside the file's
    problem = PARAMETERS.validate({"passive_damping": inside_file}, base)
    assert problem is not None and problem.startswith("passive_damping: values must lie in")
    defaults = {p.name: p.default for p in PARAMETERS}
    # without the defaults that follow the file, the paper's critical damping is outside it
    problem = PARAMETERS.validate({"mechanism_file": path})
    assert problem is not None and problem.startswith("passive_damping: values must lie")
    follow = following_mechanism(defaults, path, given={"passive_damping"})
    change = {**follow, "mechanism_file": path, "passive_damping": inside_file}
    assert PARAMETERS.validate(change) is None
    problem = PARAMETERS.validate({**change, "failsafe_damping": [5.0] * 4})
    assert problem is not None
    assert problem.startswith(
        f"failsafe_damping: values must lie in the MR dampers' range of {path}"
    )

    mech = read_mechanism(path)
    follow = following_mechanism(defaults, path, given={"skyhook_gain"})
    new = mechanism_defaults(mech)
    assert "skyhook_gain" not in follow
    assert follow == {n: new[n] for n in MECHANISM_DEFAULTS if n != "skyhook_gain"}
    # a value the user changed stays; back to the paper, the file's values follow back
    at_file = {**defaults, **follow, "mechanism_file": path, "hold_time": 0.2}
    at_file["passive_damping"] = [1.0, 1.0, 1.0, 100.0]
    back = following_mechanism(at_file, "", given=set())
    assert "passive_damping" not in back and back["stiffness"] == defaults["stiffness"]
    assert following_mechanism(defaults, str(tmp_path / "missing.urdf"), given=set()) == {}

"""A new control law is one file: the registry, its entry point and the compiled loop.

- a law module written here (in a temporary folder, with the dist-info of a tiny
  distribution that declares it in the ``dock_controller.laws`` entry point group, as
  ``pip install`` of a plug-in would leave it) is listed by ``dock simulate --help``
  and runs through ``dock simulate --controller`` as a real subprocess;
- physics: the toy law commands a fraction ``toy_fraction`` of the MR range on every
  damper at every tick, by default 1: the MR maximum (a passive preset, no locks:
  ``auto_lock=false``); its peaks are those of the open-loop passive run with every
  damper at the MR maximum (``dock simulate --damping``, the plant alone: no sensors,
  no controller, no MR lag; the pulse comes once the MR dampers have reached the
  maximum) within the 100 Hz sampling of the closed loop's peaks, and exactly those of
  the built-in ``passive`` law asked for the same coefficients (the same loop, another
  law kernel);
- the law's own parameter, declared in its module: ``--set toy_fraction=0.5`` gives
  exactly the run of ``passive`` at the middle of the MR range, a fraction outside
  [0, 1] is one line naming it; it is a parameter of a real controller_node process
  (``ros2 param get``/``describe``/``set``: the value given at start-up, the
  description and range declared in the law module, a value out of range refused with
  the rule's range) and an entry of its YAML;
- the registry: the built-in modes in their order, one summary per mode in the help,
  a kernel of another signature or a second law of the same name refused, an unknown
  mode refused with a one-line error naming it.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numba import njit

from dock_common.paper_tables import MR_DAMPING_MAX, MR_DAMPING_OFF
from dock_controller import control_laws as CL
from dock_controller import controller_kernel as K
from dock_controller import laws
from dock_controller.controller_settings import PARAMETERS

TOY = textwrap.dedent(
    '''
    """A toy control law: a fixed fraction of the MR range on every damper, always."""

    from numba import njit

    from dock_common.params import scalar
    from dock_controller import controller_kernel as K
    from dock_controller.laws import ControlLaw, LawParameter, register

    FRACTION = LawParameter(
        "toy_fraction",
        1.0,
        "test: the fraction of the MR range commanded (0: off-state, 1: maximum).",
        scalar(0.0, 1.0),
    )


    @njit(K.LAW_SIGNATURE, cache=True)
    def kernel(par, q, qd, carrier, out):
        for j in range(4):
            out[j] = par[K.V_PASSIVE + j]


    def pack(par, mode, p):
        off, top = p.damping_off, p.damping_max
        par[K.V_PASSIVE : K.V_PASSIVE + 4] = off + p.toy_fraction * (top - off)


    register(
        ControlLaw(
            "toy_max",
            "test: a fraction of the MR range, the maximum by default",
            kernel,
            pack,
            passive=True,
            parameters=(FRACTION,),
        )
    )
    '''
)

MAX = ",".join(f"{c:g}" for c in MR_DAMPING_MAX)
DURATION = "1.3"
#: The pulse comes 0.3 s after the start: 20 MR time constants, the dampers are at the
#: maximum by then in the closed loop as in the open loop.
START = "0.3"


def _plugin(tmp_path: Path) -> dict[str, str]:
    """The toy law as an installed plug-in: its module and its distribution's
    dist-info on PYTHONPATH; the environment for the subprocesses."""
    (tmp_path / "toy_max_law.py").write_text(TOY)
    info = tmp_path / "toy_max_law-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-max-law\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{laws.ENTRY_POINT_GROUP}]\ntoy_max = toy_max_law\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    return env


def _dock(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dock_tools.cli", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )


def _json(proc: subprocess.CompletedProcess[str]) -> dict:
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_a_toy_law_module_runs_through_dock_simulate(tmp_path: Path) -> None:
    env = _plugin(tmp_path)
    helped = _dock(env, "--help")
    assert helped.returncode == 0, helped.stderr
    assert "toy_max" in helped.stdout

    no_locks = ["--set", "auto_lock=false", "--duration", DURATION, "--start", START]
    toy = _json(_dock(env, "--controller", "toy_max", *no_locks))
    assert toy["mode"] == "toy_max"
    assert toy["locked"] is False
    same = _json(
        _dock(env, "--controller", "passive", *no_locks, "--set", f"passive_damping=[{MAX}]")
    )
    assert toy["peaks"] == same["peaks"]  # the same loop, bit for bit

    open_loop = _json(
        _dock(
            env,
            *("--damping", *(f"{c:g}" for c in MR_DAMPING_MAX)),
            *("--duration", DURATION, "--start", START),
        )
    )
    passive = np.array([open_loop[f"peak_x{i}"] for i in (4, 5, 6, 10)])
    # The closed loop reads its peaks from the 100 Hz samples (at most a sample's
    # curvature below the integrator's); measured: within 4e-4.
    np.testing.assert_allclose(toy["peaks"], passive, rtol=2e-3)


def test_a_toy_laws_own_parameter_is_a_set_option(tmp_path: Path) -> None:
    env = _plugin(tmp_path)
    helped = _dock(env, "--help")
    assert "toy_fraction" in helped.stdout
    no_locks = ["--set", "auto_lock=false", "--duration", DURATION, "--start", START]
    half = _json(_dock(env, "--controller", "toy_max", *no_locks, "--set", "toy_fraction=0.5"))
    middle = MR_DAMPING_OFF + 0.5 * (MR_DAMPING_MAX - MR_DAMPING_OFF)
    text = ",".join(repr(float(c)) for c in middle)  # exact: repr round-trips
    same = _json(
        _dock(env, "--controller", "passive", *no_locks, "--set", f"passive_damping=[{text}]")
    )
    assert half["peaks"] == same["peaks"]
    full = _json(_dock(env, "--controller", "toy_max", *no_locks))
    assert all(h > f for h, f in zip(half["peaks"], full["peaks"], strict=True))  # less damped
    refused = _dock(env, "--controller", "toy_max", "--set", "toy_fraction=1.5")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert (
        refused.stderr.strip() == "dock simulate: error: toy_fraction: must be in [0, 1], got 1.5"
    )


def _ros2(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ros2", *args], capture_output=True, text=True, timeout=120, env=env)


def test_a_toy_laws_own_parameter_is_a_controller_node_parameter(
    tmp_path: Path, spawn: Any
) -> None:
    env = _plugin(tmp_path)
    yaml_text = subprocess.run(
        [sys.executable, "-m", "dock_controller.controller_node", "--print-params-yaml"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=True,
    ).stdout
    assert "    toy_fraction: 1.0\n" in yaml_text
    node = spawn(
        [sys.executable, "-m", "dock_controller.controller_node", "--ros-args"]
        + ["-p", "mode:=toy_max", "-p", "toy_fraction:=0.25"],
        env=env,
    )
    node.wait_for_output(r"controller_node ready: mode toy_max", timeout=120, stream="stderr")
    got = _ros2(env, "param", "get", "/controller_node", "toy_fraction")
    assert got.returncode == 0 and got.stdout.strip() == "Double value is: 0.25", got
    described = _ros2(env, "param", "describe", "/controller_node", "toy_fraction").stdout
    assert "the fraction of the MR range commanded" in described, described
    assert "Min value: 0.0" in described and "Max value: 1.0" in described, described
    refused = _ros2(env, "param", "set", "/controller_node", "toy_fraction", "2.0")
    # refused by rclpy with the descriptor's range, which is the rule's
    assert refused.returncode != 0
    assert "toy_fraction out of range Min: 0.0, Max: 1.0, value: 2.0" in refused.stderr, refused
    accepted = _ros2(env, "param", "set", "/controller_node", "toy_fraction", "0.5")
    assert accepted.stdout.strip() == "Set parameter successful", accepted
    after = _ros2(env, "param", "get", "/controller_node", "toy_fraction").stdout.strip()
    assert after == "Double value is: 0.5"
    assert node.poll() is None  # still running


def test_the_registry_lists_the_built_in_laws_and_refuses_bad_ones() -> None:
    assert laws.names()[:8] == (
        "passive_damping1",
        "passive_damping2",
        "passive",
        "skyhook",
        "skyhook_on_off",
        "groundhook",
        "balance",
        "lyapunov",
    )
    mode = PARAMETERS.by_name["mode"]
    for name in laws.names():
        assert f"{name} ({laws.get(name).summary})" in mode.description

    @njit(cache=False)
    def untyped(par, q, qd, carrier, out):
        out[0] = 0.0

    with pytest.raises(TypeError, match="LAW_SIGNATURE"):
        laws.ControlLaw("untyped", "no signature", untyped)
    with pytest.raises(ValueError, match="registered twice"):
        laws.register(laws.ControlLaw("balance", "again", laws.get("lyapunov").kernel))
    with pytest.raises(ValueError, match="unknown mode 'nope'"):
        laws.get("nope")
    # a law's own parameters: declared once, by one law; each a settings field
    other_zeta = laws.LawParameter("lyapunov_zeta", 2.0, "another zeta")
    with pytest.raises(ValueError, match="'lyapunov_zeta' is declared by another law"):
        laws.register(
            laws.ControlLaw("zeta2", "again", laws.get("lyapunov").kernel, parameters=(other_zeta,))
        )
    assert "zeta2" not in laws.names()
    for p in laws.parameters():
        assert p.name in PARAMETERS and PARAMETERS.by_name[p.name].description == p.description
    with pytest.raises(TypeError, match="'nope_gain' is no control law's parameter"):
        CL.LawParameters(nope_gain=[1.0] * 4)
    # a lock strategy declares its own the same way: swing's, after lock_strategy
    from dock_controller import lock_strategies

    swing = [p.name for p in lock_strategies.get("swing").parameters]
    assert swing == [
        "lock_slip_torque",
        "swing_brake_damping",
        "swing_lead_time",
        "swing_offset_tolerance",
    ]
    order = [p.name for p in PARAMETERS]
    at = order.index("lock_strategy")
    assert order[at + 1 : at + 5] == swing
    for p in lock_strategies.parameters():
        assert PARAMETERS.by_name[p.name].description == p.description


def test_an_unknown_mode_is_one_line_naming_it(tmp_path: Path) -> None:
    proc = _dock(dict(os.environ), "--controller", "toy_max", "--duration", "0.1")
    assert proc.returncode == 2
    assert "toy_max" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_the_law_kernels_share_one_numba_type() -> None:
    """Every law is passed to the kernels as FunctionType(LAW_SIGNATURE): the
    controller and the fused loop are compiled once for every law."""
    from numba import typeof

    kinds = {typeof(laws.compiled(name)) for name in laws.names()}
    assert len(kinds) == 1
    # A pickled law (a worker process's ControllerCore) is its mode's law there.
    assert pickle.loads(pickle.dumps(laws.compiled("balance"))) is laws.compiled("balance")
    out = np.empty(4)
    par = np.zeros(K.N_PAR)
    par[K.V_C_OFF : K.V_C_OFF + 4] = 0.1
    par[K.V_C_MAX : K.V_C_MAX + 4] = MR_DAMPING_MAX
    q, qd = np.array([0.1, -0.1, 0.1, 0.0]), np.array([0.2, 0.2, -0.2, 0.0])
    K.law(laws.compiled("balance"), par, q, qd, np.zeros(4), out)
    np.testing.assert_array_equal(out, [MR_DAMPING_MAX[0], 0.1, 0.1, 0.1])


def test_an_edit_of_the_kernel_layout_drops_the_law_caches() -> None:
    """A law kernel compiles the slot constants of controller_kernel in (numba checks
    only its own file): the set-up's warm-up drops its cache when controller_kernel
    changes, and an edit of a law drops the law's own."""
    from dock_sim import warmup

    now, _ = warmup.stale_modules({})

    def stale_after(module: str) -> set[str]:
        return warmup.stale_modules(dict(now, **{module: "an older version"}))[1]

    kernel_edit = stale_after("dock_controller.controller_kernel")
    for name in laws.BUILTIN:
        assert f"dock_controller.laws.{name}" in kernel_edit
    law_edit = stale_after("dock_controller.laws.lyapunov")
    assert "dock_controller.laws.lyapunov" in law_edit

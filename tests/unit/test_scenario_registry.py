"""The scenario registry (dock_sim.scenarios): every scenario, its fields, the CSV format.

- every registered scenario refuses each field it does not use, naming the field;
- a pulse of any force, torque, duration and start gives that load, and the six
  unidirectional pulses of Section 5.2 one component each;
- a wrench CSV file becomes the piecewise-linear load it lists (checked at points
  computed by hand from the file), and bad files are refused naming ``file`` and the
  line;
- a new scenario is one registration: ``make`` and the request paths pick it up.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dock_sim import scenarios as S
from dock_sim.docking_experiment import DockingScenario
from dock_sim.loads import AXES, mean_wrench
from dock_sim.scenarios import registry

#: a value for each request field that the scenarios using it accept
GOOD = {
    "axis": "fy",
    "magnitude": 40.0,
    "force": (10.0, 0.0, 0.0),
    "torque": (0.0, 5.0, 0.0),
    "duration": 0.02,
    "start": 0.5,
    "mode": "damping1",
    "target": DockingScenario(),
}


def _csv(tmp_path: Path, text: str) -> str:
    path = tmp_path / "wrench.csv"
    path.write_text(text)
    return str(path)


def test_the_registry_holds_the_papers_scenarios_and_a_csv_series() -> None:
    assert set(S.SCENARIOS) == {"pulse_6d", "custom", "unidirectional", "docking", "wrench_csv"}
    for name in S.SCENARIOS:
        scenario = S.get(name)
        assert scenario.summary and set(scenario.uses) <= set(registry.FIELDS)


@pytest.mark.parametrize("name", S.SCENARIOS)
def test_every_unused_field_is_refused_naming_it(name: str, tmp_path: Path) -> None:
    uses = S.get(name).uses
    base = {f: GOOD[f] for f in uses if f in GOOD}
    if name == "wrench_csv":
        base["file"] = _csv(tmp_path, "t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.01,1,0,0,0,0,0\n")
    S.make(name, S.ScenarioRequest(**base))  # the used fields together are fine
    for field in registry.FIELDS:
        if field in uses:
            continue
        value = GOOD.get(field, "x.csv")
        with pytest.raises(S.ScenarioError, match=f"^{field}: not used by scenario '{name}'"):
            S.make(name, S.ScenarioRequest(**base, **{field: value}))


def test_a_pulse_of_any_load_duration_and_start() -> None:
    spec = S.make(
        "custom",
        S.ScenarioRequest(force=(60.0, -120.0, 80.0), torque=(-90.0, 40.0, 110.0), start=0.25),
    )
    load = spec.schedule(1.0)  # a scenario started at t = 1 s
    assert load.t0.tolist() == [1.25] and load.t1[0] == pytest.approx(1.26)
    assert load.at(1.255).tolist() == [60.0, -120.0, 80.0, -90.0, 40.0, 110.0]
    assert not load.at(1.249).any() and not load.at(1.27).any()
    with pytest.raises(S.ScenarioError, match="^start:"):
        S.make("custom", S.ScenarioRequest(start=-1.0))
    for axis, index in AXES.items():  # Section 5.2: one component, the paper's 100
        w = S.make("unidirectional", S.ScenarioRequest(axis=axis)).schedule(0.0).at(0.005)
        expected = np.zeros(6)
        expected[index] = 100.0
        np.testing.assert_array_equal(w, expected)


def test_a_wrench_csv_series_is_the_load_it_lists(tmp_path: Path) -> None:
    path = _csv(
        tmp_path,
        "t,Fx,Fy,Fz,Mx,My,Mz\n0.0,0,0,0,0,0,0\n0.002,80,0,-40,0,5,0\n0.010,0,0,0,0,0,0\n",
    )
    spec = S.make("wrench_csv", S.ScenarioRequest(file=path, start=0.1))
    assert spec.duration == pytest.approx(0.010) and path in spec.describe(0.0)
    load = spec.schedule(0.0)
    # linear between the samples: at t = 0.101 (half way to the second) half of it
    np.testing.assert_allclose(load.at(0.101), [40.0, 0.0, -20.0, 0.0, 2.5, 0.0])
    np.testing.assert_allclose(load.at(0.106), [40.0, 0.0, -20.0, 0.0, 2.5, 0.0])
    assert not load.at(0.0995).any() and not load.at(0.111).any()
    # the impulse of two triangles: 0.5 * 0.010 * 80 N
    assert load.impulse()[0] == pytest.approx(0.4)
    assert mean_wrench(load, 0.1, 0.11)[0] == pytest.approx(40.0)


@pytest.mark.parametrize(
    "text, words",
    [
        ("a,b\n0,1\n", "header"),
        ("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n", "at least 2"),
        ("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.1,0,0,0\n", "line 3"),
        ("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0,1,0,0,0,0,0\n", "line 3: t must increase"),
        ("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.1,nan,0,0,0,0,0\n", "finite"),
        ("t,Fx,Fy,Fz,Mx,My,Mz\n0,0,0,0,0,0,0\n0.1,2e4,0,0,0,0,0\n", "10000 N"),
        ("t,Fx,Fy,Fz,Mx,My,Mz\n-1,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n", ">= 0"),
    ],
)
def test_a_bad_csv_is_refused_naming_the_file_and_line(
    text: str, words: str, tmp_path: Path
) -> None:
    with pytest.raises(S.ScenarioError, match="^file: ") as err:
        S.make("wrench_csv", S.ScenarioRequest(file=_csv(tmp_path, text)))
    assert words in str(err.value)
    with pytest.raises(S.ScenarioError, match="^file: .*cannot read"):
        S.make("wrench_csv", S.ScenarioRequest(file=str(tmp_path / "missing.csv")))
    with pytest.raises(S.ScenarioError, match="^file: "):
        S.make("wrench_csv")


def test_a_new_scenario_is_one_registration() -> None:
    def build(request: S.ScenarioRequest) -> S.ScenarioSpec:
        m = request.magnitude or 1.0
        return S.ScenarioSpec("toy", (m, 0.0, 0.0), (0.0, 0.0, 0.0), 0.05)

    toy = S.register(S.Scenario("toy", "a toy pulse along X", ("magnitude",), build))
    try:
        assert "toy" in S.names()
        assert S.scenario_spec("toy", magnitude=3.0).force == (3.0, 0.0, 0.0)
        with pytest.raises(S.ScenarioError, match="^axis: not used by scenario 'toy'"):
            S.scenario_spec("toy", axis="fx")
        assert S.autostart_spec("toy").schedule(0.0).at(0.01)[0] == 1.0
    finally:
        registry._REGISTRY.pop(toy.name)

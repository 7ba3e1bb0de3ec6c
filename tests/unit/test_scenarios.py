"""dock_sim.scenarios: StartScenario requests → the paper's collisions, without rclpy."""

from __future__ import annotations

import math

import pytest

from dock_sim.scenarios import (
    ScenarioError,
    autostart_spec,
    check_autostart,
    names,
    scenario_spec,
    text_forms,
)
from dock_sim.sim_settings import PARAMETERS as SIM_PARAMETERS


def test_scenario_requests_map_to_the_papers_loads() -> None:
    pulse = scenario_spec("pulse_6d")
    assert pulse.force == (100.0, 100.0, 100.0) and pulse.torque == (100.0, 100.0, 100.0)
    assert pulse.duration == 0.01
    assert scenario_spec("pulse_6d", magnitude=-20.0).torque == (-20.0, -20.0, -20.0)
    uni = scenario_spec("unidirectional", axis="my", magnitude=50.0, duration=0.02)
    assert uni.force == (0.0, 0.0, 0.0) and uni.torque == (0.0, 50.0, 0.0)
    assert uni.duration == 0.02
    assert scenario_spec("unidirectional", axis="fx").force == (100.0, 0.0, 0.0)
    custom = scenario_spec("custom", force=(1.0, 0.0, 0.0), torque=(0.0, 0.0, 3.0))
    assert custom.force == (1.0, 0.0, 0.0) and custom.torque == (0.0, 0.0, 3.0)
    assert scenario_spec("custom").force == (100.0, 100.0, 100.0)
    for kwargs, field in [
        ({"scenario": "warp"}, "scenario"),
        ({"scenario": "docking", "mode": "soft"}, "mode"),
        ({"scenario": "unidirectional"}, "axis"),
        ({"scenario": "unidirectional", "axis": "fq"}, "axis"),
        ({"scenario": "pulse_6d", "duration": -1.0}, "duration"),
        ({"scenario": "pulse_6d", "magnitude": math.nan}, "magnitude"),
        ({"scenario": "pulse_6d", "force": (1.0, 0.0, 0.0)}, "force"),
        ({"scenario": "custom", "torque": (math.inf, 0.0, 0.0)}, "torque"),
    ]:
        with pytest.raises(ScenarioError, match=field):
            scenario_spec(**kwargs)


def test_docking_requests_name_the_mode_and_refuse_load_fields() -> None:
    assert scenario_spec("docking").mode == "damping2"  # empty → Table 9 Damping 2
    rigid = scenario_spec("docking", mode="rigid")
    assert rigid.docking and rigid.mode == "rigid" and rigid.force == (0.0, 0.0, 0.0)
    assert not scenario_spec("pulse_6d").docking
    for kwargs, word in [
        ({"scenario": "docking", "mode": "soft"}, "mode"),
        ({"scenario": "pulse_6d", "mode": "rigid"}, "mode"),
        ({"scenario": "docking", "axis": "fx"}, "axis"),
        ({"scenario": "docking", "magnitude": 5.0}, "magnitude"),
        ({"scenario": "docking", "force": (1.0, 0.0, 0.0)}, "force"),
        ({"scenario": "docking", "duration": 1.0}, "duration"),
    ]:
        with pytest.raises(ScenarioError, match=word):
            scenario_spec(**kwargs)


def test_autostart_values() -> None:
    assert autostart_spec("unidirectional:mz").torque == (0.0, 0.0, 100.0)
    custom = autostart_spec("custom")  # the Section 5.1 pulse
    assert (custom.name, custom.force, custom.torque) == ("custom", (100.0,) * 3, (100.0,) * 3)
    assert check_autostart("") is None and check_autostart("pulse_6d") is None
    assert "unidirectional:<axis>" in check_autostart("unidirectional")
    assert "service" in check_autostart("docking")
    assert "scenario" in check_autostart("warp")
    # the load schedule starts at the given time and lasts the pulse
    sched = scenario_spec("pulse_6d").schedule(2.0)
    assert sched.t0[0] == 2.0 and sched.t1[-1] == pytest.approx(2.01)
    assert scenario_spec("docking").schedule(2.0).t0.size == 0


def test_autostart_constraint_text_is_what_the_rule_accepts() -> None:
    """sim_node's autostart_scenario lists exactly the forms its check accepts: a bare
    name is started, a 'name:<argument>' without its argument is refused with that
    form, and every registered scenario left out is one the check refuses."""
    forms = text_forms(autostart=True)
    (constraint,) = [p.constraints for p in SIM_PARAMETERS if p.name == "autostart_scenario"]
    assert constraint == " | ".join(["''", *forms])
    for form in forms:
        name, _, arg = form.partition(":")
        if arg:
            assert form in check_autostart(name)
        else:
            assert check_autostart(name) is None, form
    assert "unidirectional:<axis>" in forms and "wrench_csv:<file>" in forms
    for name in set(names()) - {f.partition(":")[0] for f in forms}:
        assert "cannot be autostarted" in check_autostart(name)

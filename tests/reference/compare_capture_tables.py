"""The capture tables unchanged: the compiled controller against the Python one.

Run: ``source scripts/env.sh && python tests/reference/compare_capture_tables.py goal``
(the 32 rows of docs/capture_goal.py) or ``... robust`` (the 40 runs of
``docs/capture_robustness.py --controller lyapunov --set lock_strategy=swing``). Each
job runs through ``tuning.run_all`` (the fused compiled loop) and through
``dock_sim.rollout.rollout`` with the pre-issue-20 Python controller of
tests/reference/python_controller, period by period; prints the largest difference of
every tuning.Outcome field. A script, not a test (the Python side takes minutes).
"""

import math
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np

from dock_controller import closed_loop, tuning
from dock_controller.control_laws import MODES
from dock_sim import layout as L
from dock_sim.plant import Plant
from dock_sim.rollout import rollout
from dock_tools.commands.simulate_loop import controller_settings
from reference.python_controller.controller_core import ControllerCore as PyCore


class PyController:
    def __init__(self, mode, controller):
        self.core = PyCore({**controller, "mode": mode}, now=0.0)
        self.phases = []

    def step(self, sample):
        core, t = self.core, sample.t
        for i, a in enumerate(sample.angles.tolist()):
            core.joint_sample(i, t, a, sample.encoder_resolution, t)
        core.joint_sample(3, t, sample.displacement, sample.slide_resolution, t)
        core.base_rate_sample(t, sample.base_rate, t)
        core.lock_state_sample(sample.lock_state, t)
        before = core.phase
        core.watchdog(t)
        cmd = core.tick(t) or core.failsafe_command()
        if core.phase is not before or not self.phases:
            self.phases.append((t, core.phase.value))
        return cmd.damping, cmd.lock


def old(mode, values, c):
    r = rollout(Plant.build(c.plant), PyController(mode, dict(values)), c.duration)
    m = closed_loop.evaluate(r, c.duration)
    last = r.state[-1, L.JOINT_X] if len(r.t) else np.zeros(4)
    return tuning.outcome(c, m, last.tolist())


jobs = []
which = sys.argv[1]
if which == "goal":
    for mode in MODES:
        for strategy in ("rate", "swing"):
            values, _ = controller_settings(mode, [f"lock_strategy={strategy}"])
            for c in tuning.cases(noise_seed=0):
                jobs.append((mode, values, c))
else:
    values, _ = controller_settings("lyapunov", ["lock_strategy=swing"])
    for s in range(20):
        rng = np.random.default_rng(s)
        k = tuple(float(v) for v in rng.uniform(0.9, 1.1, 4))
        cc = tuple(float(v) for v in rng.uniform(0.9, 1.1, 4))
        for case in tuning.cases(noise_seed=s):
            jobs.append(
                (
                    "lyapunov",
                    values,
                    replace(case, plant=replace(case.plant, stiffness_scale=k, damper_scale=cc)),
                )
            )
t0 = time.perf_counter()
new = tuning.run_all(jobs, 2)
t1 = time.perf_counter()
print(f"{len(jobs)} jobs new {t1 - t0:.1f}s", flush=True)
worst = {}


def d(a, b):
    if a is None or b is None:
        return 0.0 if a == b else math.inf
    return float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float))))


for (mode, values, c), n in zip(jobs, new, strict=True):
    o = old(mode, values, c)
    for f in (
        "capture_s",
        "offsets",
        "peaks",
        "base_peak_rate",
        "jolt_ratio",
        "jolt_ratio_before_lock",
        "energy_j",
        "first_lock_s",
    ):
        worst[f] = max(worst.get(f, 0.0), d(getattr(n, f), getattr(o, f)))
    assert (
        n.captured == o.captured
        and n.status == o.status
        and n.peaks_over_limited == o.peaks_over_limited
    ), (mode, c.name)
print(f"old done {time.perf_counter() - t1:.1f}s; worst differences:", worst)

"""One campaign case through the suite's offline simulation, and its success criteria.

No second simulator: a docking case is :func:`dock_sim.docking_experiment.simulate_docking` (the
``dock simulate --scenario docking`` path) with a :class:`~dock_sim.docking_experiment.
DockingScenario` built from the case's inputs; a load case (pulse, unidirectional,
wrench_csv) is :func:`dock_sim.simulation.simulate` with the load of the scenario
registry's spec (:func:`load_spec`: ``dock simulate --scenario custom``,
``unidirectional``, ``wrench_csv``'s path); a case in a controller mode, docking or a
load, is the closed loop offline (:func:`controller_plant`, dock_controller.closed_loop's
fused loop, ``dock simulate --controller``'s path). Metrics come from the suite's definitions: joint
peaks tracked by the integrator, ``DockingRun.summary()`` (contact episodes, refined
peak contact force, rest time) and :mod:`dock_sim.response_times`.

Docking geometry of a case: the plate lies in the inertial XY plane at rest (normal +Z,
centre at the tip of segment 5). The probe's centre reaches
``tip + ρ·[cos ψ, sin ψ, 0] + r_probe·[0, 0, 1]`` at ``approach_time_s`` on a straight
line at the case's velocity, so the first contact is at lateral offset ρ
(``lateral_offset_m``) in direction ψ (``lateral_offset_azimuth_rad``); the nominal
inputs give exactly the default :class:`DockingScenario` (start at tip + 200 mm per
axis, −500 mm/s per axis, first contact 71 mm off centre at 0.3 s).

Criteria and margins (relative, > 0 passes; ``margin_min`` the smallest):

* joint limit: ``min_j (f·L_j − peak_j) / (f·L_j)``, L the Table 1 limited amplitude,
  f ``joint_limit_fraction``;
* rest, lock and capture: ``(T − t) / T`` with t counted from the first contact
  (docking) or the load's beginning (the pulse's start, ``load_start_s``; a wrench
  series' first sample), each under its own name in every mode:
  ``rest_time_s`` the joints' rest time (:func:`dock_sim.response_times.rest_time`:
  every gyro rate below 1 deg/s and the slide below 1 mm/s from then on; criterion
  ``rest_within_s``), ``lock_time_s`` the lock time (all four locks engaged for good,
  :func:`~dock_sim.response_times.capture_time`; criterion ``lock_within_s``; none in a
  passive mode, which has no locks), ``capture_time_s`` the later of the two where the
  mode has locks, the rest time where it has none (at rest with every lock the mode
  has engaged; criterion ``capture_within_s``). Not reached within the run (or no
  contact): fails, and the margin is the bound ``(T − t_run) / T`` with t_run the time
  simulated after the collision;
* base rate: ``(B − max_t |ω_base|) / B`` (ω_base = y1..y3, inertial);
* contact force (docking): ``(F − peak) / F``, peak from the 1 µs re-integration in
  every mode (dock_sim.contact_metrics: a controller mode replays each control period
  with contact at the same resolution), never from the 10 ms means.

A case whose simulation failed (status other than ``ok``) passes no criterion and has
no margin (NaN): an error is never a pass.
"""

from __future__ import annotations

import functools
import math
import time
from typing import Any

import numpy as np

from dock_common import paper_tables as P
from dock_tools.campaign.config import JOINTS, CampaignConfig, direction, draw_case

STIFFNESS = {
    "table6": P.STIFFNESS_TABLE6,
    "min_fitness": P.STIFFNESS_MIN_FITNESS,
    "max_fitness": P.STIFFNESS_MAX_FITNESS,
}
PULSE_DAMPING = {"table3": P.DAMPING_TABLE3, "damping1": P.DAMPING_1, "damping2": P.DAMPING_2}
PEAK_NAMES = ("peak_x4_rad", "peak_x5_rad", "peak_x6_rad", "peak_x10_m")
CRITERIA = (
    ("joint_limit", "joint_limit_fraction"),
    ("capture", "capture_within_s"),
    ("rest", "rest_within_s"),
    ("lock", "lock_within_s"),
    ("base_rate", "peak_base_rate_rad_s"),
    ("contact_force", "peak_contact_force_n"),
)
PROBE_NORMAL = np.array([0.0, 0.0, 1.0])
#: criterion -> the time column it judges
TIME_COLUMNS = {"capture": "capture_time_s", "rest": "rest_time_s", "lock": "lock_time_s"}


def result_columns(scenario: str) -> list[str]:
    """Result columns of the table, after the inputs (fixed per scenario)."""
    cols = ["status"]
    if scenario == "docking":
        cols += [
            "first_contact_s",
            "contact_episodes",
            "contact_duration_s",
            "peak_contact_force_n",
        ]
    cols += [*PEAK_NAMES, *TIME_COLUMNS.values(), "peak_base_rate_rad_s"]
    names = [c for c, _ in CRITERIA if scenario == "docking" or c != "contact_force"]
    cols += [f"margin_{c}" for c in names] + ["margin_min"]
    cols += [f"pass_{c}" for c in names] + ["pass"]
    return cols


def closed_loop_available() -> bool:
    """True when dock_controller's in-process closed loop takes a docking scenario (the
    hook controller modes run through)."""
    try:
        from dock_controller.closed_loop import PlantSettings
    except ImportError:
        return False
    return "docking_scenario" in getattr(PlantSettings, "__dataclass_fields__", {})


def _nan_row(scenario: str, status: str) -> dict[str, Any]:
    row: dict[str, Any] = {c: math.nan for c in result_columns(scenario)}
    row["status"] = status
    for c in row:
        if c.startswith("pass"):
            row[c] = False
    return row


def _joint_vector(base: np.ndarray, inputs: dict[str, Any], stem: str) -> np.ndarray:
    return base * (1.0 + np.array([inputs[f"{stem}_{j}"] for j in JOINTS]))


def springs(config: CampaignConfig, inputs: dict[str, Any]) -> np.ndarray:
    """The nominal springs of a case (before its tolerance): ``hardware.stiffness``, else
    the case's ``stiffness_set``."""
    if config.hardware.stiffness is not None:
        return np.asarray(config.hardware.stiffness, dtype=float)
    return STIFFNESS[inputs["stiffness_set"]]


def _damper_scale(config: CampaignConfig) -> np.ndarray:
    return np.asarray(config.hardware.damper_scale, dtype=float)


def docking_scenario(config: CampaignConfig, inputs: dict[str, Any]):
    """The DockingScenario of a case (see the module docstring for the geometry)."""
    from dock_sim.docking_experiment import DockingScenario

    base = DockingScenario()
    v = inputs["approach_speed_m_s"] * direction(
        config.axis("approach_direction"),
        inputs["approach_off_axis_rad"],
        inputs["approach_azimuth_rad"],
    )
    w = inputs["target_rate_rad_s"] * direction(
        config.axis("target_rate_direction"),
        inputs["target_rate_off_axis_rad"],
        inputs["target_rate_azimuth_rad"],
    )
    rho, psi = inputs["lateral_offset_m"], inputs["lateral_offset_azimuth_rad"]
    centre = (
        np.array([rho * math.cos(psi), rho * math.sin(psi), 0.0]) + base.probe_radius * PROBE_NORMAL
    )
    offset = centre - v * config.settings["approach_time_s"]
    return DockingScenario(
        target_mass=inputs["target_mass_kg"],
        target_inertia=np.full(3, inputs["target_inertia_kg_m2"]),
        target_offset=offset,
        target_velocity=v,
        target_angular_velocity=w,
    )


def _criteria(config: CampaignConfig, row: dict[str, Any], t_after: float) -> None:
    """Margins and pass flags of every criterion into ``row`` (see module docstring)."""
    crit = config.criteria
    margins: dict[str, float] = {}
    passes: dict[str, bool] = {}
    f = crit.get("joint_limit_fraction")
    if f is not None:
        limit = f * _mechanism(config.mechanism).limited_amplitude
        peaks = np.array([row[c] for c in PEAK_NAMES])
        margins["joint_limit"] = float(np.min((limit - peaks) / limit))
        passes["joint_limit"] = margins["joint_limit"] > 0
    for name, key in CRITERIA:
        column = TIME_COLUMNS.get(name)
        T = crit.get(key)
        if column is None or T is None:
            continue
        tc = row[column]
        if tc is None or not math.isfinite(tc):
            margins[name] = float((T - t_after) / T)
            passes[name] = False
        else:
            margins[name] = float((T - tc) / T)
            passes[name] = tc <= T
    B = crit.get("peak_base_rate_rad_s")
    if B is not None:
        margins["base_rate"] = float((B - row["peak_base_rate_rad_s"]) / B)
        passes["base_rate"] = margins["base_rate"] > 0
    F = crit.get("peak_contact_force_n")
    if F is not None and "peak_contact_force_n" in row:
        margins["contact_force"] = float((F - row["peak_contact_force_n"]) / F)
        passes["contact_force"] = margins["contact_force"] > 0
    if row["status"] != "ok":
        # a simulation that failed judged nothing: no margin, and it passes no criterion
        margins = {name: math.nan for name in margins}
        passes = {name: False for name in passes}
    for name, _ in CRITERIA:
        if name != "contact_force" or config.scenario == "docking":
            row[f"margin_{name}"] = margins.get(name, math.nan)
            row[f"pass_{name}"] = passes.get(name, True)
    finite = [m for m in margins.values() if math.isfinite(m)]
    row["margin_min"] = min(finite) if finite and row["status"] == "ok" else math.nan
    row["pass"] = row["status"] == "ok" and all(passes.values())


def _times(row: dict[str, Any], rest: float | None, lock: float | None, locks: bool) -> None:
    """The rest, lock and capture columns of a row (seconds after the collision;
    ``locks``: the mode has a lock sequence, so capture needs the locks too)."""
    row["rest_time_s"] = rest
    row["lock_time_s"] = lock
    if not locks:
        row["capture_time_s"] = rest
    else:
        row["capture_time_s"] = None if rest is None or lock is None else max(rest, lock)


def _options(config: CampaignConfig):
    from dock_sim.simulation import IntegratorOptions

    return IntegratorOptions(rtol=config.settings["rtol"], atol=config.settings["atol"])


@functools.lru_cache(maxsize=4)
def _mechanism(path: str) -> Any:
    """The config's mechanism (read once per worker; "" = the paper's)."""
    from dock_sim.description import PAPER, read_mechanism

    return read_mechanism(path) if path else PAPER


def _run_docking(config: CampaignConfig, inputs: dict[str, Any]) -> dict[str, Any]:
    from dock_sim.docking_experiment import MODES, mode_settings, simulate_docking

    s = config.settings
    mode = inputs["mode"]
    if mode not in MODES:
        return _run_controllers(config, [inputs])[0]
    mech = _mechanism(config.mechanism)
    _, b0, _ = mode_settings(mode, mech)  # the file's MR off-state / range (Table 9's)
    k = _joint_vector(springs(config, inputs), inputs, "spring_tolerance")
    b = _joint_vector(b0 * _damper_scale(config), inputs, "damper_tolerance")
    run = simulate_docking(
        mode,
        s["duration_s"],
        scenario=docking_scenario(config, inputs),
        stiffness=k,
        damping=b,
        options=_options(config),
        sample=s["sample_s"],
        refine_dt=s["refine_dt_s"],
        mechanism=mech,
    )
    summary = run.summary()
    row: dict[str, Any] = {"status": "ok" if run.status == 0 else str(summary["status"])}
    first = summary["first_contact_s"]
    row["first_contact_s"] = math.nan if first is None else float(first)
    row["contact_episodes"] = int(summary["contact_episodes"])
    row["contact_duration_s"] = float(summary["contact_duration_s"])
    row["peak_contact_force_n"] = float(summary["peak_contact_force_n"])
    for name, key in zip(PEAK_NAMES, ("peak_x4", "peak_x5", "peak_x6", "peak_x10"), strict=True):
        row[name] = float(summary[key])
    tc = summary["rest_time_s"]
    # from the run's start in the summary; the criteria count from the first contact
    rest = None if tc is None or first is None else max(float(tc) - float(first), 0.0)
    _times(row, rest, None, locks=False)
    from dock_sim.layout import BASE_OMEGA

    row["peak_base_rate_rad_s"] = float(np.linalg.norm(run.state[:, BASE_OMEGA], axis=1).max())
    t_after = float(run.t[-1]) - (float(first) if first is not None else 0.0)
    _criteria(config, row, t_after)
    return row


def pulse_load(config: CampaignConfig, inputs: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """(force [N] (3,), torque [N·m] (3,), duration [s]) of a pulse case's pulse."""
    force = inputs["pulse_force_n"] * direction(
        config.axis("force_direction"), inputs["force_off_axis_rad"], inputs["force_azimuth_rad"]
    )
    torque = inputs["pulse_torque_nm"] * direction(
        config.axis("torque_direction"), inputs["torque_off_axis_rad"], inputs["torque_azimuth_rad"]
    )
    return force, torque, inputs["pulse_duration_s"]


@functools.lru_cache(maxsize=2)
def _wrench_series(path: str) -> Any:
    """The registry's spec of a wrench_csv file (read once per worker)."""
    from dock_sim.scenarios import ScenarioRequest, make

    return make("wrench_csv", ScenarioRequest(file=path))


def load_spec(config: CampaignConfig, inputs: dict[str, Any]) -> Any:
    """The scenario registry's spec (dock_sim.scenarios.ScenarioSpec) of a load case,
    the one every path runs: ``custom`` for a pulse case (:func:`pulse_load`),
    ``unidirectional`` (``axis``, ``pulse_magnitude``, ``pulse_duration_s``) or
    ``wrench_csv`` (the config's ``file``, every component × ``wrench_scale``, every
    time × ``wrench_time_scale``), each started ``load_start_s`` after t = 0.

    Raises:
        dock_sim.scenarios.ScenarioError (a ValueError): a load the registry refuses.
    """
    from dataclasses import replace

    from dock_sim.loads import LoadSchedule
    from dock_sim.scenarios import ScenarioRequest, make

    start = float(inputs["load_start_s"])
    if config.scenario == "pulse":
        force, torque, duration = pulse_load(config, inputs)
        request = ScenarioRequest(
            force=tuple(float(v) for v in force),
            torque=tuple(float(v) for v in torque),
            duration=float(duration),
            start=start,
        )
        return make("custom", request)
    if config.scenario == "unidirectional":
        request = ScenarioRequest(
            axis=inputs["axis"],
            magnitude=float(inputs["pulse_magnitude"]),
            duration=float(inputs["pulse_duration_s"]),
            start=start,
        )
        return make("unidirectional", request)
    if config.scenario != "wrench_csv":
        raise AssertionError(config.scenario)
    spec = _wrench_series(config.file)
    a, ts, w = float(inputs["wrench_scale"]), float(inputs["wrench_time_scale"]), spec.wrench
    scaled = LoadSchedule(w.t0 * ts, w.t1 * ts, w.w0 * a, w.w1 * a)
    return replace(spec, start=start, duration=spec.duration * ts, wrench=scaled)


def load_origin(spec: Any) -> float:
    """When a load case's load begins [s] (the origin of its rest, lock and capture
    times): the pulse's start, or a wrench series' first sample."""
    load = spec.schedule(0.0)
    return float(load.t0[0]) if load.t0.size else float(spec.start)


def controller_plant(config: CampaignConfig, inputs: dict[str, Any]):
    """The closed loop's plant of a controller-mode case: the case's docking or pulse,
    its sensor noise seed, and the config's hardware with the case's tolerances (springs
    ``k·(1 + δ)``, MR dampers ``hardware.damper_scale·(1 + δ)`` times the paper's, lock
    ratings ``hardware.lock_holding``). In a docking the MR dampers start at Damping 1
    (off-state), in a load case at Table 3, as in ``dock simulate --controller`` (the first
    command replaces them after one sensor period). With ``mechanism:`` the plant is
    that file's (its body, MR dampers and locks), as ``dock simulate --controller
    --mechanism``."""
    from dock_common.paper_tables import STIFFNESS_TABLE6
    from dock_controller import closed_loop

    s = config.settings
    k = _joint_vector(springs(config, inputs), inputs, "spring_tolerance")
    c = _joint_vector(_damper_scale(config), inputs, "damper_tolerance")
    holding = config.hardware.lock_holding
    common: dict[str, Any] = {
        "mechanism": _mechanism(config.mechanism),
        "noise_seed": int(inputs["sensor_noise_seed"]),
        "rtol": s["rtol"],
        "damper_scale": tuple(float(v) for v in c),
        "lock_holding": None if holding is None else tuple(holding),
    }
    if config.scenario != "docking":
        return closed_loop.PlantSettings(
            scenario=load_spec(config, inputs), stiffness=tuple(float(v) for v in k), **common
        )
    return closed_loop.PlantSettings(
        scenario="docking",
        docking_mode="damping1",
        docking_scenario=docking_scenario(config, inputs),
        refine_dt=s["refine_dt_s"],
        stiffness_scale=tuple(float(v) for v in k / STIFFNESS_TABLE6),
        **common,
    )


def controller_values(config: CampaignConfig, mode: str) -> dict[str, Any]:
    """Every controller setting of a controller-mode case: controller_node's defaults,
    the config's ``controller`` settings, and the springs the controller's linearised
    model believes (the nominal ``hardware.stiffness``, Table 6 without one). With
    ``mechanism:`` the controller's linearised model, MR range and the defaults that
    follow the file are that file's. The same for every case of a config and mode:
    built and validated once per worker (:data:`_VALUES`), a copy returned."""
    key = (id(config), mode)
    held = _VALUES.get(key)
    if held is None or held[0] is not config:
        from dock_tools.commands.simulate_loop import controller_settings

        values, _ = controller_settings(mode, [], _mechanism(config.mechanism))
        values.update(config.controller)
        if config.hardware.stiffness is not None:
            values["stiffness"] = [float(v) for v in config.hardware.stiffness]
        if len(_VALUES) >= 16:
            _VALUES.clear()
        held = _VALUES[key] = (config, values)
    return dict(held[1])


#: (id(config), mode) -> (the config, its controller_values): the config is held, so
#: its id is not reused while the entry lives
_VALUES: dict[tuple[int, str], tuple[CampaignConfig, dict[str, Any]]] = {}


def closed_loop_batch(jobs: list[Any]) -> list[tuple[Any, dict[str, Any]]]:
    """Every closed-loop run of a campaign or design (dock_controller.closed_loop Jobs),
    in order: (run, dock evaluate metrics) per job. The one place the campaign and
    ``dock design`` call the closed loop, so that a batched closed loop (many cases in
    one compiled call) replaces this body alone.

    The metrics are dock_sim.evaluation.evaluate_run's (closed_loop.evaluate's, the
    same values) without the base-relative rigid-body rate, which no row reads (it was
    2.4 ms of a pulse case's 37 ms), and with the refined contact metrics
    (``"contact"``) of a docking."""
    from dock_controller import closed_loop
    from dock_sim.evaluation import evaluate_run

    out = []
    for job in jobs:
        result = closed_loop.run(job.mode, job.controller, job.duration, job.plant)
        r = evaluate_run(result.run_data(), job.duration, with_rigid_rate=False)
        contact = result.contact_summary()
        if contact is not None:
            r["contact"] = contact
        out.append((result, r))
    return out


def _run_controllers(config: CampaignConfig, cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Controller-mode cases: dock_controller.closed_loop (the controller core, sensor
    models and MR devices in one process, as ``dock simulate --controller``) through
    :func:`closed_loop_batch`, metrics from dock_sim.evaluation (``dock evaluate``'s),
    the contact ones from the refined contact integration of dock_sim.contact_metrics
    (``refine_dt_s``, as the passive modes). The plant: :func:`controller_plant`."""
    from dock_controller import closed_loop

    s = config.settings
    jobs = [
        closed_loop.Job(
            inputs["mode"],
            controller_values(config, inputs["mode"]),
            s["duration_s"],
            controller_plant(config, inputs),
        )
        for inputs in cases
    ]
    origins = [
        None if config.scenario == "docking" else load_origin(job.plant.scenario) for job in jobs
    ]
    return [
        _controller_row(config, result, r, origin)
        for (result, r), origin in zip(closed_loop_batch(jobs), origins, strict=True)
    ]


def _controller_row(
    config: CampaignConfig, result: Any, r: dict[str, Any], origin: float | None
) -> dict[str, Any]:
    """A controller case's row; ``origin``: a load case's load beginning (load_origin)."""
    row: dict[str, Any] = {"status": "ok" if result.status == "ok" else result.status}
    first = origin
    if config.scenario == "docking":
        contact = r.get("contact") or {}
        first = contact.get("first_contact_s")
        row["first_contact_s"] = math.nan if first is None else float(first)
        row["contact_episodes"] = int(contact.get("contact_episodes", 0))
        row["contact_duration_s"] = float(contact.get("contact_duration_s", math.nan))
        row["peak_contact_force_n"] = float(contact.get("peak_contact_force_n", math.nan))
    # the peaks tracked by the integrator, as the passive modes' rows (r["peaks"] are
    # the 10 ms samples' peaks, dock evaluate's)
    for name, v in zip(PEAK_NAMES, result.peaks, strict=True):
        row[name] = float(v)
    # evaluate's times count from its collision time (the start of the first 10 ms
    # period with a load); the criteria count from the first (refined) contact of a
    # docking, the load's beginning of a load case, as the passive modes
    shift = r["collision_time_s"] - (first if first is not None else r["collision_time_s"])

    def after_contact(x: float | None) -> float | None:
        return None if x is None else max(float(x) + shift, 0.0)

    _times(row, after_contact(r["rest_s"]), after_contact(r["capture_s"]), locks=True)
    row["peak_base_rate_rad_s"] = float(r["base_peak_rate"])
    _criteria(config, row, float(r["simulated_s"]))
    return row


def _run_load(config: CampaignConfig, inputs: dict[str, Any]) -> dict[str, Any]:
    """A passive load case (pulse, unidirectional, wrench_csv): ``dock simulate``'s open
    loop with the registry spec's load; times from the load's beginning."""
    from dock_sim.layout import BASE_OMEGA, JOINT_Y
    from dock_sim.response_times import rest_time
    from dock_sim.simulation import simulate

    if inputs["mode"] not in PULSE_DAMPING:
        return _run_controllers(config, [inputs])[0]
    s = config.settings
    spec = load_spec(config, inputs)
    load, origin = spec.schedule(0.0), load_origin(spec)
    k = _joint_vector(springs(config, inputs), inputs, "spring_tolerance")
    b = _joint_vector(
        PULSE_DAMPING[inputs["mode"]] * _damper_scale(config), inputs, "damper_tolerance"
    )
    traj = simulate(
        k,
        b,
        load,
        s["duration_s"],
        sample=s["sample_s"],
        options=_options(config),
        mechanism=_mechanism(config.mechanism).body,
    )
    row: dict[str, Any] = {"status": "ok" if traj.ok else traj.message}
    for i, name in enumerate(PEAK_NAMES):
        row[name] = float(traj.peaks[i])
    tc = rest_time(traj.t, traj.state[:, JOINT_Y])
    _times(row, None if tc is None else max(float(tc) - origin, 0.0), None, locks=False)
    row["peak_base_rate_rad_s"] = float(np.linalg.norm(traj.state[:, BASE_OMEGA], axis=1).max())
    _criteria(config, row, float(traj.t[-1]) - origin)
    return row


def run_case(config: CampaignConfig, case_id: int) -> dict[str, Any]:
    """Inputs and results of one case (a flat, JSON-ready row, no timing in it).

    A simulation that fails (a ValueError or RuntimeError from the model) gives a row
    with its status text, NaN results and pass = False, so a campaign goes on.
    """
    inputs = draw_case(config, case_id)
    try:
        if config.scenario == "docking":
            results = _run_docking(config, inputs)
        else:
            results = _run_load(config, inputs)
    except (ValueError, RuntimeError, FloatingPointError) as err:
        results = _nan_row(config.scenario, f"error: {err}")
    return {**inputs, **results}


def run_cases(raw: dict[str, Any], case_ids: list[int]) -> list[dict[str, Any]]:
    """Worker entry point: the rows of ``case_ids`` with their wall time (``wall_s``,
    kept out of the table). ``raw`` is the normalised config mapping (small, picklable)."""
    from dock_tools.campaign.config import parse_config

    config = _cached_config(raw, parse_config)
    out = []
    for cid in case_ids:
        t0 = time.perf_counter()
        row = run_case(config, int(cid))
        row["wall_s"] = time.perf_counter() - t0
        out.append(row)
    return out


_CACHE: dict[str, CampaignConfig] = {}


def _cached_config(raw: dict[str, Any], parse) -> CampaignConfig:
    import json

    key = json.dumps(raw, sort_keys=True)
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = parse(raw)
    return _CACHE[key]

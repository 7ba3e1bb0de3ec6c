# dock campaign docs/campaigns/docking-controller.yaml
#
# docking.yaml in the controller modes: every case runs the closed loop offline (the
# controller core of controller_node, the seeded noisy sensors, the MR dampers and the
# locks: dock_controller.closed_loop's fused loop, the `dock simulate --scenario docking
# --controller MODE` path), the contact force from the same 10 us refinement as the
# passive modes. Only the mode (and the controller settings) differ from docking.yaml.
# SI units and radians everywhere; every key is optional except `scenario`.
# A key the scenario does not know is an error (named), checked before any case runs.
scenario: docking
description: >
  Section 6 docking under skyhook on-off or Lyapunov control with swing capture, Table 6
  springs: approach speed, direction,
  first-contact offset, target mass, inertia and spin, spring and damper tolerances
  dispersed.
cases: 1000            # N; every case draws its inputs from SeedSequence(seed, (case id, k))
seed: 2026
duration_s: 10.0       # simulated time of each case (Section 6: 10 s)
sample_s: 0.01         # output samples after the first second (0.1 ms before it)
approach_time_s: 0.3   # the probe reaches its first contact this long after the start
rtol: 1.0e-6           # Dormand-Prince tolerances (dock simulate: 1e-8, 1e-10)
atol: 1.0e-8
refine_dt_s: 1.0e-5    # re-integrate every contact episode with samples this far apart
                       # (dock simulate: 1e-6; 1e-5 gives the peak force within 0.2 %; 0: off)
worst_cases: 10        # how many of the worst cases summary.md lists

# Inputs not named here keep their nominal value (dock_tools/campaign/config.py, INPUTS:
# the default DockingScenario, Table 7, Table 6 springs). A distribution is a number
# (fixed), {uniform: [lo, hi]}, {normal: [mean, std]} (unbounded inputs only),
# {truncnormal: [mean, std, lo, hi]} or {choice: [...], weights: [...]}; a direction
# is {cone_rad: HALF_ANGLE} about its nominal axis (or axis: [x, y, z]).
dispersions:
  mode: {choice: [skyhook_on_off, lyapunov]}  # controller modes (the MR dampers start at Damping 1)
  target_mass_kg: {uniform: [1.0, 4.0]}
  target_inertia_kg_m2: {uniform: [0.025, 0.1]}
  approach_speed_m_s: {uniform: [0.2, 1.5]}        # nominal 0.866 (500 mm/s per axis)
  approach_direction: {cone_rad: 0.26}             # 15 deg about -[1, 1, 1]/sqrt(3)
  target_rate_rad_s: {uniform: [0.0, 1.2]}         # nominal 0.907 (30 deg/s per axis)
  target_rate_direction: {cone_rad: 3.14159}       # any axis
  lateral_offset_m: {uniform: [0.0, 0.14]}         # the plate's radius is 0.15 m
  lateral_offset_azimuth_rad: {uniform: [0.0, 6.283185]}
  spring_tolerance: {truncnormal: [0.0, 0.05, -0.15, 0.15]}   # per joint, relative
  damper_tolerance: {uniform: [-0.2, 0.2]}                    # per joint, relative
  sensor_noise_seed: per_case         # used by controller modes; passive modes read none

# controller_node settings of the controller modes (the rest keep their defaults)
controller:
  lock_strategy: swing

# Success criteria (null switches one off). Margins are relative: (limit - value)/limit.
criteria:
  joint_limit_fraction: 1.0     # no joint past this fraction of its Table 1 limited amplitude
  capture_within_s: 8.0         # captured within T of the first contact: joints at rest (dock_sim.response_times.rest_time) and, in a controller mode, every lock engaged (column capture_time_s)
  rest_within_s: null           # joints at rest alone (column rest_time_s, every mode)
  lock_within_s: null           # every lock engaged for good (column lock_time_s; a passive mode has none and fails it)
  peak_base_rate_rad_s: 0.004   # max |base angular velocity| over the run (0.23 deg/s)
  peak_contact_force_n: 4000.0  # refined peak contact force (1 us re-integration, every mode)

# Envelope plots besides approach_speed_m_s x lateral_offset_m (always drawn):
plots:
  - [target_mass_kg, target_rate_rad_s]

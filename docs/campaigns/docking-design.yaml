# dock design docs/campaigns/docking-design.yaml --out out/designs/docking
#
# The springs and MR damper sizes chosen together for the capture rate over the docking
# envelope of docs/campaigns/docking.yaml (Section 6 docking: approach speed, direction,
# first-contact offset, target mass, inertia and spin, spring and damper tolerances;
# the same settings and criteria). Every campaign key means what it means there
# (docs/campaigns.md); `cases` and `seed` are the design cases every candidate meets;
# `design:` is what dock design chooses (docs/dock-design.md).
scenario: docking
description: >
  Section 6 docking over the docking.yaml envelope; springs and damper sizes chosen
  for the capture rate. Baseline: Table 6 springs, Damping 2 (39.9 % on seed 2026).
cases: 24              # design cases (common random numbers: every candidate meets them)
seed: 2026
duration_s: 10.0
sample_s: 0.01
approach_time_s: 0.3
rtol: 1.0e-6
atol: 1.0e-8
refine_dt_s: 1.0e-5
worst_cases: 10

dispersions:
  mode: damping2                      # the baseline's mode (a design picks its own)
  target_mass_kg: {uniform: [1.0, 4.0]}
  target_inertia_kg_m2: {uniform: [0.025, 0.1]}
  approach_speed_m_s: {uniform: [0.2, 1.5]}
  approach_direction: {cone_rad: 0.26}
  target_rate_rad_s: {uniform: [0.0, 1.2]}
  target_rate_direction: {cone_rad: 3.14159}
  lateral_offset_m: {uniform: [0.0, 0.14]}
  lateral_offset_azimuth_rad: {uniform: [0.0, 6.283185]}
  spring_tolerance: {truncnormal: [0.0, 0.05, -0.15, 0.15]}
  damper_tolerance: {uniform: [-0.2, 0.2]}
  sensor_noise_seed: per_case

criteria:
  joint_limit_fraction: 1.0
  capture_within_s: 8.0
  rest_within_s: null
  lock_within_s: null
  peak_base_rate_rad_s: 0.004
  peak_contact_force_n: 4000.0

design:
  population: 12
  generations: 2
  seed: 1
  variables:                                  # SI; springs inside the paper's PSO box
    stiffness_gyro_x: [0.2865, 5.729]         # N·m/rad (5 to 100 N·mm/deg)
    stiffness_gyro_y: [2.865, 22.918]         # N·m/rad (50 to 400 N·mm/deg)
    stiffness_gyro_z: [0.573, 11.459]         # N·m/rad (10 to 200 N·mm/deg)
    stiffness_slide_z: [200.0, 2000.0]        # N/m (0.2 to 2 N/mm)
    damper_scale_gyro_x: [0.25, 10.0]         # MR damper size against the paper's
    damper_scale_gyro_y: [0.25, 10.0]
    damper_scale_gyro_z: [0.25, 10.0]
    damper_scale_slide_z: [0.25, 10.0]
    mode: {choice: [damping1, damping2]}      # the Table 9 preset the dampers hold
    # controller candidates (a controller case costs 4.4x a passive one's CPU
    # time today, see docs/dock-design.md) add e.g.:
    #   mode: {choice: [damping1, damping2, skyhook_on_off]}
    #   lock_holding_gyro_x: [1.0, 10.0]      # N·m (clutch rating)
    #   lock_strategy: {choice: [rate, swing]}
    #   hold_time: [0.0, 0.5]
  objectives: [success_rate, margin_min, peak_base_rate, cost]
  cost:                                       # hardware cost: the MR dampers' total size
    damper_scale_gyro_x: 1.0
    damper_scale_gyro_y: 1.0
    damper_scale_gyro_z: 1.0
    damper_scale_slide_z: 1.0
  baseline: {mode: damping2}                  # Table 6 springs, Damping 2, the paper's dampers
  holdout: {cases: 1000, seed: 2027}
  verify: 1

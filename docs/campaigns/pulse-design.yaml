# dock design docs/campaigns/pulse-design.yaml --out out/designs/pulse
#
# The springs and MR damper sizes chosen together for the capture rate over the pulse
# envelope of docs/campaigns/pulse.yaml (Section 5 collision, dispersed magnitude,
# direction and duration, spring and damper tolerances). Every campaign key means what
# it means there (docs/campaigns.md); `cases` and `seed` are the design cases every
# candidate meets; `design:` is what dock design chooses (docs/dock-design.md).
scenario: pulse
description: >
  Section 5.1 pulse with dispersed magnitude, direction and duration; springs and
  damper sizes chosen for the capture rate. Baseline: Table 6 springs, Damping 2.
cases: 100              # design cases (common random numbers: every candidate meets them)
seed: 7
duration_s: 10.0
sample_s: 0.01
rtol: 1.0e-8
atol: 1.0e-10
worst_cases: 10

dispersions:
  mode: damping2                              # the baseline's damping set (a design picks its own)
  pulse_force_n: {uniform: [50.0, 200.0]}
  force_direction: {cone_rad: 0.5}
  pulse_torque_nm: {uniform: [50.0, 200.0]}
  torque_direction: {cone_rad: 0.5}
  pulse_duration_s: {uniform: [0.005, 0.02]}
  spring_tolerance: {uniform: [-0.1, 0.1]}
  damper_tolerance: {uniform: [-0.1, 0.1]}

criteria:
  joint_limit_fraction: 1.0
  capture_within_s: 8.0
  peak_base_rate_rad_s: 0.1

design:
  population: 16
  generations: 8
  seed: 1
  variables:                                  # SI; springs inside the paper's PSO box
    stiffness_gyro_x: [0.2865, 5.729]          # N·m/rad (5 to 100 N·mm/deg)
    stiffness_gyro_y: [2.865, 22.918]          # N·m/rad (50 to 400 N·mm/deg)
    stiffness_gyro_z: [0.573, 11.459]          # N·m/rad (10 to 200 N·mm/deg)
    stiffness_slide_z: [200.0, 2000.0]        # N/m (0.2 to 2 N/mm)
    damper_scale_gyro_x: [0.25, 10.0]         # MR damper size against the paper's
    damper_scale_gyro_y: [0.25, 10.0]
    damper_scale_gyro_z: [0.25, 10.0]
    damper_scale_slide_z: [0.25, 10.0]
    mode: {choice: [damping1, damping2]}      # the preset the dampers hold (Table 9)
  objectives: [success_rate, margin_min, peak_base_rate, cost]
  cost:                                       # hardware cost: the MR dampers' total size
    damper_scale_gyro_x: 1.0
    damper_scale_gyro_y: 1.0
    damper_scale_gyro_z: 1.0
    damper_scale_slide_z: 1.0
  baseline: {mode: damping2}                  # Table 6 springs, Damping 2, the paper's dampers
  holdout: {cases: 1000, seed: 70}
  verify: 3

# dock campaign docs/campaigns/pulse-controller.yaml
#
# pulse.yaml in the controller modes: every case runs the closed loop offline
# (dock_controller.closed_loop's fused loop, the `dock simulate --controller MODE` path
# with the case's pulse), the rest and lock times from the dock evaluate metrics.
# Only the mode, the controller settings and the lock criterion differ from pulse.yaml.
scenario: pulse
description: >
  Section 5.1 pulse (nominal F = M = [100, 100, 100] N, N m for 0.01 s) with dispersed
  magnitude and direction under skyhook on-off or Lyapunov control with swing capture,
  Table 6 springs, seeded sensor noise.
cases: 1000
seed: 7
duration_s: 10.0       # Section 5.2 horizon; the Section 5.1 peak search uses 50 s
sample_s: 0.01
rtol: 1.0e-8
atol: 1.0e-10
worst_cases: 10
# mechanism: my_chaser.urdf  # a mechanism file (docs/mechanism.md), relative to this file;
#                            # default: the paper's

dispersions:
  mode: {choice: [skyhook_on_off, lyapunov]}  # controller modes
  sensor_noise_seed: per_case
  pulse_force_n: {uniform: [50.0, 200.0]}     # nominal 173.2 = |[100, 100, 100]|
  force_direction: {cone_rad: 0.5}            # about [1, 1, 1]/sqrt(3)
  pulse_torque_nm: {uniform: [50.0, 200.0]}
  torque_direction: {cone_rad: 0.5}
  pulse_duration_s: {uniform: [0.005, 0.02]}
  spring_tolerance: {uniform: [-0.1, 0.1]}
  damper_tolerance: {uniform: [-0.1, 0.1]}

criteria:
  joint_limit_fraction: 1.0     # Table 1 limited amplitudes
  capture_within_s: 8.0         # at rest and every lock engaged within T of the pulse (capture_time_s)
  rest_within_s: null           # the same rest time alone (column rest_time_s)
  lock_within_s: null           # locks engaged alone (lock_time_s)
  peak_base_rate_rad_s: 0.1     # 5.7 deg/s

controller:
  lock_strategy: swing

plots:
  - [pulse_duration_s, pulse_force_n]

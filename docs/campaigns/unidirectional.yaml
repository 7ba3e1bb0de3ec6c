# dock campaign docs/campaigns/unidirectional.yaml
#
# Monte Carlo campaign of the Section 5.2 unidirectional pulses (Fig. 15): one wrench
# component at a time, the axis drawn per case among the six, with dispersed magnitude,
# duration and start (dock_sim.scenarios' `unidirectional`, the `dock simulate
# --scenario unidirectional` path). SI units and radians; every key: docs/campaigns.md.
scenario: unidirectional
description: >
  Section 5.2 unidirectional pulses (nominal 100 N or N m for 0.01 s) on a drawn axis,
  dispersed magnitude, duration and start; Table 3 or Damping 2 damping, Table 6 springs.
cases: 1000
seed: 7
duration_s: 10.0
sample_s: 0.01
rtol: 1.0e-8
atol: 1.0e-10
worst_cases: 10

dispersions:
  mode: {choice: [table3, damping2]}           # damping sets (Tables 3, 9)
  axis: {choice: [fx, fy, fz, mx, my, mz]}     # one axis alone: `axis: mx`
  pulse_magnitude: {uniform: [50.0, 200.0]}    # N (fx..fz) or N m (mx..mz); signed
  pulse_duration_s: {uniform: [0.005, 0.02]}
  load_start_s: {uniform: [0.0, 0.05]}         # the criteria count from the pulse's start
  spring_tolerance: {uniform: [-0.1, 0.1]}
  damper_tolerance: {uniform: [-0.1, 0.1]}

criteria:
  joint_limit_fraction: 1.0     # Table 1 limited amplitudes
  capture_within_s: 8.0         # joints at rest within T of the pulse's start
  peak_base_rate_rad_s: 0.1

plots:
  - [pulse_magnitude, pulse_duration_s]

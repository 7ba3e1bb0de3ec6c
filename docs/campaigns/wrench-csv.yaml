# dock campaign docs/campaigns/wrench-csv.yaml
#
# Monte Carlo campaign of a measured contact wrench: the series of contact-wrench.csv
# (t, Fx, Fy, Fz, Mx, My, Mz; SI; force at the tip of segment 5, torque on segment 5,
# linear between samples), scaled in amplitude and in time and started later per case
# (dock_sim.scenarios' `wrench_csv`, the `dock simulate --scenario wrench_csv` path).
# Why these dispersions: docs/campaigns.md ("A measured wrench series").
scenario: wrench_csv
file: contact-wrench.csv       # relative to this file; its sha256 is kept with the campaign
description: >
  A 20 ms half-sine contact (150 N peak along z) scaled 0.5 to 2 in amplitude and
  0.5 to 2 in duration, started within 50 ms; Damping 2, Table 6 springs.
cases: 1000
seed: 7
duration_s: 10.0
sample_s: 0.01
rtol: 1.0e-8
atol: 1.0e-10
worst_cases: 10

dispersions:
  mode: damping2
  wrench_scale: {uniform: [0.5, 2.0]}          # every component × this (sensor calibration, approach speed)
  wrench_time_scale: {uniform: [0.5, 2.0]}     # every time × this (a stiffer or softer contact)
  load_start_s: {uniform: [0.0, 0.05]}         # the criteria count from the series' first sample
  spring_tolerance: {uniform: [-0.1, 0.1]}
  damper_tolerance: {uniform: [-0.1, 0.1]}

criteria:
  joint_limit_fraction: 1.0
  capture_within_s: 8.0
  peak_base_rate_rad_s: 0.1

plots:
  - [wrench_scale, wrench_time_scale]

# Section VI baseline: six homogeneous vehicles (leader + 5), no delay, the leader's engine torque
# pulses three times between 15 and 30 N m. The paper does not give the pulse timing: we use
# 10-20 s, 35-45 s and 60-70 s with 2 s raised-cosine edges over a 100 s run (docs/experiments.md).
name: paper_baseline
description: Homogeneous string, no delay, leader torque pulses (paper Fig. baseline).
seed: 0
duration_s: 100.0
control_period_s: 0.01
theta_s: 0.0
history: frozen
integration_substeps: 1
vehicles:
  count: 6
  gamma: 0.011
  drag: 0.463
  initial_gap_m: 2.0
  initial_speed_mps: 10.0
limits:
  u_min_mps2: -1000.0
  u_max_mps2: 1000.0
  allow_reverse: false
follower:
  beta: 100.0
  sigma: 1.0
  potential_c: 100.0
  v_max_mps: 60.0
  feedforward: true
  heterogeneity_compensation: true
  delay_compensation: true
  printed_potential_sign: false
  allow_beta_below_alpha: false
leader:
  profile: pulses
  gear_ratio: 1.8
  wheel_radius_m: 0.5
  low_nm: 15.0
  high_nm: 30.0
  pulses_s: [[10.0, 20.0], [35.0, 45.0], [60.0, 70.0]]
  ramp_s: 2.0
sensors:
  gap_std_m: 0.0
  rel_speed_std_mps: 0.0
  speed_std_mps: 0.0

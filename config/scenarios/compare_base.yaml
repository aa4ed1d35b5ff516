# Base of the controller comparison (platoon compare, docs/comparison.md): the paper's homogeneous
# vehicles (gamma 0.011, drag 0.463), leader + 5, every follower started at its own law's desired gap
# (initial_gap_m: equilibrium) and the leader at its 15 N m steady speed
# sqrt((3.6*15 - 0.011*9.81)/0.463) = 10.7888 m/s, so each manoeuvre starts from equilibrium.
# history: moving (past commands hold the initial speeds), so the delayed CACC links start steady.
extends: paper_baseline
name: compare_base
description: Controller comparison on the paper's vehicles, equilibrium start, the paper's torque pulses.
duration_s: 60.0
history: moving
vehicles:
  initial_gap_m: equilibrium
  initial_speed_mps: 10.7888
controller:
  law: paper
  acc: {headway_s: 1.2, lambda_per_s: 0.1, standstill_m: 2.0}
  ploeg: {headway_s: 0.5, kp: 0.2, kd: 0.7, standstill_m: 2.0}
  path: {c1: 0.5, xi: 1.0, omega_n: 0.2, spacing_m: 5.0}
plant:
  actuation_lag_s: 0.0
# Leader inputs for --leader, calibrated for these vehicles (u_0 = 3.6 * w).
manoeuvres:
  pulses:  # the paper's three torque pulses (paper_baseline)
    profile: pulses
    low_nm: 15.0
    high_nm: 30.0
    pulses_s: [[10.0, 20.0], [35.0, 45.0], [60.0, 70.0]]
    ramp_s: 2.0
  sinusoid:  # as Plexe's sinusoidal scenario, 0.2 Hz: the speed swings about 9.7-11.8 m/s
    profile: sinusoid
    torque_nm: 15.0
    amplitude_nm: 3.0
    frequency_hz: 0.2
  brake:  # emergency brake at 20 s: engine torque to -2 N m (-7.2 m/s^2 on top of the resistance)
    profile: brake
    torque_nm: 15.0
    brake_at_s: 20.0
    brake_torque_nm: -2.0
    ramp_s: 0.5

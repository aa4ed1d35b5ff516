# The comparison on car-like vehicles: air drag 3e-4 1/m (0.5*rho*Cd*A/m for a 1500 kg car with
# Cd*A = 0.75 m^2), rolling resistance 0.01. On the paper's vehicles the drag's own velocity feedback
# (df/dv = -2*drag*v = -10 1/s at 10.8 m/s) swamps an actuation lag; here it is negligible, so the
# classic linear string-stability theory (Rajamani ch. 5-7, Ploeg 2011) applies (docs/comparison.md).
# Torque holding 10 m/s: (0.01*9.81 + 3e-4*100)/3.6 = 0.0356 N m.
extends: compare_base
name: compare_car
description: Controller comparison on car-like vehicles (low drag), equilibrium start at 10 m/s.
vehicles:
  gamma: 0.01
  drag: 0.0003
  initial_speed_mps: 10.0
leader:
  low_nm: 0.0356
  high_nm: 0.2356
manoeuvres:
  pulses:  # the paper's timing, +0.72 m/s^2 during each pulse
    profile: pulses
    low_nm: 0.0356
    high_nm: 0.2356
    pulses_s: [[10.0, 20.0], [35.0, 45.0], [60.0, 70.0]]
    ramp_s: 2.0
  sinusoid:  # 0.2 Hz, +-1.26 m/s^2: the speed swings between 10 and 12 m/s
    profile: sinusoid
    torque_nm: 0.0356
    amplitude_nm: 0.35
    frequency_hz: 0.2
  brake:  # emergency brake at 20 s, -7.2 m/s^2
    profile: brake
    torque_nm: 0.0356
    brake_at_s: 20.0
    brake_torque_nm: -2.0
    ramp_s: 0.5

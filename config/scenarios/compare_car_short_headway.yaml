# ACC with a short time headway and Plexe's engine lag: h = 0.3 s < 2*tau = 1 s, the bound below
# which Rajamani (Vehicle Dynamics and Control, sec. 5.5) shows a constant-time-gap ACC is not string
# stable. The other laws run on the same lagged vehicles.
extends: compare_car
name: compare_car_short_headway
description: Car-like vehicles with a 0.5 s actuation lag; ACC time headway 0.3 s.
controller:
  acc: {headway_s: 0.3}
plant:
  actuation_lag_s: 0.5

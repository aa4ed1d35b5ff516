# The same link delay without compensation: u_{k-1}(t - theta) with the instantaneous measurements.
extends: paper_delay
name: paper_delay_naive
description: Heterogeneous vehicles, theta = 0.2 s, delayed feed-forward with instantaneous measurements.
follower:
  delay_compensation: false

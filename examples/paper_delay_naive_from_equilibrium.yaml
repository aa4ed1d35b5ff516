# paper_delay_naive started at equilibrium (docs/experiments.md): every regulated gap at the
# potential's minimum and the history before t = 0 moving at the initial speeds, so that what grows
# along the string is the leader pulses' error, not the 2 m start (which saturates vehicle 5).
# A scenario of your own, outside config/scenarios: `extends` finds paper_delay_naive among the
# package's scenarios.
extends: paper_delay_naive
name: paper_delay_naive_from_equilibrium
description: The naive delay scheme from equilibrium, leader pulsing; errors grow along the string.
history: moving
vehicles:
  initial_gap_m: equilibrium

# Exit at run time (the paper's footnote on merging and exit): paper_delay from equilibrium, and
# vehicle 3 leaves the lane at 20 s. Only vehicle 4 reconfigures: it now measures the gap to
# vehicle 2 and follows vehicle 2's model and control; the string closes the gap (docs/experiments.md).
extends: paper_delay
name: paper_leave
description: paper_delay from equilibrium; vehicle 3 leaves the lane at 20 s and vehicle 4 follows vehicle 2.
duration_s: 60.0
leader:
  pulses_s: [[5.0, 10.0]]   # one pulse, so the string cruises when the event comes
vehicles:
  initial_gap_m: equilibrium
events:
  - {at_s: 20.0, leave: 3}

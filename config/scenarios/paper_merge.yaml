# Merge at run time (the paper's footnote on merging and exit): paper_delay from equilibrium with a
# 7th vehicle outside the lane; at 20 s it enters the middle of the gap behind vehicle 2 at vehicle
# 3's speed. Only vehicles 6 (which now follows 2) and 3 (which now follows 6) reconfigure; the
# string opens the gaps to the equilibrium again (docs/experiments.md).
extends: paper_delay
name: paper_merge
description: paper_delay from equilibrium; vehicle 6, outside the lane, merges behind vehicle 2 at 20 s.
duration_s: 60.0
leader:
  pulses_s: [[5.0, 10.0]]   # one pulse, so the string cruises when the event comes
vehicles:
  count: 7
  gamma: [0.003, 0.007, 0.011, 0.015, 0.019, 0.023, 0.013]
  drag: [0.3, 0.4, 0.45, 0.5, 0.6, 0.7, 0.42]
  initial_gap_m: equilibrium
  outside: [6]
events:
  - {at_s: 20.0, merge: 6, behind: 2}

# paper_baseline with 50 vehicles (leader + 49) and theta = 0.2 s on every link: the string README
# runs with `platoon run examples/paper_baseline_50.yaml --per-node` (one process per node, 100
# processes, so a discovery server of the run's own). 20 s of scenario.
extends: paper_baseline
name: paper_baseline_50
description: paper_baseline with 50 vehicles and theta 0.2 s (a large graph).
theta_s: 0.2
duration_s: 20.0
vehicles:
  count: 50

# Heterogeneous string of Section VI, compensated with -f_k(v_k) + f_{k-1}(v_k) (Fig. heterog, bottom).
extends: paper_baseline
name: paper_heterogeneous
description: Heterogeneous vehicles with the heterogeneity compensation term, no delay.
vehicles:
  gamma: [0.003, 0.007, 0.011, 0.015, 0.019, 0.023]
  drag: [0.3, 0.4, 0.45, 0.5, 0.6, 0.7]

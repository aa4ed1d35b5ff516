# Heterogeneous string without the compensation term: velocity agreement is lost (Fig. heterog, top).
extends: paper_heterogeneous
name: paper_heterogeneous_uncompensated
description: Heterogeneous vehicles without the heterogeneity compensation term, no delay.
follower:
  heterogeneity_compensation: false

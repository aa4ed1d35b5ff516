# Proposition 4: without the predecessor's control u_{k-1} velocity agreement is lost (Fig. nouprev).
extends: paper_baseline
name: paper_no_feedforward
description: Baseline without the predecessor's control in the law (Proposition 4).
follower:
  feedforward: false

# paper_delay with every link down for 1 s (30 s to 31 s of run time): every control sent in the
# window is lost. The followers hold, then drive autonomously, and return to the cooperative law
# when controls flow again.
extends: paper_delay
name: paper_delay_outage
description: paper_delay with a 1 s outage of every link at t = 30 s.
links:
  outages_s: [[30.0, 31.0]]

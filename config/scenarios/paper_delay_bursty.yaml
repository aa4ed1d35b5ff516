# paper_delay through bad radio links: delays jittering over [0, theta] and 20 % bursty loss with a
# mean burst of 5 messages (Gilbert-Elliott: p_bg = 1/5, p_gb = 0.05). Followers that miss
# u_{k-1}(t - theta) hold the last one for up to hold_limit_s, then drive autonomously with a
# larger gap (platoon_ros/core/follower.py). The offline simulator emulates the links as the
# lockstep relays do, so `platoon sim` and `platoon run` agree bit for bit.
extends: paper_delay
name: paper_delay_bursty
description: paper_delay with delays jittering up to theta and 20 % bursty loss (mean burst 5).
links:
  delay_model: uniform
  delay_s: 0.2
  jitter_s: 0.2
  ge_p_good_to_bad: 0.05
  ge_p_bad_to_good: 0.2

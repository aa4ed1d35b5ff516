# theta = 0.2 s on every link, heterogeneous vehicles, the delay compensation of Section V
# (Fig. delay). History before t = 0: every state frozen at its t = 0 value (Proposition 5), and
# u_{k-1}(t - theta) = 0 for t < theta as in eq. (ours-del).
extends: paper_heterogeneous
name: paper_delay
description: Heterogeneous vehicles, theta = 0.2 s, delay compensation of Section V.
theta_s: 0.2
history: frozen

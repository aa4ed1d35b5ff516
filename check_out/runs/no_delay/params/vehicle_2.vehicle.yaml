/**:
  ros__parameters:
    allow_beta_below_alpha: true
    beta: 100.0
    control_period_s: 0.01
    controller: paper
    delay_compensation: true
    drag: 0.463
    fallback_margin_m: 5.0
    feedforward: true
    gamma: 0.011
    heterogeneity_compensation: true
    history: moving
    hold_limit_s: 0.1
    index: 2
    mode: lockstep
    potential_c: 100.0
    printed_potential_sign: false
    run_id: 6c5e7226e0db
    sigma: 1.0
    theta_s: 0.0
    v_max_mps: 60.0

# Parameters of a vehicle node, one file for every namespace:
#   ros2 run platoon_ros vehicle --ros-args -r __ns:=/vehicle_3 -p index:=3 --params-file vehicle.yaml
# The values are paper_delay's follower settings (config/scenarios/paper_delay.yaml); the launcher
# writes such a file per node from the scenario. docs/interfaces.md lists every parameter.
/**:
  ros__parameters:
    mode: lockstep
    control_period_s: 0.01
    theta_s: 0.2
    gamma: 0.011
    drag: 0.45
    beta: 100.0
    sigma: 1.0
    potential_c: 100.0
    v_max_mps: 60.0
    feedforward: true
    heterogeneity_compensation: true
    delay_compensation: true
    printed_potential_sign: false
    allow_beta_below_alpha: false
    history: frozen
    realtime_wait_s: 0.005
    diagnostics_period_s: 1.0

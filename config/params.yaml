# Parameters of `speed-advisor node` (a standard ROS 2 parameters file).
# Every key is optional; the values below are the defaults. See launch_notes.md.
speed_advisor:
  ros__parameters:
    vehicle: type1               # preset (type1, type2) or a YAML file
    map: type2                   # type1..type5, constant, constant:<eta>, loss-leaf, or a file
    use_sim_time: false          # true: time from rosgraph_msgs/Clock on /clock
    dt_s: 0.5                    # planning step, s
    replan_period_s: 0.5         # re-plan at most this often, s (= dt_s: grid-aligned warm starts)
    stale_after_s: 1.0           # no VehicleState for this long -> STALE
    penalty: 0.0                 # transient penalty fraction (paper section 4)
    default_speed_limit_mps: 20.0
    warm_max_iterations: 20
    time_budget_ms: 0.0          # 0: no wall-time budget per plan (launch_notes.md: why)
    warm_time_budget_ms: 50.0    # wall-time budget of a warm re-plan; 0: none
    first_plan_budget_ms: 50.0   # wall-time budget of a new stop's first plan, the whole plan at the next state; 0: none
    dead_band_mps: 0.3           # the advised speed moves only by more than this
    hold_speed_tol_mps: 0.2      # re-plans keep the solved plan while the speed is within this of it (0: always solve)
    hold_distance_tol_m: 2.0     # ... and the distance to go within this
    max_hold_s: 5.0              # ... for at most this long, s
    qp_solver: reduced           # QP solver of the SQP: reduced, or clarabel (launch_notes.md)
    diagnostics_period_s: 1.0
    frame_id: base_link
    vehicle_state_type: speed_advisor_msgs/VehicleState   # or nav_msgs/Odometry
    topics:
      stop_target: stop_target
      vehicle_state: vehicle_state
      speed_profile: speed_profile
      energy_prediction: energy_prediction
      advised_speed: advised_speed

# Gait preset "fast" of the paper (docs/design.md section 4): S = 0.12 m, T = 0.6 s,
# 0.2 m/s, 20 % double support, 20 steps including setting off. Parameters of
# planner_node (cipm_planner.planner_node); every parameter not listed keeps its documented
# default (gait/parameters.py); robot facts (mass, foot, reach) come from the URDF (robot.yaml).
# The model heights follow the fairness rule of gait/parameters.py and are not repeated here.
planner_node:
  ros__parameters:
    use_sim_time: true
    model: cipm                # lipm, cipm or ipm (launch argument / runner --model)
    steps_ahead: 2             # step periods planned beyond the clock
    start_delay: 0.5           # [s] first clock reading -> walk start
    gait:
      step_length: 0.12        # [m] S
      step_period: 0.6         # [s] T
      double_support_ratio: 0.2
      num_steps: 20            # foot placements, including setting off and closing
      swing_height: 0.025      # [m]
      dt: 0.002                # [s] = the physics step
    # closed loop (docs/design.md section 13): off for the paper's experiment (open loop);
    # cipm_walk --feedback / the launch argument feedback:=true turn it on
    feedback:
      enabled: false
      state_source: estimator  # estimator (/joint_states + /imu/data) or ground_truth (/odom)
      replan_delay: 0.012      # [s] >= the bridge's feedback_max_lag

# ik_node (cipm_planner.ik_node): /gait/reference chunks -> /joint_commands for 12 joints.
# The kinematics (link lengths, limits) come from the URDF; see robot.yaml.
ik_node:
  ros__parameters:
    use_sim_time: true
    com_tolerance: 1.0e-9      # [m] whole-body COM placement error accepted
    max_iterations: 30         # COM placement iterations before a chunk is rejected
    past_tolerance: 0.0        # [s] how far in the past a chunk may start
    check_velocity_limits: true
    trunk_pitch: 0.0           # [rad] waist pitch command
    trunk_roll: 0.0            # [rad] waist roll command
    multibody_zmp_tracking: false  # correct the COM so the multibody ZMP follows the plan

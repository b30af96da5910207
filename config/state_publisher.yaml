# state_publisher_node (cipm_sim_bridge.state_publisher_node): /tf and /tf_static from
# /joint_states and /odom, as robot_state_publisher does, through the library's kinematics.
# Started by the launch file (publish_tf:=true, the default) and by cipm_walk --tf.
state_publisher_node:
  ros__parameters:
    use_sim_time: true         # stamps are the messages' (sim time); the clock is /clock
    publish_frequency: 20.0    # [Hz] of sim time, on the /joint_states and /odom stamps

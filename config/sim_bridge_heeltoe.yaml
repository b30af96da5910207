# Heel-strike and toe-off in the simulator, on top of sim_bridge.yaml (loaded with
# planner_heeltoe.yaml: ros2 launch cipm_bringup walk.launch.py feet:=heeltoe, or
# cipm_walk --feet heeltoe). The value is cipm_sim_bridge.backend.HEEL_TOE_FOOT_SPINNING_FRICTION
# (a test keeps them equal); docs/design.md section 12 says why. The flat-foot runs keep 0.
# Everything else, the pelvis IMU's imu.* noise (zero: perfect) included, is sim_bridge.yaml's.
sim_bridge_node:
  ros__parameters:
    foot_spinning_friction: 0.01  # [m] torsional friction of the feet's ground contacts

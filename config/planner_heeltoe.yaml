# Heel-strike and toe-off on top of a speed preset (planner_slow.yaml / planner_fast.yaml):
#   ros2 launch cipm_bringup walk.launch.py feet:=heeltoe     or     cipm_walk --feet heeltoe
# The same for every model (the fairness rule); zero angles are the paper's flat feet.
# The values are cipm_core.gait.foot_motion.HEEL_TOE (a test keeps them equal).
planner_node:
  ros__parameters:
    foot_rotation:
      toe_off_angle: 0.13962634015954636      # [rad] 8 deg about the toe edge, heel up
      heel_strike_angle: 0.20943951023931956   # [rad] 12 deg about the heel edge, toe up
      toe_off_before: 0.05                    # [s] on the ground, before lift-off
      toe_off_after: 0.2                      # [s] in the air, back to flat
      heel_strike_before: 0.2                 # [s] in the air, toe up before touchdown
      heel_strike_after: 0.06                 # [s] on the ground, flat after touchdown
      min_support_margin: 0.005               # [m] planned ZMP inside the edge supports

# Velocity mode on top of a speed preset (planner_slow.yaml / planner_fast.yaml): the planner
# stands until /cmd_vel asks to walk, walks, closes the walk with the feet side by side when
# linear.x and linear.y are 0, stands, and sets off again on the next command (a walking
# engine's behaviour; the fixed walk of gait.num_steps is the experiment's, walk_mode: steps).
#   ros2 launch cipm_bringup walk.launch.py walk_mode:=velocity   or   cipm_walk --velocity
# A stop lands within steps_ahead + 1 steps of the command (the steps already planned walk
# on): one step ahead makes that "within two".
planner_node:
  ros__parameters:
    walk_mode: velocity
    steps_ahead: 1             # step periods planned beyond the clock

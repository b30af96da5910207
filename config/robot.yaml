# The robot, for every node: its URDF (cipm_core/robot/urdf/cipm_biped.urdf, installed with
# cipm_core) is the one source of its dimensions, masses and limits. The nodes read what they
# need from it: planner_node the point mass (total mass), the leg reach (thigh + shank), the
# foot separation (hip width) and the sole size; energy_monitor_node the total mass for the
# cost of transport; ik_node and state_publisher_node the kinematics (the TF tree);
# sim_bridge_node loads it (its urdf_path is in sim_bridge.yaml). No number of the robot is repeated here. Passed before each node's own file.
#
# No "/**" wildcard sections in these files: rcl merges every "/**" entry (the command line's
# -p values and launch_ros's parameter dicts are "/**" entries too) into the position of the
# first one, and node-specific sections read after it then override them. A wildcard here
# would silently beat `-p model:=lipm` or a launch argument.
energy_monitor_node:
  ros__parameters:
    urdf_path: ""              # empty: the installed cipm_biped.urdf
planner_node:
  ros__parameters:
    urdf_path: ""              # empty: the installed cipm_biped.urdf
ik_node:
  ros__parameters:
    urdf_path: ""              # empty: the installed cipm_biped.urdf
state_publisher_node:
  ros__parameters:
    urdf_path: ""              # empty: the installed cipm_biped.urdf

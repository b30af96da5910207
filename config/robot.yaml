# Robot facts the nodes need besides the URDF (cipm_planner/robot/urdf/cipm_biped.urdf, the
# source of dimensions, masses and limits). Passed before each node's own file.
#
# No "/**" wildcard sections in these files: rcl merges every "/**" entry (the command line's
# -p values and launch_ros's parameter dicts are "/**" entries too) into the position of the
# first one, and node-specific sections read after it then override them. A wildcard here
# would silently beat `-p model:=lipm` or a launch argument.
energy_monitor_node:
  ros__parameters:
    robot_mass: 3.4            # [kg] URDF total mass, for the cost of transport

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
planner_node:
  ros__parameters:
    gait:
      mass: 3.4                # [kg] URDF total mass (the pendulum's point mass)
      max_leg_length: 0.24     # [m] thigh + shank (URDF), reach limit of |COM - foothold|
      foot_separation: 0.06    # [m] hip width (paper, Table I)
      foot_length: 0.09        # [m] URDF sole box
      foot_width: 0.05         # [m] URDF sole box
ik_node:
  ros__parameters:
    urdf_path: ""              # empty: the installed cipm_biped.urdf

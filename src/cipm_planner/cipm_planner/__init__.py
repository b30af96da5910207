"""cipm_planner: the planner and IK nodes (thin ROS wrappers of :mod:`cipm_core`)."""

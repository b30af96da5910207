"""Topic, service and frame names and the joint order shared by every cipm node.

``JOINT_NAMES`` is re-exported from :mod:`cipm_core.robot.description`. This module is
pure (no rclpy import): library code and tests may use it freely. The names
follow ``docs/contract.md``; change them only together with every user.
"""

from __future__ import annotations

from typing import Final

from cipm_core.robot.description import JOINT_NAMES

# Joint order of every joint array and every JointState / JointTrajectory on the wire
# (URDF joint names); the robot description owns it.
NUM_JOINTS: Final[int] = len(JOINT_NAMES)

# "Joint" names of the /gait/reference MultiDOFJointTrajectory, in this order.
REFERENCE_POINT_NAMES: Final[tuple[str, ...]] = ("com", "left_foot", "right_foot", "zmp")

# Frame ids (REP-105 / REP-120).
ODOM_FRAME: Final[str] = "odom"
BASE_FRAME: Final[str] = "base_link"
TORSO_FRAME: Final[str] = "torso"
LEFT_SOLE_FRAME: Final[str] = "l_sole"
RIGHT_SOLE_FRAME: Final[str] = "r_sole"

# Topics (absolute names, standard message types only).
CLOCK_TOPIC: Final[str] = "/clock"
ROBOT_DESCRIPTION_TOPIC: Final[str] = "/robot_description"
JOINT_STATES_TOPIC: Final[str] = "/joint_states"
ODOM_TOPIC: Final[str] = "/odom"
COM_MEASURED_TOPIC: Final[str] = "/com/measured"
ZMP_MEASURED_TOPIC: Final[str] = "/zmp/measured"
IMU_TOPIC: Final[str] = "/imu/data"  # the pelvis IMU, frame base_link (REP-145)
GAIT_REFERENCE_TOPIC: Final[str] = "/gait/reference"
COM_REFERENCE_TOPIC: Final[str] = "/gait/com_reference"
ZMP_REFERENCE_TOPIC: Final[str] = "/gait/zmp_reference"
SUPPORT_PHASE_TOPIC: Final[str] = "/gait/support_phase"
FOOTSTEPS_TOPIC: Final[str] = "/gait/footsteps"
FOOTSTEP_PLAN_TOPIC: Final[str] = "/gait/footstep_plan"
CMD_VEL_TOPIC: Final[str] = "/cmd_vel"
JOINT_COMMANDS_TOPIC: Final[str] = "/joint_commands"
ENERGY_TOTALS_TOPIC: Final[str] = "/energy/totals"
TF_TOPIC: Final[str] = "/tf"  # state_publisher_node (opt-in): OPTIONAL_TOPIC_TYPES
TF_STATIC_TOPIC: Final[str] = "/tf_static"
# The IK node's answer to a /gait/reference chunk it cannot follow (the planner replans).
REFERENCE_REJECTIONS_TOPIC: Final[str] = "/gait/reference_rejections"
# The planner with feedback on: the last state sample it has acted on (the bridge's lockstep
# waits for it, so the simulator cannot run ahead of the closed loop).
FEEDBACK_STAMP_TOPIC: Final[str] = "/gait/feedback_stamp"
# The planner: its walk's last chunk is planned (stamp = its last sample); nothing else ends a
# walk (a velocity-mode walk stands between commands and never publishes it).
WALK_END_TOPIC: Final[str] = "/gait/walk_end"

# Services.
ENERGY_RESET_SERVICE: Final[str] = "/energy/reset"
DIAGNOSTICS_TOPIC: Final[str] = "/diagnostics"  # diagnostic_msgs/DiagnosticArray (REP-107)

# Topic -> fully qualified ROS type name, as node.get_topic_names_and_types() reports it.
TOPIC_TYPES: Final[dict[str, str]] = {
    CLOCK_TOPIC: "rosgraph_msgs/msg/Clock",
    ROBOT_DESCRIPTION_TOPIC: "std_msgs/msg/String",
    JOINT_STATES_TOPIC: "sensor_msgs/msg/JointState",
    ODOM_TOPIC: "nav_msgs/msg/Odometry",
    COM_MEASURED_TOPIC: "geometry_msgs/msg/PointStamped",
    ZMP_MEASURED_TOPIC: "geometry_msgs/msg/PointStamped",
    IMU_TOPIC: "sensor_msgs/msg/Imu",
    GAIT_REFERENCE_TOPIC: "trajectory_msgs/msg/MultiDOFJointTrajectory",
    COM_REFERENCE_TOPIC: "geometry_msgs/msg/PointStamped",
    ZMP_REFERENCE_TOPIC: "geometry_msgs/msg/PointStamped",
    SUPPORT_PHASE_TOPIC: "std_msgs/msg/UInt8",
    FOOTSTEPS_TOPIC: "visualization_msgs/msg/MarkerArray",
    FOOTSTEP_PLAN_TOPIC: "nav_msgs/msg/Path",
    CMD_VEL_TOPIC: "geometry_msgs/msg/Twist",
    JOINT_COMMANDS_TOPIC: "trajectory_msgs/msg/JointTrajectory",
    ENERGY_TOTALS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    REFERENCE_REJECTIONS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
    WALK_END_TOPIC: "std_msgs/msg/Header",
    DIAGNOSTICS_TOPIC: "diagnostic_msgs/msg/DiagnosticArray",
}

# Topics of the nodes a walk starts only when asked (state_publisher_node: the launch file's
# publish_tf, cipm_walk --tf), so a walk without them is complete; same form as TOPIC_TYPES.
OPTIONAL_TOPIC_TYPES: Final[dict[str, str]] = {
    TF_TOPIC: "tf2_msgs/msg/TFMessage",
    TF_STATIC_TOPIC: "tf2_msgs/msg/TFMessage",
    FEEDBACK_STAMP_TOPIC: "std_msgs/msg/Header",  # planner with feedback.enabled only
}

# Service -> fully qualified ROS type name.
SERVICE_TYPES: Final[dict[str, str]] = {
    ENERGY_RESET_SERVICE: "std_srvs/srv/Trigger",
}

# Node names (the keys of the config/*.yaml files).
PLANNER_NODE: Final[str] = "planner_node"
IK_NODE: Final[str] = "ik_node"
SIM_BRIDGE_NODE: Final[str] = "sim_bridge_node"
ENERGY_MONITOR_NODE: Final[str] = "energy_monitor_node"
STATE_PUBLISHER_NODE: Final[str] = "state_publisher_node"


# The parameter files of each node, in command-line order (``{speed}``: the gait preset,
# ``slow`` or ``fast``), as the launch file and cipm_walk pass them.
CONFIG_FILES: Final[dict[str, tuple[str, ...]]] = {
    SIM_BRIDGE_NODE: ("robot.yaml", "sim_bridge.yaml"),
    PLANNER_NODE: ("robot.yaml", "planner_{speed}.yaml"),
    IK_NODE: ("robot.yaml", "ik.yaml"),
    ENERGY_MONITOR_NODE: ("robot.yaml", "energy_monitor.yaml"),
    STATE_PUBLISHER_NODE: ("robot.yaml", "state_publisher.yaml"),
}

# The options of a walk (launch arguments, cipm_walk, cipm_experiment), the default first.
SPEEDS: Final[tuple[str, ...]] = ("slow", "fast")  # the gait presets, planner_{speed}.yaml
FEET: Final[tuple[str, ...]] = ("flat", "heeltoe")  # flat (the paper's), heel-strike + toe-off
WALK_MODES: Final[tuple[str, ...]] = ("steps", "velocity")  # the fixed walk, /cmd_vel driven


def config_files(
    node: str, speed: str = "", feet: str = FEET[0], walk_mode: str = WALK_MODES[0]
) -> tuple[str, ...]:
    """The parameter files of a node for a walk, in command-line order (later ones override).

    :data:`CONFIG_FILES` with the speed preset filled in, then the overlays: feet other than
    flat add ``planner_<feet>.yaml`` to the planner (the foot rotation) and
    ``sim_bridge_<feet>.yaml`` to the simulator (the feet's contact for that gait); a walk mode
    other than steps adds ``planner_<walk_mode>.yaml`` to the planner.

    Args:
        node: One of the five node names.
        speed: A :data:`SPEEDS` preset (used by the planner's files only).
        feet: One of :data:`FEET`.
        walk_mode: One of :data:`WALK_MODES`.
    """
    files = [name.format(speed=speed) for name in CONFIG_FILES[node]]
    if node == PLANNER_NODE and feet != FEET[0]:
        files.append(f"planner_{feet}.yaml")
    if node == PLANNER_NODE and walk_mode != WALK_MODES[0]:
        files.append(f"planner_{walk_mode}.yaml")
    if node == SIM_BRIDGE_NODE and feet != FEET[0]:
        files.append(f"sim_bridge_{feet}.yaml")
    return tuple(files)

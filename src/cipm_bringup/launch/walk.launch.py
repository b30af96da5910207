"""Walk the simulated biped: planner, IK, PyBullet bridge and energy monitor (ROS 2 Jazzy).

Usage::

    ros2 launch cipm_bringup walk.launch.py model:=cipm speed:=slow
    ros2 launch cipm_bringup walk.launch.py model:=lipm speed:=fast gui:=true
    ros2 launch cipm_bringup walk.launch.py use_robot_state_publisher:=true

Every node runs on sim time (sim_bridge_node publishes /clock and takes its own use_sim_time
from sim_bridge.yaml). Parameters come from the YAML
files installed in share/cipm_bringup/config: robot.yaml (robot facts, one section per
node), then the node's own file (planner_<speed>.yaml, ik.yaml, sim_bridge.yaml,
energy_monitor.yaml), then the launch arguments. Without ros2 launch, ``cipm_walk``
(cipm_tools.runner) starts the same executables with the same files.
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from cipm_core.gait.registry import MODEL_NAMES
from cipm_msgs_py import names
from cipm_msgs_py.time_step import TIME_STEP_PARAMETERS, check_time_steps, resolved_time_step

SPEEDS = ("slow", "fast")


def _check_time_steps(context: LaunchContext) -> list[Node]:
    """Refuse, before any node starts, a configuration whose nodes disagree on the step."""
    config_dir = Path(get_package_share_directory("cipm_bringup")) / "config"
    speed = LaunchConfiguration("speed").perform(context)
    check_time_steps(
        {
            node: resolved_time_step(
                node, [config_dir / f.format(speed=speed) for f in names.CONFIG_FILES[node]]
            )
            for node in TIME_STEP_PARAMETERS
        }
    )
    return []


def _robot_state_publisher(context: LaunchContext) -> list[Node]:
    """robot_state_publisher with the installed URDF (read here: no xacro needed)."""
    urdf = Path(get_package_share_directory("cipm_core")) / "urdf" / "cipm_biped.urdf"
    return [
        Node(
            package="robot_state_publisher",
            executable="robot_state_publisher",
            name="robot_state_publisher",
            output="screen",
            parameters=[
                {
                    "robot_description": ParameterValue(urdf.read_text(), value_type=str),
                    "use_sim_time": True,
                }
            ],
            condition=IfCondition(LaunchConfiguration("use_robot_state_publisher")),
        )
    ]


def generate_launch_description() -> LaunchDescription:
    model = LaunchConfiguration("model")
    speed = LaunchConfiguration("speed")
    gui = LaunchConfiguration("gui")
    summary_path = LaunchConfiguration("energy_summary_path")
    config_dir = PathJoinSubstitution([FindPackageShare("cipm_bringup"), "config"])

    def config(file_name: str) -> PathJoinSubstitution:
        return PathJoinSubstitution([config_dir, file_name])

    robot_yaml = config("robot.yaml")
    sim_time = {"use_sim_time": True}

    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "model",
                default_value="cipm",
                choices=list(MODEL_NAMES),
                description="Pendulum model of single support: lipm, cipm or ipm.",
            ),
            DeclareLaunchArgument(
                "speed",
                default_value="slow",
                choices=list(SPEEDS),
                description="Gait preset: slow (S = 0.10 m, T = 0.8 s) or fast"
                " (S = 0.12 m, T = 0.6 s).",
            ),
            DeclareLaunchArgument(
                "gui",
                default_value="false",
                choices=["true", "false"],
                description="Open the PyBullet window (headless by default).",
            ),
            DeclareLaunchArgument(
                "use_robot_state_publisher",
                default_value="false",
                choices=["true", "false"],
                description="Also start robot_state_publisher (TF for RViz / Foxglove).",
            ),
            DeclareLaunchArgument(
                "energy_summary_path",
                default_value="",
                description="JSON file the energy monitor writes at shutdown; empty for none.",
            ),
            OpaqueFunction(function=_check_time_steps),
            Node(
                package="cipm_sim_bridge",
                executable="sim_bridge_node",
                name="sim_bridge_node",
                output="screen",
                parameters=[
                    robot_yaml,
                    config("sim_bridge.yaml"),  # the clock master: use_sim_time from here
                    {"gui": ParameterValue(gui, value_type=bool)},
                ],
            ),
            Node(
                package="cipm_planner",
                executable="planner_node",
                name="planner_node",
                output="screen",
                parameters=[
                    robot_yaml,
                    [config_dir, "/planner_", speed, ".yaml"],  # concatenated to one path
                    sim_time,
                    {"model": ParameterValue(model, value_type=str)},
                ],
            ),
            Node(
                package="cipm_planner",
                executable="ik_node",
                name="ik_node",
                output="screen",
                parameters=[robot_yaml, config("ik.yaml"), sim_time],
            ),
            Node(
                package="cipm_sim_bridge",
                executable="energy_monitor_node",
                name="energy_monitor_node",
                output="screen",
                parameters=[
                    robot_yaml,
                    config("energy_monitor.yaml"),
                    sim_time,
                    {"summary_path": ParameterValue(summary_path, value_type=str)},
                ],
            ),
            OpaqueFunction(function=_robot_state_publisher),
        ]
    )

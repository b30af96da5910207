"""Walk the simulated biped: planner, IK, simulator bridge and energy monitor (ROS 2 Jazzy).

Usage::

    ros2 launch cipm_bringup walk.launch.py model:=cipm speed:=slow
    ros2 launch cipm_bringup walk.launch.py model:=lipm speed:=fast gui:=true
    ros2 launch cipm_bringup walk.launch.py engine:=mujoco   # MuJoCo instead of PyBullet
    ros2 launch cipm_bringup walk.launch.py publish_tf:=false
    ros2 launch cipm_bringup walk.launch.py use_robot_state_publisher:=true
    ros2 launch cipm_bringup walk.launch.py model:=lipm steps:=8 step_length:=0.08
    ros2 launch cipm_bringup walk.launch.py exit_after_walk:=true   # ends (exit 0) after the walk

Every node runs on sim time (sim_bridge_node publishes /clock and takes its own use_sim_time
from sim_bridge.yaml). Parameters come from the YAML
files installed in share/cipm_bringup/config: robot.yaml (robot facts, one section per
node), then the node's own file (planner_<speed>.yaml, ik.yaml, sim_bridge.yaml,
energy_monitor.yaml), then the launch arguments (``steps``, ``step_length`` and
``step_period`` override the preset when given). With ``publish_tf:=true`` (the default)
state_publisher_node publishes /tf and /tf_static (odom -> base_link and every URDF link), so
RViz and Foxglove show the robot with fixed frame ``odom``; with
``use_robot_state_publisher:=true`` as well, robot_state_publisher publishes the joints and
state_publisher_node only odom -> base_link. After the walk the simulation goes on in real
time, the robot standing, until Ctrl-C (``exit_after_walk:=false``, the default: RViz, Foxglove
and ``ros2 topic`` keep a live robot to look at); with ``exit_after_walk:=true`` the simulator
ends at the walk's end, once the energy monitor has the last sample, and the launch shuts the
other nodes down and exits 0. Before any node starts, the launch refuses a run dependency
that is not installed (every ``exec_depend`` of the packages it starts, robot_state_publisher
when requested) and parameter files whose nodes disagree on the physics step. Without ros2
launch, ``cipm_walk`` (cipm_tools.runner) starts the same executables with the same files.
"""

import importlib.util
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from launch import LaunchContext, LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
    Shutdown,
)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from cipm_core.gait.registry import MODEL_NAMES
from cipm_msgs_py import names
from cipm_msgs_py.time_step import TIME_STEP_PARAMETERS, check_time_steps, resolved_time_step
from cipm_sim_bridge.backend import ENGINES

#: Launch arguments that override a planner parameter when given (empty: the preset's).
PLANNER_ARGUMENTS = {
    "steps": ("gait.num_steps", int, "Foot placements of the walk, including setting off"
              " and stopping (empty: the preset's 20)."),
    "step_length": ("gait.step_length", float, "Step length S [m] (empty: the preset's)."),
    "step_period": ("gait.step_period", float, "Step period T [s] (empty: the preset's)."),
    "feedback": ("feedback.enabled", lambda text: text.lower() == "true",
                 "Closed loop: replan from the estimated state (true / false; empty: the"
                 " preset's, off)."),
}


def _config_path(name: str) -> str:
    """An installed parameter file of cipm_bringup."""
    return str(Path(get_package_share_directory("cipm_bringup")) / "config" / name)


def _config_files(
    node: str, speed: str = "", feet: str = names.FEET[0], walk_mode: str = names.WALK_MODES[0]
) -> list[str]:
    """The installed parameter files of a node, in order (names.config_files)."""
    return [_config_path(f) for f in names.config_files(node, speed, feet, walk_mode)]


#: The packages whose executables the launch starts, and the ones their code imports.
LAUNCHED_PACKAGES = (
    "cipm_bringup", "cipm_planner", "cipm_sim_bridge", "cipm_msgs_py", "cipm_core",
)


def _module_of(dependency: str) -> str:
    """The Python module a package.xml dependency key provides (python3-yaml-pip -> yaml)."""
    name = dependency.removeprefix("python3-").removesuffix("-pip")
    return {"pybullet": "pybullet"}.get(name, name.replace("-", "_"))


def _installed(dependency: str) -> bool:
    """Whether a run dependency is there: a ROS package on the ament index or a Python module."""
    module = _module_of(dependency)
    if any(m == module or m.startswith(module + ".") for m in sys.modules):
        return True  # imported already (launch, launch_ros: this file runs on them)
    try:
        get_package_share_directory(dependency)
        return True
    except (PackageNotFoundError, ValueError, LookupError):
        pass
    try:
        return importlib.util.find_spec(_module_of(dependency)) is not None
    except (ImportError, ValueError):
        return False


def missing_run_dependencies(packages: tuple[str, ...] = LAUNCHED_PACKAGES) -> list[str]:
    """Every ``exec_depend`` of ``packages`` that is not installed, as ``dependency (of pkg)``.

    robot_state_publisher (a C++ node, started only on request) is checked on its own.
    """
    missing = []
    for package in packages:
        manifest = Path(get_package_share_directory(package)) / "package.xml"
        for element in ElementTree.parse(manifest).getroot().iter("exec_depend"):
            dependency = (element.text or "").strip()
            if dependency in packages or dependency == "robot_state_publisher":
                continue
            if dependency and not _installed(dependency):
                missing.append(f"{dependency} (of {package})")
    return missing


def _check_before_start(context: LaunchContext) -> list[Node]:
    """Refuse, before any node starts, what would fail later.

    A run dependency that is not installed, a requested robot_state_publisher that is not
    installed, and parameter files whose nodes disagree on the physics step stop the launch
    here, with the reason.
    """
    missing = missing_run_dependencies()
    if missing:
        raise RuntimeError(
            f"run dependencies not installed: {', '.join(missing)} (the package.xml files"
            " declare them; install them, e.g. apt install ros-jazzy-<name with dashes> or"
            " python3-<name>), so no node was started"
        )
    if LaunchConfiguration("use_robot_state_publisher").perform(context) == "true":
        try:
            get_package_share_directory("robot_state_publisher")
        except PackageNotFoundError as error:
            raise RuntimeError(
                "use_robot_state_publisher:=true but the package robot_state_publisher is not"
                " installed (apt install ros-jazzy-robot-state-publisher), so no node was"
                " started"
            ) from error
    speed = LaunchConfiguration("speed").perform(context)
    files = {node: _config_files(node, speed) for node in TIME_STEP_PARAMETERS}
    check_time_steps({node: resolved_time_step(node, paths) for node, paths in files.items()})
    return []


def _sim_bridge(context: LaunchContext) -> list[object]:
    """The simulator with its files; feet:=heeltoe adds sim_bridge_heeltoe.yaml after them.

    With exit_after_walk:=true the simulator ends at the walk's end, and its exit shuts the
    launch down (every other node gets SIGINT and exits 0; the launch exits 0).
    """
    feet = LaunchConfiguration("feet").perform(context)
    gui = LaunchConfiguration("gui").perform(context) == "true"
    engine = LaunchConfiguration("engine").perform(context)
    exit_after_walk = LaunchConfiguration("exit_after_walk").perform(context) == "true"
    bridge = Node(
        package="cipm_sim_bridge",
        executable="sim_bridge_node",
        name="sim_bridge_node",
        output="screen",
        parameters=[
            # The clock master: use_sim_time is in its own files.
            *_config_files(names.SIM_BRIDGE_NODE, feet=feet),
            {"gui": gui, "engine": engine, "exit_after_walk": exit_after_walk},
        ],
    )
    if not exit_after_walk:
        return [bridge]
    return [bridge, RegisterEventHandler(OnProcessExit(
        target_action=bridge,
        on_exit=[
            LogInfo(msg="sim_bridge_node has ended (exit_after_walk:=true): the launch ends"),
            Shutdown(reason="sim_bridge_node ended (exit_after_walk:=true)"),
        ],
    ))]


def _planner(context: LaunchContext) -> list[Node]:
    """The planner with its preset, the model and the gait arguments that were given."""
    speed = LaunchConfiguration("speed").perform(context)
    overrides: dict[str, object] = {
        "use_sim_time": True,
        "model": LaunchConfiguration("model").perform(context),
    }
    for argument, (parameter, kind, _) in PLANNER_ARGUMENTS.items():
        text = LaunchConfiguration(argument).perform(context)
        if text:
            overrides[parameter] = kind(text)
    feet = LaunchConfiguration("feet").perform(context)
    walk_mode = LaunchConfiguration("walk_mode").perform(context)
    if walk_mode not in names.WALK_MODES:
        raise ValueError(f"walk_mode:={walk_mode} is not one of {', '.join(names.WALK_MODES)}")
    files = _config_files(names.PLANNER_NODE, speed, feet, walk_mode)
    return [
        Node(
            package="cipm_planner",
            executable="planner_node",
            name="planner_node",
            output="screen",
            parameters=[*files, overrides],
        )
    ]


def _state_publisher(context: LaunchContext) -> list[Node]:
    """state_publisher_node when publish_tf is true (only odom -> base_link beside rsp)."""
    if LaunchConfiguration("publish_tf").perform(context) != "true":
        return []
    joints = LaunchConfiguration("use_robot_state_publisher").perform(context) != "true"
    return [
        Node(
            package="cipm_sim_bridge",
            executable="state_publisher_node",
            name="state_publisher_node",
            output="screen",
            parameters=[
                *_config_files("state_publisher_node"),
                {"use_sim_time": True, "publish_joint_transforms": joints},
            ],
        )
    ]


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
    summary_path = LaunchConfiguration("energy_summary_path")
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
                choices=list(names.SPEEDS),
                description="Gait preset: slow (S = 0.10 m, T = 0.8 s) or fast"
                " (S = 0.12 m, T = 0.6 s).",
            ),
            DeclareLaunchArgument(
                "feet",
                default_value="flat",
                choices=list(names.FEET),
                description="flat feet (the paper's gait) or heeltoe: heel-strike and toe-off"
                " (config/planner_heeltoe.yaml, the same for every model).",
            ),
            DeclareLaunchArgument(
                "walk_mode",
                default_value="steps",
                choices=list(names.WALK_MODES),
                description="steps: the fixed walk of gait.num_steps (the experiment's);"
                " velocity: stand until /cmd_vel asks to walk, stop when it is zero, walk"
                " again (config/planner_velocity.yaml).",
            ),
            DeclareLaunchArgument(
                "gui",
                default_value="false",
                choices=["true", "false"],
                description="Open the PyBullet window (headless by default).",
            ),
            DeclareLaunchArgument(
                "engine",
                default_value=ENGINES[0],
                choices=list(ENGINES),
                description="Physics engine of the simulator: pybullet (the results') or"
                " mujoco (headless; docs/engines.md).",
            ),
            DeclareLaunchArgument(
                "exit_after_walk",
                default_value="false",
                choices=["true", "false"],
                description="true: end the launch (exit 0) when the walk is over; false: the"
                " simulation goes on in real time, the robot standing, until Ctrl-C.",
            ),
            DeclareLaunchArgument(
                "publish_tf",
                default_value="true",
                choices=["true", "false"],
                description="Start state_publisher_node: /tf and /tf_static of every link"
                " (odom -> base_link -> ...) for RViz / Foxglove with fixed frame odom.",
            ),
            DeclareLaunchArgument(
                "use_robot_state_publisher",
                default_value="false",
                choices=["true", "false"],
                description="Also start robot_state_publisher (TF of the joints from"
                " /joint_states; state_publisher_node then adds only odom -> base_link).",
            ),
            DeclareLaunchArgument(
                "energy_summary_path",
                default_value="",
                description="JSON file the energy monitor writes at shutdown; empty for none.",
            ),
            *(
                DeclareLaunchArgument(name, default_value="", description=description)
                for name, (_, _, description) in PLANNER_ARGUMENTS.items()
            ),
            OpaqueFunction(function=_check_before_start),
            OpaqueFunction(function=_sim_bridge),
            OpaqueFunction(function=_planner),
            Node(
                package="cipm_planner",
                executable="ik_node",
                name="ik_node",
                output="screen",
                parameters=[*_config_files("ik_node"), sim_time],
            ),
            Node(
                package="cipm_sim_bridge",
                executable="energy_monitor_node",
                name="energy_monitor_node",
                output="screen",
                parameters=[
                    *_config_files("energy_monitor_node"),
                    sim_time,
                    {"summary_path": ParameterValue(summary_path, value_type=str)},
                ],
            ),
            OpaqueFunction(function=_state_publisher),
            OpaqueFunction(function=_robot_state_publisher),
        ]
    )

"""walk.launch.py is a valid Jazzy launch file (checked by parsing: launch is not installed)."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "src" / "cipm_bringup" / "launch" / "walk.launch.py"


@pytest.fixture(scope="module")
def tree() -> ast.Module:
    """The parsed launch file."""
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def _calls(tree: ast.Module, name: str) -> list[ast.Call]:
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == name
    ]


def _keyword(call: ast.Call, key: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == key), None)


def test_defines_generate_launch_description(tree: ast.Module) -> None:
    """ros2 launch calls generate_launch_description()."""
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions


def test_declares_the_documented_arguments(tree: ast.Module) -> None:
    """model, speed, gui, publish_tf and use_robot_state_publisher are launch arguments."""
    declared = {
        call.args[0].value
        for call in _calls(tree, "DeclareLaunchArgument")
        if isinstance(call.args[0], ast.Constant)
    }
    assert {"model", "speed", "gui", "publish_tf", "use_robot_state_publisher"} <= declared
    [publish_tf] = [
        c for c in _calls(tree, "DeclareLaunchArgument")
        if getattr(c.args[0], "value", None) == "publish_tf"
    ]
    assert getattr(_keyword(publish_tf, "default_value"), "value", None) == "true"


def test_starts_the_five_nodes_and_robot_state_publisher(tree: ast.Module) -> None:
    """Node actions for the five executables with their packages, plus robot_state_publisher."""
    nodes = {}
    for call in _calls(tree, "Node"):
        package, executable = _keyword(call, "package"), _keyword(call, "executable")
        assert isinstance(package, ast.Constant) and isinstance(executable, ast.Constant)
        nodes[executable.value] = package.value
    assert nodes == {
        "sim_bridge_node": "cipm_sim_bridge",
        "planner_node": "cipm_planner",
        "ik_node": "cipm_planner",
        "energy_monitor_node": "cipm_sim_bridge",
        "state_publisher_node": "cipm_sim_bridge",
        "robot_state_publisher": "robot_state_publisher",
    }


def test_every_node_gets_parameters_and_sim_time(tree: ast.Module) -> None:
    """Every Node passes parameters, and use_sim_time appears in them (or in the YAML)."""
    source = LAUNCH.read_text()
    assert '"use_sim_time": True' in source
    for call in _calls(tree, "Node"):
        assert _keyword(call, "parameters") is not None


def test_rsp_is_conditional(tree: ast.Module) -> None:
    """robot_state_publisher only starts when use_robot_state_publisher is true."""
    [rsp] = [
        c for c in _calls(tree, "Node")
        if getattr(_keyword(c, "executable"), "value", None) == "robot_state_publisher"
    ]
    condition = _keyword(rsp, "condition")
    assert isinstance(condition, ast.Call) and getattr(condition.func, "id", "") == "IfCondition"


def test_referenced_config_files_exist(tree: ast.Module) -> None:
    """The launch file takes its files from names.config_files, and each one is in config/."""
    from cipm_msgs_py import names

    assert "names.config_files" in LAUNCH.read_text()
    files = {
        name
        for node in names.CONFIG_FILES
        for speed in names.SPEEDS
        for feet in names.FEET
        for walk_mode in names.WALK_MODES
        for name in names.config_files(node, speed, feet, walk_mode)
    }
    missing = sorted(f for f in files if not (REPO / "config" / f).is_file())
    assert not missing, f"config files named by the launch file are missing: {missing}"


# ---------------------------------------------------------------- executed with stub modules
class _Config:
    """Stand-in for launch.substitutions.LaunchConfiguration."""

    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


class _Action:
    """Stand-in for every launch action: keeps its arguments."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch_module(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> object:
    """walk.launch.py imported with stub launch modules and an ament share in tmp_path."""
    import importlib.util
    import sys
    import types

    share = tmp_path / "share"
    for package in ("cipm_bringup", "cipm_core", "cipm_planner", "cipm_sim_bridge",
                    "cipm_msgs_py"):
        (share / package).mkdir(parents=True)
        (share / package / "package.xml").symlink_to(REPO / "src" / package / "package.xml")
    (share / "cipm_bringup" / "config").symlink_to(REPO / "config")

    class PackageNotFoundError(KeyError):
        pass

    def get_package_share_directory(package: str) -> str:
        if not (share / package).is_dir():
            raise PackageNotFoundError(package)
        return str(share / package)

    stubs = {
        "ament_index_python.packages": {
            "PackageNotFoundError": PackageNotFoundError,
            "get_package_share_directory": get_package_share_directory,
        },
        "launch": {"LaunchContext": dict, "LaunchDescription": _Action},
        "launch.actions": {
            "DeclareLaunchArgument": _Action, "OpaqueFunction": _Action, "LogInfo": _Action,
            "RegisterEventHandler": _Action, "Shutdown": _Action,
        },
        "launch.event_handlers": {"OnProcessExit": _Action},
        "launch.conditions": {"IfCondition": _Action},
        "launch.substitutions": {"LaunchConfiguration": _Config},
        "launch_ros.actions": {"Node": _Action},
        "launch_ros.parameter_descriptions": {"ParameterValue": _Action},
    }
    for name, attributes in stubs.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attributes))
    spec = importlib.util.spec_from_file_location("walk_launch", LAUNCH)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.share = share  # type: ignore[attr-defined]
    return module


def _context(**arguments: str) -> dict[str, str]:
    context = {
        "model": "cipm", "speed": "slow", "use_robot_state_publisher": "false",
        "publish_tf": "true", "feet": "flat", "walk_mode": "steps", "exit_after_walk": "false",
        "engine": "pybullet",
    }
    context.update({"steps": "", "step_length": "", "step_period": "", "feedback": ""})
    context.update(arguments)
    return context


def test_planner_gets_the_preset_and_only_the_given_gait_arguments(launch_module: Any) -> None:
    """steps/step_length given on the command line override the preset; empty ones do not."""
    [node] = launch_module._planner(_context(model="lipm", speed="fast", steps="8"))
    *files, overrides = node.kwargs["parameters"]
    assert [Path(f).name for f in files] == ["robot.yaml", "planner_fast.yaml"]
    assert overrides == {"use_sim_time": True, "model": "lipm", "gait.num_steps": 8}


def test_feedback_true_turns_the_planners_closed_loop_on(launch_module: Any) -> None:
    """feedback:=true sets feedback.enabled; empty leaves the preset's (off)."""
    [node] = launch_module._planner(_context(feedback="true"))
    assert node.kwargs["parameters"][-1]["feedback.enabled"] is True
    [node] = launch_module._planner(_context())
    assert "feedback.enabled" not in node.kwargs["parameters"][-1]


def test_feet_heeltoe_adds_the_foot_rotation_file_after_the_preset(launch_module: Any) -> None:
    """feet:=heeltoe loads planner_heeltoe.yaml after the speed preset, before overrides."""
    [node] = launch_module._planner(_context(feet="heeltoe"))
    *files, _ = node.kwargs["parameters"]
    assert [Path(f).name for f in files] == ["robot.yaml", "planner_slow.yaml",
                                             "planner_heeltoe.yaml"]


def test_walk_mode_velocity_adds_the_velocity_file_last(launch_module: Any) -> None:
    """walk_mode:=velocity loads planner_velocity.yaml after the preset (and the feet file)."""
    [node] = launch_module._planner(_context(feet="heeltoe", walk_mode="velocity"))
    *files, _ = node.kwargs["parameters"]
    assert [Path(f).name for f in files] == ["robot.yaml", "planner_slow.yaml",
                                             "planner_heeltoe.yaml", "planner_velocity.yaml"]
    with pytest.raises(ValueError, match="walk_mode"):
        launch_module._planner(_context(walk_mode="teleport"))


def test_feet_heeltoe_adds_the_foot_contact_file_to_the_simulator(launch_module: Any) -> None:
    """feet:=heeltoe also loads sim_bridge_heeltoe.yaml (after sim_bridge.yaml); flat does not."""
    for feet, extra in (("flat", []), ("heeltoe", ["sim_bridge_heeltoe.yaml"])):
        [node] = launch_module._sim_bridge(_context(feet=feet, gui="false"))
        *files, overrides = node.kwargs["parameters"]
        assert [Path(f).name for f in files] == ["robot.yaml", "sim_bridge.yaml", *extra]
        assert overrides == {"gui": False, "engine": "pybullet", "exit_after_walk": False}


def test_engine_argument_reaches_the_simulator(launch_module: Any) -> None:
    """engine:=mujoco becomes the bridge's engine parameter; pybullet is the default."""
    [node] = launch_module._sim_bridge(_context(gui="false", engine="mujoco"))
    assert node.kwargs["parameters"][-1]["engine"] == "mujoco"


def test_missing_robot_state_publisher_is_refused_before_any_node(launch_module: Any) -> None:
    """use_robot_state_publisher:=true without the package stops the launch with the reason."""
    with pytest.raises(RuntimeError, match="robot_state_publisher is not installed"):
        launch_module._check_before_start(_context(use_robot_state_publisher="true"))
    (launch_module.share / "robot_state_publisher").mkdir()
    assert launch_module._check_before_start(_context(use_robot_state_publisher="true")) == []


def test_check_runs_before_every_node(launch_module: Any) -> None:
    """The start-up check is the first action after the arguments; every node comes later."""
    entities = launch_module.generate_launch_description().args[0]
    kinds = [
        "check" if getattr(e, "kwargs", {}).get("function") is launch_module._check_before_start
        else type(e).__name__
        for e in entities
        if not (e.args and isinstance(e.args[0], str))  # DeclareLaunchArgument
    ]
    assert kinds[0] == "check"


def test_state_publisher_follows_publish_tf_and_robot_state_publisher(
    launch_module: Any,
) -> None:
    """publish_tf:=true starts it with its files; beside rsp it publishes only the base."""
    [node] = launch_module._state_publisher(_context())
    *files, overrides = node.kwargs["parameters"]
    assert [Path(f).name for f in files] == ["robot.yaml", "state_publisher.yaml"]
    assert overrides == {"use_sim_time": True, "publish_joint_transforms": True}
    [node] = launch_module._state_publisher(_context(use_robot_state_publisher="true"))
    assert node.kwargs["parameters"][-1]["publish_joint_transforms"] is False
    assert launch_module._state_publisher(_context(publish_tf="false")) == []

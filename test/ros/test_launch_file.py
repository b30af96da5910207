"""walk.launch.py is a valid Jazzy launch file (checked by parsing: launch is not installed)."""

from __future__ import annotations

import ast
from pathlib import Path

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
    """model, speed, gui and use_robot_state_publisher are launch arguments."""
    declared = {
        call.args[0].value
        for call in _calls(tree, "DeclareLaunchArgument")
        if isinstance(call.args[0], ast.Constant)
    }
    assert {"model", "speed", "gui", "use_robot_state_publisher"} <= declared


def test_starts_the_four_nodes_and_robot_state_publisher(tree: ast.Module) -> None:
    """Node actions for the four executables with their packages, plus robot_state_publisher."""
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
    """Every YAML file the launch file names is in config/ (planner presets per speed)."""
    names = {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
        and node.value.endswith(".yaml")
    }
    files = {n.lstrip("/") for n in names}
    files.discard(".yaml")
    for speed in ("slow", "fast"):
        files.add(f"planner_{speed}.yaml")
    missing = sorted(f for f in files if not (REPO / "config" / f).is_file())
    assert not missing, f"config files named by the launch file are missing: {missing}"

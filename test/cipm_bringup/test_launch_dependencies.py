"""walk.launch.py checks every declared run dependency before it starts a node.

The launch file is executed with stand-in launch modules (as in test_launch_file.py) and an
ament share in tmp_path holding the packages' own package.xml files.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "src" / "cipm_bringup" / "launch" / "walk.launch.py"
PACKAGES = ("cipm_bringup", "cipm_core", "cipm_planner", "cipm_sim_bridge", "cipm_msgs_py")


class _Config:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: dict[str, str]) -> str:
        return context[self.name]


class _Action:
    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> Any:
    share = tmp_path / "share"
    for package in PACKAGES:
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
            name: _Action for name in (
                "DeclareLaunchArgument", "OpaqueFunction", "LogInfo", "RegisterEventHandler",
                "Shutdown",
            )
        },
        "launch.event_handlers": {"OnProcessExit": _Action},
        "launch.conditions": {"IfCondition": _Action},
        "launch.substitutions": {"LaunchConfiguration": _Config},
        "launch_ros.actions": {"Node": _Action},
        "launch_ros.parameter_descriptions": {"ParameterValue": _Action},
    }
    for name, attributes in stubs.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attributes))
    spec = importlib.util.spec_from_file_location("walk_launch_dependencies", LAUNCH)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CONTEXT = {"use_robot_state_publisher": "false", "speed": "slow"}


def test_every_run_dependency_of_this_machine_is_found(launch: Any) -> None:
    """In the test environment every exec_depend is there: the launch goes ahead."""
    assert launch.missing_run_dependencies() == []
    assert launch._check_before_start(CONTEXT) == []


def test_a_missing_tf2_msgs_stops_the_launch_before_any_node(
    launch: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without tf2_msgs (state_publisher_node's /tf type) no node starts, and it says why."""
    real = importlib.util.find_spec

    def find_spec(name: str, *args: Any) -> Any:
        return None if name == "tf2_msgs" else real(name, *args)

    share = launch.get_package_share_directory

    def share_directory(name: str) -> str:
        if name == "tf2_msgs":  # nor on the ament index (a venv build of it registers it)
            raise launch.PackageNotFoundError(name)
        return share(name)

    monkeypatch.setattr(launch.importlib.util, "find_spec", find_spec)
    monkeypatch.setattr(launch, "get_package_share_directory", share_directory)
    for name in [m for m in sys.modules if m == "tf2_msgs" or m.startswith("tf2_msgs.")]:
        monkeypatch.delitem(sys.modules, name)  # another test of the worker may import it
    assert launch.missing_run_dependencies() == ["tf2_msgs (of cipm_sim_bridge)"]
    with pytest.raises(RuntimeError, match=r"tf2_msgs \(of cipm_sim_bridge\).*no node was"):
        launch._check_before_start(CONTEXT)


def test_dependency_keys_name_their_python_modules(launch: Any) -> None:
    """Rosdep keys map to the modules they provide."""
    assert launch._module_of("python3-numpy") == "numpy"
    assert launch._module_of("python3-pybullet-pip") == "pybullet"
    assert launch._module_of("tf2_msgs") == "tf2_msgs"


def test_exit_after_walk_ends_the_launch_with_the_simulator(launch: Any) -> None:
    """exit_after_walk:=true passes the parameter and shuts the launch down on its exit."""
    context = {"feet": "flat", "gui": "false", "engine": "pybullet"}
    [node] = launch._sim_bridge({**context, "exit_after_walk": "false"})
    assert node.kwargs["parameters"][-1] == {
        "gui": False, "engine": "pybullet", "exit_after_walk": False
    }
    node, handler = launch._sim_bridge({**context, "exit_after_walk": "true"})
    assert node.kwargs["parameters"][-1] == {
        "gui": False, "engine": "pybullet", "exit_after_walk": True
    }
    [on_exit] = handler.args
    assert on_exit.kwargs["target_action"] is node
    assert [type(a).__name__ for a in on_exit.kwargs["on_exit"]] == ["_Action", "_Action"]

"""config/*.yaml: every key is a parameter the node declares, with the value it ends up with.

rcl ignores an override for a parameter nobody declares, so a misspelt key would silently do
nothing; these tests start each node in-process with the files the runner and the launch file
pass and check every key.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import pytest
import yaml

from cipm_msgs_py import names
from cipm_msgs_py.time_step import flatten_parameter_tree

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config"
MODULES = {
    "planner_node": "cipm_planner.planner_node",
    "ik_node": "cipm_planner.ik_node",
    "sim_bridge_node": "cipm_sim_bridge.sim_bridge_node",
    "energy_monitor_node": "cipm_sim_bridge.energy_monitor_node",
    "state_publisher_node": "cipm_sim_bridge.state_publisher_node",
}
NODE_CLASSES = {
    "planner_node": "PlannerNode",
    "ik_node": "IkNode",
    "sim_bridge_node": "SimBridgeNode",
    "energy_monitor_node": "EnergyMonitorNode",
    "state_publisher_node": "StatePublisherNode",
}


def _sections(path: Path) -> dict[str, dict[str, Any]]:
    data = yaml.safe_load(path.read_text())
    return {
        node.lstrip("/"): flatten_parameter_tree(body["ros__parameters"])
        for node, body in data.items()
    }


def test_no_wildcard_sections() -> None:
    """No file has a "/**" section (it would override the command line's -p values)."""
    for path in sorted(CONFIG.glob("*.yaml")):
        assert "/**" not in yaml.safe_load(path.read_text()), path.name


def test_every_section_names_a_cipm_node() -> None:
    """Sections are keyed by the five node names, in the ros__parameters form."""
    for path in sorted(CONFIG.glob("*.yaml")):
        assert set(_sections(path)) <= set(MODULES), path.name


def _cases() -> list[tuple[str, tuple[str, ...]]]:
    cases = []
    for node, templates in names.CONFIG_FILES.items():
        speeds = ("slow", "fast") if any("{speed}" in t for t in templates) else ("slow",)
        for speed in speeds:
            cases.append((node, tuple(t.format(speed=speed) for t in templates)))
    return cases


@pytest.mark.parametrize(("node_name", "files"), _cases())
def test_node_declares_every_key(node_name: str, files: tuple[str, ...]) -> None:
    """Start the node with its files: every key is declared and holds the file's value."""
    module = pytest.importorskip(MODULES[node_name])
    import rclpy
    from rclpy.context import Context

    args = ["--ros-args"]
    expected: dict[str, Any] = {}
    for name in files:
        args += ["--params-file", str(CONFIG / name)]
        expected.update(_sections(CONFIG / name).get(node_name, {}))
    assert expected, f"no parameters for {node_name} in {files}"
    context = Context()
    rclpy.init(context=context, args=args)
    try:
        node = getattr(importlib.import_module(module.__name__), NODE_CLASSES[node_name])(
            context=context
        )
        try:
            for key, value in expected.items():
                assert node.has_parameter(key), f"{node_name} does not declare {key}"
                actual = node.get_parameter(key).value
                if isinstance(value, float):
                    assert actual == pytest.approx(value), key
                else:
                    assert actual == value, key
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


ROBOT_FACT_KEYS = (
    "robot_mass", "gait.mass", "gait.max_leg_length", "gait.foot_separation",
    "gait.foot_length", "gait.foot_width",
)


def test_no_file_repeats_a_robot_fact_of_the_urdf() -> None:
    """Mass, leg reach, hip width and sole size are nowhere in config/: the URDF has them."""
    for path in sorted(CONFIG.glob("*.yaml")):
        for node, keys in _sections(path).items():
            assert not set(keys) & set(ROBOT_FACT_KEYS), f"{path.name}: {node}"


def test_robot_yaml_names_the_urdf_of_the_planner_monitor_ik_and_state_publisher() -> None:
    """robot.yaml stays (the runner and the launch file pass it): only urdf_path entries."""
    sections = _sections(CONFIG / "robot.yaml")
    assert set(sections) == {
        "planner_node", "energy_monitor_node", "ik_node", "state_publisher_node"
    }
    assert all(keys == {"urdf_path": ""} for keys in sections.values())


def test_presets_are_the_papers_two_speeds() -> None:
    """slow: S = 0.10 m, T = 0.8 s; fast: S = 0.12 m, T = 0.6 s; 20 steps, 20 % DSP."""
    for name, (length, period) in {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}.items():
        gait = _sections(CONFIG / f"planner_{name}.yaml")["planner_node"]
        assert (gait["gait.step_length"], gait["gait.step_period"]) == (length, period)
        assert (gait["gait.num_steps"], gait["gait.double_support_ratio"]) == (20, 0.2)


def test_heel_toe_file_is_the_library_preset() -> None:
    """config/planner_heeltoe.yaml holds exactly cipm_core's HEEL_TOE foot rotation."""
    import dataclasses
    from pathlib import Path

    import yaml

    from cipm_core.gait.foot_motion import HEEL_TOE

    path = Path(__file__).resolve().parents[2] / "config" / "planner_heeltoe.yaml"
    values = yaml.safe_load(path.read_text())["planner_node"]["ros__parameters"]
    assert values["foot_rotation"] == dataclasses.asdict(HEEL_TOE)


def test_heel_toe_simulator_file_is_the_library_setting() -> None:
    """sim_bridge_heeltoe.yaml holds the library's heel-toe spinning friction; flat keeps 0."""
    from pathlib import Path

    import yaml

    from cipm_sim_bridge.backend import HEEL_TOE_FOOT_SPINNING_FRICTION, SimulationConfig

    config = Path(__file__).resolve().parents[2] / "config"
    values = yaml.safe_load((config / "sim_bridge_heeltoe.yaml").read_text())
    assert values["sim_bridge_node"]["ros__parameters"] == {
        "foot_spinning_friction": HEEL_TOE_FOOT_SPINNING_FRICTION
    }
    base = yaml.safe_load((config / "sim_bridge.yaml").read_text())
    assert base["sim_bridge_node"]["ros__parameters"]["foot_spinning_friction"] == 0.0
    assert SimulationConfig().foot_spinning_friction == 0.0

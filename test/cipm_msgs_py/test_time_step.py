"""The start-up check that every node of a walk uses the same physics step."""

from pathlib import Path

import pytest

from cipm_core.constants import PHYSICS_DT
from cipm_core.errors import ParameterError
from cipm_msgs_py import names
from cipm_msgs_py.time_step import TIME_STEP_PARAMETERS, check_time_steps, resolved_time_step

CONFIG = Path(__file__).resolve().parents[2] / "config"
FILES = {
    node: [f.format(speed="slow") for f in names.CONFIG_FILES[node]]
    for node in TIME_STEP_PARAMETERS
}


def _resolved(node: str, **overrides: float) -> float:
    return resolved_time_step(node, [CONFIG / f for f in FILES[node]], overrides)


def test_the_shipped_configuration_agrees() -> None:
    """config/*.yaml give every node the same step, the library's PHYSICS_DT."""
    steps = {node: _resolved(node) for node in TIME_STEP_PARAMETERS}
    assert set(steps.values()) == {PHYSICS_DT}
    check_time_steps(steps)


def test_override_wins_over_the_files() -> None:
    """A -p override replaces the YAML value."""
    assert _resolved(names.PLANNER_NODE, **{"gait.dt": 0.001}) == 0.001


def test_later_file_and_wildcard_section_apply(tmp_path: Path) -> None:
    """A later file wins, and a /** section applies to every node."""
    later = tmp_path / "later.yaml"
    later.write_text("/**:\n  ros__parameters:\n    expected_dt: 0.004\n")
    files = [CONFIG / f for f in FILES[names.ENERGY_MONITOR_NODE]] + [later]
    assert resolved_time_step(names.ENERGY_MONITOR_NODE, files) == 0.004


def test_disagreeing_steps_are_refused_naming_each_node() -> None:
    """Different steps raise a ParameterError that lists every node's parameter and value."""
    steps = {node: _resolved(node) for node in TIME_STEP_PARAMETERS}
    steps[names.PLANNER_NODE] = 0.001
    with pytest.raises(ParameterError, match=r"planner_node gait\.dt = 0\.001 s") as error:
        check_time_steps(steps)
    assert "sim_bridge_node dt = 0.002 s" in str(error.value)


@pytest.mark.parametrize("value", [0.0, -0.002, float("nan"), "2 ms", True])
def test_a_step_that_is_not_a_positive_number_is_refused(value: object) -> None:
    """Zero, negative, NaN, strings and booleans are not a step."""
    with pytest.raises(ParameterError, match="finite number of seconds"):
        resolved_time_step(names.SIM_BRIDGE_NODE, [], {"dt": value})  # type: ignore[dict-item]


def test_a_node_without_a_step_is_refused() -> None:
    """Only the nodes that hold a step can be asked for one."""
    with pytest.raises(ParameterError, match="no physics-step parameter"):
        resolved_time_step(names.IK_NODE)

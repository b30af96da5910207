"""Every parameter descriptor of every node advertises what the node accepts.

For every writable numeric parameter of the five nodes (in process, real rclpy): it has a
range; both ends of it are accepted when set alone from the defaults, unless the descriptor's
``additional_constraints`` states the rule that refuses them (one that depends on another
parameter or on the robot: no range can hold it); a value just outside is refused. Every
enumerated string lists its choices in ``additional_constraints``; each choice is accepted and
any other value refused, with the choices in the reason.
"""

from __future__ import annotations

from typing import Any

import pytest
from rclpy.parameter import Parameter

from cipm_msgs_py import names

pytestmark = pytest.mark.slow

# Enumerated string parameters per node, with their choices.
ENUMERATED = {
    names.PLANNER_NODE: {
        "model": ("lipm", "cipm", "ipm"),
        "walk_mode": ("steps", "velocity"),
        "feedback.state_source": ("estimator", "ground_truth"),
    },
    names.SIM_BRIDGE_NODE: {"engine": ("pybullet", "mujoco")},
}


def _nodes(context: Any) -> dict[str, Any]:
    from cipm_planner import ik_node, planner_node
    from cipm_sim_bridge import energy_monitor_node, sim_bridge_node, state_publisher_node
    from cipm_sim_bridge.mock_backend import MockBackend

    return {
        names.PLANNER_NODE: planner_node.PlannerNode(context=context),
        names.IK_NODE: ik_node.IkNode(context=context),
        names.SIM_BRIDGE_NODE: sim_bridge_node.SimBridgeNode(
            context=context, backend_factory=lambda config: MockBackend(config.dt)
        ),
        names.ENERGY_MONITOR_NODE: energy_monitor_node.EnergyMonitorNode(context=context),
        names.STATE_PUBLISHER_NODE: state_publisher_node.StatePublisherNode(context=context),
    }


def _set(node: Any, name: str, value: Any) -> Any:
    return node.set_parameters([Parameter(name, value=value)])[0]


def test_ranges_and_choices_are_what_validation_accepts(ros_context: Any) -> None:
    nodes = _nodes(ros_context)
    problems = []
    checked = 0
    try:
        for label, node in nodes.items():
            for name in sorted(node._parameters):
                descriptor = node.describe_parameter(name)
                parameter = node.get_parameter(name)
                if name == "use_sim_time" or descriptor.read_only:
                    continue
                if parameter.type_ not in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
                    continue
                checked += 1
                ranges = [*descriptor.floating_point_range, *descriptor.integer_range]
                if not ranges:
                    problems.append(f"{label} {name}: numeric without a range")
                    continue
                [r] = ranges
                kind = float if parameter.type_ == Parameter.Type.DOUBLE else int
                for end in (r.from_value, r.to_value):
                    result = _set(node, name, kind(end))
                    if result.successful:
                        assert _set(node, name, parameter.value).successful
                    elif not descriptor.additional_constraints:
                        problems.append(
                            f"{label} {name} = {end} lies in [{r.from_value}, {r.to_value}] but"
                            f" is refused, and no additional constraint says why: {result.reason}"
                        )
                # rclpy takes a float within 1e-6 of a range end: test clearly outside.
                step = 1 if kind is int else max(1e-5, 1e-5 * abs(r.to_value))
                for outside in (r.from_value - step, r.to_value + step):
                    if _set(node, name, kind(outside)).successful:
                        problems.append(f"{label} {name} = {outside} outside its range accepted")
                        assert _set(node, name, parameter.value).successful
        for label, enumerated in ENUMERATED.items():
            node = nodes[label]
            for name, choices in enumerated.items():
                text = node.describe_parameter(name).additional_constraints
                assert text.startswith("one of: " + ", ".join(choices)), (name, text)
                if node.describe_parameter(name).read_only:
                    continue
                current = node.get_parameter(name).value
                for choice in choices:
                    assert _set(node, name, choice).successful, (name, choice)
                refused = _set(node, name, "teleport")
                assert not refused.successful and all(c in refused.reason for c in choices)
                assert _set(node, name, current).successful
    finally:
        for node in nodes.values():
            node.destroy_node()
    assert checked > 60  # 67: the closed loop's settings (feedback.*) are read-only
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize(
    ("name", "low"), [("gait.step_period", 0.01), ("gait.double_support_ratio", 0.01)]
)
def test_open_bounds_are_advertised_as_the_closed_range_accepted(
    ros_context: Any, name: str, low: float
) -> None:
    """``step_period`` and the ratio must be > 0: the range starts at the first value accepted."""
    from cipm_planner import planner_node

    node = planner_node.PlannerNode(context=ros_context)
    try:
        [r] = node.describe_parameter(name).floating_point_range
        assert r.from_value == low
        assert not _set(node, name, 0.0).successful
    finally:
        node.destroy_node()

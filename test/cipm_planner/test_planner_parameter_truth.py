"""planner_node's parameter service tells the truth (real rclpy and DDS, one process).

A set is answered successful only for a change the walk takes, and the log says from which
step; anything else is refused with the reason, and the parameter keeps its value. The sets
go through the node's real parameter services (rclpy's AsyncParameterClient from a probe
node); the log is read from /rosout. The probe publishes /clock, so the node runs on sim time.
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from cipm_core.gait import GaitParameters

rclpy = pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros

SLOW_PERIOD = 0.8  # [s] the default gait's step period (the slow preset's)


class Harness:
    """Planner node, and a probe that drives /clock, sends /cmd_vel and sets parameters."""

    def __init__(self, context: Any, overrides: dict[str, Any]) -> None:
        from geometry_msgs.msg import Twist
        from rcl_interfaces.msg import Log
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile
        from rosgraph_msgs.msg import Clock

        from cipm_msgs_py import names
        from cipm_msgs_py.qos import qos_for
        from cipm_planner.planner_node import PlannerNode

        params = [Parameter("use_sim_time", value=True)]
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        self.node = PlannerNode(context=context, parameter_overrides=params)
        self.probe = rclpy.create_node("parameter_truth_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.clock_pub = self.probe.create_publisher(Clock, "/clock", 10)
        self.cmd_pub = self.probe.create_publisher(Twist, names.CMD_VEL_TOPIC,
                                                   qos_for(names.CMD_VEL_TOPIC))
        self.client = AsyncParameterClient(self.probe, names.PLANNER_NODE)
        self.logs: list[str] = []
        self.probe.create_subscription(
            Log, "/rosout",
            lambda m: self.logs.append(m.msg) if m.name == names.PLANNER_NODE else None,
            QoSProfile(depth=1000),
        )
        self.planned: dict[int, GaitParameters] = {}  # step -> the gait it was planned with
        self.time = 0.0
        self._clock, self._parameter, self._twist = Clock, Parameter, Twist
        assert self.client.wait_for_services(timeout_sec=10.0)

    def spin_until(self, done: Callable[[], bool], what: str, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.01)

    def run_until(self, sim_time: float, step: float = 0.01) -> None:
        from cipm_msgs_py.convert import seconds_to_time_msg

        while self.time < sim_time:
            self.time += step
            self.clock_pub.publish(self._clock(clock=seconds_to_time_msg(self.time)))
            for _ in range(3):
                self.executor.spin_once(timeout_sec=0.002)
            self._record()

    def _record(self) -> None:
        walk = self.node.walk
        if walk is None:
            return
        for i in range(walk.planner.next_step_index):
            gait = walk.gait_of(i)
            if gait is not None:
                self.planned.setdefault(i, gait)

    def set(self, name: str, value: Any) -> Any:
        """Set one parameter through the node's set_parameters service: its result."""
        future = self.client.set_parameters([self._parameter(name, value=value)])
        self.spin_until(future.done, f"the answer to setting {name}")
        [result] = future.result().results
        return result

    def get(self, name: str) -> Any:
        """The value get_parameters returns."""
        from rclpy.parameter import parameter_value_to_python

        future = self.client.get_parameters([name])
        self.spin_until(future.done, f"the value of {name}")
        [value] = future.result().values
        return parameter_value_to_python(value)

    def log_line(self, *parts: str) -> str:
        """The planner's first /rosout line that has every part (waits for it)."""

        def found() -> str | None:
            return next((m for m in self.logs if all(p in m for p in parts)), None)

        self.spin_until(lambda: found() is not None, f"a log line with {parts}; got {self.logs}")
        line = found()
        assert line is not None
        return line

    def cmd_vel(self, x: float, y: float = 0.0) -> None:
        msg = self._twist()
        msg.linear.x, msg.linear.y = x, y
        self.cmd_pub.publish(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def steps(ros_context: Any) -> Iterator[Harness]:
    """The experiment's fixed walk (steps mode), CIPM, 8 steps."""
    h = Harness(ros_context, {"model": "cipm", "gait.num_steps": 8, "start_delay": 0.2})
    h.run_until(0.5)
    yield h
    h.close()


@pytest.fixture
def velocity(ros_context: Any) -> Iterator[Harness]:
    """Velocity mode, one step ahead (config/planner_velocity.yaml), CIPM."""
    h = Harness(ros_context, {"model": "cipm", "walk_mode": "velocity", "steps_ahead": 1,
                              "start_delay": 0.2})
    h.run_until(0.5)
    yield h
    h.close()


def test_a_reversal_of_the_fixed_walk_is_refused_with_the_planners_reason(
    steps: Harness,
) -> None:
    """gait.step_length -0.1 in steps mode: refused, reason = the planner's; value kept."""
    result = steps.set("gait.step_length", -0.1)
    assert not result.successful
    assert "reverses the walk" in result.reason and "stop first" in result.reason
    assert steps.get("gait.step_length") == 0.1
    assert steps.node.walk.planner.gait.step_length == 0.1
    steps.run_until(1.5)
    assert not [m for m in steps.logs if "not applied" in m]


def test_an_inactive_models_unreachable_height_is_refused(steps: Harness) -> None:
    """lipm.com_height 0.5 m while CIPM walks: refused as LIPM would be; the value stays."""
    before = steps.get("lipm.com_height")
    result = steps.set("lipm.com_height", 0.5)
    assert not result.successful
    assert "as if lipm were the active model" in result.reason
    assert "com_height 0.5 m" in result.reason and "cannot reach" in result.reason
    assert steps.get("lipm.com_height") == before


def test_an_inactive_models_height_the_robot_cannot_walk_is_refused(steps: Harness) -> None:
    """lipm.com_height 0.21 m (the point mass reaches it; the knee would bend too little)."""
    result = steps.set("lipm.com_height", 0.21)
    assert not result.successful
    assert "the robot cannot walk this gait" in result.reason and "knee" in result.reason
    assert steps.get("lipm.com_height") == pytest.approx(0.205)
    assert steps.set("robot_check", False).successful  # without it: the reach check only
    assert steps.set("lipm.com_height", 0.21).successful


def test_a_valid_change_is_accepted_and_the_log_says_from_which_step(steps: Harness) -> None:
    """Setting model lipm: accepted; the log names the next unplanned step, then LIPM."""
    walk = steps.node.walk
    first = walk.planner.next_step_index
    assert steps.set("model", "lipm").successful
    assert steps.get("model") == "lipm"
    steps.log_line("model = lipm", f"from step {first}:", "model lipm")
    steps.run_until(2.5)
    assert walk.planner.model.name == "lipm"


def test_an_inactive_models_valid_change_is_kept_for_it(steps: Harness) -> None:
    """lipm.com_height 0.2 m while CIPM walks: accepted, kept for LIPM; CIPM walks on."""
    assert steps.set("lipm.com_height", 0.2).successful
    steps.log_line("lipm.com_height = 0.2", "kept for model lipm", "the active model is cipm")
    assert steps.node.walk.planner.model.name == "cipm"
    assert steps.set("model", "lipm").successful
    assert steps.node.walk.planner.model.parameters.com_height == 0.2


def test_velocity_mode_keeps_its_commanded_speed_through_a_model_change(
    velocity: Harness,
) -> None:
    """0.1 m/s, then model lipm: every step after it is 0.1 m/s x T; the stop logs that step."""
    velocity.cmd_vel(0.1)
    velocity.run_until(3.0)
    walk = velocity.node.walk
    assert not walk.planner.standing
    assert velocity.set("model", "lipm").successful
    first = walk.planner.next_step_index
    velocity.run_until(7.0)
    after = [g for i, g in velocity.planned.items() if i >= first]
    assert len(after) >= 4
    assert [g.step_length for g in after] == pytest.approx([0.1 * SLOW_PERIOD] * len(after))
    velocity.cmd_vel(0.0)
    velocity.run_until(7.2)
    velocity.log_line("(stopping)", f"step_length {0.1 * SLOW_PERIOD:.4f} m")


def test_velocity_mode_keeps_its_commanded_speed_through_a_gait_change(
    velocity: Harness,
) -> None:
    """0.1 m/s, then step_period 0.7 s: the steps after it are 0.07 m (the same speed)."""
    velocity.cmd_vel(0.1)
    velocity.run_until(3.0)
    walk = velocity.node.walk
    assert velocity.set("gait.step_period", 0.7).successful
    first = walk.planner.next_step_index
    velocity.log_line("gait.step_period = 0.7", f"from step {first}:", "step_length 0.0700 m")
    velocity.run_until(7.0)
    after = [g for i, g in velocity.planned.items() if i >= first]
    assert len(after) >= 4
    assert [g.speed for g in after] == pytest.approx([0.1] * len(after))


def test_velocity_mode_refuses_the_step_cmd_vel_sets(velocity: Harness) -> None:
    """gait.step_length in velocity mode would never take effect: refused, naming /cmd_vel."""
    result = velocity.set("gait.step_length", 0.12)
    assert not result.successful and "/cmd_vel sets the step" in result.reason
    assert velocity.get("gait.step_length") == 0.1
    num = velocity.set("gait.num_steps", 10)
    assert not num.successful and "gait.num_steps" in num.reason


def test_start_delay_is_refused_once_the_walk_is_scheduled(steps: Harness) -> None:
    """start_delay after the first clock reading would never take effect: refused."""
    result = steps.set("start_delay", 1.0)
    assert not result.successful and "start_delay 1.0 s would not take effect" in result.reason
    assert steps.get("start_delay") == 0.2


def test_a_walk_that_is_over_refuses_every_change(ros_context: Any) -> None:
    """After the last chunk is planned nothing takes effect: refused, saying so."""
    h = Harness(ros_context, {"model": "cipm", "gait.num_steps": 2, "start_delay": 0.2})
    try:
        h.run_until(1.0)
        assert h.node.walk.finished
        result = h.set("steps_ahead", 3)
        assert not result.successful and "the walk is over" in result.reason
        assert h.get("steps_ahead") == 2
    finally:
        h.close()


def test_a_change_while_a_set_off_is_pending_is_refused(velocity: Harness) -> None:
    """Between a /cmd_vel set-off and its planning, a change would be dropped: refused."""
    velocity.cmd_vel(0.1)
    velocity.spin_until(lambda: velocity.node.walk.planner.next_stance is not None,
                        "the set-off to be commanded")
    result = velocity.set("gait.swing_height", 0.03)
    assert not result.successful and "set-off is pending" in result.reason
    assert velocity.get("gait.swing_height") == 0.025
    velocity.run_until(2.0)  # the set-off is planned
    assert velocity.set("gait.swing_height", 0.03).successful


def test_the_closed_loop_settings_are_read_only(steps: Harness) -> None:
    """feedback.enabled and feedback.loop.* are read at start-up: a set is refused."""
    for name, value in (("feedback.enabled", True), ("feedback.loop.control_period", 0.02)):
        result = steps.set(name, value)
        assert not result.successful and "read-only" in result.reason, name
    assert steps.get("feedback.enabled") is False
    assert steps.set("feedback.replan_delay", 0.02).successful  # read at every replan


def test_setting_the_value_a_parameter_has_is_accepted_after_the_walk(ros_context: Any) -> None:
    """A set that changes nothing is answered successful, even once nothing is planned."""
    h = Harness(ros_context, {"model": "cipm", "gait.num_steps": 2, "start_delay": 0.2})
    try:
        h.run_until(1.0)
        assert h.node.walk.finished
        assert h.set("steps_ahead", 2).successful
    finally:
        h.close()


def test_a_longer_step_the_robot_cannot_walk_names_the_longest_it_can(steps: Harness) -> None:
    """gait.step_length 0.12 m refused with the sim time and the longest accepted step.

    That step is accepted; 1 mm longer is refused. The log says the same as the reason.
    """
    result = steps.set("gait.step_length", 0.12)
    assert not result.successful
    found = re.search(r"refused at t = ([0-9.]+) s: .*longest gait.step_length accepted now is "
                      r"([0-9.]+) m", result.reason)
    assert found is not None, result.reason
    assert float(found.group(1)) == pytest.approx(steps.time, abs=0.05)
    longest = float(found.group(2))
    assert 0.1 <= longest < 0.12
    steps.log_line("gait.step_length = 0.12 refused at t =", "longest gait.step_length")
    assert not steps.set("gait.step_length", round(longest + 0.001, 3)).successful
    assert steps.set("gait.step_length", longest).successful


def test_a_refused_cmd_vel_names_the_sim_time_and_the_fastest_speed(velocity: Harness) -> None:
    """/cmd_vel 0.15 m/s at the slow preset: the warning says when and what is accepted."""
    velocity.cmd_vel(0.15)
    line = velocity.log_line("cmd_vel refused at t = 0.5", "fastest linear.x accepted now is")
    found = re.search(r"accepted now is ([0-9.]+) m/s", line)
    assert found is not None and 0.125 <= float(found.group(1)) < 0.15


def test_the_start_up_line_names_the_feet(ros_context: Any) -> None:
    """The walk's first log line says flat or heel-toe feet, with the angles."""
    from cipm_core.gait.foot_motion import HEEL_TOE

    rotation = {f"foot_rotation.{k}": v for k, v in dataclasses.asdict(HEEL_TOE).items()}
    h = Harness(ros_context, {"model": "lipm", "start_delay": 0.2, **rotation})
    try:
        h.run_until(0.3)
        h.log_line("walk starts at t = ", "model lipm, heel-toe feet (heel strike 12.0 deg, "
                   "toe-off 8.0 deg)", "20 steps of 0.1000 m")
    finally:
        h.close()

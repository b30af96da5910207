"""Experiment command: config parsing, offline bags that the report reads back exactly."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from cipm_core.errors import ParameterError
from cipm_core.gait import POINT_MASS_ONLY, CipmParameters, GaitParameters, plan_walk
from cipm_core.robot.kinematics import RobotKinematics
from cipm_msgs_py import names
from cipm_tools.experiment import (
    PAPER_CONFIG,
    Walk,
    config_from_mapping,
    load_config,
    write_walk_bag,
)
from cipm_tools.report import load_run, summarize


def test_paper_config_is_the_paper_experiment() -> None:
    """Default: CIPM, LIPM, IPM at the paper's two walks, 20 steps, through ROS."""
    assert set(PAPER_CONFIG.models) == {"cipm", "lipm", "ipm"}
    assert PAPER_CONFIG.walks == (Walk(0.10, 0.8), Walk(0.12, 0.6))
    assert PAPER_CONFIG.steps == 20
    assert PAPER_CONFIG.pipeline == "ros"
    assert PAPER_CONFIG.feet == ("flat", "heeltoe")  # the paper's gait and the heel-toe one


def test_heel_toe_section_reads_degrees_and_seconds() -> None:
    """heel_toe angles are given in degrees, windows in seconds; feet may be one string."""
    config = config_from_mapping(
        {"feet": "heeltoe", "heel_toe": {"toe_off_angle_deg": 8, "heel_strike_after": 0.04}}
    )
    assert config.feet == ("heeltoe",)
    assert config.heel_toe.toe_off_angle == pytest.approx(math.radians(8.0))
    assert config.heel_toe.heel_strike_after == 0.04
    assert config.rule_for("heeltoe").foot_rotation == config.heel_toe
    assert config.rule_for("flat").foot_rotation.flat


def test_config_walks_grid_and_speeds(tmp_path: Path) -> None:
    """Explicit walks (by S or by v), plus an S x T grid, from YAML and from JSON."""
    data = {
        "models": ["lipm", "cipm"],
        "walks": [{"speed": 0.2, "step_period": 0.6}],
        "step_lengths": [0.08, 0.1],
        "step_periods": [0.8],
        "steps": 6,
    }
    (tmp_path / "c.json").write_text(json.dumps(data))
    yaml_text = "\n".join(
        [
            "models: [lipm, cipm]",
            "walks:",
            "  - {speed: 0.2, step_period: 0.6}",
            "step_lengths: [0.08, 0.1]",
            "step_periods: [0.8]",
            "steps: 6",
        ]
    )
    (tmp_path / "c.yaml").write_text(yaml_text)
    for name in ("c.json", "c.yaml"):
        config = load_config(tmp_path / name)
        assert config.models == ("lipm", "cipm")
        assert [(w.step_length, w.step_period) for w in config.walks] == [
            pytest.approx((0.12, 0.6)),
            (0.08, 0.8),
            (0.1, 0.8),
        ]
        assert config.steps == 6


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"models": ["zmp"]}, "models"),
        ({"pipeline": "gazebo"}, "pipeline"),
        ({"steps": 1}, "steps"),
        ({"step_lengths": [0.1]}, "step_periods"),
        ({"walks": [{"step_period": 0.8}]}, "step_length or speed"),
        ({"colour": "red"}, "unknown config keys"),
        ({"walks": [{"step_length": -0.1, "step_period": 0.8}]}, "step_length"),
        ({"feet": ["flat", "tiptoe"]}, "feet"),
        ({"heel_toe": {"toe_off_angle_deg": 95}}, "toe_off_angle"),
        ({"heel_toe": {"toe_off_before": 0.0}}, "toe_off_before"),
        ({"heel_toe": {"toe_angle": 10}}, "unknown heel_toe keys"),
        ({"heel_toe": {"toe_off_angle_deg": 0, "heel_strike_angle_deg": 0}}, "heel_toe"),
        ({"engine": "ode"}, "engine"),
        ({"solver_iterations": 0}, "solver_iterations"),
        ({"solver_iterations": 2.5}, "solver_iterations"),
    ],
)
def test_bad_config_rejected(data: dict[str, object], match: str) -> None:
    """Each invalid config raises ParameterError naming what is wrong."""
    with pytest.raises(ParameterError, match=match):
        config_from_mapping(data)


def test_engine_and_solver_reach_every_simulated_walk() -> None:
    """The engine and solver_iterations set the cases', the sweeps' and the bridge's simulator."""
    from cipm_sim_bridge.backend import SimulationConfig, heel_toe_simulation
    from cipm_tools.experiment import build_parser

    default = config_from_mapping({})
    assert default.simulation(True) is None and default.simulation(False) is None
    assert default.bridge_parameters() == {}
    config = config_from_mapping({"engine": "mujoco", "solver_iterations": 200})
    flat = SimulationConfig(engine="mujoco", solver_iterations=200)
    assert config.simulation(True) == flat
    assert config.simulation(False) == heel_toe_simulation(flat)
    assert config.bridge_parameters() == {"engine": "mujoco", "solver_iterations": 200}
    args = build_parser().parse_args(["--engine", "mujoco", "--solver-iterations", "100"])
    assert (args.engine, args.solver_iterations) == ("mujoco", 100)


@pytest.fixture(scope="module")
def offline_bag(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    from cipm_tools.offline_walk import run_planned_walk

    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=3)
    result = run_planned_walk(plan_walk(gait, CipmParameters(radius=0.2105),
                                        feasibility=POINT_MASS_ONLY))
    meta = {"cipm.model": "cipm", "cipm.step_length": "0.1", "cipm.step_period": "0.8"}
    bag = write_walk_bag(result, tmp_path_factory.mktemp("offline") / "cipm", meta)
    return result, bag


def test_offline_bag_efforts_integrate_to_simulator_totals(offline_bag) -> None:  # type: ignore[no-untyped-def]
    """The bag's /joint_states efforts give the simulator's own |torque| integrals."""
    result, bag = offline_bag
    summary = summarize(load_run(bag))
    expected = result.abs_torque_integral_per_joint
    assert summary.torque_integral[("total", "all")] == pytest.approx(expected.sum(), rel=1e-9)
    knees = [result.joint_names.index(j) for j in ("l_knee", "r_knee")]
    assert summary.torque_integral[("knee", "all")] == pytest.approx(
        expected[knees].sum(), rel=1e-9
    )


def test_offline_bag_phase_rule_matches_plan(offline_bag) -> None:  # type: ignore[no-untyped-def]
    """The report's phase rule (reference feet) gives the planned single-support time."""
    from cipm_tools.report import phase_at

    result, bag = offline_bag
    run = load_run(bag)
    phase = phase_at(run, run.joint_time)
    planned = np.asarray(result.support_phase)
    assert np.mean(phase == planned) > 0.995


def test_offline_bag_holds_contract_topics(offline_bag) -> None:  # type: ignore[no-untyped-def]
    """Every topic of the contract (docs/contract.md) is in the bag with the contract's type."""
    _, bag = offline_bag
    with AnyReader([bag]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
    for topic in (
        names.JOINT_STATES_TOPIC,
        names.ODOM_TOPIC,
        names.ZMP_MEASURED_TOPIC,
        names.GAIT_REFERENCE_TOPIC,
        names.JOINT_COMMANDS_TOPIC,
        names.ENERGY_TOTALS_TOPIC,
        names.ROBOT_DESCRIPTION_TOPIC,
    ):
        assert topics[topic] == names.TOPIC_TYPES[topic]


def test_offline_bag_monitor_totals_agree(offline_bag) -> None:  # type: ignore[no-untyped-def]
    """The bag's /energy/totals (energy library) equals the report's total integral."""
    _, bag = offline_bag
    summary = summarize(load_run(bag))
    monitor = summary.metrics()["monitor_tau_int_total_Nms"]
    assert monitor == pytest.approx(summary.torque_integral[("total", "all")], rel=1e-6)


@pytest.mark.ros
def test_clock_progress_says_a_line_at_every_tenth(
    ros_env: dict[str, str], ros_context: Any
) -> None:
    """The progress bar of a ROS case says one line per new 10 % of the planned sim time."""
    import rclpy
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock

    from cipm_msgs_py.convert import clock_msg
    from cipm_tools.experiment import ClockProgress

    lines: list[str] = []
    node = rclpy.create_node("test_progress_clock", context=ros_context)
    publisher = node.create_publisher(Clock, names.CLOCK_TOPIC, QoSProfile(depth=10))

    def wait(condition: Any, what: str) -> None:
        deadline = time.monotonic() + 30.0
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out waiting for {what}; lines {lines}")
            time.sleep(0.02)

    # Times and whether each starts a new tenth (a line) of the 1 s walk.
    times = [(0.0, True), (0.05, False), (0.12, True), (0.26, True), (0.57, True),
             (0.93, True), (1.0, True), (1.5, False)]
    try:
        with ClockProgress(ros_env, 1.0, lines.append):
            wait(lambda: publisher.get_subscription_count() > 0, "the progress subscriber")
            expected = 0
            for t, new_line in times:
                publisher.publish(clock_msg(t))
                if not new_line:
                    time.sleep(0.1)
                    continue
                expected += 1

                def said(count: int = expected, t: float = t) -> bool:
                    if len(lines) < count:
                        publisher.publish(clock_msg(t))  # best effort: send it again
                        time.sleep(0.02)
                    return len(lines) >= count

                wait(said, f"the line of sim time {t}")
    finally:
        node.destroy_node()
    sims = [line.split(" sim ")[1].split(" s of")[0].strip() for line in lines]
    assert sims == ["0.0", "0.1", "0.3", "0.6", "0.9", "1.0"]
    assert all(line.endswith("of 1.0 s") for line in lines)


@pytest.mark.slow
def test_rotation_sweep_starts_at_the_flat_gait(kinematics: RobotKinematics) -> None:
    """Scale 0 is the flat gait: the rule's flat heights; the preset's are higher for both."""
    from cipm_core.fairness import FairnessRule, highest_feasible
    from cipm_tools.experiment import rotation_sweep

    walk = Walk(0.12, 0.6)
    sweep = rotation_sweep(walk, PAPER_CONFIG, kinematics, 3, lambda line: None, (0.0, 1.0))
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=3)
    flat = highest_feasible(gait, "cipm", kinematics, FairnessRule()).value
    assert sweep.toe_off_deg.tolist() == [0.0, pytest.approx(8.0)]
    assert sweep.cipm_radius[0] == pytest.approx(flat, abs=1e-12)
    assert sweep.cipm_radius[1] > sweep.cipm_radius[0]
    assert sweep.lipm_height[1] > sweep.lipm_height[0]
    assert np.all(np.isfinite(sweep.knee_ssp_ratio)) and np.all(np.isfinite(sweep.total_ratio))

"""Contract of the MuJoCo backend, and the engine choice; the cheap checks run on both engines.

The standing robot is simulated once per engine (module fixture ``standing``) and read by the
standing tests; the 6-step walk once (``mujoco_walk``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import robot_model
from static_torques import static_joint_torques

from cipm_core.errors import ParameterError, SimulationError
from cipm_core.gait import CipmParameters, GaitParameters
from cipm_core.robot import JOINT_NAMES
from cipm_sim_bridge.backend import (
    ENGINES,
    Backend,
    ExternalPush,
    JointCommand,
    Observation,
    SimulationConfig,
)
from cipm_sim_bridge.engines import make_backend
from cipm_sim_bridge.mujoco_backend import MujocoBackend
from cipm_sim_bridge.pybullet_backend import PyBulletBackend
from cipm_tools.offline_walk import WalkResult, run_walk

GRAVITY = 9.81  # [m/s^2]
STATIC_TORQUE_TOLERANCE = 0.005  # [N·m] measured: PyBullet within 1.0e-3, MuJoCo within 1e-6


def crouch(knee: float = 0.8, waist_pitch: float = 0.0) -> np.ndarray:
    """Joint angles of a symmetric crouch with flat feet under an upright pelvis."""
    q = np.zeros(len(JOINT_NAMES))
    q[JOINT_NAMES.index("waist_pitch")] = waist_pitch
    for side in ("l", "r"):
        q[JOINT_NAMES.index(f"{side}_hip_pitch")] = -knee / 2
        q[JOINT_NAMES.index(f"{side}_knee")] = knee
        q[JOINT_NAMES.index(f"{side}_ankle_pitch")] = -knee / 2
    return q


def hold(sim: Backend, q: np.ndarray, seconds: float) -> Observation:
    """Hold the joint targets ``q`` for ``seconds`` and return the last observation."""
    command = JointCommand(q)
    observation = None
    for _ in range(int(round(seconds / sim.dt))):
        observation = sim.step(command)
    assert observation is not None
    return observation


@dataclass(frozen=True)
class Standing:
    """One engine's robot after 1 s standing still in a leaning crouch."""

    start: Observation
    end: Observation
    contacts: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    total_mass: float


STANDING_POSTURE = crouch(knee=0.9, waist_pitch=0.3)


@pytest.fixture(scope="module", params=ENGINES)
def standing(request: pytest.FixtureRequest) -> Standing:
    with make_backend(SimulationConfig(), request.param) as sim:
        assert isinstance(sim, MujocoBackend | PyBulletBackend)
        start = sim.reset(STANDING_POSTURE)
        end = hold(sim, STANDING_POSTURE, 1.0)
        return Standing(start, end, sim.foot_contact_points(), sim.total_mass)


@pytest.fixture(scope="module")
def mujoco_walk() -> WalkResult:
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=6)  # the slow preset
    return run_walk(CipmParameters(), gait, engine="mujoco")


# ------------------------------------------------------------------ the engine choice


def test_make_backend_builds_pybullet_by_default_and_mujoco_on_request() -> None:
    """Without an engine the factory builds PyBullet; engine 'mujoco' builds MuJoCo."""
    with make_backend() as default:
        assert isinstance(default, PyBulletBackend)
    with make_backend(SimulationConfig(engine="mujoco")) as chosen:
        assert isinstance(chosen, MujocoBackend)
    with make_backend(SimulationConfig(), "mujoco") as overridden:
        assert isinstance(overridden, MujocoBackend)


def test_an_unknown_engine_is_refused_naming_the_allowed_ones() -> None:
    """An engine outside ENGINES raises ParameterError listing pybullet and mujoco."""
    with pytest.raises(ParameterError, match="pybullet, mujoco"):
        SimulationConfig(engine="bullet")
    with pytest.raises(ParameterError, match="pybullet, mujoco"):
        make_backend(SimulationConfig(), "ode")


def test_the_gui_needs_pybullet() -> None:
    """gui=True with the MuJoCo engine is refused: that backend runs headless."""
    with pytest.raises(ParameterError, match="headless"):
        SimulationConfig(engine="mujoco", gui=True)


# ------------------------------------------------------------------ standing, both engines


def test_standing_torques_equal_the_static_torques_of_the_model(standing: Standing) -> None:
    """At rest every servo torque balances gravity and the ground forces (static_torques.py).

    Tolerance :data:`STATIC_TORQUE_TOLERANCE` (5 mN·m) on torques up to about 1 N·m.
    """
    expected = static_joint_torques(robot_model.kinematics(), standing.end, standing.contacts)
    assert np.abs(expected).max() > 0.3  # the posture loads the joints
    np.testing.assert_allclose(
        standing.end.joint_torques, expected, rtol=0.0, atol=STATIC_TORQUE_TOLERANCE
    )


def test_standing_robot_rests_on_both_flat_feet_carrying_its_weight(standing: Standing) -> None:
    """Held still, the robot neither sinks nor tips; both feet touch and carry m·g."""
    moved = standing.end.base_position_in_world - standing.start.base_position_in_world
    assert np.linalg.norm(moved) < 1e-3
    assert np.abs(standing.end.base_roll_pitch_yaw[:2]).max() < math.radians(0.5)
    weight = standing.total_mass * GRAVITY
    assert standing.end.total_contact_force_in_world[2] == pytest.approx(weight, rel=1e-3)
    for force, normals in (
        (standing.end.left_foot_force_in_world, standing.contacts[1]),
        (standing.end.right_foot_force_in_world, standing.contacts[3]),
    ):
        assert force[2] > 0.3 * weight
        assert len(normals) >= 3 and np.all(normals > 0.0)  # a flat sole: its corners
    assert np.abs(standing.end.total_contact_force_in_world[:2]).max() < 0.01 * weight


def test_standing_imu_reads_gravity_up_and_no_rotation(standing: Standing) -> None:
    """At rest the accelerometer reads +g along the pelvis z axis and the gyroscope zero."""
    imu = standing.end.imu
    assert imu.linear_acceleration == pytest.approx([0.0, 0.0, GRAVITY], abs=0.02)
    assert np.abs(imu.angular_velocity).max() < 0.01


def test_standing_zmp_lies_under_the_com(standing: Standing) -> None:
    """Standing still, the measured ZMP (centre of pressure) is under the COM."""
    zmp = standing.end.zmp_in_world
    assert zmp[:2] == pytest.approx(standing.end.com_position_in_world[:2], abs=2e-3)
    assert zmp[2] == 0.0


@pytest.mark.parametrize("engine", ENGINES)
def test_push_is_carried_by_ground_friction(engine: str) -> None:
    """A steady push on the trunk is balanced by the ground: friction -F, the CoP ahead.

    In equilibrium the ground force is -F and the CoP moves ahead of the COM by
    F h / (m g), h the height of the point the push acts on (the trunk COM).
    """
    force = 2.0  # [N]
    push = ExternalPush(start_time=0.3, duration=1.0, force_in_world=(force, 0.0, 0.0))
    with make_backend(SimulationConfig(pushes=(push,)), engine) as sim:
        assert isinstance(sim, MujocoBackend | PyBulletBackend)
        sim.reset(crouch())
        before = hold(sim, crouch(), 0.3)
        during = hold(sim, crouch(), 0.6)
        height = sim.link_frame_and_com_in_world("torso")[1][2]
        mass = sim.total_mass
    assert before.total_contact_force_in_world[0] == pytest.approx(0.0, abs=0.01)
    assert during.total_contact_force_in_world[0] == pytest.approx(-force, abs=0.02)
    shift = during.zmp_in_world[0] - during.com_position_in_world[0]
    assert shift == pytest.approx(force * height / (mass * GRAVITY), rel=0.05)


@pytest.mark.parametrize("engine", ENGINES)
def test_reported_torque_saturates_at_the_effort_limit(engine: str) -> None:
    """A far-off target drives the servo exactly to its effort limit, and no further."""
    with make_backend(SimulationConfig(effort_scale=0.1), engine) as sim:
        assert isinstance(sim, MujocoBackend | PyBulletBackend)
        sim.reset(crouch())
        q = crouch()
        index = JOINT_NAMES.index("waist_roll")
        q[index] += 0.3
        observation = sim.step(JointCommand(q))
        limit = sim.effort_limits[index]
    assert limit == pytest.approx(0.3)  # 0.1 x the URDF's 3 N·m
    assert observation.joint_torques[index] == pytest.approx(limit, rel=1e-6)


# ------------------------------------------------------------------ MuJoCo


def test_joint_names_follow_the_contract() -> None:
    """The MuJoCo backend's joint order is the contract's JOINT_NAMES order."""
    with MujocoBackend() as sim:
        assert sim.joint_names == JOINT_NAMES
        assert sim.total_mass == pytest.approx(3.4)


def test_reset_puts_both_soles_flat_on_the_ground() -> None:
    """After reset both sole frames are at z = 0, flat, at the requested pelvis pose."""
    with MujocoBackend() as sim:
        observation = sim.reset(crouch(), base_xy_in_world=(0.3, -0.2), base_yaw=0.5)
        left, left_q, right, right_q = sim.sole_poses_in_world()
    assert left[2] == pytest.approx(0.0, abs=1e-9)
    assert right[2] == pytest.approx(0.0, abs=1e-9)
    for quaternion in (left_q, right_q):
        assert quaternion[:2] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert observation.base_position_in_world[:2] == pytest.approx([0.3, -0.2], abs=1e-9)
    assert observation.base_roll_pitch_yaw[2] == pytest.approx(0.5, abs=1e-9)
    assert observation.time == 0.0 and observation.step_count == 0
    assert np.all(observation.joint_torques == 0.0)
    assert np.all(np.isnan(observation.zmp_in_world))


def test_free_fall_drops_the_robot_with_g() -> None:
    """Lifted off the ground, the robot falls with g: v = -g t, and its IMU reads zero.

    MuJoCo's semi-implicit Euler step gives v_n = -g n dt and z_n = z_0 - g dt^2 n (n + 1) / 2
    exactly; the servos hold the posture, so the base falls with the COM.
    """
    with MujocoBackend() as sim:
        start = sim.reset(crouch())
        sim.data.qpos[2] += 0.5  # the free joint's z: lift the robot 0.5 m
        mujoco.mj_forward(sim.model, sim.data)
        n = 100
        end = hold(sim, crouch(), n * sim.dt)
        dt = sim.dt
    fallen = start.com_position_in_world[2] + 0.5 - end.com_position_in_world[2]
    assert fallen == pytest.approx(GRAVITY * dt**2 * n * (n + 1) / 2, rel=1e-9)
    assert end.base_linear_velocity_in_world[2] == pytest.approx(-GRAVITY * n * dt, rel=1e-9)
    assert np.abs(end.imu_linear_acceleration_in_base).max() < 1e-9
    assert np.all(end.total_contact_force_in_world == 0.0)
    assert np.all(np.isnan(end.zmp_in_world))


def test_trunk_com_offset_moves_the_simulated_com() -> None:
    """A 4 cm forward trunk COM offset moves the whole-body COM by m_trunk / m * 4 cm."""
    moved_config = SimulationConfig(trunk_com_offset=(0.04, 0.0, 0.0))
    with MujocoBackend() as nominal, MujocoBackend(moved_config) as moved:
        a = nominal.reset(crouch())
        b = moved.reset(crouch())
        share = moved.link_mass("torso") / moved.total_mass
    shift = b.com_position_in_world - a.com_position_in_world
    assert shift == pytest.approx([0.04 * share, 0.0, 0.0], abs=1e-12)


def test_joint_damping_replaces_the_urdf_damping() -> None:
    """joint_damping sets every actuated joint's viscous damping; None keeps the URDF's 0.05."""
    with MujocoBackend() as urdf, MujocoBackend(SimulationConfig(joint_damping=0.3)) as set_:
        for sim, expected in ((urdf, 0.05), (set_, 0.3)):
            dofs = [sim.model.jnt_dofadr[sim.model.joint(name).id] for name in JOINT_NAMES]
            assert sim.model.dof_damping[dofs] == pytest.approx([expected] * len(dofs))


def test_two_identical_runs_give_identical_observations() -> None:
    """Lockstep determinism: the same commands (a wobble, a push) give bit-identical states."""
    push = ExternalPush(start_time=0.05, duration=0.05, force_in_world=(3.0, -2.0, 0.0))
    wobble = crouch()
    wobble[JOINT_NAMES.index("waist_roll")] = 0.2
    wobble[JOINT_NAMES.index("l_hip_roll")] = 0.05
    runs = []
    for _ in range(2):
        with MujocoBackend(SimulationConfig(pushes=(push,))) as sim:
            sim.reset(crouch())
            runs.append([sim.step(JointCommand(wobble)) for _ in range(100)])
    for first, second in zip(*runs, strict=True):
        for name in Observation.__dataclass_fields__:
            assert np.array_equal(
                np.asarray(getattr(first, name)), np.asarray(getattr(second, name)), equal_nan=True
            ), name


def test_reset_starts_the_same_run_again() -> None:
    """A second reset of the same backend replays the first run bit for bit."""
    wobble = crouch()
    wobble[JOINT_NAMES.index("waist_pitch")] = 0.2
    with MujocoBackend() as sim:
        sim.reset(crouch())
        first = hold(sim, wobble, 0.1)
        sim.reset(crouch())
        second = hold(sim, wobble, 0.1)
    assert np.array_equal(first.joint_torques, second.joint_torques)
    assert np.array_equal(first.base_position_in_world, second.base_position_in_world)


def test_misuse_raises() -> None:
    """Step before reset, a wrong-sized or non-finite command, use after close: errors."""
    sim = MujocoBackend()
    with pytest.raises(SimulationError, match="before reset"):
        sim.step(JointCommand(crouch()))
    sim.reset(crouch())
    with pytest.raises(SimulationError, match="shape"):
        sim.step(JointCommand(np.zeros(11)))
    bad = crouch()
    bad[0] = math.nan
    with pytest.raises(SimulationError, match="NaN"):
        sim.step(JointCommand(bad))
    sim.close()
    with pytest.raises(SimulationError, match="closed"):
        sim.reset(crouch())


def test_reset_refuses_tilted_feet() -> None:
    """Joint angles that tilt a sole under an upright pelvis are refused at reset."""
    q = crouch()
    q[JOINT_NAMES.index("l_ankle_roll")] = 0.1
    with MujocoBackend() as sim, pytest.raises(SimulationError, match="tilted"):
        sim.reset(q)


def test_unknown_push_link_raises() -> None:
    """A push on a link the robot does not have is refused when the backend is built."""
    push = ExternalPush(start_time=0.0, duration=0.1, force_in_world=(1.0, 0.0, 0.0),
                        link_name="tail")
    with pytest.raises(SimulationError, match="tail"):
        MujocoBackend(SimulationConfig(pushes=(push,)))


def test_a_missing_urdf_is_refused(tmp_path: Path) -> None:
    """A urdf_path that does not exist raises SimulationError naming it."""
    missing = tmp_path / "nothing.urdf"
    with pytest.raises(SimulationError, match="nothing.urdf"):
        MujocoBackend(SimulationConfig(urdf_path=str(missing)))


def test_six_step_cipm_walk_does_not_fall(mujoco_walk: WalkResult) -> None:
    """The offline pipeline walks 6 steps of the slow CIPM walk on MuJoCo without a fall."""
    summary = mujoco_walk.summary
    assert summary.succeeded, summary.failure
    assert not summary.fell
    assert abs(summary.distance_error_ratio) < 0.15


def test_six_step_walk_torques_stay_within_the_effort_limits() -> None:
    """With a third of the effort limits the servos saturate, and no torque exceeds its limit.

    The limits are then 1 N·m (waist) and 2 N·m (legs). A step whose servo would exceed its
    limit is taken again with that servo at its limit (MujocoBackend.servo_repeats).
    """
    config = SimulationConfig(effort_scale=1.0 / 3.0)
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=6)
    result = run_walk(CipmParameters(), gait, config, engine="mujoco")
    limits = np.array([3.0, 3.0] + [6.0] * 10) / 3.0
    torques = np.abs(result.joint_torques)
    assert np.all(torques <= limits * (1.0 + 1e-12))
    assert np.any(torques >= limits * (1.0 - 1e-12))  # the limits were reached


def test_bridge_node_builds_the_engine_its_parameter_names(ros_context: Any) -> None:
    """sim_bridge_node with engine:=mujoco simulates with MuJoCo; by default with PyBullet."""
    from rclpy.parameter import Parameter

    from cipm_sim_bridge.sim_bridge_node import SimBridgeNode

    cases = (([], PyBulletBackend), ([Parameter("engine", value="mujoco")], MujocoBackend))
    for overrides, expected in cases:
        node = SimBridgeNode(context=ros_context, parameter_overrides=overrides)
        try:
            assert isinstance(node._backend, expected)
            assert node.get_parameter("engine").value == (
                "mujoco" if expected is MujocoBackend else "pybullet"
            )
        finally:
            node.destroy_node()  # closes the backend

"""Contract of the PyBullet backend: reset, stepping, reported state, disturbances, misuse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cipm_core.errors import ParameterError, SimulationError
from cipm_core.robot import JOINT_NAMES
from cipm_sim_bridge.backend import ExternalPush, JointCommand, Observation, SimulationConfig
from cipm_sim_bridge.pybullet_backend import PyBulletBackend

GRAVITY = 9.81  # [m/s^2]


def crouch(knee: float = 0.8, waist_pitch: float = 0.0) -> np.ndarray:
    """Joint angles of a symmetric crouch with flat feet under an upright pelvis."""
    q = np.zeros(len(JOINT_NAMES))
    q[JOINT_NAMES.index("waist_pitch")] = waist_pitch
    for side in ("l", "r"):
        q[JOINT_NAMES.index(f"{side}_hip_pitch")] = -knee / 2
        q[JOINT_NAMES.index(f"{side}_knee")] = knee
        q[JOINT_NAMES.index(f"{side}_ankle_pitch")] = -knee / 2
    return q


def hold(sim: PyBulletBackend, q: np.ndarray, seconds: float) -> Observation:
    """Hold the joint targets ``q`` for ``seconds`` and return the last observation."""
    command = JointCommand(q)
    observation = None
    for _ in range(int(round(seconds / sim.dt))):
        observation = sim.step(command)
    assert observation is not None
    return observation


@pytest.fixture
def sim() -> PyBulletBackend:
    backend = PyBulletBackend(SimulationConfig())
    yield backend
    backend.close()


def test_joint_names_follow_the_contract(sim: PyBulletBackend) -> None:
    """The backend's joint order is the contract's JOINT_NAMES order."""
    assert sim.joint_names == JOINT_NAMES


def test_reset_puts_both_soles_flat_on_the_ground(sim: PyBulletBackend) -> None:
    """After reset both sole frames are at z = 0, flat, at the requested pelvis position."""
    observation = sim.reset(crouch(), base_xy_in_world=(0.3, -0.2))
    left, left_q, right, right_q = sim.sole_poses_in_world()
    assert left[2] == pytest.approx(0.0, abs=1e-6)
    assert right[2] == pytest.approx(0.0, abs=1e-6)
    for quaternion in (left_q, right_q):
        assert abs(quaternion[3]) == pytest.approx(1.0, abs=1e-9)
    assert observation.base_position_in_world[:2] == pytest.approx([0.3, -0.2], abs=1e-9)
    assert observation.time == 0.0 and observation.step_count == 0
    assert np.all(observation.joint_torques == 0.0)


def test_robot_rests_after_reset(sim: PyBulletBackend) -> None:
    """Held still, the robot neither sinks nor tips and the ground carries its weight."""
    start = sim.reset(crouch())
    end = hold(sim, crouch(), 1.0)
    moved = end.base_position_in_world - start.base_position_in_world
    assert np.linalg.norm(moved) < 1e-3
    assert np.abs(end.base_roll_pitch_yaw[:2]).max() < math.radians(0.5)
    weight = sim.total_mass * GRAVITY
    assert end.total_contact_force_in_world[2] == pytest.approx(weight, rel=0.01)
    assert end.left_foot_force_in_world[2] > 0.3 * weight
    assert end.right_foot_force_in_world[2] > 0.3 * weight


def test_step_advances_time_by_dt() -> None:
    """Every step advances the time by exactly one dt, counted in steps."""
    with PyBulletBackend(SimulationConfig(dt=0.001)) as sim:
        sim.reset(crouch())
        times = [sim.step(JointCommand(crouch())).time for _ in range(5)]
        assert times == [k * 0.001 for k in range(1, 6)]
        assert sim.step_count == 5


def test_standing_zmp_lies_between_the_feet_under_the_com(sim: PyBulletBackend) -> None:
    """Standing still, the measured ZMP is inside the feet's hull and under the COM."""
    sim.reset(crouch())
    observation = hold(sim, crouch(), 0.5)
    left, _, right, _ = sim.sole_poses_in_world()
    zmp = observation.zmp_in_world
    assert abs(zmp[0] - left[0]) < 0.045  # half the 0.09 m foot length
    assert right[1] - 0.025 < zmp[1] < left[1] + 0.025  # outer edges of the 0.05 m feet
    assert zmp[:2] == pytest.approx(observation.com_position_in_world[:2], abs=2e-3)


def test_reported_torque_balances_gravity_at_the_waist(sim: PyBulletBackend) -> None:
    """Leaning the trunk, the waist-pitch torque equals the gravity moment of the trunk."""
    q = crouch(waist_pitch=0.3)
    sim.reset(q)
    observation = hold(sim, q, 1.0)
    axis_point, _ = sim.link_frame_and_com_in_world("waist_link")
    moment = np.zeros(3)
    for link in ("waist_link", "torso"):  # everything the waist pitch joint carries
        _, com = sim.link_frame_and_com_in_world(link)
        moment += np.cross(com - axis_point, [0.0, 0.0, -sim.link_mass(link) * GRAVITY])
    torque = observation.joint_torques[JOINT_NAMES.index("waist_pitch")]
    assert moment[1] > 0.15  # the test leans the trunk enough to matter
    assert torque == pytest.approx(-moment[1], abs=0.01 + 0.02 * moment[1])


def test_reported_torque_saturates_at_the_effort_limit() -> None:
    """A far-off target drives the joint motor exactly to its effort limit, and no further."""
    with PyBulletBackend(SimulationConfig(effort_scale=0.1)) as sim:
        sim.reset(crouch())
        q = crouch()
        index = JOINT_NAMES.index("waist_roll")
        q[index] += 0.3
        observation = sim.step(JointCommand(q))
        limit = sim.effort_limits[index]
        assert limit == pytest.approx(0.3)  # 0.1 x the URDF's 3 N·m
        assert observation.joint_torques[index] == pytest.approx(limit, rel=1e-6)


def test_trunk_com_offset_moves_the_simulated_com() -> None:
    """A 4 cm trunk COM offset moves the whole-body COM by m_trunk / m_total x 4 cm."""
    with PyBulletBackend(SimulationConfig()) as nominal:
        com_nominal = nominal.reset(crouch()).com_position_in_world
    offset = SimulationConfig(trunk_com_offset=(0.04, 0.0, 0.0))
    with PyBulletBackend(offset) as shifted:
        com_shifted = shifted.reset(crouch()).com_position_in_world
        trunk_mass = shifted.link_mass("torso")
        assert shifted.total_mass == pytest.approx(3.4)
    assert trunk_mass == pytest.approx(0.85)
    expected = trunk_mass * 0.04 / 3.4
    assert com_shifted - com_nominal == pytest.approx([expected, 0.0, 0.0], abs=1e-9)


def test_base_link_frame_is_reported_not_the_inertial_frame() -> None:
    """With the pelvis COM off its link origin, the base pose is still the base_link frame."""
    config = SimulationConfig(trunk_link_name="base_link", trunk_com_offset=(0.02, 0.01, 0.03))
    with PyBulletBackend(config) as sim:
        observation = sim.reset(crouch(), base_xy_in_world=(0.1, 0.2), base_yaw=0.3)
        left, _, right, _ = sim.sole_poses_in_world()
        base = observation.base_position_in_world
        assert base[:2] == pytest.approx([0.1, 0.2], abs=1e-9)
        assert observation.base_roll_pitch_yaw == pytest.approx([0.0, 0.0, 0.3], abs=1e-9)
        # The soles sit symmetric about the pelvis origin, 0.06 m apart (the hip width);
        # PyBullet reports link poses in single precision.
        assert (left[:2] + right[:2]) / 2 == pytest.approx(base[:2], abs=1e-7)
        assert np.linalg.norm(left[:2] - right[:2]) == pytest.approx(0.06, abs=1e-7)
        moving = hold(sim, crouch(), 0.2)
        assert np.linalg.norm(moving.base_linear_velocity_in_world) < 0.01


def test_push_is_carried_by_ground_friction() -> None:
    """A steady push on the trunk is balanced by the ground: friction and a shifted CoP.

    In equilibrium the ground force is -F and the CoP moves ahead of the COM by
    F h / (m g), h the height of the point the push acts on (the trunk COM).
    """
    force = 2.0  # [N]
    push = ExternalPush(start_time=0.5, duration=2.0, force_in_world=(force, 0.0, 0.0))
    with PyBulletBackend(SimulationConfig(pushes=(push,))) as sim:
        sim.reset(crouch())
        before = hold(sim, crouch(), 0.5)
        during = hold(sim, crouch(), 1.0)
        height = sim.link_frame_and_com_in_world("torso")[1][2]
    assert before.total_contact_force_in_world[0] == pytest.approx(0.0, abs=0.01)
    assert during.total_contact_force_in_world[0] == pytest.approx(-force, abs=0.02)
    shift = during.zmp_in_world[0] - during.com_position_in_world[0]
    assert shift == pytest.approx(force * height / (sim.total_mass * GRAVITY), rel=0.05)


def test_two_backends_in_one_process_are_independent() -> None:
    """Interleaving two backends gives each the same results as running it alone."""
    q = crouch()
    wobble = q.copy()
    wobble[JOINT_NAMES.index("waist_roll")] = 0.2
    with PyBulletBackend() as alone:
        alone.reset(q)
        expected = hold(alone, wobble, 0.2).joint_torques
    with PyBulletBackend() as first, PyBulletBackend() as second:
        first.reset(q)
        second.reset(q)
        for _ in range(100):
            got = first.step(JointCommand(wobble))
            second.step(JointCommand(q))
    assert np.array_equal(got.joint_torques, expected)


def test_step_before_reset_raises(sim: PyBulletBackend) -> None:
    """Stepping a backend that was never reset is refused."""
    with pytest.raises(SimulationError, match="before reset"):
        sim.step(JointCommand(crouch()))


@pytest.mark.parametrize("size", [11, 13])
def test_wrong_command_size_raises(sim: PyBulletBackend, size: int) -> None:
    """A command with the wrong number of joints is refused."""
    sim.reset(crouch())
    with pytest.raises(SimulationError, match=r"expected \(12,\)"):
        sim.step(JointCommand(np.zeros(size)))


def test_non_finite_command_raises(sim: PyBulletBackend) -> None:
    """A command with NaN never reaches the simulator."""
    sim.reset(crouch())
    q = crouch()
    q[3] = math.nan
    with pytest.raises(SimulationError, match="NaN"):
        sim.step(JointCommand(q))
    assert sim.step_count == 0


def test_use_after_close_raises() -> None:
    """A closed backend refuses to reset or step; closing twice is harmless."""
    sim = PyBulletBackend()
    sim.close()
    sim.close()
    with pytest.raises(SimulationError, match="closed"):
        sim.reset(crouch())


def test_reset_refuses_tilted_feet(sim: PyBulletBackend) -> None:
    """Joint angles that do not give flat feet cannot be a standing start."""
    q = crouch()
    q[JOINT_NAMES.index("l_ankle_pitch")] += 0.2
    with pytest.raises(SimulationError, match="tilted"):
        sim.reset(q)


@pytest.mark.parametrize(
    "settings",
    [
        {"dt": 0.0},
        {"dt": math.nan},
        {"solver_iterations": 0},
        {"position_gain": 1.5},
        {"joint_damping": -0.1},
        {"trunk_com_offset": (0.0, math.inf, 0.0)},
        {"foot_spinning_friction": -0.001},
        {"foot_spinning_friction": 0.5},
        {"foot_spinning_friction": math.nan},
    ],
)
def test_invalid_config_raises(settings: dict[str, object]) -> None:
    """Out-of-range or non-finite settings are rejected when the config is built."""
    with pytest.raises(ParameterError):
        SimulationConfig(**settings)  # type: ignore[arg-type]


def test_unknown_push_link_raises() -> None:
    """A push on a link the robot does not have is refused when the backend is built."""
    push = ExternalPush(0.0, 0.1, force_in_world=(1.0, 0.0, 0.0), link_name="no_such_link")
    with pytest.raises(SimulationError, match="push link"):
        PyBulletBackend(SimulationConfig(pushes=(push,)))


def test_foot_spinning_friction_is_set_on_the_feet_only_and_is_off_by_default() -> None:
    """The heel-toe contact setting gives the foot links (and only them) spinning friction.

    The default leaves every link at PyBullet's 0: the flat-foot preset's world, unchanged.
    """
    import pybullet

    from cipm_sim_bridge.backend import HEEL_TOE_FOOT_SPINNING_FRICTION, heel_toe_simulation

    def spinning(backend: PyBulletBackend) -> dict[int, float]:
        cid, robot = backend.physics_client_id, backend._robot
        links = range(-1, pybullet.getNumJoints(robot, physicsClientId=cid))
        return {
            link: pybullet.getDynamicsInfo(robot, link, physicsClientId=cid)[7] for link in links
        }

    with PyBulletBackend(SimulationConfig()) as flat:
        assert set(spinning(flat).values()) == {0.0}
    config = heel_toe_simulation(SimulationConfig(solver_iterations=40))
    assert config.solver_iterations == 40  # the rest of the settings kept
    with PyBulletBackend(config) as heel_toe:
        for _ in range(2):  # also after a reset, which rebuilds the world
            values = spinning(heel_toe)
            feet = heel_toe._left_foot_links | heel_toe._right_foot_links
            assert {values[k] for k in feet} == {HEEL_TOE_FOOT_SPINNING_FRICTION}
            assert {v for k, v in values.items() if k not in feet} == {0.0}
            heel_toe.reset(crouch())

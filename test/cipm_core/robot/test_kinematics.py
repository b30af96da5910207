"""Tests of cipm_core.robot.kinematics: FK against PyBullet, analytic leg IK, errors."""

from __future__ import annotations

import numpy as np
import pybullet
import pytest
from scipy.spatial.transform import Rotation

from cipm_core.errors import JointLimitError, ParameterError, UnreachableError
from cipm_core.robot import default_urdf_path, load_robot_description, parse_urdf
from cipm_core.robot.kinematics import RobotKinematics, rotation_x, rotation_y


@pytest.fixture(scope="module")
def bullet():
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(
        str(default_urdf_path()), flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
    )
    yield client, body
    pybullet.disconnect(client)


def _random_configurations(model, n, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower_limits, model.upper_limits, (n, 12))
    base = rng.uniform(-1.0, 1.0, (n, 3))
    rotation = Rotation.random(n, random_state=seed).as_matrix()
    return q, base, rotation


def test_fk_matches_pybullet_link_frames(model, bullet):
    """For random joint angles and base poses, every URDF link frame matches PyBullet's."""
    client, body = bullet
    q, base, rotation = _random_configurations(model, 25, seed=3)
    frames = model.forward_kinematics(base, q, rotation)
    count = pybullet.getNumJoints(body, physicsClientId=client)
    infos = [pybullet.getJointInfo(body, j, physicsClientId=client) for j in range(count)]
    movable = [j for j, info in enumerate(infos) if info[2] != pybullet.JOINT_FIXED]
    assert pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[3] == pytest.approx(
        (0, 0, 0)
    ), "the base inertial frame must coincide with base_link for this comparison"
    worst_position = worst_rotation = 0.0
    for k in range(q.shape[0]):
        quaternion = Rotation.from_matrix(rotation[k]).as_quat()
        pybullet.resetBasePositionAndOrientation(body, base[k], quaternion, physicsClientId=client)
        for column, joint in enumerate(movable):
            pybullet.resetJointState(body, joint, q[k, column], physicsClientId=client)
        for joint, info in enumerate(infos):
            state = pybullet.getLinkState(
                body, joint, computeForwardKinematics=True, physicsClientId=client
            )
            name = info[12].decode()
            position_error = np.abs(np.array(state[4]) - frames.position(name)[k]).max()
            bullet_rotation = Rotation.from_quat(state[5]).as_matrix()
            rotation_error = np.abs(bullet_rotation - frames.rotation(name)[k]).max()
            worst_position = max(worst_position, position_error)
            worst_rotation = max(worst_rotation, rotation_error)
    assert worst_position < 1e-6
    assert worst_rotation < 1e-6


def test_com_matches_pybullet_link_inertial_frames(model, bullet):
    """The link COMs of the model equal PyBullet's link inertial-frame positions."""
    client, body = bullet
    q, base, rotation = _random_configurations(model, 5, seed=4)
    frames = model.forward_kinematics(base, q, rotation)
    coms = model.link_com_positions(frames)
    count = pybullet.getNumJoints(body, physicsClientId=client)
    infos = [pybullet.getJointInfo(body, j, physicsClientId=client) for j in range(count)]
    movable = [j for j, info in enumerate(infos) if info[2] != pybullet.JOINT_FIXED]
    for k in range(q.shape[0]):
        quaternion = Rotation.from_matrix(rotation[k]).as_quat()
        pybullet.resetBasePositionAndOrientation(body, base[k], quaternion, physicsClientId=client)
        for column, joint in enumerate(movable):
            pybullet.resetJointState(body, joint, q[k, column], physicsClientId=client)
        for joint, info in enumerate(infos):
            state = pybullet.getLinkState(
                body, joint, computeForwardKinematics=True, physicsClientId=client
            )
            index = frames.index(info[12].decode())
            np.testing.assert_allclose(state[0], coms[k, index], atol=1e-6)


def test_zero_posture_com_is_below_the_pelvis(model):
    """With all joints at zero the COM is on the pelvis vertical, below the hip axis."""
    frames = model.forward_kinematics(np.zeros((1, 3)), np.zeros((1, 12)))
    com = model.center_of_mass(frames)[0]
    assert com[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert -0.08 < com[2] < -0.02


def test_leg_geometry_is_read_from_the_urdf(model):
    """Thigh, shank, hip offset and ankle height come from the URDF joints."""
    description = load_robot_description()
    for side, leg in model.legs.items():
        assert leg.thigh_length == -description.joint(f"{side}_knee").origin_xyz[2]
        assert leg.shank_length == -description.joint(f"{side}_ankle_pitch").origin_xyz[2]
        assert leg.hip_in_pelvis == pytest.approx(description.joint(f"{side}_hip_roll").origin_xyz)


def test_longer_thigh_in_the_urdf_changes_the_model():
    """Editing the knee origin in the URDF text changes the model's thigh length."""
    text = load_robot_description().urdf_text.replace(
        '<origin xyz="0 0 -0.12" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n    <limit lower="0"',
        '<origin xyz="0 0 -0.13" rpy="0 0 0"/>\n    <axis xyz="0 1 0"/>\n    <limit lower="0"',
    )
    model = RobotKinematics(parse_urdf(text))
    assert model.legs["l"].thigh_length == pytest.approx(0.13)
    assert model.legs["r"].thigh_length == pytest.approx(0.13)


def _reachable_targets(n, seed):
    rng = np.random.default_rng(seed)
    pelvis = np.c_[
        rng.uniform(-0.05, 0.05, n), rng.uniform(-0.03, 0.03, n), rng.uniform(0.19, 0.255, n)
    ]
    left = np.c_[rng.uniform(-0.06, 0.06, n), rng.uniform(0.02, 0.04, n), rng.uniform(0, 0.03, n)]
    right = left * np.array([1.0, -1.0, 1.0])
    return pelvis, left, right


def test_ik_then_fk_returns_the_flat_foot_targets(model):
    """IK of random reachable targets, then FK, gives the sole poses back within 1e-12 m."""
    pelvis, left, right = _reachable_targets(500, seed=5)
    q = model.solve_ik(pelvis, left, right)
    frames = model.forward_kinematics(pelvis, q)
    for name, target in (("l_sole", left), ("r_sole", right)):
        np.testing.assert_allclose(frames.position(name), target, atol=1e-12)
        np.testing.assert_allclose(
            frames.rotation(name), np.broadcast_to(np.eye(3), (500, 3, 3)), atol=1e-12
        )


def test_ik_recovers_random_leg_angles(model):
    """FK of random leg angles (knee flexed) and IK of the resulting soles give the angles back."""
    rng = np.random.default_rng(6)
    n = 200
    q = np.zeros((n, 12))
    for leg in model.legs.values():
        hip_roll = rng.uniform(-0.3, 0.3, n)
        hip_pitch = rng.uniform(-0.8, 0.4, n)
        knee = rng.uniform(0.05, 1.5, n)
        # a flat foot: ankle roll undoes hip roll, ankle pitch undoes hip pitch + knee
        q[:, leg.columns] = np.c_[hip_roll, hip_pitch, knee, -hip_pitch - knee, -hip_roll]
    pelvis = rng.uniform(-0.1, 0.1, (n, 3))
    frames = model.forward_kinematics(pelvis, q)
    solved = model.solve_ik(pelvis, frames.position("l_sole"), frames.position("r_sole"))
    np.testing.assert_allclose(solved, q, atol=1e-10)


def test_ik_with_tilted_pelvis_and_foot_round_trips(model):
    """A pure-pitch pelvis over a foot pitched the same way is solved exactly (no yaw needed)."""
    rng = np.random.default_rng(7)
    n = 100
    angle = rng.uniform(-0.3, 0.3, n)
    pelvis_rotation = rotation_y(angle)
    pelvis, left, _ = _reachable_targets(n, seed=8)
    angles = model.leg_ik("l", pelvis, left, pelvis_rotation, pelvis_rotation)
    q = np.zeros((n, 12))
    q[:, model.legs["l"].columns] = angles
    frames = model.forward_kinematics(pelvis, q, pelvis_rotation)
    np.testing.assert_allclose(frames.position("l_sole"), left, atol=1e-12)
    np.testing.assert_allclose(frames.rotation("l_sole"), pelvis_rotation, atol=1e-12)


def test_one_sample_leg_ik_equals_the_vectorised_leg_ik(model):
    """leg_ik_in_pelvis gives leg_ik's angles and refuses the same targets.

    Tilted and arbitrarily rotated soles; bit for bit where numpy reduces the same way as on
    the development machine, 1e-15 rad allowed elsewhere.
    """
    rng = np.random.default_rng(11)
    compared = refused = 0
    for k in range(3000):
        side = "lr"[k % 2]
        if k % 3:
            rotation = Rotation.from_euler("xy", rng.normal(scale=0.1, size=2)).as_matrix()
        else:
            rotation = Rotation.random(random_state=k).as_matrix()
        hip = model.legs[side].hip_in_pelvis
        sole = hip + np.array([0.0, 0.0, -0.2]) + rng.normal(scale=[0.05, 0.05, 0.03])
        try:
            expected = model.leg_ik(
                side, np.zeros((1, 3)), sole[None, :], None, rotation[None], yaw_tolerance=0.1
            )[0]
        except UnreachableError:
            with pytest.raises(UnreachableError):
                model.leg_ik_in_pelvis(side, sole.tolist(), rotation, yaw_tolerance=0.1)
            refused += 1
            continue
        got = model.leg_ik_in_pelvis(side, sole.tolist(), rotation, yaw_tolerance=0.1)
        assert isinstance(got, tuple) and all(isinstance(v, float) for v in got)
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-15)
        compared += 1
    assert compared > 1000 and refused > 100  # both branches exercised


def test_one_sample_leg_ik_reports_like_the_vectorised_one(model):
    """Beyond reach, a needed hip yaw and bad arguments raise what leg_ik raises."""
    leg = model.legs["r"]
    flat = np.eye(3)
    far = leg.hip_in_pelvis + leg.sole_in_foot - np.array([0.0, 0.0, leg.reach + 0.01])
    with pytest.raises(UnreachableError, match=r"right leg: .*10\.000 mm beyond full reach"):
        model.leg_ik_in_pelvis("r", far.tolist(), flat)
    reachable = (leg.hip_in_pelvis + np.array([0.0, 0.0, -0.2])).tolist()
    yawed = Rotation.from_euler("z", 0.2).as_matrix()
    with pytest.raises(UnreachableError, match="hip yaw"):
        model.leg_ik_in_pelvis("r", reachable, yawed)
    with pytest.raises(ParameterError):
        model.leg_ik_in_pelvis("x", reachable, flat)
    with pytest.raises(ParameterError):
        model.leg_ik_in_pelvis("r", reachable, flat, yaw_tolerance=-1.0)
    with pytest.raises(ParameterError):
        model.leg_ik_in_pelvis("r", reachable, np.eye(4))


def test_target_needing_hip_yaw_is_unreachable(model):
    """A pelvis yawed against the foot raises UnreachableError naming the missing hip yaw."""
    pelvis, left, _ = _reachable_targets(3, seed=9)
    yawed = np.broadcast_to(Rotation.from_euler("z", 0.2).as_matrix(), (3, 3, 3)).copy()
    with pytest.raises(UnreachableError, match="hip yaw"):
        model.leg_ik("l", pelvis, left, yawed)


def test_foot_beyond_reach_raises_with_leg_and_distance(model):
    """A sole 1 cm beyond full stretch raises UnreachableError naming the leg and the excess."""
    leg = model.legs["r"]
    pelvis = np.array([[0.0, 0.0, 0.0]])
    sole = pelvis + leg.hip_in_pelvis + leg.sole_in_foot - np.array([0.0, 0.0, leg.reach + 0.01])
    with pytest.raises(UnreachableError, match=r"right leg: .*10\.000 mm beyond full reach"):
        model.leg_ik("r", pelvis, sole, time=np.array([1.25]))


def test_foot_exactly_at_full_reach_gives_a_straight_knee(model):
    """A sole at exactly full stretch is reachable, with the knee straight."""
    leg = model.legs["l"]
    pelvis = np.zeros((1, 3))
    sole = leg.hip_in_pelvis + leg.sole_in_foot - np.array([0.0, 0.0, leg.reach])
    angles = model.leg_ik("l", pelvis, sole[None, :])
    assert angles[0] == pytest.approx(np.zeros(5), abs=1e-7)


def test_joint_limit_violation_names_joint_value_and_limit(model):
    """An angle past its URDF limit raises JointLimitError with joint, value and limit."""
    q = np.zeros((4, 12))
    q[2, 4] = -0.1  # l_knee below its lower limit 0
    with pytest.raises(
        JointLimitError, match=r"l_knee = -0\.1000 rad at sample 2 .*lower limit 0\.0000"
    ):
        model.check_joint_limits(q)


def test_joint_velocity_limit_violation_is_reported(model):
    """A velocity past the URDF velocity limit raises JointLimitError."""
    q = np.zeros((3, 12))
    qd = np.zeros((3, 12))
    qd[1, 9] = 100.0
    with pytest.raises(JointLimitError, match="r_knee velocity"):
        model.check_joint_limits(q, qd)


def test_fk_rejects_mismatched_shapes(model):
    """FK with N mismatched between base and joints raises ParameterError."""
    with pytest.raises(ParameterError, match="same N"):
        model.forward_kinematics(np.zeros((2, 3)), np.zeros((3, 12)))


def test_elementary_rotations_are_right_handed():
    """rotation_x / rotation_y turn +y to +z and +z to +x for a positive quarter turn."""
    quarter = np.array([np.pi / 2])
    assert rotation_x(quarter)[0] @ [0, 1, 0] == pytest.approx([0, 0, 1])
    assert rotation_y(quarter)[0] @ [0, 0, 1] == pytest.approx([1, 0, 0])

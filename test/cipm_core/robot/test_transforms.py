"""Tests of cipm_core.robot.transforms: the /tf tree against the forward kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cipm_core.errors import ParameterError
from cipm_core.robot import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.robot.transforms import (
    RobotTransforms,
    StampDecimator,
    compose_to_frames,
    stamp_nanoseconds,
)
from cipm_core.rotations import canonical_quaternion, quaternion_from_matrix, quaternion_to_matrix


@pytest.fixture(scope="module")
def tree(model: RobotKinematics) -> RobotTransforms:
    return RobotTransforms(model)


def _pose(seed: int, model: RobotKinematics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower_limits, model.upper_limits)
    base = rng.uniform(-2.0, 2.0, 3)
    orientation = Rotation.random(random_state=seed).as_quat()  # x, y, z, w
    return q, base, orientation


def test_every_urdf_link_is_a_frame_once(model: RobotKinematics, tree: RobotTransforms) -> None:
    """odom, then every URDF link; each link the child of exactly one transform."""
    description = load_robot_description()
    assert tree.frames == ("odom", *description.link_names)
    assert len(description.link_names) == 15
    children = [
        tree.base_transform([0, 0, 0], [0, 0, 0, 1]).child_frame,
        *tree.moving_child_frames,
        *tree.static_child_frames,
    ]
    assert sorted(children) == sorted(description.link_names)
    assert tree.static_child_frames == ("l_sole", "r_sole")
    assert len(tree.moving_child_frames) == 12


def test_parents_and_children_are_the_urdf_joints(tree: RobotTransforms) -> None:
    """Each transform is parent link -> child link of one URDF joint (robot_state_publisher)."""
    joints = {(j.parent, j.child) for j in load_robot_description().joints}
    q = np.zeros(12)
    edges = {(t.parent_frame, t.child_frame) for t in tree.joint_transforms(q)}
    edges |= {(t.parent_frame, t.child_frame) for t in tree.static_transforms}
    assert edges == joints
    base = tree.base_transform([0, 0, 0], [0, 0, 0, 1])
    assert (base.parent_frame, base.child_frame) == ("odom", "base_link")


@pytest.mark.parametrize("seed", range(8))
def test_chained_transforms_are_the_forward_kinematics(
    model: RobotKinematics, tree: RobotTransforms, seed: int
) -> None:
    """Chaining odom -> base_link -> ... gives every link frame of forward_kinematics."""
    q, base, orientation = _pose(seed, model)
    transforms = [
        tree.base_transform(base, orientation), *tree.joint_transforms(q), *tree.static_transforms
    ]
    poses = compose_to_frames(transforms, "odom")
    rotation = Rotation.from_quat(orientation).as_matrix()
    frames = model.forward_kinematics(base[None], q[None], rotation[None])
    assert set(poses) == {"odom", *frames.names}
    for name in frames.names:
        np.testing.assert_allclose(poses[name][0], frames.position(name)[0], atol=1e-14)
        np.testing.assert_allclose(poses[name][1], frames.rotation(name)[0], atol=1e-14)


def test_joint_rotation_is_the_angle_about_the_urdf_axis(
    model: RobotKinematics, tree: RobotTransforms
) -> None:
    """One joint moved: its transform is the joint origin and the rotation by q about the axis."""
    description = load_robot_description()
    for column, name in enumerate(description.joint_names):
        q = np.zeros(12)
        q[column] = 0.7
        joint = description.joint(name)
        [t] = [t for t in tree.joint_transforms(q) if t.child_frame == joint.child]
        assert t.parent_frame == joint.parent
        np.testing.assert_allclose(t.translation, joint.origin_xyz, atol=0.0)
        half = 0.35
        expected = (*(math.sin(half) * joint.axis), math.cos(half))
        np.testing.assert_allclose(t.rotation_xyzw, expected, atol=1e-15)


def test_quaternions_are_unit_with_non_negative_w(model: RobotKinematics) -> None:
    """Every quaternion has norm 1 to rounding and w >= 0, also for rotations near 180°."""
    tree = RobotTransforms(model)
    for seed in range(20):
        q, base, orientation = _pose(seed, model)
        for t in (*tree.joint_transforms(q), tree.base_transform(base, -orientation)):
            assert abs(math.hypot(*t.rotation_xyzw) - 1.0) < 1e-15
            assert t.rotation_xyzw[3] >= 0.0
    # Shepperd's four branches, and angles of ~pi (w ~ 0) about each axis.
    rotvecs = [np.eye(3) * (math.pi - 1e-9), np.eye(3) * 0.3, Rotation.random(50, 1).as_rotvec()]
    matrices = Rotation.from_rotvec(np.vstack(rotvecs)).as_matrix()
    quaternions = canonical_quaternion(quaternion_from_matrix(matrices))
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(quaternion_to_matrix(quaternions), matrices, atol=1e-14)
    assert np.all(quaternions[:, 3] >= 0.0)


def test_base_transform_normalises_and_refuses_bad_orientations(tree: RobotTransforms) -> None:
    """A quaternion off by rounding is normalised; a wrong norm, NaN or a short one is refused."""
    t = tree.base_transform([1.0, 2.0, 0.25], [0.0, 0.0, 0.0, 1.0 + 1e-6])
    assert t.translation == (1.0, 2.0, 0.25)
    assert t.rotation_xyzw == (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ParameterError, match="unit quaternion"):
        tree.base_transform([0, 0, 0], [0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="unit quaternion"):
        tree.base_transform([0, 0, 0], [0.0, 0.0, 0.0, 2.0])
    with pytest.raises(ParameterError, match="NaN"):
        tree.base_transform([0, math.nan, 0], [0, 0, 0, 1])
    with pytest.raises(ParameterError, match="shape"):
        tree.base_transform([0, 0, 0], [0, 0, 1])


@pytest.mark.parametrize(
    "angles",
    [np.zeros(11), np.zeros(13), np.zeros((2, 12)), np.full(12, math.nan), [0.0] * 11 + [math.inf],
     None, "twelve"],
)
def test_joint_transforms_refuse_malformed_angles(tree: RobotTransforms, angles: object) -> None:
    with pytest.raises(ParameterError):
        tree.joint_transforms(angles)


def test_odom_frame_must_not_be_a_link(model: RobotKinematics) -> None:
    assert RobotTransforms(model, "world").frames[0] == "world"
    for bad in ("", "base_link", "l_sole"):
        with pytest.raises(ParameterError, match="odom_frame"):
            RobotTransforms(model, bad)


def test_decimator_publishes_the_first_sample_of_each_period() -> None:
    """20 Hz on a 2 ms grid: every 25th sample, on the 50 ms grid, whatever the start."""
    decimator = StampDecimator(20.0)
    assert decimator.period_ns == 50_000_000
    stamps = [stamp_nanoseconds(0, 0) + 2_000_000 * k for k in range(3, 503)]  # 6 ms .. 1.004 s
    due = [s for s in stamps if decimator.offer(s)]
    assert due[0] == 6_000_000  # the first sample
    assert due[1:] == [50_000_000 * k for k in range(1, 21)]


def test_decimator_keeps_the_average_rate_for_a_period_off_the_grid() -> None:
    """30 Hz from 500 Hz samples: 30 per second on average (no drift), not 500 / 17."""
    decimator = StampDecimator(30.0)
    due = sum(decimator.offer(2_000_000 * k) for k in range(5000))  # 10 s
    assert due == 300


def test_decimator_starts_over_when_time_goes_back_and_on_a_new_frequency() -> None:
    decimator = StampDecimator(10.0)
    assert decimator.offer(1_000_000_000)
    assert not decimator.offer(1_050_000_000)
    assert decimator.offer(20_000_000)  # a new simulation from 0
    assert not decimator.offer(40_000_000)
    decimator.set_frequency(100.0)
    assert decimator.offer(42_000_000)
    assert decimator.offer(50_000_000)


@pytest.mark.parametrize("frequency", [0.0, -1.0, math.nan, math.inf])
def test_decimator_refuses_a_frequency_that_is_not_positive(frequency: float) -> None:
    with pytest.raises(ParameterError, match="publish_frequency"):
        StampDecimator(frequency)


def test_compose_refuses_a_frame_with_two_parents(tree: RobotTransforms) -> None:
    transforms = [*tree.static_transforms, tree.static_transforms[0]]
    with pytest.raises(ParameterError, match="two transforms"):
        compose_to_frames(transforms, "l_foot")


def test_a_due_sample_not_taken_leaves_its_period_open() -> None:
    """due() changes nothing: after a skipped due sample the next one of its period is due."""
    decimator = StampDecimator(20.0)
    assert decimator.due(0) and decimator.due(0)
    assert decimator.due(2_000_000)
    decimator.take(2_000_000)
    assert not decimator.due(4_000_000)
    assert decimator.due(50_000_000)

"""Tests of the URDF and of cipm_core.robot.description."""

from __future__ import annotations

import numpy as np
import pybullet
import pytest

from cipm_core.errors import ParameterError
from cipm_core.robot import (
    JOINT_NAMES,
    RobotDescription,
    default_urdf_path,
    load_robot_description,
    parse_urdf,
)


@pytest.fixture(scope="module")
def robot() -> RobotDescription:
    return load_robot_description()


@pytest.fixture(scope="module")
def bullet_robot():
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(
        str(default_urdf_path()),
        flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        physicsClientId=client,
    )
    yield client, body
    pybullet.disconnect(client)


def test_urdf_loads_in_pybullet_with_twelve_movable_joints_in_contract_order(bullet_robot):
    """PyBullet (DIRECT) sees exactly the 12 contract joints, movable, in contract order."""
    client, body = bullet_robot
    movable = [
        pybullet.getJointInfo(body, j, physicsClientId=client)[1].decode()
        for j in range(pybullet.getNumJoints(body, physicsClientId=client))
        if pybullet.getJointInfo(body, j, physicsClientId=client)[2] != pybullet.JOINT_FIXED
    ]
    assert tuple(movable) == JOINT_NAMES


def test_total_mass_in_pybullet_is_3_4_kg(bullet_robot):
    """The masses PyBullet loads (sole frames included) add up to 3.4 kg."""
    client, body = bullet_robot
    total = sum(
        pybullet.getDynamicsInfo(body, j, physicsClientId=client)[0]
        for j in range(-1, pybullet.getNumJoints(body, physicsClientId=client))
    )
    assert total == pytest.approx(3.4, abs=1e-9)


def test_description_mass_split_follows_table_one(robot):
    """Each leg weighs 1.1 kg and pelvis + waist + torso 1.2 kg (paper Table I)."""
    legs = {
        side: sum(m.mass for name, m in robot.links.items() if name.startswith(side + "_"))
        for side in ("l", "r")
    }
    trunk = robot.total_mass - legs["l"] - legs["r"]
    assert legs["l"] == pytest.approx(1.1)
    assert legs["r"] == pytest.approx(1.1)
    assert trunk == pytest.approx(1.2)


def test_link_lengths_and_hip_width_follow_table_one(robot):
    """Thigh and shank are 0.12 m, the hip joint centres 0.06 m apart."""
    for side in ("l", "r"):
        assert robot.joint(f"{side}_knee").origin_xyz == pytest.approx([0, 0, -0.12])
        assert robot.joint(f"{side}_ankle_pitch").origin_xyz == pytest.approx([0, 0, -0.12])
    width = robot.joint("l_hip_roll").origin_xyz - robot.joint("r_hip_roll").origin_xyz
    assert width == pytest.approx([0, 0.06, 0])


def test_inertias_are_those_of_the_uniform_collision_boxes(robot):
    """Every massive link's inertia and COM are those of its uniform collision box."""
    for link in robot.links.values():
        if link.mass == 0.0:
            continue
        assert link.box_size is not None and link.box_origin is not None
        a, b, c = link.box_size
        expected = link.mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        np.testing.assert_allclose(link.inertia, expected, rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(link.com_offset, link.box_origin, atol=1e-12)


def test_joint_limits_are_finite_and_of_small_servos(robot):
    """Every actuated joint has finite position limits, 0 < effort <= 10 N·m, velocity > 0."""
    assert np.all(np.isfinite(robot.lower_limits)) and np.all(np.isfinite(robot.upper_limits))
    assert np.all(robot.effort_limits > 0) and np.all(robot.effort_limits <= 10.0)
    assert np.all(robot.velocity_limits > 0)


def test_axes_follow_the_contract(robot):
    """Pitch joints turn about +y, roll joints about +x."""
    for joint in robot.actuated_joints:
        expected = [1, 0, 0] if joint.name.endswith("roll") else [0, 1, 0]
        assert joint.axis == pytest.approx(expected), joint.name


def test_sole_frames_lie_under_the_ankles_on_the_foot_underside(robot):
    """l_sole / r_sole sit on the underside of the foot boxes, straight under the ankle."""
    for side in ("l", "r"):
        sole = robot.parent_joint(f"{side}_sole")
        foot = robot.link(f"{side}_foot")
        assert sole.origin_xyz[:2] == pytest.approx([0.0, 0.0])
        assert foot.box_origin is not None and foot.box_size is not None
        underside = foot.box_origin[2] - foot.box_size[2] / 2
        assert sole.origin_xyz[2] == pytest.approx(underside)


def test_wrong_joint_set_is_rejected(robot):
    """A URDF whose actuated joints are not the contract's raises ParameterError."""
    text = robot.urdf_text.replace('name="l_knee"', 'name="l_knee_joint"')
    with pytest.raises(ParameterError, match="contract"):
        parse_urdf(text)


def test_malformed_xml_is_rejected():
    """Malformed XML raises ParameterError, not a bare ParseError."""
    with pytest.raises(ParameterError, match="XML"):
        parse_urdf("<robot><link></robot>")

"""Joint torques of a robot at rest, from the library's model: gravity and the ground's forces.

For a robot held still by its servos, each joint's torque balances, about the joint axis, the
weight of every link on the far side of the joint (from the pelvis) and the ground forces on
the foot, if that side holds one. The torque the servo applies to its child link about the
axis ``a`` through the joint origin ``p`` is then::

    tau = -a . [ sum_links (c_i - p) x (0, 0, -m_i g) + sum_contacts (x_k - p) x f_k ]

with the link COMs ``c_i`` and masses ``m_i`` of
:class:`cipm_core.robot.kinematics.RobotKinematics` (forward kinematics of the measured base
pose and joint angles) and the ground forces ``f_k``
at the contact points ``x_k``. In double support the split of the weight between the feet is
the simulator's (a closed chain has no unique static torques), so the ground forces come from
the backend: every contact's normal force at its point (``foot_contact_points``) and the
foot's remaining (friction) force from the observation, which, acting in the ground plane,
has the same moment about a horizontal axis wherever it acts there; it is put at the foot's
centre of pressure. The pitch and roll axes of this robot are horizontal while its soles are
flat, so the contacts' torsional moments (about z) do not enter.

The waist-pitch test of test/cipm_sim_bridge/test_pybullet_backend.py is this formula for one
joint whose far side has no contact.
"""

from __future__ import annotations

import numpy as np

from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.rotations import quaternion_to_matrix
from cipm_sim_bridge.backend import Observation

GRAVITY = 9.81  # [m/s^2]


def _far_side_links(kinematics: RobotKinematics, child_link: str) -> set[str]:
    """The links from ``child_link`` down (away from base_link)."""
    members = {child_link}
    for joint in kinematics.description.joints:  # parents before children
        if joint.parent in members:
            members.add(joint.child)
    return members


def static_joint_torques(
    kinematics: RobotKinematics,
    observation: Observation,
    foot_contacts: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    gravity: float = GRAVITY,
) -> np.ndarray:
    """Servo torques that hold the robot still in ``observation``'s posture [N·m].

    Args:
        kinematics: The robot model.
        observation: The measured state (base pose, joint angles, per-foot ground forces).
        foot_contacts: ``backend.foot_contact_points()``: left points (K, 3) [m], their
            normal forces (K,) [N], right points, right normal forces.
        gravity: Gravity magnitude [m/s^2].

    Returns:
        One torque per actuated joint in contract order, shape (12,) [N·m].
    """
    rotation = quaternion_to_matrix(observation.base_orientation_in_world)
    frames = kinematics.forward_kinematics(
        observation.base_position_in_world[None],
        observation.joint_positions[None],
        rotation[None],
    )
    coms = kinematics.link_com_positions(frames)[0]
    masses = kinematics.link_masses
    names = kinematics.link_names
    left_points, left_normals, right_points, right_normals = foot_contacts
    feet = []
    for sole, points, normals, total in (
        ("l_sole", left_points, left_normals, observation.left_foot_force_in_world),
        ("r_sole", right_points, right_normals, observation.right_foot_force_in_world),
    ):
        normal_sum = float(np.sum(normals))
        centre = (normals @ points) / normal_sum if normal_sum > 0.0 else np.zeros(3)
        friction = np.array(total, dtype=float) - np.array([0.0, 0.0, normal_sum])
        feet.append((sole, points, normals, centre, friction))
    description = kinematics.description
    torques = []
    for name in description.joint_names:
        joint = description.joint(name)
        origin = frames.position(joint.child)[0]
        axis = frames.rotation(joint.child)[0] @ joint.axis
        far = _far_side_links(kinematics, joint.child)
        moment = np.zeros(3)
        for index, link in enumerate(names):
            if link in far:
                weight = np.array([0.0, 0.0, -masses[index] * gravity])
                moment += np.cross(coms[index] - origin, weight)
        for sole, points, normals, centre, friction in feet:
            if sole in far:
                for point, normal in zip(points, normals, strict=True):
                    moment += np.cross(point - origin, np.array([0.0, 0.0, normal]))
                moment += np.cross(centre - origin, friction)
        torques.append(-float(axis @ moment))
    return np.array(torques)

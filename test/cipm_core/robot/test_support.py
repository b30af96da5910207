"""Sole geometry, edge-contact support region and pitched-foot leg IK (cipm_core.robot.support)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import robot_model

from cipm_core.errors import ParameterError, UnreachableError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    LipmParameters,
    plan_walk,
)
from cipm_core.gait.analysis import convex_hull
from cipm_core.gait.foot_motion import FootRotationParameters, plan_foot_motion
from cipm_core.phases import SupportPhase
from cipm_core.robot import load_robot_description, parse_urdf
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.robot.support import (
    ContactState,
    SoleGeometry,
    convex_hull_margin,
    default_sole_geometry,
    foot_contact_states,
    support_phase_of_contacts,
    support_region_margin,
    yaw_compensated_sole_pose,
)

SOLE = default_sole_geometry()
FLAT, TOE, HEEL, SWING = (int(c) for c in ContactState)


def flat_feet_phase(left_position, left_velocity, right_position, right_velocity):
    """The one support rule on flat feet (zero pitch), from their poses alone."""
    zero = np.zeros(len(left_position))
    return support_phase_of_contacts(
        foot_contact_states(left_position, left_velocity, zero, zero),
        foot_contact_states(right_position, right_velocity, zero, zero),
    )


@pytest.mark.parametrize("model", [CipmParameters(), LipmParameters()])
def test_the_rule_is_the_plan_but_for_each_lift_off_sample(model) -> None:
    """The rule gives the plan's phase except at the first sample of each single support.

    There the swing foot is still on the ground and at rest, so it supports.
    """
    gait = GaitParameters(step_length=0.10, step_period=0.8, num_steps=4)
    plan = plan_walk(gait, model, feasibility=POINT_MASS_ONLY)
    phases = flat_feet_phase(plan.left_foot_position, plan.left_foot_velocity,
                             plan.right_foot_position, plan.right_foot_velocity)
    differ = np.nonzero(phases != plan.support_phase)[0]
    assert len(differ) == 4  # one per single support
    assert np.all(plan.support_phase[differ - 1] == SupportPhase.DOUBLE)
    assert np.all(phases[differ] == SupportPhase.DOUBLE)


def test_a_raised_or_moving_flat_foot_does_not_support() -> None:
    """Height or speed above the tolerance makes a foot swing; both feet swinging is DOUBLE."""
    ground, rest = np.zeros((1, 3)), np.zeros((1, 3))
    raised = np.array([[0.0, 0.0, 1e-6]])
    moving = np.array([[1e-6, 0.0, 0.0]])
    assert flat_feet_phase(ground, rest, raised, rest)[0] == SupportPhase.LEFT
    assert flat_feet_phase(ground, moving, ground, rest)[0] == SupportPhase.RIGHT
    assert flat_feet_phase(raised, rest, ground, moving)[0] == SupportPhase.DOUBLE


def _margin(point: tuple[float, float], left: tuple[float, float], right: tuple[float, float],
            left_contact: int, right_contact: int) -> float:
    return float(
        support_region_margin(
            np.array([point]),
            np.array([[left[0], left[1], 0.0]]),
            np.array([[right[0], right[1], 0.0]]),
            np.array([left_contact]),
            np.array([right_contact]),
            SOLE,
        )[0]
    )


# ----------------------------------------------------------------------------- geometry
def test_the_sole_is_the_urdf_foot_box_around_the_sole_frame() -> None:
    """Toe and heel edges lie half the box length either side of the sole origin (both feet)."""
    description = load_robot_description()
    for side in "lr":
        foot = description.link(f"{side}_foot")
        assert foot.box_size is not None
        sole = SoleGeometry.from_description(description, side)
        assert sole == SOLE
        assert sole.length == pytest.approx(foot.box_size[0], abs=1e-15)
        assert sole.width == pytest.approx(foot.box_size[1], abs=1e-15)
    assert (SOLE.toe, SOLE.heel, SOLE.left, SOLE.right) == pytest.approx(
        (0.045, -0.045, 0.025, -0.025), abs=1e-15
    )


def test_a_sole_frame_off_the_underside_of_the_foot_box_is_refused() -> None:
    """If l_sole is not on the box's underside the edges are not on the ground: refused."""
    text = load_robot_description().urdf_text
    tail = '"/>\n  </joint>\n  <link name="l_sole">'
    moved = text.replace('<origin xyz="0 0 -0.03" rpy="0 0 0' + tail,
                         '<origin xyz="0 0 -0.02" rpy="0 0 0' + tail)
    assert moved != text
    with pytest.raises(ParameterError, match="l_sole_joint.*underside"):
        SoleGeometry.from_description(parse_urdf(moved), "l")


@pytest.mark.parametrize(
    ("values", "name"),
    [((-0.01, -0.045, 0.025, -0.025), "toe"), ((0.045, 0.0, 0.025, -0.025), "heel"),
     ((0.045, -0.045, -0.01, -0.025), "left"), ((0.045, -0.045, 0.025, math.nan), "right")],
)
def test_a_sole_whose_origin_is_not_inside_it_is_refused(
    values: tuple[float, float, float, float], name: str
) -> None:
    """Each edge must lie on its side of the sole origin; the message names the edge."""
    with pytest.raises(ParameterError, match=name):
        SoleGeometry(*values)


# ------------------------------------------------------------------------ support region
def test_a_flat_foot_supports_over_its_rectangle() -> None:
    """Flat foot alone: centre margin = half width; 1 cm past the toe edge: -1 cm."""
    assert _margin((0.0, 0.0), (0.0, 0.0), (0.0, -0.06), FLAT, SWING) == pytest.approx(0.025)
    assert _margin((0.055, 0.0), (0.0, 0.0), (0.0, -0.06), FLAT, SWING) == pytest.approx(-0.01)
    corner = _margin((0.048, 0.029), (0.0, 0.0), (0.0, -0.06), FLAT, SWING)
    assert corner == pytest.approx(-0.005)  # 3-4-5 from the corner (0.045, 0.025)


def test_a_foot_on_its_toe_edge_supports_along_that_edge_only() -> None:
    """Toe edge alone: 0 on the edge, minus the distance off it, also beyond its ends."""
    assert _margin((0.045, 0.0), (0.0, 0.0), (0.0, -0.06), TOE, SWING) == pytest.approx(0.0)
    assert _margin((0.0, 0.0), (0.0, 0.0), (0.0, -0.06), TOE, SWING) == pytest.approx(-0.045)
    beyond = _margin((0.045, 0.035), (0.0, 0.0), (0.0, -0.06), TOE, SWING)
    assert beyond == pytest.approx(-0.01)
    assert _margin((-0.045, 0.0), (0.0, 0.0), (0.0, -0.06), HEEL, SWING) == pytest.approx(0.0)


def test_flat_foot_and_trailing_toe_edge_span_their_hull() -> None:
    """Left flat at (0.1, 0.03), right on its toe edge at x = 0.045: the hull's known edges."""
    # Hull vertices: toe edge (0.045, -0.055)-(0.045, -0.005), rectangle x 0.055..0.145,
    # y 0.005..0.055. Right side x = 0.145: a point at (0.135, 0.03) is 10 mm inside.
    assert _margin((0.135, 0.03), (0.1, 0.03), (0.0, -0.03), FLAT, TOE) == pytest.approx(0.01)
    # Behind the toe edge: outside by the distance to the edge.
    assert _margin((0.035, -0.03), (0.1, 0.03), (0.0, -0.03), FLAT, TOE) == pytest.approx(-0.01)
    # The same point with the right foot flat lies inside its sole.
    assert _margin((0.035, -0.03), (0.1, 0.03), (0.0, -0.03), FLAT, FLAT) > 0.0
    assert _margin((0.0, 0.0), (0.1, 0.03), (0.0, -0.03), SWING, SWING) == -math.inf


def test_the_hull_margin_is_the_exact_signed_distance_on_random_point_sets() -> None:
    """The hull margin is the exact signed distance, checked on random point sets.

    Against a monotone-chain hull: inside the min edge distance, outside minus the
    distance to the nearest hull edge segment; one call for all samples at once.
    """
    rng = np.random.default_rng(10)
    n, k = 5000, 8  # more samples than one block of the vectorised hull
    vertices = rng.uniform(-0.1, 0.1, (n, k, 2))
    valid = rng.uniform(size=(n, k)) < 0.8
    valid[:, :3] = True
    points = rng.uniform(-0.15, 0.15, (n, 2))
    margin = convex_hull_margin(points, vertices, valid)
    for i in range(0, n, 7):
        hull = convex_hull(vertices[i][valid[i]])
        edges = np.roll(hull, -1, axis=0) - hull
        rel = points[i] - hull
        line = (edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]) / np.hypot(*edges.T)
        t = np.clip(np.einsum("ij,ij->i", rel, edges) / np.einsum("ij,ij->i", edges, edges),
                    0.0, 1.0)
        distance = float(np.min(np.hypot(*(rel - t[:, None] * edges).T)))
        expected = float(np.min(line)) if np.all(line >= 0.0) else -distance
        assert margin[i] == pytest.approx(expected, abs=1e-13)


def test_the_flat_walk_margin_is_that_of_the_flat_support_polygon() -> None:
    """With zero angles the region is the planner's flat-foot polygon (robot.zmp).

    Compared where the feet-only support rule agrees with the planner's phase (all but the
    lift-off samples).
    """
    from cipm_core.robot.zmp import support_polygon_margin

    walk = plan_walk(GaitParameters(num_steps=4), LipmParameters(), feasibility=POINT_MASS_ONLY)
    motion = plan_foot_motion(walk)
    ours = motion.support_margin(walk.zmp_reference)
    theirs = support_polygon_margin(walk.zmp_reference, walk.left_foot_position,
                                    walk.right_foot_position, walk.support_phase,
                                    (SOLE.length, SOLE.width))
    same = flat_feet_phase(walk.left_foot_position, walk.left_foot_velocity,
                           walk.right_foot_position, walk.right_foot_velocity
                           ) == walk.support_phase
    assert np.count_nonzero(~same) == 4  # the four lift-off samples
    assert np.allclose(ours[same], theirs[same], rtol=0.0, atol=1e-15)


def test_the_support_region_refuses_bad_contacts_and_shapes() -> None:
    """A contact that is not a ContactState, or mismatched shapes, raise ParameterError."""
    one = np.zeros((1, 3))
    with pytest.raises(ParameterError, match="left_contact|contact"):
        support_region_margin(one, one, one, np.array([7]), np.array([FLAT]))
    with pytest.raises(ParameterError, match="right_position"):
        support_region_margin(one, one, np.zeros((2, 3)), np.array([FLAT]), np.array([FLAT]))
    with pytest.raises(ParameterError, match="point"):
        support_region_margin(np.zeros((1, 4)), one, one, np.array([FLAT]), np.array([FLAT]))


# ------------------------------------------------------------------- IK with pitched feet
@pytest.fixture(scope="module")
def pitched_walk() -> tuple[object, object, np.ndarray]:
    walk = plan_walk(GaitParameters(), CipmParameters(), feasibility=POINT_MASS_ONLY)
    rotation = FootRotationParameters(toe_off_angle=math.radians(20.0),
                                      heel_strike_angle=math.radians(20.0))
    motion = plan_foot_motion(walk, rotation)
    model = robot_model.kinematics()
    zero = np.zeros((1, 3))
    # Upright pelvis at the zero-posture pelvis-to-COM offset from the planned COM (the
    # initial guess of walk_ik.place_pelvis).
    offset = zero - model.center_of_mass(model.forward_kinematics(zero, np.zeros((1, 12))))
    return motion, model, walk.com_position + offset


def test_ik_then_fk_returns_the_pitched_foot_poses(
    pitched_walk: tuple[object, RobotKinematics, np.ndarray]
) -> None:
    """IK then FK returns the pitched (yaw-compensated) foot poses of a real plan.

    Toe-off and heel-strike samples: FK of the leg IK puts each sole at its target within
    1e-9 m (and 1e-9 in rotation); the contact edge's midpoint is where the plan has it and
    the edge stays level.
    """
    motion, model, pelvis = pitched_walk
    for side, foot in (("l", motion.left), ("r", motion.right)):  # type: ignore[attr-defined]
        for contact in (ContactState.TOE, ContactState.HEEL):
            rows = np.flatnonzero(foot.contact == contact)
            assert rows.size > 100
            edge = SOLE.edge_x(contact)
            position, rotation, yaw = yaw_compensated_sole_pose(
                model, side, pelvis[rows], foot.position[rows], foot.pitch[rows], edge
            )
            q = np.zeros((rows.size, 12))
            q[:, model.legs[side].columns] = model.leg_ik(
                side, pelvis[rows], position, None, rotation
            )
            frames = model.forward_kinematics(pelvis[rows], q)
            assert np.max(np.abs(frames.position(f"{side}_sole") - position)) < 1e-9
            assert np.max(np.abs(frames.rotation(f"{side}_sole") - rotation)) < 1e-9
            planned_edge = foot.point_in_world(np.array([edge, 0.0, 0.0]))[rows]
            reached_edge = position + rotation @ np.array([edge, 0.0, 0.0])
            assert np.max(np.abs(reached_edge - planned_edge)) < 1e-12
            assert np.max(np.abs(rotation[:, 2, 1])) < 1e-15  # sole y axis horizontal
            assert 0.0 < float(np.max(np.abs(yaw))) < math.radians(2.0)


def test_a_pitched_foot_without_yaw_asks_for_a_hip_yaw_the_leg_lacks(
    pitched_walk: tuple[object, RobotKinematics, np.ndarray]
) -> None:
    """The gait-notes trap: Ry(pitch) alone under a rolled hip is refused by leg_ik."""
    motion, model, pelvis = pitched_walk
    foot = motion.right  # type: ignore[attr-defined]
    rows = np.flatnonzero(foot.contact == ContactState.TOE)
    with pytest.raises(UnreachableError, match="hip yaw"):
        model.leg_ik("r", pelvis[rows], foot.position[rows], None, foot.rotation[rows])


def test_yaw_compensation_of_a_flat_foot_under_an_upright_pelvis_is_zero(
    pitched_walk: tuple[object, RobotKinematics, np.ndarray]
) -> None:
    """A flat sole under an upright pelvis needs no yaw: the pose comes back unchanged."""
    motion, model, pelvis = pitched_walk
    foot = motion.left  # type: ignore[attr-defined]
    rows = np.flatnonzero(foot.contact == ContactState.FLAT)[:200]
    position, rotation, yaw = yaw_compensated_sole_pose(
        model, "l", pelvis[rows], foot.position[rows], foot.pitch[rows]
    )
    assert not np.any(yaw)
    assert np.array_equal(position, foot.position[rows])
    assert np.array_equal(rotation, np.broadcast_to(np.eye(3), (rows.size, 3, 3)))


def test_yaw_compensation_refuses_bad_arguments(
    pitched_walk: tuple[object, RobotKinematics, np.ndarray]
) -> None:
    """Bad side, tolerance, iteration count or shape: ParameterError naming it."""
    _, model, pelvis = pitched_walk
    p, s, pitch = pelvis[:2], np.zeros((2, 3)), np.zeros(2)
    for kwargs, name in (
        ({"side": "x"}, "side"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"sole_pitch": np.zeros(3)}, "sole_pitch"),
    ):
        call = {"model": model, "side": "l", "pelvis_position": p, "sole_position": s,
                "sole_pitch": pitch, **kwargs}
        with pytest.raises(ParameterError, match=name):
            yaw_compensated_sole_pose(**call)  # type: ignore[arg-type]


def test_contact_state_of_a_pitched_foot_follows_its_lowest_edge() -> None:
    """On the ground and at rest: FLAT at zero pitch, TOE toe down, HEEL toe up; else SWING."""
    from cipm_core.gait.trajectory import ContactState
    from cipm_core.robot.support import default_sole_geometry, foot_contact_states

    sole = default_sole_geometry()
    pitch = np.array([0.0, 0.3, -0.3, 0.3, 0.0])
    # Sole origins that put the toe / heel edge on the ground; the last two are lifted.
    z = np.array([0.0, sole.toe * np.sin(0.3), sole.heel * np.sin(-0.3), 0.03, 0.01])
    position = np.stack([np.zeros(5), np.zeros(5), z], axis=1)
    # The edge at rest while rotating: origin velocity = -w x r of the edge point.
    rate = np.array([0.0, 2.0, -2.0, 0.0, 0.0])
    velocity = np.zeros((5, 3))
    for k in (1, 2):
        edge = sole.toe if pitch[k] > 0 else sole.heel
        velocity[k] = (rate[k] * edge * np.sin(pitch[k]), 0.0, rate[k] * edge * np.cos(pitch[k]))
    states = foot_contact_states(position, velocity, pitch, rate, sole)
    assert states.tolist() == [ContactState.FLAT, ContactState.TOE, ContactState.HEEL,
                               ContactState.SWING, ContactState.SWING]

"""Stance-ankle stabiliser: which joints it corrects, by how much, and with which sign."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import robot_model
from scipy.spatial.transform import Rotation

from cipm_core.errors import ParameterError, SimulationError
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_core.robot import JOINT_NAMES
from cipm_core.robot.kinematics import LEG_JOINTS
from cipm_sim_bridge.backend import JointCommand, Observation, SimulationConfig
from cipm_sim_bridge.pybullet_backend import PyBulletBackend
from cipm_sim_bridge.stabilizer import AnkleStabilizer, StabilizerConfig

ANKLES = {
    side: (JOINT_NAMES.index(f"{side}_ankle_pitch"), JOINT_NAMES.index(f"{side}_ankle_roll"))
    for side in ("l", "r")
}


def quaternion(roll: float, pitch: float, yaw: float = 0.0) -> np.ndarray:
    """Quaternion (x, y, z, w) of Z-Y-X Euler angles."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def tilted(
    roll: float,
    pitch: float,
    yaw: float = 0.0,
    rates=(0.0, 0.0, 0.0),
    feet=(0.0, 0.0),
    joints: np.ndarray | None = None,
) -> Observation:
    """An observation whose pelvis has the given Z-Y-X Euler angles and angular velocity.

    ``feet`` is the (roll, pitch) of both soles, ``joints`` the measured joint angles.
    """
    zeros = np.zeros(12)
    sole = quaternion(feet[0], feet[1], yaw)
    return Observation(
        time=0.0,
        step_count=0,
        joint_positions=zeros if joints is None else joints,
        joint_velocities=zeros,
        joint_torques=zeros,
        base_position_in_world=np.zeros(3),
        base_orientation_in_world=quaternion(roll, pitch, yaw),
        base_linear_velocity_in_world=np.zeros(3),
        base_angular_velocity_in_world=np.array(rates, dtype=float),
        com_position_in_world=np.zeros(3),
        zmp_in_world=np.zeros(3),
        left_foot_force_in_world=np.zeros(3),
        right_foot_force_in_world=np.zeros(3),
        left_sole_position_in_world=np.array([0.0, 0.03, 0.0]),
        left_sole_orientation_in_world=sole,
        right_sole_position_in_world=np.array([0.0, -0.03, 0.0]),
        right_sole_orientation_in_world=sole,
    )


def test_single_support_corrects_only_the_stance_ankle() -> None:
    """In left support only the left ankle moves: pitch by 0.6 x pitch, roll by 0.6 x roll."""
    stabilizer = AnkleStabilizer(StabilizerConfig(swing_compensation=False))
    q = np.linspace(-0.5, 0.5, 12)
    corrected = stabilizer.correct(tilted(0.02, 0.05), q, SupportPhase.LEFT)
    delta = corrected - q
    pitch, roll = ANKLES["l"]
    assert delta[pitch] == pytest.approx(0.6 * 0.05, rel=1e-6)
    assert delta[roll] == pytest.approx(0.6 * 0.02, rel=1e-6)
    delta[[pitch, roll]] = 0.0
    assert np.all(delta == 0.0)


def test_double_support_corrects_both_ankles_alike() -> None:
    """In double support both ankles get the same correction."""
    corrected = AnkleStabilizer(StabilizerConfig(swing_compensation=False)).correct(
        tilted(-0.01, 0.03), np.zeros(12), SupportPhase.DOUBLE
    )
    assert corrected[list(ANKLES["l"])] == pytest.approx(corrected[list(ANKLES["r"])])
    assert corrected[ANKLES["r"][0]] == pytest.approx(0.018, rel=1e-6)


def test_tilt_rate_term_uses_the_heading_frame() -> None:
    """A pitch rate about the robot's own y axis gives the rate term whatever the heading."""
    config = StabilizerConfig(tilt_gain=0.0, tilt_rate_gain=0.02)
    yaw = 1.0
    rates = (-math.sin(yaw) * 0.5, math.cos(yaw) * 0.5, 0.0)  # 0.5 rad/s about the body y
    pitch, roll = AnkleStabilizer(config).ankle_correction(tilted(0.0, 0.0, yaw, rates), "l")
    assert pitch == pytest.approx(0.01, rel=1e-9)
    assert roll == pytest.approx(0.0, abs=1e-12)


def test_heading_does_not_change_the_tilt_correction() -> None:
    """The same lean gives the same correction at any heading."""
    stabilizer = AnkleStabilizer()
    reference = stabilizer.ankle_correction(tilted(0.02, -0.03, 0.0), "r")
    for yaw in (0.5, 2.0, -2.5):
        correction = stabilizer.ankle_correction(tilted(0.02, -0.03, yaw), "r")
        assert correction == pytest.approx(reference)


def test_proportional_term_acts_on_the_tilt_relative_to_the_sole() -> None:
    """A foot rolled onto its toe together with the pelvis asks for no toe-down correction."""
    stabilizer = AnkleStabilizer(StabilizerConfig(tilt_rate_gain=0.0))
    assert stabilizer.ankle_correction(tilted(0.0, 0.08, feet=(0.0, 0.08)), "l") == (
        pytest.approx(0.0, abs=1e-12),
        pytest.approx(0.0, abs=1e-12),
    )
    pitch, _ = stabilizer.ankle_correction(tilted(0.0, 0.08, feet=(0.0, 0.05)), "l")
    assert pitch == pytest.approx(0.6 * 0.03, rel=1e-9)


def test_disabled_stabilizer_passes_targets_through() -> None:
    """Switched off, the targets come back unchanged (as a copy)."""
    q = np.linspace(-0.5, 0.5, 12)
    stabilizer = AnkleStabilizer(StabilizerConfig(enabled=False))
    corrected = stabilizer.correct(tilted(0.1, 0.1), q, SupportPhase.RIGHT)
    assert np.array_equal(corrected, q) and corrected is not q


def test_forward_lean_is_answered_by_leaning_back() -> None:
    """In the simulator, a positive ankle-pitch correction tilts a standing pelvis back.

    This fixes the sign of the law against the physics, not against the docstring.
    """
    q = np.zeros(12)
    for side in ("l", "r"):
        q[JOINT_NAMES.index(f"{side}_hip_pitch")] = -0.4
        q[JOINT_NAMES.index(f"{side}_knee")] = 0.8
        q[JOINT_NAMES.index(f"{side}_ankle_pitch")] = -0.4
    leaning = AnkleStabilizer(
        StabilizerConfig(tilt_gain=1.0, tilt_rate_gain=0.0, swing_compensation=False)
    )
    # A pelvis pitched forward by 0.05 rad asks for +0.05 rad on both ankles.
    target = leaning.correct(tilted(0.0, 0.05), q, SupportPhase.DOUBLE)
    with PyBulletBackend(SimulationConfig()) as sim:
        sim.reset(q)
        for k in range(500):  # a 0.5 s ramp to the corrected targets, then 0.5 s hold
            blend = min(1.0, k / 250)
            observation = sim.step(JointCommand(q + blend * (target - q)))
    assert observation.base_roll_pitch_yaw[1] == pytest.approx(-0.05, abs=0.005)


def test_bad_inputs_raise() -> None:
    """Wrong target size, an unknown support phase and negative gains are refused."""
    stabilizer = AnkleStabilizer()
    with pytest.raises(SimulationError, match="shape"):
        stabilizer.correct(tilted(0.0, 0.0), np.zeros(11), SupportPhase.LEFT)
    with pytest.raises(SimulationError, match="support phase"):
        stabilizer.correct(tilted(0.0, 0.0), np.zeros(12), 7)
    with pytest.raises(ParameterError, match="tilt_gain"):
        StabilizerConfig(tilt_gain=-0.1)
    with pytest.raises(ParameterError, match="every leg joint"):
        AnkleStabilizer(joint_names=("a", "b"))


def walking_posture() -> np.ndarray:
    """Joint targets of a left-support posture with the right foot ahead and lifted."""
    kinematics = robot_model.kinematics()
    pelvis = np.array([[0.0, 0.0, 0.225]])
    left = np.array([[-0.02, 0.03, 0.0]])
    right = np.array([[0.06, -0.03, 0.02]])
    return kinematics.solve_ik(pelvis, left, right)[0]


def test_sole_forward_kinematics_matches_the_robot_model() -> None:
    """The stabiliser's leg FK agrees with the robot kinematics library."""
    kinematics = robot_model.kinematics()
    q = walking_posture()
    frames = kinematics.forward_kinematics(np.zeros((1, 3)), q[None, :])
    stabilizer = AnkleStabilizer()
    for side, link in (("l", "l_sole"), ("r", "r_sole")):
        columns = [JOINT_NAMES.index(f"{side}_{j}") for j in LEG_JOINTS]
        position, rotation = stabilizer.sole_in_pelvis(side, q[columns])
        assert position == pytest.approx(frames.position(link)[0], abs=1e-12)
        assert rotation == pytest.approx(frames.rotation(link)[0], abs=1e-12)


def test_swing_compensation_is_neutral_for_an_upright_pelvis() -> None:
    """With an upright pelvis and encoders on target, the swing leg keeps its plan."""
    q = walking_posture()
    stabilizer = AnkleStabilizer()
    corrected = stabilizer.correct(tilted(0.0, 0.0, joints=q), q, SupportPhase.LEFT)
    assert corrected == pytest.approx(q, abs=1e-9)


def test_swing_foot_stays_flat_and_on_its_offset_under_a_tilted_pelvis() -> None:
    """Re-solved for a tilted pelvis, the swing sole is flat and keeps its planned offset.

    The offset is from the stance sole, in the world; the 5-DOF leg leaves out a yaw of order
    roll x pitch, which costs a fraction of a millimetre at this offset.
    """
    q = walking_posture()
    roll, pitch = 0.03, -0.08
    stabilizer = AnkleStabilizer(StabilizerConfig(tilt_gain=0.0, tilt_rate_gain=0.0))
    corrected = stabilizer.correct(tilted(roll, pitch, joints=q), q, SupportPhase.LEFT)
    left = [JOINT_NAMES.index(f"l_{j}") for j in LEG_JOINTS]
    right = [JOINT_NAMES.index(f"r_{j}") for j in LEG_JOINTS]
    assert np.array_equal(corrected[left], q[left])
    tilt = Rotation.from_euler("xyz", [roll, pitch, 0.0]).as_matrix()
    stance, _ = stabilizer.sole_in_pelvis("l", q[left])
    planned_swing, _ = stabilizer.sole_in_pelvis("r", q[right])
    swing, swing_rotation = stabilizer.sole_in_pelvis("r", corrected[right])
    offset_in_world = tilt @ (swing - stance)
    assert offset_in_world == pytest.approx(planned_swing - stance, abs=5e-4)
    flat = tilt @ swing_rotation
    assert flat[2, 2] == pytest.approx(1.0, abs=1e-5)  # sole z axis vertical


# ------------------------------------------------------------------ heel-strike and toe-off

FLAT, TOE, HEEL, SWING = (int(c) for c in ContactState)


def test_ankle_feedback_goes_only_to_flat_stance_feet() -> None:
    """In double support a foot on its toe or heel edge follows its reference, unchanged."""
    stabilizer = AnkleStabilizer(StabilizerConfig(swing_compensation=False))
    q = np.linspace(-0.5, 0.5, 12)
    observation = tilted(0.02, 0.05, rates=(0.1, -0.2, 0.0))
    both = stabilizer.correct(observation, q, SupportPhase.DOUBLE)
    for contacts, corrected_sides in (
        ((FLAT, FLAT), "lr"),
        ((HEEL, FLAT), "r"),
        ((FLAT, TOE), "l"),
        ((TOE, HEEL), ""),
    ):
        corrected = stabilizer.correct(observation, q, SupportPhase.DOUBLE, contacts)
        for side in "lr":
            columns = list(ANKLES[side])
            expected = both[columns] if side in corrected_sides else q[columns]
            assert np.array_equal(corrected[columns], expected), (contacts, side)
        others = [k for k in range(12) if k not in (*ANKLES["l"], *ANKLES["r"])]
        assert np.array_equal(corrected[others], q[others])


def test_flat_contact_states_are_the_flat_foot_behaviour_bit_for_bit() -> None:
    """FLAT stance feet and a SWING foot with zero pitch change nothing, in every phase."""
    q = walking_posture()
    stabilizer = AnkleStabilizer()
    observation = tilted(0.03, -0.04, rates=(0.2, 0.1, 0.0), joints=q)
    for phase, contacts in (
        (SupportPhase.LEFT, (FLAT, SWING)),
        (SupportPhase.RIGHT, (SWING, FLAT)),
        (SupportPhase.DOUBLE, (FLAT, FLAT)),
    ):
        plain = stabilizer.correct(observation, q, phase)
        given = stabilizer.correct(observation, q, phase, contacts, (0.0, 0.0))
        assert np.array_equal(plain, given)


def pitched_walking_posture(pitch: float) -> np.ndarray:
    """Left support, the right foot ahead and lifted, its sole pitched toe up by ``-pitch``."""
    kinematics = robot_model.kinematics()
    q = walking_posture()
    right = [JOINT_NAMES.index(f"r_{j}") for j in LEG_JOINTS]
    sole = Rotation.from_euler("y", pitch).as_matrix()
    q[right] = kinematics.leg_ik(
        "r", np.array([[0.0, 0.0, 0.225]]), np.array([[0.06, -0.03, 0.02]]),
        None, sole[None], yaw_tolerance=1e-6,
    )[0]
    return q


def test_a_pitched_swing_foot_keeps_its_planned_orientation_under_a_tilted_pelvis() -> None:
    """Re-solved for a tilted pelvis, a swing sole planned toe up stays toe up in the world.

    Held flat instead (no pitch given), the heel-strike would be undone before touchdown.
    """
    heel_strike = -0.17
    q = pitched_walking_posture(heel_strike)
    roll, pitch = 0.03, -0.08
    stabilizer = AnkleStabilizer(StabilizerConfig(tilt_gain=0.0, tilt_rate_gain=0.0))
    right = [JOINT_NAMES.index(f"r_{j}") for j in LEG_JOINTS]
    left = [JOINT_NAMES.index(f"l_{j}") for j in LEG_JOINTS]
    tilt = Rotation.from_euler("xyz", [roll, pitch, 0.0]).as_matrix()
    observation = tilted(roll, pitch, joints=q)
    # Upright and on target: the plan is kept.
    upright = stabilizer.correct(
        tilted(0.0, 0.0, joints=q), q, SupportPhase.LEFT, (FLAT, SWING), (0.0, heel_strike)
    )
    assert upright == pytest.approx(q, abs=1e-9)
    corrected = stabilizer.correct(
        observation, q, SupportPhase.LEFT, (FLAT, SWING), (0.0, heel_strike)
    )
    assert np.array_equal(corrected[left], q[left])
    stance, _ = stabilizer.sole_in_pelvis("l", q[left])
    planned, planned_rotation = stabilizer.sole_in_pelvis("r", q[right])
    swing, swing_rotation = stabilizer.sole_in_pelvis("r", corrected[right])
    assert tilt @ (swing - stance) == pytest.approx(planned - stance, abs=5e-4)
    world = tilt @ swing_rotation
    # Same sole orientation as planned (the pelvis was upright in the plan), up to the small
    # yaw the 5-DOF leg leaves out.
    assert world[:, 0] == pytest.approx(planned_rotation[:, 0], abs=5e-3)
    assert math.atan2(world[0, 2], world[2, 2]) == pytest.approx(heel_strike, abs=1e-3)
    flattened = stabilizer.correct(observation, q, SupportPhase.LEFT, (FLAT, SWING))
    _, flat_rotation = stabilizer.sole_in_pelvis("r", flattened[right])
    assert (tilt @ flat_rotation)[2, 2] == pytest.approx(1.0, abs=1e-5)  # held flat


def test_bad_contact_states_raise() -> None:
    """A contact state that is not a ContactState value is refused."""
    with pytest.raises(SimulationError, match="contact states"):
        AnkleStabilizer().correct(tilted(0.0, 0.0), np.zeros(12), SupportPhase.DOUBLE, (0, 7))


# --- the swing-leg counterweight (item 4) -------------------------------------------------

HIP_ROLL = {side: JOINT_NAMES.index(f"{side}_hip_roll") for side in ("l", "r")}
COUNTERWEIGHT = StabilizerConfig(swing_compensation=False, swing_abduction_gain=8.0)


def _delta(config: StabilizerConfig, observation: Observation, phase: SupportPhase) -> np.ndarray:
    """Targets with ``config`` minus the targets without the counterweight."""
    q = np.linspace(-0.3, 0.3, 12)
    base = replace(config, swing_abduction_gain=0.0)
    return AnkleStabilizer(config).correct(observation, q, phase) - AnkleStabilizer(
        base
    ).correct(observation, q, phase)


def test_counterweight_is_off_by_default() -> None:
    """The default stabiliser never abducts the swing leg, however far the robot tips."""
    assert StabilizerConfig().swing_abduction_gain == 0.0
    stabilizer = AnkleStabilizer(StabilizerConfig(swing_compensation=False))
    assert stabilizer.swing_abduction(tilted(-0.2, 0.0), "r") == 0.0


def test_counterweight_abducts_the_swing_leg_away_from_a_tip_to_the_stance_side() -> None:
    """Left support tipping left (roll < 0): the right hip rolls outward, its sole stays put.

    The offset is gain x (|roll| - deadband) on the swing hip roll (negative: outward for
    the right leg) and its opposite on the swing ankle roll; nothing else changes.
    """
    delta = _delta(COUNTERWEIGHT, tilted(-0.05, 0.0), SupportPhase.LEFT)
    expected = 8.0 * (0.05 - 0.02)
    assert delta[HIP_ROLL["r"]] == pytest.approx(-expected, rel=1e-9)
    assert delta[ANKLES["r"][1]] == pytest.approx(expected, rel=1e-9)
    delta[[HIP_ROLL["r"], ANKLES["r"][1]]] = 0.0
    assert np.all(delta == 0.0)


def test_counterweight_mirrors_in_right_support() -> None:
    """Right support tipping right (roll > 0): the left hip rolls outward (positive)."""
    delta = _delta(COUNTERWEIGHT, tilted(0.05, 0.0), SupportPhase.RIGHT)
    assert delta[HIP_ROLL["l"]] == pytest.approx(8.0 * 0.03, rel=1e-9)
    assert delta[ANKLES["l"][1]] == pytest.approx(-8.0 * 0.03, rel=1e-9)


def test_counterweight_leaves_a_tip_to_the_swing_side_and_the_deadband_alone() -> None:
    """No offset for a tip towards the swing foot, within the deadband or in double support."""
    for observation, phase in (
        (tilted(0.1, 0.0), SupportPhase.LEFT),
        (tilted(-0.1, 0.0), SupportPhase.RIGHT),
        (tilted(-0.019, 0.0), SupportPhase.LEFT),
        (tilted(-0.1, 0.0), SupportPhase.DOUBLE),
    ):
        assert np.all(_delta(COUNTERWEIGHT, observation, phase) == 0.0)


def test_counterweight_predicts_the_roll_with_its_rate_in_the_heading_frame() -> None:
    """An upright pelvis rolling at -0.5 rad/s about its own x axis reads as -0.05 rad."""
    yaw = 2.0
    rates = (math.cos(yaw) * -0.5, math.sin(yaw) * -0.5, 0.0)
    offset = AnkleStabilizer(COUNTERWEIGHT).swing_abduction(tilted(0.0, 0.0, yaw, rates), "r")
    assert offset == pytest.approx(-8.0 * (0.1 * 0.5 - 0.02), rel=1e-9)


def test_counterweight_is_limited_and_counted() -> None:
    """The offset stops at ``swing_abduction_limit``; each acting step is counted."""
    stabilizer = AnkleStabilizer(COUNTERWEIGHT)
    assert stabilizer.swing_abduction(tilted(-0.3, 0.0), "r") == pytest.approx(-0.4)
    stabilizer.correct(tilted(-0.3, 0.0), np.zeros(12), SupportPhase.LEFT)
    stabilizer.correct(tilted(0.0, 0.0), np.zeros(12), SupportPhase.LEFT)
    assert stabilizer.abduction_count == 1
    stabilizer.reset()
    assert stabilizer.abduction_count == 0


@pytest.mark.parametrize(
    "field", ["swing_abduction_gain", "swing_abduction_deadband", "swing_abduction_lead",
              "swing_abduction_limit"],
)
def test_counterweight_settings_are_validated(field: str) -> None:
    """Negative, non-finite and too-large counterweight settings are refused by name."""
    for value in (-0.1, math.nan, 100.0):
        with pytest.raises(ParameterError, match=field):
            StabilizerConfig(**{field: value})

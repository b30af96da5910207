"""How LIPM's height h and CIPM's (and IPM's) radius r are chosen, by one stated rule.

**The rule** (:func:`fair_heights`): for the given walk, each model gets the *highest* COM
its family allows such that, over the whole walk (setting off, every single and double
support, stopping; whole-body COM placed by the robot's inverse kinematics), **no knee is ever
straighter than** :attr:`FairnessRule.knee_margin` (default 15 degrees of bend). Every model
gets the same knee budget; what differs is where its COM path spends it:

* LIPM keeps z = h, so its legs are longest at the ends of single support and in double
  support, and h is set by those instants; at mid-stance its stance knee is bent far more;
* CIPM keeps the sagittal pivot-to-COM distance r, so its stance leg stays near the limit over
  the whole single support: the straighter knee the paper argues for.

A higher h or r than the rule's is either unreachable (the inverse kinematics has no
solution) or leaves the knee within the margin of its singular, straight posture, where a
position servo loses authority; a lower one gives the model a needlessly crouched gait. A
straighter-knee LIPM (a higher h with a smaller margin) recovers part of CIPM's advantage:
:func:`highest_feasible` with another margin, and the sweep figure of
:mod:`cipm_tools.figures`, show how much.

Every candidate must also keep every joint within its URDF angle and speed limits (what the
planner's robot-true check asks): where the knee margin allows a height that a limit does
not (a fast foot rotation), the rule takes the highest height below it within both.

**With heel-strike and toe-off** the rule is the same, and the feet are part of it:
:attr:`FairnessRule.foot_rotation` gives every model the same foot rotation (angles and
windows), and every leg the same knee budget at every instant (stance leg, swing leg, both
legs in double support); each model then stands at its highest COM under them. The rotation
lets the trailing leg lengthen over its toe and the leading leg reach over its heel, so the
binding instant can move from the swing leg near touchdown to the stance leg, where CIPM's
premise acts.

The search is a bisection on h (or r): the smallest knee bend over the walk decreases as
the COM rises. The walk evaluated is the requested one shortened to
:attr:`FairnessRule.steps` steps (setting off, steady steps, stopping: the steady steps repeat
exactly, so a longer walk adds no new posture).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from cipm_core.errors import CipmError, InfeasibleStepError, JointLimitError, ParameterError
from cipm_core.gait import (
    MODELS,
    POINT_MASS_ONLY,
    GaitParameters,
    ModelParameters,
    SupportPhase,
    model_parameters,
    model_spec,
    plan_walk,
)
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.wholebody import solve_walk_trajectory_ik
from cipm_core.wholebody.feasibility import KNEE_MARGIN, smallest_knee_bend

_LIMIT_SEARCH = 0.03  # [m] how far below the knee-margin height the joint-limit search goes


@dataclass(frozen=True)
class FairnessRule:
    """Settings of the height rule.

    Attributes:
        knee_margin: Smallest knee bend allowed at any time of the walk, any leg [rad].
        steps: Steps of the walk evaluated (the requested walk shortened), >= 3.
        lower: Lowest h or r searched [m].
        tolerance: Bisection stops when the bracket is narrower than this [m].
        foot_rotation: Heel-strike and toe-off every model walks with; flat feet (zero
            angles, the paper's gait) by default.
    """

    knee_margin: float = KNEE_MARGIN  # [rad] 15 degrees, the planner's feasibility check's
    steps: int = 5  # [-]
    lower: float = 0.15  # [m]
    tolerance: float = 2e-4  # [m]
    foot_rotation: FootRotationParameters = field(default_factory=FootRotationParameters)

    def __post_init__(self) -> None:
        if not isinstance(self.foot_rotation, FootRotationParameters):
            raise ParameterError(
                f"foot_rotation {self.foot_rotation!r} must be FootRotationParameters"
            )
        for name in ("knee_margin", "lower", "tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} {value} must be finite and > 0")
        if self.knee_margin >= math.pi / 2:
            raise ParameterError(
                f"knee_margin {math.degrees(self.knee_margin):.1f} deg must be below 90 deg"
            )
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 3:
            raise ParameterError(f"steps {self.steps!r} must be an integer >= 3")


@dataclass(frozen=True)
class KneeStatistics:
    """Knee angles of a planned walk after the robot's inverse kinematics.

    Attributes:
        min_knee: Smallest knee bend of any leg at any sample [rad]; -inf if unreachable.
        stance_knee_min: Smallest stance-knee bend in single support [rad].
        stance_knee_max: Largest stance-knee bend in single support [rad].
        binding: Where the smallest bend occurs, e.g. "swing leg in single support at
            t = 0.968 s" ("" if unreachable).
        reason: Why the walk could not be evaluated ("" if it could).
        limit_violation: The first joint angle or speed beyond its URDF limit ("" if none).
    """

    min_knee: float
    stance_knee_min: float
    stance_knee_max: float
    binding: str = ""
    reason: str = ""
    limit_violation: str = ""

    @property
    def feasible(self) -> bool:
        """Whether the walk was planned and the inverse kinematics solved."""
        return math.isfinite(self.min_knee)


@dataclass(frozen=True)
class FairChoice:
    """The rule's value for one model.

    Attributes:
        model: ``lipm``, ``cipm`` or ``ipm``.
        value: h (LIPM) or r (CIPM, IPM) [m].
        knees: Knee angles of the walk at that value.
    """

    model: str
    value: float
    knees: KneeStatistics

    def parameters(self) -> ModelParameters:
        """The model parameters with the chosen value."""
        return model_parameters(self.model, self.value)


@dataclass(frozen=True)
class FairHeights:
    """LIPM height and CIPM / IPM radius chosen by one rule for one walk.

    Attributes:
        gait: The walk they were chosen for.
        rule: The rule's settings.
        choices: Model name -> choice, for every model the rule could place.
    """

    gait: GaitParameters
    rule: FairnessRule
    choices: dict[str, FairChoice]

    @property
    def lipm_height(self) -> float:
        """LIPM height h [m]."""
        return self.choices["lipm"].value

    @property
    def cipm_radius(self) -> float:
        """CIPM radius r [m]."""
        return self.choices["cipm"].value

    def parameters(self, model: str) -> ModelParameters:
        """The model parameters the rule gives ``model``.

        Raises:
            KeyError: The rule has no value for this model.
        """
        return self.choices[model].parameters()

    def describe(self) -> str:
        """One line per model: value and knee angles, for printing."""
        lines = [
            f"rule: highest COM with every knee bent >= "
            f"{math.degrees(self.rule.knee_margin):.1f} deg over the whole walk "
            f"(S = {self.gait.step_length:.3f} m, T = {self.gait.step_period:.2f} s, "
            + (
                "flat feet)" if self.rule.foot_rotation.flat else
                f"toe-off {math.degrees(self.rule.foot_rotation.toe_off_angle):.0f} deg, "
                f"heel-strike {math.degrees(self.rule.foot_rotation.heel_strike_angle):.0f} deg)"
            )
        ]
        for choice in self.choices.values():
            k = choice.knees
            lines.append(
                f"  {choice.model}: {MODELS[choice.model].size_field} = {choice.value:.4f} m, "
                f"smallest knee bend {math.degrees(k.min_knee):.1f} deg, stance knee in single "
                f"support {math.degrees(k.stance_knee_min):.1f}-"
                f"{math.degrees(k.stance_knee_max):.1f} deg; smallest at {k.binding}"
            )
        return "\n".join(lines)


def knee_statistics(
    gait: GaitParameters,
    model: ModelParameters,
    kinematics: RobotKinematics,
    foot_rotation: FootRotationParameters | None = None,
) -> KneeStatistics:
    """Plan the walk, solve the whole-body inverse kinematics, measure the knee angles.

    Args:
        gait: The walk.
        model: The model and its size.
        kinematics: The robot.
        foot_rotation: Heel-strike and toe-off; flat feet if None.

    Returns:
        The knee statistics; ``min_knee = -inf`` with the reason if the walk cannot be planned
        or the legs cannot reach it; ``limit_violation`` names a joint angle or speed beyond
        its URDF limit (the walk is evaluated all the same).
    """
    try:
        walk = plan_walk(gait, model, foot_rotation=foot_rotation, feasibility=POINT_MASS_ONLY)
        joints = solve_walk_trajectory_ik(kinematics, walk, check_limits=False)
    except CipmError as err:
        return KneeStatistics(-math.inf, math.nan, math.nan, reason=f"{type(err).__name__}: {err}")
    names = kinematics.description.joint_names
    left = joints.positions[:, names.index("l_knee")]
    right = joints.positions[:, names.index("r_knee")]
    phase = walk.support_phase
    stance = np.concatenate([left[phase == SupportPhase.LEFT], right[phase == SupportPhase.RIGHT]])
    bend = smallest_knee_bend(kinematics, joints.positions, walk)  # the knee margin's measure
    try:
        kinematics.check_joint_limits(joints.positions, joints.velocities, time=walk.time)
        violation = ""
    except JointLimitError as err:
        violation = str(err)
    return KneeStatistics(
        min_knee=bend.angle,
        stance_knee_min=float(stance.min()) if stance.size else math.nan,
        stance_knee_max=float(stance.max()) if stance.size else math.nan,
        binding=bend.describe(),
        limit_violation=violation,
    )


def highest_feasible(
    gait: GaitParameters,
    model: str,
    kinematics: RobotKinematics | None = None,
    rule: FairnessRule | None = None,
) -> FairChoice:
    """The highest h (LIPM) or r (CIPM, IPM) that keeps every knee bent by the margin.

    Args:
        gait: The walk (shortened to ``rule.steps`` steps for the search).
        model: ``lipm``, ``cipm`` or ``ipm``.
        kinematics: The robot; the project's URDF if None.
        rule: The rule's settings; defaults if None.

    Returns:
        The choice, knee statistics evaluated on the shortened walk.

    Raises:
        ParameterError: Unknown model.
        InfeasibleStepError: Even ``rule.lower`` violates the margin.
    """
    spec = model_spec(model)  # ParameterError for an unknown model
    rule = rule or FairnessRule()
    kinematics = kinematics or RobotKinematics(load_robot_description())
    short = replace(gait, num_steps=min(gait.num_steps, rule.steps))
    def evaluate(value: float) -> KneeStatistics:
        return knee_statistics(short, spec.parameters(value), kinematics, rule.foot_rotation)

    low, high = rule.lower, gait.max_leg_length - 1e-6
    low_stats = evaluate(low)
    if not (low_stats.feasible and low_stats.min_knee >= rule.knee_margin):
        raise InfeasibleStepError(
            f"{model} at {spec.size_field} = {low} m already breaks the knee margin "
            f"{math.degrees(rule.knee_margin):.1f} deg (smallest bend "
            f"{math.degrees(low_stats.min_knee):.1f} deg) {low_stats.reason}".strip()
        )
    high_stats = evaluate(high)
    if high_stats.feasible and high_stats.min_knee >= rule.knee_margin:
        return FairChoice(model, high, high_stats)
    while high - low > rule.tolerance:
        mid = 0.5 * (low + high)
        stats = evaluate(mid)
        if stats.feasible and stats.min_knee >= rule.knee_margin:
            low, low_stats = mid, stats
        else:
            high = mid
    if not low_stats.limit_violation:
        return FairChoice(model, low, low_stats)
    # The knee margin allows this height but a joint angle or speed limit does not (a fast
    # foot rotation, say): the highest height below it within both, by a second bisection.
    high, low = low, max(rule.lower, low - _LIMIT_SEARCH)
    low_stats = evaluate(low)
    if not (low_stats.feasible and low_stats.min_knee >= rule.knee_margin
            and not low_stats.limit_violation):
        raise InfeasibleStepError(
            f"{model}: no {spec.size_field} in [{low:.4f}, {high:.4f}] m keeps the knee margin "
            f"within the joint limits ({low_stats.limit_violation or low_stats.reason})"
        )
    while high - low > rule.tolerance:
        mid = 0.5 * (low + high)
        stats = evaluate(mid)
        if stats.feasible and stats.min_knee >= rule.knee_margin and not stats.limit_violation:
            low, low_stats = mid, stats
        else:
            high = mid
    return FairChoice(model, low, low_stats)


def fair_heights(
    gait: GaitParameters,
    kinematics: RobotKinematics | None = None,
    rule: FairnessRule | None = None,
    models: tuple[str, ...] = ("lipm", "cipm"),
) -> FairHeights:
    """LIPM height and CIPM radius (and IPM radius if asked) by the module's rule.

    Args:
        gait: The walk.
        kinematics: The robot; the project's URDF if None.
        rule: The rule's settings; defaults if None.
        models: Models to place.

    Returns:
        The chosen values with their knee angles.

    Raises:
        InfeasibleStepError: A model cannot keep the margin at any height of the search.
    """
    rule = rule or FairnessRule()
    kinematics = kinematics or RobotKinematics(load_robot_description())
    choices = {m: highest_feasible(gait, m, kinematics, rule) for m in models}
    return FairHeights(gait=gait, rule=rule, choices=choices)

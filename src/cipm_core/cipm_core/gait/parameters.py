"""Parameters of a walk and of the three pendulum models, validated on construction.

All values are SI. Every invalid value raises :class:`cipm_core.errors.ParameterError`
naming the parameter, the value and what is allowed; nothing is clipped.

Default heights: the values the robot of ``cipm_core.robot`` (Table I, 3.4 kg, whole-body
COM about 45 mm below the hip axis) can really walk at both paper speeds, not the bare
``max_leg_length = 0.24 m`` reach of ``|COM - pivot|``, which a point mass could use but this
robot cannot (flat feet, no toe-off: the trailing leg runs out of reach first).

Robot facts: the defaults of ``GaitParameters.mass``, ``max_leg_length``, ``foot_separation``,
``foot_length`` and ``foot_width`` are read from the project's URDF
(:func:`cipm_core.robot.description.default_robot_dimensions`: total mass, thigh + shank, hip
width, sole box); :meth:`GaitParameters.for_robot` takes them from another robot's
:class:`~cipm_core.robot.description.RobotDimensions`. No number of the robot is repeated here.

* LIPM height ``h = 0.205 m`` and CIPM / IPM radius ``r = 0.2075 m``: the highest values on a
  2.5 mm grid for which whole-body inverse kinematics of both paper walks leaves every leg at
  least 2 mm of spare reach (``bench/knee_angles.py``). They also satisfy the project's
  fairness rule (:mod:`cipm_core.fairness`: no knee bent less than 15 degrees anywhere in
  the walk), which gives h = 0.2094 / 0.2057 m and r = 0.2105 / 0.2077 m for the slow / fast
  paper case; ``make demo`` uses the rule's values per case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from cipm_core.constants import GRAVITY, PHYSICS_DT
from cipm_core.errors import ParameterError
from cipm_core.robot.description import RobotDimensions, default_robot_dimensions
from cipm_core.validation import MAX_SAMPLES, check_dataclass_fields


def require_finite(obj: object) -> None:
    """Raise ParameterError if any float or int field of a dataclass is NaN or infinite.

    Args:
        obj: A dataclass instance.

    Raises:
        ParameterError: A field is not a finite number, or not a number at all (a bool, a
            str, None, ...; see :func:`cipm_core.validation.check_dataclass_fields`).
    """
    check_dataclass_fields(obj)
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if isinstance(value, bool):
            continue
        if isinstance(value, (int, float)) and not math.isfinite(value):
            raise ParameterError(f"{f.name} is {value}; it must be a finite number")


#: The shortest step [m]: a shorter one would put a foot down where it already stands
#: (stepping in place is not implemented).
MIN_STEP_LENGTH = 0.001

#: How far a phase duration may lie off the dt grid and still count as whole samples [-]
#: (products such as 0.8 x 0.2 = 0.16000000000000003 s are on the grid).
GRID_TOLERANCE = 1e-6


def whole_samples(name: str, duration: float, dt: float) -> int:
    """The number of samples of a phase, which must be a whole number of ``dt``.

    Every instant the planner decides (a step's start, a phase's end) is a sample index on
    the dt grid, so each phase lasts a whole number of samples.

    Args:
        name: The phase, for the message.
        duration: Its duration [s].
        dt: Sample period [s].

    Returns:
        ``round(duration / dt)``.

    Raises:
        ParameterError: ``duration`` is not a whole number of samples (within
            :data:`GRID_TOLERANCE` of a sample); the message names the nearest allowed
            durations.
    """
    ratio = duration / dt
    n = round(ratio)
    if not abs(ratio - n) <= GRID_TOLERANCE:
        low, high = math.floor(ratio) * dt, math.ceil(ratio) * dt
        raise ParameterError(
            f"{name} {duration:.9g} s is not a whole number of dt {dt} s samples "
            f"({ratio:.6g}); every phase of a walk lasts whole samples: use "
            f"{low:.9g} s or {high:.9g} s"
        )
    return n


def require_positive(name: str, value: float, unit: str) -> None:
    """Raise ParameterError unless ``value > 0``.

    Args:
        name: Parameter name for the message.
        value: The value to check.
        unit: Unit for the message, e.g. ``"m"``.

    Raises:
        ParameterError: ``value <= 0``.
    """
    if not value > 0.0:
        raise ParameterError(f"{name} {value} {unit} is not allowed; it must be > 0 {unit}")



#: The rule no range can hold, stated in the descriptors of the gait fields it limits.
_ROBOT_RULE = (
    "the robot (URDF) must be able to walk the gait it gives: whole-body IK, every knee bent"
    " by at least knee_margin (refused with the reason otherwise)"
)

@dataclass(frozen=True)
class GaitParameters:
    """What the walk looks like, shared by every pendulum model.

    A step is one single support (SSP) followed by one double support (DSP); the walk starts
    with both feet side by side and the COM at rest midway between them, takes ``num_steps``
    foot placements (the first lands ``step_length`` ahead, the last lands beside the stance
    foot) and ends at rest again.

    Attributes:
        step_length: S, forward distance between consecutive footholds [m]; at least 1 mm
            either way (< 0: backward walking, each single support the forward one
            reflected), and the steady step must stay within the leg's reach
            (max_leg_length) for the model's height.
        step_period: T, duration of one SSP plus one DSP [s].
        double_support_ratio: Share of T spent in double support, in (0, 1).
        foot_separation: Lateral distance between the left and right footholds [m] (default:
            the URDF's hip width).
        swing_height: Peak height of the swing sole above the ground [m], below
            max_leg_length.
        num_steps: Foot placements in the walk, including the first and the closing one.
        dt: Sample period of the output [s]: sim_bridge_node's dt; every phase needs >= 4
            samples.
        max_leg_length: Reach limit of |COM - foothold|: thigh plus shank [m] (default: the
            URDF's).
        gravity: g [m/s^2].
        mass: Total mass, the point mass of the pendulum models [kg] (default: the URDF's).
        foot_length: Sole length along x, centred on the sole origin [m] (default: the
            URDF's sole box).
        foot_width: Sole width along y, centred on the sole origin [m] (default: the URDF's
            sole box).
        start_duration: Double support that takes the COM from rest to the first SSP [s].
        stop_duration: Double support that brings the COM to rest after the last SSP [s].
        lateral_step: Sideways displacement of the body per step, + to the left [m];
            |lateral_step| < foot_separation (side-stepping: the leading foot lands
            2 |lateral_step| wider, :func:`cipm_core.gait.pattern.side_step_widening`).
    """

    # ``range`` metadata: the static bounds a ROS parameter descriptor carries (rclpy refuses
    # a value outside them), each a closed interval this validation accepts; the limits that
    # depend on other fields or on the robot are checked below and stated as ``constraint``.
    step_length: float = field(default=0.10, metadata={  # [m]
        "range": (-0.5, 0.5), "constraint": "|step_length| >= MIN_STEP_LENGTH (1 mm);"
        " the model must reach it in T_ssp; " + _ROBOT_RULE})
    step_period: float = field(default=0.8, metadata={  # [s]
        "range": (0.01, 10.0), "constraint": "both phases whole multiples of dt; " + _ROBOT_RULE})
    double_support_ratio: float = field(default=0.2, metadata={  # [-]
        "range": (0.01, 0.99), "constraint": "both phases whole multiples of dt"})
    foot_separation: float = field(  # [m]
        default_factory=lambda: default_robot_dimensions().hip_width
    )
    swing_height: float = field(default=0.025, metadata={  # [m]
        "range": (0.001, 0.2), "constraint": "below max_leg_length; " + _ROBOT_RULE})
    num_steps: int = field(default=20, metadata={"range": (2, 100000)})  # [-]
    dt: float = field(default=PHYSICS_DT, metadata={"range": (1e-4, 0.05)})  # [s]
    max_leg_length: float = field(  # [m]
        default_factory=lambda: default_robot_dimensions().leg_length
    )
    gravity: float = field(default=GRAVITY, metadata={"range": (0.0, 30.0)})  # [m/s^2]
    mass: float = field(default_factory=lambda: default_robot_dimensions().mass)  # [kg]
    foot_length: float = field(  # [m]
        default_factory=lambda: default_robot_dimensions().foot_length
    )
    foot_width: float = field(  # [m]
        default_factory=lambda: default_robot_dimensions().foot_width
    )
    start_duration: float = field(default=0.4, metadata={  # [s]
        "range": (0.01, 10.0), "constraint": "a whole multiple of dt; " + _ROBOT_RULE})
    stop_duration: float = field(default=0.4, metadata={  # [s]
        "range": (0.01, 10.0), "constraint": "a whole multiple of dt; " + _ROBOT_RULE})
    lateral_step: float = field(default=0.0, metadata={  # [m]
        "range": (-0.2, 0.2), "constraint": "|lateral_step| below foot_separation (the URDF's"
        " hip width) and within the side-step limit of the phase timing; " + _ROBOT_RULE})

    def __post_init__(self) -> None:
        require_finite(self)
        if not abs(self.step_length) >= MIN_STEP_LENGTH:
            raise ParameterError(
                f"step_length {self.step_length} m is not allowed; it must be at least "
                f"{MIN_STEP_LENGTH} m forward (> 0) or backward (< 0): stepping in place is not "
                "implemented"
            )
        require_positive("step_period", self.step_period, "s")
        if not 0.0 < self.double_support_ratio < 1.0:
            raise ParameterError(
                f"double_support_ratio {self.double_support_ratio} is not allowed; "
                "it must lie in the open interval (0, 1)"
            )
        for name, unit in (
            ("foot_separation", "m"),
            ("swing_height", "m"),
            ("dt", "s"),
            ("max_leg_length", "m"),
            ("gravity", "m/s^2"),
            ("mass", "kg"),
            ("foot_length", "m"),
            ("foot_width", "m"),
            ("start_duration", "s"),
            ("stop_duration", "s"),
        ):
            require_positive(name, getattr(self, name), unit)
        if isinstance(self.num_steps, bool) or not isinstance(self.num_steps, int):
            raise ParameterError(f"num_steps {self.num_steps!r} must be an integer >= 2")
        if self.num_steps < 2:
            raise ParameterError(
                f"num_steps {self.num_steps} is not allowed; a walk needs >= 2 steps "
                "(setting off and closing)"
            )
        shortest = min(self.double_support_duration, self.start_duration, self.stop_duration)
        if not self.dt * 4.0 <= shortest:
            raise ParameterError(
                f"dt {self.dt} s is too coarse; every phase needs >= 4 samples, "
                f"so dt <= {shortest / 4.0:.6g} s"
            )
        longest = max(
            self.start_duration + self.single_support_duration,
            self.step_period,
            self.stop_duration,
        )
        if not longest / self.dt + 1.0 <= MAX_SAMPLES:
            raise ParameterError(
                f"dt {self.dt} s is too fine: the longest step of the walk ({longest:.6g} s) "
                f"would have {longest / self.dt:.3g} samples, more than the {MAX_SAMPLES} "
                f"samples a walk may have, so dt >= {longest / (MAX_SAMPLES - 1):.3g} s"
            )
        for name, duration in (
            ("start_duration", self.start_duration),
            ("stop_duration", self.stop_duration),
            ("double support (double_support_ratio x step_period)",
             self.double_support_duration),
            ("single support ((1 - double_support_ratio) x step_period)",
             self.single_support_duration),
        ):
            whole_samples(name, duration, self.dt)
        if not self.swing_height < self.max_leg_length:
            raise ParameterError(
                f"swing_height {self.swing_height} m must be below max_leg_length "
                f"{self.max_leg_length} m"
            )
        if not abs(self.lateral_step) < self.foot_separation:
            raise ParameterError(
                f"lateral_step {self.lateral_step} m is not allowed; |lateral_step| must be "
                f"below foot_separation {self.foot_separation} m so the feet do not cross"
            )

    @classmethod
    def for_robot(cls, robot: RobotDimensions, **gait: float | int) -> GaitParameters:
        """Walk parameters whose robot facts are those of ``robot``.

        Args:
            robot: Dimensions read from a URDF
                (:func:`cipm_core.robot.description.load_robot_dimensions`).
            **gait: Any other field (step_length, step_period, ...).

        Returns:
            The parameters, with mass, max_leg_length, foot_separation, foot_length and
            foot_width taken from ``robot``.

        Raises:
            ParameterError: A value is invalid, or ``gait`` names a robot fact too.
        """
        facts = robot_facts(robot)
        clash = sorted(set(facts) & set(gait))
        if clash:
            raise ParameterError(
                f"{', '.join(clash)} come from the robot description; give only the walk's "
                "own fields besides the robot"
            )
        return cls(**facts, **gait)  # type: ignore[arg-type]

    @property
    def single_support_duration(self) -> float:
        """Duration of one single support, (1 - ratio) T [s]."""
        return self.step_period * (1.0 - self.double_support_ratio)

    @property
    def double_support_duration(self) -> float:
        """Duration of one double support, ratio T [s]."""
        return self.step_period * self.double_support_ratio

    @property
    def start_samples(self) -> int:
        """Samples of the start double support [-]."""
        return whole_samples("start_duration", self.start_duration, self.dt)

    @property
    def stop_samples(self) -> int:
        """Samples of the stop double support [-] (its end sample not counted)."""
        return whole_samples("stop_duration", self.stop_duration, self.dt)

    @property
    def double_support_samples(self) -> int:
        """Samples of one double support [-]."""
        return whole_samples("double support", self.double_support_duration, self.dt)

    @property
    def single_support_samples(self) -> int:
        """Samples of one single support [-]."""
        return whole_samples("single support", self.single_support_duration, self.dt)

    @property
    def step_samples(self) -> int:
        """Samples of one step period, double plus single support [-]."""
        return self.double_support_samples + self.single_support_samples

    @property
    def speed(self) -> float:
        """Steady forward speed S / T [m/s]."""
        return self.step_length / self.step_period


ROBOT_FACT_FIELDS: tuple[str, ...] = (
    "mass",
    "max_leg_length",
    "foot_separation",
    "foot_length",
    "foot_width",
)
"""The GaitParameters fields that are facts of the robot, read from its URDF."""


def robot_facts(robot: RobotDimensions) -> dict[str, float]:
    """The GaitParameters fields a robot's URDF fixes (:data:`ROBOT_FACT_FIELDS`).

    Args:
        robot: Dimensions read from a URDF.

    Returns:
        ``{"mass": [kg], "max_leg_length": [m], "foot_separation": [m], "foot_length": [m],
        "foot_width": [m]}``.
    """
    return {
        "mass": robot.mass,
        "max_leg_length": robot.leg_length,
        "foot_separation": robot.hip_width,
        "foot_length": robot.foot_length,
        "foot_width": robot.foot_width,
    }


@dataclass(frozen=True)
class LipmParameters:
    """Linear inverted pendulum: the COM stays at a constant height.

    Attributes:
        com_height: h, COM height above the ground [m] (default rule in the module docstring).
    """

    com_height: float = field(default=0.205, metadata={  # [m]
        "range": (0.01, 1.0), "constraint": "below max_leg_length; " + _ROBOT_RULE})

    def __post_init__(self) -> None:
        require_finite(self)
        require_positive("com_height", self.com_height, "m")


@dataclass(frozen=True)
class CipmParameters:
    """Cylindrical inverted pendulum (the paper): (x - xp)^2 + z^2 = r^2.

    Attributes:
        radius: r, cylinder radius [m] (default rule in the module docstring).
        linearized: Use the small-angle model of the paper's eq. 14-17 instead of eq. 11-13.
    """

    radius: float = field(default=0.2075, metadata={  # [m]
        "range": (0.01, 1.0), "constraint": "below max_leg_length; " + _ROBOT_RULE})
    linearized: bool = False

    def __post_init__(self) -> None:
        require_finite(self)
        require_positive("radius", self.radius, "m")
        if not isinstance(self.linearized, bool):
            raise ParameterError(f"linearized {self.linearized!r} must be a bool")


@dataclass(frozen=True)
class IpmParameters:
    """Spherical inverted pendulum with zero moment about the pivot: |COM - p| = r.

    Attributes:
        radius: r, leg length [m] (default rule in the module docstring).
    """

    radius: float = field(default=0.2075, metadata={  # [m]
        "range": (0.01, 1.0), "constraint": "below max_leg_length; " + _ROBOT_RULE})

    def __post_init__(self) -> None:
        require_finite(self)
        require_positive("radius", self.radius, "m")


ModelParameters = LipmParameters | CipmParameters | IpmParameters

"""planner_node: plans the walk online, one step ahead at a time, and publishes references.

Publishes (docs/contract.md):
    ``/gait/reference`` (trajectory_msgs/MultiDOFJointTrajectory): one chunk per step, at
    least ``steps_ahead`` step periods ahead of the clock; joint_names ``com, left_foot,
    right_foot, zmp``; header.stamp = chunk start.
    ``/gait/com_reference``, ``/gait/zmp_reference`` (geometry_msgs/PointStamped): the
    reference at the current time, every ``update_period``.
    ``/gait/support_phase`` (std_msgs/UInt8): on change (0 double, 1 left, 2 right).
    ``/gait/footsteps`` (visualization_msgs/MarkerArray) and ``/gait/footstep_plan``
    (nav_msgs/Path, stamps = landing times): the footholds planned so far, on change.
    ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): what it did about a step found
    infeasible (WARN replanned or stopping, ERROR aborted).
    ``/gait/walk_end`` (std_msgs/Header, latched): once the walk's last chunk is planned
    (``walk_mode: steps``: the stop that brings it to rest), stamp = that chunk's last sample
    (again if a rejection replans it). Nothing else ends a walk: a velocity-mode walk, which
    stands between commands, and an aborted one never publish it, and a refused /cmd_vel
    or parameter changes nothing.
Subscribes:
    ``/cmd_vel`` (geometry_msgs/Twist): linear.x sets the step length (v T, < 0 backward) of
    the next unplanned step, linear.y the side step (v_y T, at most 0.2 T_dsp^2: 5.1 mm slow,
    2.9 mm fast; side steps need linear.x != 0). ``walk_mode: steps`` (the experiment's fixed
    ``gait.num_steps`` walk, default): the walk starts after ``start_delay``, linear.x 0 stops
    it for good, a reversal is refused. ``walk_mode: velocity`` (a walking engine): the robot
    stands (standing chunks on /gait/reference) until a nonzero command, walks, closes the
    walk with the feet side by side when linear.x and linear.y are 0 (within ``steps_ahead``
    + 1 steps: run it with steps_ahead 1 for "within two"), stands, and sets off again on the
    next command; a command in the other direction closes the walk and sets off the other
    way. Requests the model or the robot cannot do are refused with a warning that names the
    limit (the walk goes on with the last accepted command); a command sent before the walk
    starts is kept and applied.
    ``/gait/reference_rejections`` (diagnostic_msgs/DiagnosticArray): chunks the IK node
    cannot follow, named by the CRC-32 of their bytes. The planner plans that step again
    (:meth:`cipm_core.gait.online.OnlineWalk.reject`): with the previous step's parameters
    (undoing the /cmd_vel or parameter change that made it infeasible), else as the closing
    step, else it aborts the walk; each outcome is logged and put on ``/diagnostics``, never
    silent. A rejection of a chunk that is not one of its current ones (replaced already, or
    someone else's) is ignored.

Closed loop (``feedback.enabled``, off by default: the paper's experiment is open loop):
    subscribes ``/joint_states`` and ``/imu/data`` (paired by stamp) and runs the library's
    :class:`~cipm_core.robot.estimation.StateEstimator` (``feedback.state_source``
    ``estimator``; ``ground_truth`` takes the pelvis pose from ``/odom`` instead of the IMU)
    and :class:`~cipm_core.gait.feedback.FeedbackLoop`: every ``feedback.loop.control_period``
    in single support the landing of the swing foot may move (step adjustment, path
    following); the replanned chunks go out on ``/gait/reference`` (the current step's from
    ``feedback.replan_delay`` after the state sample on, the next step's whole) and the new
    footholds on ``/gait/footsteps`` and ``/gait/footstep_plan``. ``/gait/feedback_stamp``
    says which state sample the loop has acted on, once every replanned chunk is back from
    the IK node (``/joint_commands``): the bridge's lockstep waits for it. Bad input (no
    IMU, NaN, samples out of order, a COM beyond physical bounds, a stale state) never moves a
    footstep: the nominal plan goes on, a throttled warning and a ``/diagnostics`` WARN say
    why, and the loop resumes when the input is sane again.

Parameters: ``urdf_path`` (read-only; empty: the project's URDF), ``model`` (lipm, cipm,
ipm), ``steps_ahead``, ``start_delay``, ``update_period``, ``gait.*`` (GaitParameters but its
robot facts), ``lipm.com_height``, ``cipm.radius``, ``cipm.linearized``, ``ipm.radius``. The
robot facts of the walk (point mass, leg reach, foot separation = hip width, sole size) come
from the URDF at ``urdf_path``, not from parameters. A change at run time is accepted only
if it takes effect, and the log says from which step: the planner tries it first on a copy
of its current state (:func:`cipm_core.gait.dry_run.check_change`: the check it runs when
the change is made); otherwise it is refused with the reason and the node keeps the old
value. The parameters of a model that is not the active one are checked as if it were (its
reach, the robot) and kept for when it is selected. Only what changed is handed to the
planner: a model or feet change keeps the walk's step, and in ``walk_mode: velocity`` a gait
change keeps the commanded speed and side speed (/cmd_vel sets them: ``gait.step_length``,
``gait.lateral_step`` and ``gait.num_steps`` are refused there once the walk exists);
``start_delay`` is refused once the walk is scheduled, and every change once nothing more is
planned (the walk over or aborted) or while a velocity-mode set-off is pending (a gait change
while a walk closes: :mod:`cipm_core.gait.dry_run` says why). ``feedback.*`` but
``feedback.replan_delay`` is read-only (the closed loop is built at start-up). The library
does the work (:class:`cipm_core.gait.online.OnlineWalk`); this node only converts. Runs on
sim time with ``use_sim_time:=true`` (/clock from the sim bridge).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header, UInt8
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from cipm_core.errors import CipmError, InfeasibleStepError, MessageError, ParameterError
from cipm_core.gait import POINT_MASS_ONLY
from cipm_core.gait.dry_run import (
    KEEP,
    ChangeOutcome,
    WalkChange,
    apply_change,
    check_change,
    gait_keeping_step,
)
from cipm_core.gait.feedback import STATE_SOURCES, FeedbackLoop, FeedbackSettings
from cipm_core.gait.foot_motion import FootRotationParameters
from cipm_core.gait.limits import STEP_RESOLUTION, largest_accepted
from cipm_core.gait.online import OnlineWalk, Recovery, RecoveryEvent
from cipm_core.gait.parameters import (
    MIN_STEP_LENGTH,
    ROBOT_FACT_FIELDS,
    CipmParameters,
    GaitParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.pattern import GaitPlanner, validate_reach
from cipm_core.gait.registry import MODEL_NAMES, make_model
from cipm_core.gait.trajectory import SupportPhase, WalkTrajectory
from cipm_core.robot.description import load_robot_description, load_robot_dimensions
from cipm_core.robot.estimation import OrientationFilter, StateEstimator
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.robot.pairing import PairingOutcome, StampPairing, Unpaired
from cipm_core.robot.transforms import stamp_nanoseconds
from cipm_core.rotations import yaw_of_quaternion
from cipm_core.wholebody.feasibility import KNEE_MARGIN, RobotFeasibility
from cipm_core.wholebody.walk_ik import solve_walk_trajectory_ik
from cipm_msgs_py import convert, fastcdr, names
from cipm_msgs_py.arrays import ReferenceChunk
from cipm_msgs_py.fastcdr import chunk_key
from cipm_msgs_py.log_throttle import LogThrottle
from cipm_msgs_py.markers import footstep_plan_to_msgs
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass, flatten_dataclass
from cipm_msgs_py.qos import qos_for

# gait.* fields that are robot facts: read from the URDF (urdf_path), never parameters.
ROBOT_FACT_PARAMETERS = tuple(f"gait.{name}" for name in ROBOT_FACT_FIELDS)
# Read at start-up only (the closed loop is built once): read-only, so a set is refused.
FEEDBACK_SETUP_PARAMETERS = ("feedback.enabled", "feedback.state_source",
                             *flatten_dataclass(FeedbackSettings(), "feedback.loop"))
_KEPT_CHUNK_KEYS = 64  # chunk keys kept for rejections (the IK answers within a few chunks)
# A joint command chunk or a rejection this close to a replanned chunk's start is that chunk's
# answer [ns] (a rejection's start_time is written to the microsecond).
_SAME_START_NS = 1000


@dataclass(frozen=True)
class PlannerRobotSource:
    """Where the planner node reads the robot from.

    Attributes:
        urdf_path: URDF of the robot; empty for the project's own (read at start-up). Its
            total mass is the point mass (gait.mass), thigh + shank the reach
            (gait.max_leg_length), the hip width the foot separation, the sole box the foot
            size.
    """

    urdf_path: str = ""


@dataclass(frozen=True)
class PlannerFeedbackParameters:
    """The planner's closed loop (module docstring).

    Attributes:
        enabled: Replan from the measured state (step adjustment, path following).
        state_source: ``estimator`` (joint encoders + pelvis IMU) or ``ground_truth`` (joint
            encoders + the simulator's pelvis orientation on /odom, paired by stamp: run the
            bridge with ``state_publish_every: 1``, else 9 of 10 joint states have no pose
            and the loop keeps falling back).
        replan_delay: A replanned current step changes from this long after the state
            sample on (the bridge may be that far ahead: keep it >= the bridge's
            ``feedback_max_lag``) [s].
        loop: The feedback loop (control period, bad-input bounds, step adjustment).
    """

    enabled: bool = False
    state_source: str = field(default="estimator", metadata={"choices": STATE_SOURCES})
    replan_delay: float = field(default=0.012, metadata={"range": (0.0, 1.0)})  # [s]
    loop: FeedbackSettings = field(default_factory=FeedbackSettings)

    def __post_init__(self) -> None:
        if self.state_source not in STATE_SOURCES:
            raise ParameterError(
                f"feedback.state_source {self.state_source!r} must be one of {STATE_SOURCES}"
            )
        if not (math.isfinite(self.replan_delay) and self.replan_delay >= 0.0):
            raise ParameterError(f"feedback.replan_delay {self.replan_delay} s must be >= 0")


@dataclass(frozen=True)
class PlannerNodeParameters:
    """Parameters of the planner node.

    Attributes:
        walk_mode: ``steps`` (a walk of ``gait.num_steps`` steps after ``start_delay``, the
            experiment's) or ``velocity`` (stand until /cmd_vel asks to walk, stop when it
            is zero, walk again; ``gait.num_steps`` unused).
        model: Single-support pendulum model: lipm, cipm or ipm.
        steps_ahead: Step periods planned beyond the current time (>= 1).
        start_delay: Time from the first valid clock reading to the walk start [s].
        update_period: Period of the planning / current-reference timer [s].
        gait: Walk parameters (step length, period, double-support share, ...).
        lipm: LIPM parameters.
        cipm: CIPM parameters.
        ipm: IPM parameters.
        foot_rotation: Heel-strike and toe-off (angles [rad], windows [s]); zero angles, the
            default, are the flat-foot gait of the paper.
        knee_margin: Smallest knee bend the robot-true check allows, any leg, any instant
            [rad] (the fairness rule's 15 degrees by default).
        robot_check: Check every gait (at start-up, ``ros2 param set`` and ``/cmd_vel``) and
            every planned step on the robot's whole-body IK within its joint limits and the
            knee margin (about 60-180 ms per gait, 10-20 ms per step). Off: only the
            point-mass reach check; the IK node's rejections then catch what it cannot do.
        feedback: The closed loop (off by default).
    """

    walk_mode: str = field(default="steps", metadata={"choices": names.WALK_MODES})
    model: str = field(default="cipm", metadata={"choices": MODEL_NAMES})
    steps_ahead: int = field(default=2, metadata={"range": (1, 20)})
    start_delay: float = field(default=0.5, metadata={"range": (0.0, 60.0)})  # [s]
    update_period: float = field(default=0.01, metadata={"range": (0.001, 1.0)})  # [s]
    gait: GaitParameters = field(default_factory=GaitParameters)
    lipm: LipmParameters = field(default_factory=LipmParameters)
    cipm: CipmParameters = field(default_factory=CipmParameters)
    ipm: IpmParameters = field(default_factory=IpmParameters)
    foot_rotation: FootRotationParameters = field(default_factory=FootRotationParameters)
    knee_margin: float = field(  # [rad]
        default=KNEE_MARGIN, metadata={
            "range": (0.001, 1.57),
            "constraint": "the robot (URDF) must be able to walk the gait with every knee bent"
            " at least this much (whole-body IK)",
        }
    )
    robot_check: bool = True
    feedback: PlannerFeedbackParameters = field(default_factory=PlannerFeedbackParameters)

    def __post_init__(self) -> None:
        if self.walk_mode not in names.WALK_MODES:
            raise ParameterError(
                f"walk_mode {self.walk_mode!r} is not one of {', '.join(names.WALK_MODES)}"
            )
        if self.model not in MODEL_NAMES:
            raise ParameterError(f"model {self.model!r} is not one of {', '.join(MODEL_NAMES)}")
        if self.steps_ahead < 1:
            raise ParameterError(f"steps_ahead {self.steps_ahead} must be >= 1")
        if not 0.0 < self.knee_margin < math.pi / 2:
            raise ParameterError(
                f"knee_margin {self.knee_margin} rad is not allowed; it must lie in (0, pi/2)"
            )
        for name in ("start_delay", "update_period"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0.0 or (name == "update_period"
                                                            and value == 0.0):
                raise ParameterError(f"{name} {value} s must be finite and > 0 (>= 0 for delay)")
        try:
            validate_reach(make_model(self.model_parameters, self.gait.gravity), self.gait)
        except InfeasibleStepError as error:
            raise ParameterError(str(error)) from error
        try:
            # Plans a short heel-toe template walk: the refusals planning would give, now.
            GaitPlanner(self.gait, self.model_parameters, foot_rotation=self.foot_rotation,
                        feasibility=POINT_MASS_ONLY)
        except InfeasibleStepError as error:
            raise ParameterError(str(error)) from error

    @property
    def model_parameters(self) -> ModelParameters:
        """Parameters of the selected model."""
        parameters: ModelParameters = getattr(self, self.model)  # one field per registry entry
        return parameters


def _changed_parameters(old: PlannerNodeParameters, new: PlannerNodeParameters) -> str:
    """``name = value`` of every parameter that differs, for the log."""
    before = flatten_dataclass(old, exclude=ROBOT_FACT_PARAMETERS)
    after = flatten_dataclass(new, exclude=ROBOT_FACT_PARAMETERS)
    return ", ".join(f"{k} = {v}" for k, v in after.items() if before.get(k) != v) or "nothing"


def _walk_line(p: PlannerNodeParameters) -> str:
    """The walk a node starts, in one line: model, feet, steps, speed."""
    g, rotation = p.gait, p.foot_rotation
    feet = "flat feet" if rotation.flat else (
        f"heel-toe feet (heel strike {math.degrees(rotation.heel_strike_angle):.1f} deg, "
        f"toe-off {math.degrees(rotation.toe_off_angle):.1f} deg)"
    )
    steps = "steps set by /cmd_vel" if p.walk_mode == "velocity" else (
        f"{g.num_steps} steps of {g.step_length:.4f} m ({g.speed:.4f} m/s)")
    return f"model {p.model}, {feet}, {steps}, step_period {g.step_period} s"


def _from_step(outcome: ChangeOutcome) -> str:
    """From which step a change takes effect, and what the walk plans with then."""
    g = outcome.gait
    where = f"from step {outcome.from_step}"
    if outcome.standing:
        where += " (standing: the next set-off is the first step walked with it)"
    return (
        f"{where}: model {outcome.model.name}, step_length {g.step_length:.4f} m, "
        f"lateral_step {g.lateral_step:.4f} m, step_period {g.step_period} s"
    )


class PlannerNode(Node):
    """The planner node (see the module docstring).

    Args:
        context: rclpy context; the default one if None.
        parameter_overrides: Start-up parameter values (besides the command line's).
    """

    def __init__(
        self,
        *,
        context: Context | None = None,
        parameter_overrides: list[Parameter] | None = None,
    ) -> None:
        super().__init__(
            names.PLANNER_NODE, context=context, parameter_overrides=parameter_overrides
        )
        self._throttle = LogThrottle()  # throttled lines: decided before they are built
        self._robot_source = declare_parameters_from_dataclass(
            self, "", PlannerRobotSource(), read_only=("urdf_path",)
        )
        urdf_path = self._robot_source.value.urdf_path
        self.robot = load_robot_dimensions(urdf_path)
        self._kinematics = RobotKinematics(load_robot_description(urdf_path or None))
        self._robot_checks: dict[float, RobotFeasibility] = {}  # knee margin -> its check
        self.walk: OnlineWalk | None = None
        self._applied: PlannerNodeParameters | None = None  # None while starting up
        self._settings = declare_parameters_from_dataclass(
            self,
            "",
            PlannerNodeParameters(gait=GaitParameters.for_robot(self.robot)),
            read_only=("gait.dt", "gait.gravity", "update_period", "walk_mode",
                       *FEEDBACK_SETUP_PARAMETERS),
            on_change=self._on_parameters,
            exclude=ROBOT_FACT_PARAMETERS,
            validator=self._validate,
        )
        self._applied = self._settings.value
        self.chunks_published = 0
        self._last_phase: int | None = None
        self._footsteps_published = 0  # footstep revision published
        self._reference_pub = self._publisher(
            MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC
        )
        self._com_pub = self._publisher(PointStamped, names.COM_REFERENCE_TOPIC)
        self._zmp_pub = self._publisher(PointStamped, names.ZMP_REFERENCE_TOPIC)
        self._phase_pub = self._publisher(UInt8, names.SUPPORT_PHASE_TOPIC)
        self._markers_pub = self._publisher(MarkerArray, names.FOOTSTEPS_TOPIC)
        self._path_pub = self._publisher(Path, names.FOOTSTEP_PLAN_TOPIC)
        self._diagnostics_pub = self._publisher(DiagnosticArray, names.DIAGNOSTICS_TOPIC)
        self._walk_end_pub = self._publisher(Header, names.WALK_END_TOPIC)
        self._last_chunk_end = math.nan  # [s] last sample of the latest chunk published
        self._announced_end = math.nan  # [s] the walk end last put on /gait/walk_end
        self._cmd_sub = self.create_subscription(
            Twist, names.CMD_VEL_TOPIC, self.on_cmd_vel, qos_for(names.CMD_VEL_TOPIC)
        )
        self._rejections_sub = self.create_subscription(
            DiagnosticArray,
            names.REFERENCE_REJECTIONS_TOPIC,
            self.on_rejections,
            qos_for(names.REFERENCE_REJECTIONS_TOPIC),
        )
        # (length, CRC-32) of each current chunk's bytes -> its step index
        self._chunk_steps: dict[tuple[int, int], int] = {}
        self.recoveries: list[RecoveryEvent] = []
        self._pending_cmd_vel: Twist | None = None  # a command before the walk started
        self._setup_feedback()
        self._timer = self.create_timer(self.parameters.update_period, self.on_timer)
        p = self.parameters
        r = self.robot
        walk = (f"{p.gait.num_steps} steps" if p.walk_mode == "steps"
                else "velocity mode (stands until /cmd_vel)")
        self.get_logger().info(
            f"planner: model {p.model}, S = {p.gait.step_length} m, T = "
            f"{p.gait.step_period} s, {walk}, {p.steps_ahead} ahead; robot "
            f"(URDF) m = {r.mass} kg, leg {r.leg_length} m, hip width {r.hip_width} m, "
            f"sole {r.foot_length} x {r.foot_width} m"
        )

    # ------------------------------------------------------------------ closed loop

    def _setup_feedback(self) -> None:
        """The closed loop's state, subscriptions and stamp publisher (feedback.enabled)."""
        p = self.parameters.feedback
        self.feedback_loop: FeedbackLoop | None = None
        self.replans_published = 0
        self.state_samples = 0
        self.feedback_fallback = False  # the loop is falling back to the nominal plan
        if not p.enabled:
            return
        self.feedback_loop = FeedbackLoop(p.loop)
        half = 0.5 * self.parameters.gait.foot_separation
        self._estimator = StateEstimator(
            self._kinematics, left_sole_in_odom=np.array([0.0, half, 0.0])
        )
        self._orientation_filter = OrientationFilter()
        self._pairing = StampPairing()  # /joint_states with /imu/data (or /odom) by stamp
        self._last_tick = -math.inf
        self._pending_replans: set[int] = set()  # chunk starts [ns] not back from the IK
        self._acted_until = math.nan  # [s] the last state sample the loop has acted on
        self._stamp_pub = self._publisher(Header, names.FEEDBACK_STAMP_TOPIC)
        self.create_subscription(
            JointState, names.JOINT_STATES_TOPIC, self._on_joint_state,
            qos_for(names.JOINT_STATES_TOPIC),
        )
        if p.state_source == "estimator":
            self.create_subscription(Imu, names.IMU_TOPIC, self._on_imu, qos_for(names.IMU_TOPIC))
        else:
            self.create_subscription(
                Odometry, names.ODOM_TOPIC, self._on_odom, qos_for(names.ODOM_TOPIC)
            )
        self.create_subscription(
            JointTrajectory, names.JOINT_COMMANDS_TOPIC, self._on_joint_commands,
            qos_for(names.JOINT_COMMANDS_TOPIC), raw=True,
        )

    def _on_joint_state(self, msg: JointState) -> None:
        """A joint-encoder sample: paired with the attitude of the same stamp."""
        try:
            sample = convert.joint_state_from_msg(msg)
            sample.require("position")
            positions = sample.position
        except (CipmError, AttributeError) as error:
            self._bad_input(f"{names.JOINT_STATES_TOPIC}: {error}")
            return
        stamp = msg.header.stamp
        self._on_pairing(
            self._pairing.add_joint_state(stamp_nanoseconds(stamp.sec, stamp.nanosec), positions)
        )

    def _on_imu(self, msg: Imu) -> None:
        """A pelvis IMU sample, paired with the joint state of that stamp.

        The orientation goes through the complementary filter with the gyro (a perfect IMU
        passes it unchanged; a noisy one would make the COM velocity noisy, section 10).
        """
        q, w = msg.orientation, msg.angular_velocity
        key = stamp_nanoseconds(msg.header.stamp.sec, msg.header.stamp.nanosec)
        try:
            attitude = self._orientation_filter.update(
                key * 1e-9, np.array((q.x, q.y, q.z, q.w)), np.array((w.x, w.y, w.z))
            )
        except CipmError as error:
            self._bad_input(f"{names.IMU_TOPIC}: {error}")
            return
        self._on_pairing(self._pairing.add_attitude(key, np.array(attitude, dtype=float)))

    def _on_odom(self, msg: Odometry) -> None:
        """Ground truth (opt-in): the pelvis orientation from the simulator's /odom."""
        q = msg.pose.pose.orientation
        key = stamp_nanoseconds(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self._on_pairing(self._pairing.add_attitude(key, np.array((q.x, q.y, q.z, q.w), float)))

    def _on_pairing(self, outcome: PairingOutcome) -> None:
        """Act on what a sample did to the pairing: process a pair, report a missing attitude.

        Joint states given up because a newer pair came or too many waited are dropped
        without a word (the newer sample is the state); an out-of-order pair and joint
        states whose attitude did not come (the IMU is missing or late) fall back.
        """
        missing = outcome.stamps(Unpaired.NO_ATTITUDE)
        if missing:
            estimator = self.parameters.feedback.state_source == "estimator"
            topic = names.IMU_TOPIC if estimator else names.ODOM_TOPIC
            self._bad_input(
                f"no {topic} sample for /joint_states at {max(missing) * 1e-9:.3f} s (missing "
                "or late)", time=max(missing) * 1e-9,
            )
        for key in outcome.stamps(Unpaired.OUT_OF_ORDER):
            self._bad_input(f"state sample at {key * 1e-9:.4f} s out of order")
        if outcome.paired is not None:
            sample = outcome.paired
            self._process_state(sample.stamp_ns, sample.joint_positions,
                                sample.pelvis_orientation)

    def _bad_input(self, why: str, time: float | None = None) -> None:
        """Fall back to the nominal plan, say why (throttled log + diagnostic), go on."""
        loop = self.feedback_loop
        assert loop is not None
        before = loop.fallback
        t = self._now() if time is None else time
        loop.observe(t, SupportPhase.LEFT, np.full(3, math.nan), np.full(3, math.nan), math.nan)
        loop.fallback = why
        self._report_feedback_events(before)
        if time is not None:
            self._acted(time)  # the stamp goes on: the nominal plan needs no state

    def _process_state(self, key: int, positions: np.ndarray, attitude: np.ndarray) -> None:
        """One paired sample, in stamp order: estimate, observe, at a control tick maybe replan.

        Args:
            key: The sample's stamp [ns].
            positions: Joint angles, contract order, shape (12,) [rad].
            attitude: Pelvis orientation (x, y, z, w), shape (4,).
        """
        loop = self.feedback_loop
        assert loop is not None
        t = key * 1e-9
        before = loop.fallback
        try:
            estimate = self._estimator.update(t, positions, attitude)
        except CipmError as error:
            self._bad_input(f"estimate refused: {error}", time=t)
            return
        self.state_samples += 1
        loop.observe(t, estimate.stance, estimate.com_position_in_stance_sole,
                     estimate.stance_sole_in_odom, yaw_of_quaternion(attitude))
        if self.walk is not None and not self.walk.finished \
                and t >= self._last_tick + loop.settings.control_period - 1e-9:
            self._last_tick = t
            delay = self.parameters.feedback.replan_delay
            try:
                chunks = loop.control(self.walk, t, self._check_on_ik, change_from=t + delay)
            except CipmError as error:  # never let a replan kill the node
                loop.events.append(f"t = {t:.3f} s: replan failed: {error}")
                chunks = []
            if chunks:
                self._publish_replan(chunks, t + delay, t)
        self._report_feedback_events(before)
        self._acted(t)

    def _check_on_ik(self, chunks: list) -> None:
        """The IK node's library call on replanned chunks: raises if it would reject one.

        A replan the IK node cannot follow must not go out (the planner would have to abort
        the step it is in); the loop then tries a smaller change.
        """
        for chunk in chunks:
            solve_walk_trajectory_ik(self._kinematics, chunk)

    def _publish_replan(
        self, chunks: list[WalkTrajectory], change_from: float, state_time: float
    ) -> None:
        """The replanned chunks: the current step's from ``change_from`` on, the next whole."""
        assert self.walk is not None
        first = int(chunks[0].step_index[0])
        self._chunk_steps = {k: i for k, i in self._chunk_steps.items() if i < first}
        for index, chunk in enumerate(chunks):
            part = chunk.after(change_from) if index == 0 else chunk
            self._publish_chunk(part)
            self._pending_replans.add(int(round(float(part.time[0]) * 1e9)))
        self.replans_published += 1
        if self.walk.finished and not self.walk.aborted \
                and self._last_chunk_end != self._announced_end:
            self._announce_end()
        record = self.feedback_loop.adjustments[-1] if self.feedback_loop else None
        if record is not None:
            if self._throttle.ready("landing moved", 0.5):
                self.get_logger().info(
                    f"t = {record.time:.3f} s: step {record.step_index} landing moved by "
                    f"({record.change[0] * 1e3:+.1f}, {record.change[1] * 1e3:+.1f}) mm"
                    + (" (clamped to the step limits)" if record.clamped else "")
                )
        self._publish_footsteps(state_time)

    def _on_joint_commands(self, data: bytes) -> None:
        """A joint command chunk from the IK node: a replanned chunk is through."""
        if not self._pending_replans:
            return
        try:
            sec, nanosec = fastcdr.stamp_from_cdr(data)
        except MessageError:
            return
        self._replan_back(stamp_nanoseconds(sec, nanosec))
        if not self._pending_replans and math.isfinite(self._acted_until):
            self._acted(self._acted_until)

    def _replan_back(self, start_ns: int) -> None:
        """The replanned chunk that starts at ``start_ns`` [ns] is through (or rejected)."""
        self._pending_replans = {
            k for k in self._pending_replans if abs(k - start_ns) > _SAME_START_NS
        }

    def _acted(self, time: float) -> None:
        """Publish the feedback stamp unless a replanned chunk is still on its way."""
        self._acted_until = max(time, self._acted_until) if math.isfinite(
            self._acted_until) else time
        if self._pending_replans:
            return
        header = Header()
        header.stamp = convert.seconds_to_time_msg(self._acted_until)
        self._stamp_pub.publish(header)

    def _report_feedback_events(self, fallback_before: str) -> None:
        """Log the loop's events and a fallback change (warning + diagnostic)."""
        loop = self.feedback_loop
        assert loop is not None
        events, loop.events = loop.events, []
        for event in events[:5]:
            if self._throttle.ready("feedback event", 1.0):
                self.get_logger().warning(event)
        if loop.fallback and loop.fallback != fallback_before:
            if self._throttle.ready("fallback", 1.0):
                self.get_logger().warning(
                    f"closed loop: {loop.fallback}; the nominal plan goes on"
                )
        # The diagnostic on each change between fallback and feedback (not per sample).
        falling_back = bool(loop.fallback) and loop.fallback != "no state yet"
        if falling_back != self.feedback_fallback:
            self.feedback_fallback = falling_back
            if not falling_back:
                self.get_logger().info("closed loop: state sane again, feedback on")
            self._diagnostics_pub.publish(convert.diagnostic_report(
                self.get_clock().now().to_msg(),
                DiagnosticStatus.WARN if falling_back else DiagnosticStatus.OK,
                f"{names.PLANNER_NODE}: feedback",
                loop.fallback if falling_back else "state sane, feedback on",
                {"state": "fallback" if falling_back else "on"},
            ))

    def _publish_chunk(self, chunk: WalkTrajectory) -> None:
        """Publish one reference chunk (pre-serialized) and remember its key."""
        reference = ReferenceChunk.from_walk_trajectory(chunk)
        data = fastcdr.reference_chunk_to_cdr(reference)
        self._reference_pub.publish(data)
        self._chunk_steps[chunk_key(data)] = int(chunk.step_index[0])
        self._last_chunk_end = float(chunk.time[-1])
        while len(self._chunk_steps) > _KEPT_CHUNK_KEYS:  # a long walk: only recent ones
            del self._chunk_steps[next(iter(self._chunk_steps))]
        self.chunks_published += 1

    def _publisher(self, msg_type: type, topic: str) -> Publisher:
        return self.create_publisher(msg_type, topic, qos_for(topic))

    @property
    def parameters(self) -> PlannerNodeParameters:
        """The current, valid parameters."""
        return self._settings.value

    def _now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    def feasibility(self, p: PlannerNodeParameters | None = None) -> RobotFeasibility | None:
        """The robot-true check with the parameters' knee margin (the URDF's robot), if on.

        One check per knee margin: it keeps its verdict per gait, so the validation of a
        change and the planner's own check of it run the template walk once.
        """
        p = p or self.parameters
        if not p.robot_check:
            return None
        check = self._robot_checks.get(p.knee_margin)
        if check is None:
            if len(self._robot_checks) >= 8:
                self._robot_checks.clear()
            check = RobotFeasibility(self._kinematics, knee_margin=p.knee_margin)
            self._robot_checks[p.knee_margin] = check
        return check

    def _check_on_robot(self, p: PlannerNodeParameters) -> None:
        """Refuse parameters whose gait the robot cannot walk (start-up or a change)."""
        check = self.feasibility(p)
        if check is None:
            return
        try:
            # The built model, as the planner passes it: one verdict for both.
            check.require_gait(
                p.gait, make_model(p.model_parameters, p.gait.gravity), p.foot_rotation
            )
        except InfeasibleStepError as error:
            raise ParameterError(f"the robot cannot walk this gait: {error}") from error

    def _validate(self, p: PlannerNodeParameters) -> None:
        """:meth:`_check_parameters`, and a refusal said in the user's terms.

        A refused change is logged and answered with the sim-time instant and, for a longer
        ``gait.step_length`` the robot cannot walk, the longest it can walk now.
        """
        old = self._applied
        try:
            self._check_parameters(p)
        except ParameterError as error:
            if old is None:
                raise  # start-up: the node does not start, with the reason
            note = self._longest_step_note(old, p) if isinstance(
                error.__cause__, InfeasibleStepError) else ""
            reason = f"refused at t = {self._now():.3f} s: {error}{note}"
            self.get_logger().warning(f"{_changed_parameters(old, p)} {reason}")
            raise ParameterError(reason) from error

    def _longest_step_note(self, old: PlannerNodeParameters, p: PlannerNodeParameters) -> str:
        """The longest ``gait.step_length`` accepted now, if only a longer one was asked for."""
        length, before = p.gait.step_length, old.gait.step_length
        only_step = dataclasses.replace(p, gait=dataclasses.replace(p.gait, step_length=before))
        if only_step != old or not (abs(length) > abs(before) and length * before >= 0.0):
            return ""
        sign = -1.0 if length < 0.0 else 1.0

        def accepts(value: float) -> bool:
            trial = dataclasses.replace(
                p, gait=dataclasses.replace(p.gait, step_length=sign * value))
            try:
                self._check_parameters(trial)
            except CipmError:
                return False
            return True

        longest = largest_accepted(accepts, abs(before), abs(length), STEP_RESOLUTION,
                                   minimum=MIN_STEP_LENGTH)
        if longest is None:
            return "; no longer gait.step_length is accepted now"
        return (f"; the longest gait.step_length accepted now is {sign * longest:.3f} m "
                f"(checked to {STEP_RESOLUTION * 1e3:.0f} mm)")

    def _check_parameters(self, p: PlannerNodeParameters) -> None:
        """Refuse parameters the node cannot use, and a change that would not take effect.

        At start-up: the robot check. A change also: the parameters of a model that is not
        the active one as if it were; a parameter the walk would never use (start_delay once
        the walk is scheduled; in velocity mode the step /cmd_vel sets and num_steps); and
        the change itself, tried on a copy of the planner (the planner's own check and
        message).
        """
        old = self._applied
        if p == old:
            return  # the values it has: nothing changes
        if old is not None:
            self._check_used(old, p)
        self._check_on_robot(p)
        if old is None:
            return
        self._check_inactive_models(old, p)
        if self.walk is None:
            return  # the walk starts with them
        try:
            check_change(self.walk, self._walk_change(old, p, self.walk))
        except CipmError as error:
            raise ParameterError(str(error)) from error

    def _check_inactive_models(
        self, old: PlannerNodeParameters, p: PlannerNodeParameters
    ) -> None:
        """The changed parameters of a model that is not the active one, as if it were."""
        for name in MODEL_NAMES:
            if name == p.model or getattr(p, name) == getattr(old, name):
                continue
            try:
                self._check_on_robot(dataclasses.replace(p, model=name))  # reach: post-init
            except ParameterError as error:
                raise ParameterError(
                    f"{name}.* checked as if {name} were the active model (it is {p.model}): "
                    f"{error}"
                ) from error

    def _check_used(self, old: PlannerNodeParameters, p: PlannerNodeParameters) -> None:
        """Refuse a change of a parameter the walk would never use."""
        walk = self.walk
        if walk is not None and p.start_delay != old.start_delay:
            raise ParameterError(
                f"start_delay {p.start_delay} s would not take effect: it sets when the walk "
                f"starts, and this walk starts at t = {walk.planner.start_time:.3f} s; set it "
                "at start-up"
            )
        if p.walk_mode != "velocity":
            return
        unused = ["num_steps"] + (["step_length", "lateral_step"] if walk is not None else [])
        for name in unused:
            if getattr(p.gait, name) != getattr(old.gait, name):
                raise ParameterError(
                    f"gait.{name} {getattr(p.gait, name)} would not take effect: in walk_mode "
                    "velocity /cmd_vel sets the step (step_length = linear.x x step_period, "
                    "lateral_step = linear.y x step_period) and a walk goes on until a zero "
                    "/cmd_vel stops it; send /cmd_vel instead"
                )

    def _walk_change(
        self, old: PlannerNodeParameters, new: PlannerNodeParameters, walk: OnlineWalk
    ) -> WalkChange:
        """What changed for the walk: only that (the rest of the walk stays as it is)."""
        model_changed = new.model != old.model or new.model_parameters != old.model_parameters
        feasibility_changed = (new.robot_check, new.knee_margin) != (
            old.robot_check, old.knee_margin)
        return WalkChange(
            gait=gait_keeping_step(walk, new.gait) if new.gait != old.gait else None,
            model=new.model_parameters if model_changed else None,
            foot_rotation=new.foot_rotation if new.foot_rotation != old.foot_rotation else None,
            feasibility=self.feasibility(new) if feasibility_changed else KEEP,
            steps_ahead=new.steps_ahead if new.steps_ahead != old.steps_ahead else None,
        )

    def _on_parameters(self, new: PlannerNodeParameters) -> None:
        """Accepted parameter change (validated on a copy): hand it to the walk."""
        old, self._applied = self._applied, new
        assert old is not None
        if new == old:
            return
        changed = _changed_parameters(old, new)
        kept = [name for name in MODEL_NAMES
                if name != new.model and getattr(new, name) != getattr(old, name)]
        note = "".join(
            f"; {name}.* kept for model {name} (the active model is {new.model}): it takes "
            f"effect when model is set to {name}" for name in kept
        )
        if self.walk is None:
            self.get_logger().info(f"{changed}: the walk starts with it{note}")
            return
        change = self._walk_change(old, new, self.walk)
        try:
            outcome = apply_change(self.walk, change)
        except CipmError as error:  # its dry run on a copy of this state was accepted
            self.get_logger().error(
                f"{changed} not applied, though the same change on a copy of the planner was "
                f"accepted: {error}"
            )
            return
        if change.plans or change.steps_ahead is not None:
            self.get_logger().info(f"{changed}: {_from_step(outcome)}{note}")
        elif kept:
            self.get_logger().info(f"{changed}{note}")
        else:
            self.get_logger().info(f"{changed}: in effect now")

    def on_cmd_vel(self, msg: Twist) -> None:
        """Velocity command: the step of the next unplanned step, a stop, or a start."""
        if self.walk is None:  # before the first clock: kept, applied when the walk starts
            self._pending_cmd_vel = msg
            self.get_logger().info("cmd_vel before the walk starts: kept for its first step")
            return
        if self.walk.finished:
            if self._throttle.ready("cmd_vel ignored", 1.0):
                self.get_logger().warning("cmd_vel ignored: no walk in progress")
            return
        try:
            gait = self.walk.command_velocity(float(msg.linear.x), float(msg.linear.y))
        except CipmError as error:
            if self._throttle.ready("cmd_vel refused", 1.0):
                self.get_logger().warning(f"cmd_vel refused at t = {self._now():.3f} s: {error}")
            return
        outcome = self.walk.command_outcome
        if outcome in ("unchanged", "standing"):
            return  # a teleop stream repeats its command: said once, when it changed
        self.get_logger().info(
            f"cmd_vel: from step {self.walk.planner.next_step_index} step_length "
            f"{gait.step_length:.4f} m, lateral_step {gait.lateral_step:.4f} m ({outcome})"
        )

    def on_timer(self) -> None:
        """Plan ahead, publish new chunks, the current references and the phase."""
        now = self._now()
        if self.walk is None:
            if now <= 0.0:
                return  # sim time not received yet
            p = self.parameters
            velocity = p.walk_mode == "velocity"
            self.walk = OnlineWalk(p.gait, p.model_parameters, now + p.start_delay,
                                   p.steps_ahead, foot_rotation=p.foot_rotation,
                                   feasibility=self.feasibility(p), continuous=velocity)
            self.get_logger().info(
                f"{'standing (velocity mode)' if velocity else 'walk starts'} at t = "
                f"{self.walk.planner.start_time:.3f} s: {_walk_line(p)}"
            )
            if self._pending_cmd_vel is not None:
                pending, self._pending_cmd_vel = self._pending_cmd_vel, None
                self.on_cmd_vel(pending)
        self._plan_and_publish(now)
        sample = self.walk.sample_at(now)
        if sample is None:
            return
        self._com_pub.publish(convert.point_stamped_to_msg(now, sample.com_position))
        self._zmp_pub.publish(convert.point_stamped_to_msg(now, sample.zmp))
        if sample.support_phase != self._last_phase:
            self._phase_pub.publish(UInt8(data=int(sample.support_phase)))
            self._last_phase = int(sample.support_phase)

    def _plan_and_publish(self, now: float) -> None:
        """Plan up to the horizon, publish the new chunks, report recoveries, footsteps."""
        assert self.walk is not None
        for chunk in self.walk.advance(now):
            # Pre-serialized: the same message, without building 4 800 message objects.
            self._publish_chunk(chunk)
        self._report_recoveries()
        if self.walk.footstep_revision != self._footsteps_published:
            self._publish_footsteps()
        if self.walk.finished and not self.walk.aborted \
                and self._last_chunk_end != self._announced_end:
            self._announce_end()

    def _announce_end(self) -> None:
        """The walk's last chunk is out: say where the walk ends (/gait/walk_end)."""
        self._announced_end = self._last_chunk_end
        header = Header()
        header.stamp = convert.seconds_to_time_msg(self._announced_end)
        self._walk_end_pub.publish(header)
        self.get_logger().info(
            f"walk planned to its end: standing at rest from t = {self._announced_end:.3f} s"
        )

    def on_rejections(self, msg: DiagnosticArray) -> None:
        """The IK node cannot follow some chunks: plan those steps again (or stop, abort)."""
        if self.walk is None:
            return
        for status in msg.status:
            try:
                rejection = convert.chunk_rejection_from_status(status)
            except MessageError:
                if self._throttle.ready("bad rejection status", 1.0):
                    self.get_logger().warning(
                        f"{names.REFERENCE_REJECTIONS_TOPIC}: a status without bytes/crc32 "
                        "ignored"
                    )
                continue
            step = self._chunk_steps.get(rejection.key)
            if step is None:
                self.get_logger().debug("rejection of a chunk that is not a current one")
                continue
            if self.feedback_loop is not None and rejection.start_ns is not None:
                self._replan_back(rejection.start_ns)  # a rejected replan is not coming back
            self.walk.reject(step, self._now(), rejection.message)
            # That step's chunks and every later one are replaced: forget them.
            self._chunk_steps = {k: i for k, i in self._chunk_steps.items() if i < step}
        # At once, not at the next timer tick: in lockstep the clock waits for these chunks.
        self._plan_and_publish(self._now())
        if self.feedback_loop is not None and not self._pending_replans \
                and math.isfinite(self._acted_until):
            self._acted(self._acted_until)

    def _report_recoveries(self) -> None:
        """Log and put on /diagnostics every recovery the walk made since the last call."""
        assert self.walk is not None
        messages, self.walk.messages = self.walk.messages, []
        for message in messages:  # a speed ramp step refused: the command is not reached
            self.get_logger().warning(message)
        events, self.walk.events = self.walk.events, []
        for event in events:
            self.recoveries.append(event)
            aborted = event.recovery is Recovery.ABORTED
            if aborted:
                self.get_logger().error(event.message)
            else:
                self.get_logger().warning(event.message)
            self._diagnostics_pub.publish(convert.diagnostic_report(
                self.get_clock().now().to_msg(),
                DiagnosticStatus.ERROR if aborted else DiagnosticStatus.WARN,
                f"{names.PLANNER_NODE}: walk",
                event.message,
                {
                    "step": str(event.step_index),
                    "start_time": f"{event.start_time:.6f}",
                    "recovery": event.recovery.name.lower(),
                },
            ))

    def _publish_footsteps(self, stamp: float | None = None) -> None:
        """The footholds on /gait/footstep_plan and /gait/footsteps.

        Args:
            stamp: Header stamp [s]: the state sample a replan came from; now if None.
        """
        assert self.walk is not None
        gait = self.walk.planner.gait
        path, markers = footstep_plan_to_msgs(
            self.walk.footsteps, self._now() if stamp is None else stamp,
            gait.foot_length, gait.foot_width,
        )
        self._path_pub.publish(path)
        self._markers_pub.publish(markers)
        self._footsteps_published = self.walk.footstep_revision


def main(args: list[str] | None = None) -> int:
    """Run the planner node until SIGINT/SIGTERM or an external shutdown, then exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(PlannerNode, args)

if __name__ == "__main__":
    raise SystemExit(main())

"""Walking patterns: footsteps, single support from a pendulum model, shared double support.

The walk (docs/design.md section 3, first stance foot: left):

* chunk 0: a start double support (``start_duration``) takes the COM from rest midway between
  the feet to the first single support, which runs from over the left foot (x = 0 relative to
  the pivot) to the steady ``+a``; the right foot lands ``step_length`` ahead;
* chunk i (1 <= i < last): the double support that follows the previous single support, then a
  steady single support from ``-a`` to ``+a`` on the next foot;
* chunk ``last`` (= num_steps - 1): the double support, then a single support from ``-a`` to
  over the stance foot (x = 0), and the swing foot lands beside the stance foot;
* chunk ``num_steps``: a stop double support (``stop_duration``) that brings the COM to rest
  midway between the feet.

Every double support is a quintic Hermite that matches position, velocity and acceleration of
the adjacent phases (C2), the same code for every model, so models differ in single support
only. The steady half-excursion ``a`` and lateral offset ``d`` make constant velocity
consistent: ``S - 2a = v_x T_dsp``, ``W - 2d = |v_y| T_dsp``.

Online use: :class:`GaitPlanner` plans one chunk at a time; :meth:`GaitPlanner.set_gait`,
:meth:`GaitPlanner.set_model` and :meth:`GaitPlanner.request_stop` take effect from the next
unplanned chunk, i.e. at the next step boundary (a landing). :func:`plan_walk` concatenates the
chunks, so the offline and online paths are the same code.

Backward walking: a negative ``step_length``. Every model is symmetric under x -> -x about its
pivot, so each single support is the forward step's arc reflected
(:meth:`~cipm_core.gait.pendulum.SingleSupportArc.backward`) and the landings go behind.

Velocity mode (``GaitPlanner(..., continuous=True)``, the way ROS walking engines take
/cmd_vel): the planner starts standing and plans standing chunks (one step period each, both
feet down, the COM at rest) until :meth:`GaitPlanner.command` asks it to walk; a walk then sets
off as chunk 0 does, runs until a stop command, closes (feet side by side) and stands again,
until the next command. ``num_steps`` is not used. A command in the other direction closes the
walk first and sets off again in the new direction (a reversal within one double support
would ask the COM to turn round between two single supports).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait.analysis import point_mass_zmp
from cipm_core.gait.foot_motion import (
    FootMotion,
    FootRotationParameters,
    PitchWindow,
    heel_strike_applies,
    heel_strike_windows,
    pitched_foot_motion,
    toe_off_applies,
    toe_off_windows,
)
from cipm_core.gait.hermite import minimum_jerk, quintic_hermite
from cipm_core.gait.parameters import (
    GaitParameters,
    ModelParameters,
)
from cipm_core.gait.pendulum import PendulumModel, SingleSupportArc, State, SteadyStep
from cipm_core.gait.registry import make_model
from cipm_core.gait.robot_check import (
    POINT_MASS_ONLY,
    ROBOT,
    FeasibilityChoice,
    GaitFeasibility,
    resolve_feasibility,
)
from cipm_core.gait.trajectory import ContactState, Footstep, SupportPhase, WalkTrajectory
from cipm_core.robot.support import SoleGeometry, default_sole_geometry, support_region_margin
from cipm_core.types import FloatArray
from cipm_core.validation import MAX_SAMPLES, float_array, integer, real

_TRANSITION_CHUNKS = 2  # [-] chunks after a change that the template walk does not hold
_SIDE_SIGN = {SupportPhase.LEFT: 1.0, SupportPhase.RIGHT: -1.0}
_OTHER = {SupportPhase.LEFT: SupportPhase.RIGHT, SupportPhase.RIGHT: SupportPhase.LEFT}
_FOREVER = 2**62  # [-] the closing step of a velocity-mode walk before a stop is asked for
#: The planner fields a command sets (change, request_stop, command), for the command log.
_COMMAND_FIELDS = (
    "_pending_gait", "_pending_model", "_pending_rotation", "_stop_requested", "_last",
    "_start_gait", "_transition",
)
_COMMAND_LOG = 256  # [-] commands kept for carry_commands_from (a replan's hand-over)


def _forward(gait: GaitParameters) -> GaitParameters:
    """The same walk taken forward (``|step_length|``): the models solve forward steps."""
    if gait.step_length >= 0.0:
        return gait
    return dataclasses.replace(gait, step_length=-gait.step_length)


def _oriented(arc: SingleSupportArc, gait: GaitParameters) -> SingleSupportArc:
    """A forward step's arc, reflected for a backward walk."""
    return arc.backward() if gait.step_length < 0.0 else arc


def validate_reach(model: PendulumModel, gait: GaitParameters) -> None:
    """Check that the leg can reach the model's height and the steady step.

    Args:
        model: The pendulum model.
        gait: The walk parameters.

    Raises:
        ParameterError: h or r is not below ``max_leg_length``, or an argument has the
            wrong type.
        InfeasibleStepError: The steady step needs a leg longer than ``max_leg_length``
            (stance leg over single support, or either leg at the ends of double support),
            or its leg length is not finite.
    """
    _check_types(model, gait)
    gait = _forward(gait)  # x -> -x symmetric: a backward step needs the same reach
    what = "com_height" if model.name == "lipm" else "radius"
    if not model.size < gait.max_leg_length:
        raise ParameterError(
            f"{what} {model.size} m: the {gait.max_leg_length} m leg cannot reach it "
            f"(allowed 0 < {what} < max_leg_length)"
        )
    with _overflow_is_infeasible(model):
        steady = model.steady_step(
            gait.step_length,
            gait.foot_separation,
            gait.single_support_duration,
            gait.double_support_duration,
        )
        arc = steady.arc
        pos, _, _ = arc.sample(np.linspace(0.0, arc.duration, 41))
    stance = float(np.max(np.linalg.norm(pos, axis=1)))
    # At the ends of the single support the other foot is one step behind / ahead.
    # Left stance (COM at y < 0): the rear foot is at (-S, -W), the landing foot at (S, -W).
    rear = float(np.linalg.norm(pos[0] - np.array([-gait.step_length, -gait.foot_separation, 0])))
    front = float(np.linalg.norm(pos[-1] - np.array([gait.step_length, -gait.foot_separation, 0])))
    longest = max(stance, rear, front)
    if not math.isfinite(stance + rear + front):
        raise InfeasibleStepError(
            f"step_length {gait.step_length} m with step_period {gait.step_period} s, "
            f"foot_separation {gait.foot_separation} m and {what} {model.size} m: the steady "
            "step's leg length is not finite (the numbers overflow); use walk parameters of "
            "the robot's size"
        )
    if not longest <= gait.max_leg_length:
        raise InfeasibleStepError(
            f"step_length {gait.step_length} m with step_period {gait.step_period} s and "
            f"{what} {model.size} m needs a leg of {longest:.4f} m, beyond max_leg_length "
            f"{gait.max_leg_length} m"
        )


def side_step_widening(gait: GaitParameters, swing: SupportPhase, closing: bool) -> float:
    """How much wider than ``foot_separation`` a landing is, for ``gait.lateral_step`` [m].

    Side-stepping by delta per step: the foot on the side of the motion (the leading foot)
    lands ``2 |delta|`` further out, the other one back at ``foot_separation`` from it, so
    that every step moves the feet's midpoint by ``|delta|`` and the feet never come closer
    than ``foot_separation`` (no crossing). The closing step lands at ``foot_separation``.
    Each single support is the model's steady arc about its stance foot; the double support
    that follows a wide step carries the COM the extra ``2 |delta|`` sideways.

    Args:
        gait: Walk parameters.
        swing: The foot that lands.
        closing: The closing step (feet side by side).

    Returns:
        The widening [m], >= 0.
    """
    delta = gait.lateral_step
    if closing or delta == 0.0:
        return 0.0
    leading = (delta > 0.0) == (swing == SupportPhase.LEFT)
    return 2.0 * abs(delta) if leading else 0.0


_STEADY_CACHE: dict[tuple[object, ...], SteadyStep] = {}
_STEADY_CACHE_SIZE = 64
_BACK = np.array([-1.0, 1.0, 1.0])


def steady_step_of(model: PendulumModel, gait: GaitParameters) -> SteadyStep:
    """``model.steady_step`` for the walk ``gait``, kept for the next call with the same pair.

    A walk plans the same steady step every chunk (a root find for CIPM and IPM); the models'
    parameters are frozen dataclasses, so (model class, parameters, g, S, w, T_ssp, T_dsp) is
    the whole input. A backward walk (``step_length < 0``) gets the forward step's arc
    reflected (x -> -x); ``half_excursion`` stays the positive a.

    Args:
        model: The model.
        gait: The walk.

    Returns:
        The steady step (shared: arcs are never modified).
    """
    key = (
        type(model), getattr(model, "parameters", None), model.gravity, gait.step_length,
        gait.foot_separation, gait.single_support_duration, gait.double_support_duration,
    )
    steady = _STEADY_CACHE.get(key)
    if steady is None:
        steady = model.steady_step(
            abs(gait.step_length), gait.foot_separation, gait.single_support_duration,
            gait.double_support_duration,
        )
        if gait.step_length < 0.0:
            steady = dataclasses.replace(
                steady, arc=steady.arc.backward(), end_velocity=steady.end_velocity * _BACK
            )
        if len(_STEADY_CACHE) >= _STEADY_CACHE_SIZE:
            _STEADY_CACHE.clear()
        _STEADY_CACHE[key] = steady
    return steady


@contextmanager
def _overflow_is_infeasible(model: PendulumModel) -> Iterator[None]:
    """Turn a float overflow inside a model (sinh of a huge w T) into InfeasibleStepError."""
    try:
        yield
    except OverflowError as exc:
        raise InfeasibleStepError(
            f"model {model.name} with size {model.size} m overflows ({exc}): w T = "
            "sqrt(g / size) T is far too large for this step; use a size of the robot's "
            "order (tenths of a metre)"
        ) from None


def _check_types(model: object, gait: object) -> None:
    if not isinstance(gait, GaitParameters):
        raise ParameterError(
            f"gait {gait!r} ({type(gait).__name__}) is not allowed; it must be GaitParameters"
        )
    if not isinstance(model, PendulumModel):
        raise ParameterError(
            f"model {model!r} ({type(model).__name__}) is not allowed; it must be a "
            "PendulumModel"
        )


def _check_rotation(
    rotation: FootRotationParameters | None, gait: GaitParameters
) -> FootRotationParameters:
    """The rotation parameters (flat if None), checked against the walk's phases."""
    rotation = FootRotationParameters() if rotation is None else rotation
    if not isinstance(rotation, FootRotationParameters):
        raise ParameterError(
            f"foot_rotation {rotation!r} ({type(rotation).__name__}) is not allowed; it must "
            "be FootRotationParameters"
        )
    rotation.check_gait(gait)
    return rotation


_CONTACT_NAMES = {int(c): c.name.lower() for c in ContactState}
_EDGE_CONTACTS = (int(ContactState.TOE), int(ContactState.HEEL))


def walk_samples(gait: GaitParameters) -> int:
    """Number of samples of the whole walk that ``gait`` describes [-].

    Args:
        gait: Walk parameters.

    Returns:
        The samples of the start, of every step and of the stop, its last sample included.
    """
    return (
        gait.start_samples
        + gait.single_support_samples
        + (gait.num_steps - 1) * gait.step_samples
        + gait.stop_samples
        + 1
    )


#: The finest time a sample instant must hold exactly [s]: a ROS stamp's nanosecond.
TIME_RESOLUTION = 1e-9


def check_time_resolution(name: str, time: float, dt: float) -> None:
    """Refuse a time at which float seconds no longer hold the dt grid to a nanosecond.

    Sample ``k`` of a walk is at ``start_time + k dt`` [s]; far from zero a float's spacing
    (``math.ulp``) grows beyond a nanosecond (from about 4.2e6 s, 48 days), and the sample
    instants drift off the grid (at 1e9 s by up to 6e-8 s).

    Args:
        name: What the time is, for the message.
        time: The time [s].
        dt: The sample period [s], for the message.

    Raises:
        ParameterError: ``time``'s float spacing exceeds :data:`TIME_RESOLUTION`.
    """
    if not math.ulp(abs(time)) <= TIME_RESOLUTION:
        raise ParameterError(
            f"{name} {time:.9g} s is too far from 0: float seconds there are "
            f"{math.ulp(abs(time)):.2g} s apart, so the {dt} s sample grid is not exact to "
            f"{TIME_RESOLUTION:g} s; walk times must stay within +-4.19e6 s (give times "
            "relative to a start, such as a simulation clock)"
        )


def _check_com(com: State, step: int, model: PendulumModel) -> None:
    """Refuse a planned COM that is not finite or not above the ground."""
    for values in com:
        if not np.all(np.isfinite(values)):
            raise InfeasibleStepError(
                f"step {step}: the planned COM is not finite (model {model.name}, size "
                f"{model.size} m); the walk parameters are too extreme for a plan"
            )
    lowest = float(np.min(com[0][:, 2])) if com[0].size else math.inf
    if not lowest > 0.0:
        raise InfeasibleStepError(
            f"step {step}: the planned COM goes down to z = {lowest:.4f} m, not above the "
            f"ground (model {model.name}, size {model.size} m); use a larger height or "
            "radius, or a shorter double_support_ratio"
        )


@dataclass(frozen=True)
class Phase:
    """One planned phase, kept for inspection (continuity checks, plots).

    Attributes:
        support: DOUBLE, LEFT or RIGHT.
        step_index: Chunk the phase belongs to.
        start_time: Start, in walk time (seconds from the planner's start_time) [s].
        duration: [s].
        pivot_in_world: Stance-foot sole origin in single support, None in double support.
        evaluate: World-frame COM position, velocity, acceleration at times from the phase
            start, each shape (N, 3).
    """

    support: SupportPhase
    step_index: int
    start_time: float
    duration: float
    pivot_in_world: FloatArray | None
    evaluate: Callable[[FloatArray], State]


def _arc_in_world(arc: SingleSupportArc, pivot: FloatArray) -> Callable[[FloatArray], State]:
    def evaluate(t: FloatArray) -> State:
        pos, vel, acc = arc.sample(t)
        return pos + pivot, vel, acc

    return evaluate


def _quintic_phase(start: State, end: State, duration: float) -> Callable[[FloatArray], State]:
    def evaluate(t: FloatArray) -> State:
        return quintic_hermite(start, end, duration, t)

    return evaluate


_BUMPS = 4  # [-] shape functions of the edge-aware double-support correction
_MARGIN_TARGET = 0.005  # [m] the correction aims this far beyond min_support_margin
_PROJECTIONS = 4  # [-] projected least-squares passes of the correction
_REGULARISATION = 1e-6  # [-] keeps the correction small where no bound is active


def _bump_polynomials() -> list[tuple[np.polynomial.Polynomial, ...]]:
    """s^(3+j) (1 - s)^3 and its first two derivatives in s, j < _BUMPS.

    Each vanishes with its first two derivatives at s = 0 and s = 1, so adding it to the
    double-support quintic keeps the C2 joins with the adjacent phases.
    """
    out: list[tuple[np.polynomial.Polynomial, ...]] = []
    for j in range(_BUMPS):
        bump = np.polynomial.Polynomial([0.0] * (3 + j) + [1.0]) * np.polynomial.Polynomial(
            [1.0, -1.0]
        ) ** 3
        out.append((bump, bump.deriv(1), bump.deriv(2)))
    return out


_BUMP_POLYNOMIALS = _bump_polynomials()


def _bumps(t: FloatArray, duration: float) -> State:
    """Shape functions of time (N, _BUMPS): values, rates, accelerations."""
    s = np.clip(t / duration, 0.0, 1.0)
    cols = [(f(s), df(s) / duration, d2f(s) / duration**2) for f, df, d2f in _BUMP_POLYNOMIALS]
    return (
        np.stack([c[0] for c in cols], axis=1),
        np.stack([c[1] for c in cols], axis=1),
        np.stack([c[2] for c in cols], axis=1),
    )


def _edge_bounds(
    rear: FootMotion, front: FootMotion, n: int, sole: SoleGeometry, margin: float
) -> tuple[FloatArray, FloatArray]:
    """Bounds on the double support's ZMP x, (n,) each, from the feet on their edges.

    While the rear foot is on its toe edge the region ends there behind, while the front
    foot is on its heel edge it ends there in front; ``margin`` [m] inside.
    """
    lower = np.full(n, -np.inf)
    upper = np.full(n, np.inf)
    toe = rear.contact[:n] == ContactState.TOE
    heel = front.contact[:n] == ContactState.HEEL
    # The edge point (edge, 0, 0) of a pitched sole: x = origin x + edge cos(pitch).
    lower[toe] = rear.position[:n][toe, 0] + sole.toe * np.cos(rear.pitch[:n][toe]) + margin
    upper[heel] = (
        front.position[:n][heel, 0] + sole.heel * np.cos(front.pitch[:n][heel]) - margin
    )
    return lower, upper


def _edge_aware_phase(
    start: State,
    end: State,
    duration: float,
    tau: FloatArray,
    gravity: float,
    lower: FloatArray,
    upper: FloatArray,
) -> Callable[[FloatArray], State]:
    """The double-support quintic plus the forward correction that keeps its ZMP in bounds.

    The point-mass ZMP x of the quintic, ``x - z x'' / (g + z'')``, is projected onto
    ``[lower, upper]`` at the samples ``tau``; a combination of the C2 shape functions
    (:func:`_bumps`) is fitted so that the corrected ZMP follows the projection (a
    regularised least-squares fit, repeated with the corrected ZMP). The vertical motion and
    y are the quintic's, and the same code serves every model.
    """
    base = quintic_hermite(start, end, duration, tau)
    if not (np.any(np.isfinite(lower)) or np.any(np.isfinite(upper))):
        return _quintic_phase(start, end, duration)
    ratio = base[0][:, 2] / (gravity + base[2][:, 2])  # z / (g + z'') [s^2]
    phi, _, phi_acc = _bumps(tau, duration)
    effect = phi - ratio[:, None] * phi_acc  # d ZMP x / d coefficient
    zmp = base[0][:, 0] - ratio * base[2][:, 0]
    system = np.vstack([effect, math.sqrt(_REGULARISATION) * np.eye(_BUMPS)])
    coefficients = np.zeros(_BUMPS)
    for _ in range(_PROJECTIONS):
        target = np.clip(zmp + effect @ coefficients, lower, upper)
        rhs = np.concatenate([target - zmp, np.zeros(_BUMPS)])
        coefficients = np.linalg.lstsq(system, rhs, rcond=None)[0]

    def evaluate(t: FloatArray) -> State:
        pos, vel, acc = quintic_hermite(start, end, duration, t)
        shapes = _bumps(t, duration)
        for value, shape in zip((pos, vel, acc), shapes, strict=True):
            value[:, 0] += shape @ coefficients
        return pos, vel, acc

    return evaluate


def _swing(
    start: FloatArray, end: FloatArray, height: float, duration: float, t: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Swing sole: minimum-jerk horizontal path, lift 64 h tau^3 (1 - tau)^3 (peak h).

    Position, velocity (and acceleration) vanish at lift-off and landing.
    """
    tau = np.clip(t / duration, 0.0, 1.0)[:, None]
    blend, slope = minimum_jerk(tau)
    blend_rate = slope / duration
    pos = start + (end - start) * blend
    vel = (end - start) * blend_rate
    bump = 64.0 * height * (tau * (1.0 - tau)) ** 3
    bump_rate = 192.0 * height * (tau * (1.0 - tau)) ** 2 * (1.0 - 2.0 * tau) / duration
    pos[:, 2] = pos[:, 2] + bump[:, 0]
    vel[:, 2] = vel[:, 2] + bump_rate[:, 0]
    return pos, vel


class GaitPlanner:
    """Incremental walking-pattern planner: one chunk (one step) per call.

    Args:
        gait: Walk parameters of the first chunk.
        model: Pendulum model, or its parameters.
        start_time: Time of the first sample [s]; sample k is at ``start_time + k dt``.
        phase_history: How many planned phases to keep in :attr:`phases`.
        foot_rotation: Heel-strike and toe-off (:mod:`cipm_core.gait.foot_motion`); the
            flat-foot gait if None (zero angles).
        sole: The sole rectangle the rotations pivot on; the project's URDF's if None.
        feasibility: The robot-true check (:mod:`cipm_core.gait.robot_check`):
            :data:`~cipm_core.gait.robot_check.ROBOT` (the default), the project's robot
            (:class:`~cipm_core.wholebody.feasibility.RobotFeasibility` of the suite's URDF:
            its whole-body IK within every joint limit and the knee margin); a
            :class:`~cipm_core.gait.robot_check.GaitFeasibility` of one's own; or
            :data:`~cipm_core.gait.robot_check.POINT_MASS_ONLY`. With a check the planner
            refuses a gait, at construction and at every change, whose template walk the
            robot cannot do, and every chunk the robot cannot do (the planner state
            unchanged). With POINT_MASS_ONLY only the point-mass reach check
            (``max_leg_length``) applies: not the robot's IK, joint limits or knee margin.
        continuous: Velocity mode (module docstring): start standing, walk when
            :meth:`command` asks, stand again after a stop; never finished.

    Raises:
        ParameterError: Invalid parameters, a height the leg cannot reach, rotation windows
            that do not fit the walk's phases, or ``feasibility=ROBOT`` with no robot check
            registered (import :mod:`cipm_core.wholebody`).
        InfeasibleStepError: The model cannot realise the steady step, or the robot the gait.
    """

    def __init__(
        self,
        gait: GaitParameters,
        model: PendulumModel | ModelParameters,
        start_time: float = 0.0,
        phase_history: int = 512,
        foot_rotation: FootRotationParameters | None = None,
        sole: SoleGeometry | None = None,
        feasibility: FeasibilityChoice = ROBOT,
        *,
        continuous: bool = False,
        _check_template: bool = True,
    ) -> None:
        if not isinstance(gait, GaitParameters):
            raise ParameterError(
                f"gait {gait!r} ({type(gait).__name__}) is not allowed; it must be "
                "GaitParameters"
            )
        check_time_resolution("start_time", real("start_time", start_time, "s"), gait.dt)
        if not continuous:
            check_time_resolution(
                "the walk's end (start_time + its duration)",
                float(start_time) + (walk_samples(gait) - 1) * gait.dt, gait.dt,
            )
        if not integer("phase_history", phase_history) >= 0:
            raise ParameterError(f"phase_history {phase_history} must be >= 0")
        self._model = make_model(model, gait.gravity)
        validate_reach(self._model, gait)
        self._sole = default_sole_geometry() if sole is None else sole
        if not isinstance(self._sole, SoleGeometry):
            raise ParameterError(f"sole {sole!r} ({type(sole).__name__}) must be SoleGeometry")
        self._rotation = _check_rotation(foot_rotation, gait)
        self.feasibility: GaitFeasibility | None = resolve_feasibility(feasibility)
        if _check_template:
            self._check_template(gait, self._model, self._rotation)
        self._gait = gait
        self._pending_gait: GaitParameters | None = None
        self._pending_model: PendulumModel | None = None
        self._pending_rotation: FootRotationParameters | None = None
        self._transition = 0  # chunks left to check on the robot (a change's transition)
        # The heel-strike of the last landing, finished in the next chunk's double support.
        self._landing_windows: list[PitchWindow] = []
        self.start_time = float(start_time)
        self._next = 0  # next chunk to plan
        self._last = gait.num_steps - 1  # chunk of the closing single support
        self._k_next = 0  # global sample index of the next chunk's first sample
        self._t_next = 0.0  # start of the next chunk, walk time [s]
        half = 0.5 * gait.foot_separation
        self._feet = {
            SupportPhase.LEFT: np.array([0.0, half, 0.0]),
            SupportPhase.RIGHT: np.array([0.0, -half, 0.0]),
        }
        self._com_end: State | None = None
        self._stop_requested = False
        self.phases: deque[Phase] = deque(maxlen=phase_history)
        self.finished = False
        # Velocity mode: standing between walks; the set-off chunk of the current walk.
        self.continuous = bool(continuous)
        self.standing = self.continuous
        self._set_off = 0
        self._start_gait: GaitParameters | None = None  # set off with it when standing
        self._sent_start_feet = False
        if self.continuous:
            self._last = _FOREVER
        # The command log: (sequence number, the fields the command set), the newest last.
        # (sequence number, the next unplanned step when it was given, the fields it set)
        self._commands: tuple[tuple[int, int, tuple[tuple[str, object], ...]], ...] = ()
        self._command_seq = 0
        self._logging = False

    @property
    def gait(self) -> GaitParameters:
        """Parameters the next chunk will use."""
        return self._pending_gait if self._pending_gait is not None else self._gait

    @property
    def model(self) -> PendulumModel:
        """Model the next chunk will use."""
        return self._pending_model if self._pending_model is not None else self._model

    @property
    def foot_rotation(self) -> FootRotationParameters:
        """Heel-strike and toe-off the next chunk will use."""
        return self._pending_rotation if self._pending_rotation is not None else self._rotation

    @property
    def next_step_index(self) -> int:
        """Index of the next chunk to plan."""
        return self._next

    @property
    def next_chunk_start_time(self) -> float:
        """Time of the next chunk's first sample [s]."""
        return self.start_time + self._k_next * self._gait.dt

    @property
    def last_step_index(self) -> int:
        """Index of the closing single support (the stop chunk follows it)."""
        return self._last

    @property
    def set_off_index(self) -> int:
        """Index of the chunk the current (or last) walk set off with."""
        return self._set_off

    @property
    def next_stance(self) -> SupportPhase | None:
        """The stance foot of the next chunk's single support; None for a stop or standing."""
        if self.standing:  # a walk sets off on the left foot
            return SupportPhase.LEFT if self._start_gait is not None else None
        if self.finished or self._next > self._last:
            return None
        offset = self._next - self._set_off
        return SupportPhase.LEFT if offset % 2 == 0 else SupportPhase.RIGHT

    @property
    def start_pending(self) -> bool:
        """Velocity mode: whether a set-off is pending (standing, or after a reversal's stop)."""
        return self._start_gait is not None

    @property
    def stop_requested(self) -> bool:
        """Whether a stop was asked for (the closing step moved to the next unplanned one)."""
        return self._stop_requested

    @property
    def walking(self) -> bool:
        """Whether the next chunk is part of a walk (not standing, not finished)."""
        return not self.finished and not (self.standing and self._start_gait is None)

    def _check_template(
        self, gait: GaitParameters, model: PendulumModel, rotation: FootRotationParameters
    ) -> None:
        """Refuse, before walking, a gait whose steps the planner would refuse.

        A four-step walk has every kind of chunk (setting off, the first transition, the
        steady step, the closing step and the stop), so planning it finds a support margin
        or reach the gait cannot keep; with a robot-true check every template chunk is also
        checked on the robot. A flat-foot gait without that check needs no template.
        """
        if self.feasibility is not None:
            try:
                self.feasibility.require_gait(gait, model, rotation)
            except InfeasibleStepError as error:
                raise InfeasibleStepError(
                    f"gait refused on its check walk (a walk of this gait from rest; t counted "
                    f"from that walk's start): {error}"
                ) from None
            return
        if rotation.flat:
            return
        template = GaitPlanner(
            dataclasses.replace(gait, num_steps=min(gait.num_steps, 4)), model,
            foot_rotation=rotation, sole=self._sole, phase_history=0,
            feasibility=POINT_MASS_ONLY, _check_template=False,
        )
        try:
            while not template.finished:
                template.plan_next_chunk()
        except InfeasibleStepError as error:
            raise InfeasibleStepError(f"heel-toe gait refused: {error}") from None

    def copy(self) -> GaitPlanner:
        """An independent planner in the same state (to plan again from this point later).

        Returns:
            The copy: planning with it leaves this planner unchanged, and the reverse.
        """
        twin = copy.copy(self)
        # Arrays in _feet and _com_end are replaced, never written in place: sharing is safe.
        twin._feet = dict(self._feet)
        twin._landing_windows = list(self._landing_windows)  # feasibility is shared: frozen
        twin.phases = deque(self.phases, maxlen=self.phases.maxlen)
        return twin

    def carry_commands_from(self, other: GaitPlanner, *, up_to_step: int | None = None) -> None:
        """Take the commands given to ``other`` since this planner's state (a replan's hand-over).

        A step adjustment replans from a copy made before a later step was planned; the
        commands given since (a /cmd_vel, a parameter change, a stop, a start) went to the
        walk's current planner and would be lost with it. Every command is logged with what
        it set (the pending gait, model and foot rotation, the stop and its closing step's
        index, the start); this sets the same on this planner, in order, for each command
        ``other`` took after the last one this planner has. What ``other`` has consumed
        since, by planning (a start planned as its set-off, a pending gait planned with), is
        not a command: this planner, which has not planned those steps, keeps it. The stop's
        closing step keeps its index.

        A command takes effect from the step that was the next unplanned one when it was
        given: with ``up_to_step``, only the commands (in order) given while the next
        unplanned step was at most ``up_to_step`` are taken, so that the caller can plan that
        step with them and then take the rest.

        Args:
            other: The walk's current planner, of which this planner is an earlier state's
                copy (or a copy of one).
            up_to_step: Take only the commands that take effect at this step or before
                (None: all).
        """
        for seq, given_at, fields in other._commands:
            if seq <= self._command_seq:
                continue
            if up_to_step is not None and given_at > up_to_step:
                break  # it takes effect after that step: the caller plans that step first
            for name, value in fields:
                setattr(self, name, value)
            self._log_command(seq, fields, given_at)
        self.feasibility = other.feasibility

    def _log_command(
        self, seq: int, fields: tuple[tuple[str, object], ...], given_at: int | None = None
    ) -> None:
        """Append a command to the log (the latest ``_COMMAND_LOG`` kept)."""
        at = self._next if given_at is None else given_at
        self._commands = (*self._commands[1 - _COMMAND_LOG:], (seq, at, fields))
        self._command_seq = seq

    @contextmanager
    def _logged(self) -> Iterator[None]:
        """Log what the command in the block sets (the outermost one: command() -> change())."""
        if self._logging:
            yield
            return
        before = tuple(getattr(self, name) for name in _COMMAND_FIELDS)
        self._logging = True
        try:
            yield
        finally:
            self._logging = False
        fields = tuple(
            (name, getattr(self, name))
            for name, old in zip(_COMMAND_FIELDS, before, strict=True)
            if getattr(self, name) is not old
        )
        if fields:
            self._log_command(self._command_seq + 1, fields)

    def change(
        self,
        *,
        gait: GaitParameters | None = None,
        model: PendulumModel | ModelParameters | None = None,
        foot_rotation: FootRotationParameters | None = None,
    ) -> None:
        """Use new walk parameters, model and / or foot rotation from the next unplanned step.

        What is given is checked together, with what is kept for the rest: one template walk
        of the combination (so a joint change is never refused for an intermediate that
        mixes old and new). ``dt``, ``gravity`` and ``foot_separation`` cannot change during
        a walk. A new ``num_steps`` moves the closing step, but never before the next
        unplanned one. A landing already planned keeps the heel-strike it was planned with.
        Nothing changes if a check fails. Once the closing step of a fixed walk is planned,
        every change is refused: nothing it could change is left to plan.

        Args:
            gait: The new walk parameters; the current ones if None.
            model: The new model or its parameters; the current one if None.
            foot_rotation: The new heel-strike and toe-off (zero angles: flat feet); the
                current ones if None.

        Raises:
            ParameterError: A wrong type, dt, gravity or foot_separation changed, a height
                the leg cannot reach, rotation windows that do not fit the phases, or the
                closing step of a fixed walk is planned already.
            InfeasibleStepError: The combination cannot be realised (the model's steady
                step, the support margin of the rotations, or the robot-true check).
        """
        if not self.continuous and (self.finished or self._next > self._last):
            raise ParameterError(
                f"the walk's closing step {self._last} is planned already (it ends at rest "
                "with the stop that follows): a change of gait, model or feet would not take "
                "effect"
            )
        new_gait, built, rotation = self._checked(
            gait, model, foot_rotation, may_reverse=gait is None or not self._in_walk()
        )
        with self._logged():
            if gait is not None:
                self._pending_gait = new_gait
                if not self._stop_requested and not self.continuous:
                    self._last = max(new_gait.num_steps - 1, self._next, 1)
            if model is not None:
                self._pending_model = built
            if foot_rotation is not None:
                self._pending_rotation = rotation
            self._transition = _TRANSITION_CHUNKS

    def set_gait(self, gait: GaitParameters) -> None:
        """Use new walk parameters from the next unplanned step on (:meth:`change`).

        Args:
            gait: The new parameters.

        Raises:
            ParameterError: dt, gravity or foot_separation changed, or a height is unreachable.
            InfeasibleStepError: The current model cannot realise the new step.
        """
        self.change(gait=gait)

    def set_model(self, model: PendulumModel | ModelParameters) -> None:
        """Use another pendulum model from the next unplanned step on (:meth:`change`).

        Args:
            model: The model or its parameters.

        Raises:
            ParameterError: Unreachable height or radius.
            InfeasibleStepError: The model cannot realise the current step.
        """
        self.change(model=model)

    def set_foot_rotation(self, foot_rotation: FootRotationParameters) -> None:
        """Use other heel-strike and toe-off from the next unplanned step on (:meth:`change`).

        A landing already planned keeps the heel-strike it was planned with.

        Args:
            foot_rotation: The new parameters (zero angles: flat feet).

        Raises:
            ParameterError: Not FootRotationParameters, or windows that do not fit the phases.
            InfeasibleStepError: The rotations leave the ZMP too little support margin.
        """
        self.change(foot_rotation=foot_rotation)

    def standing_foot(self, side: SupportPhase) -> FloatArray:
        """Where a foot stands before the next chunk, plan frame (3,) [m] (a copy)."""
        return self._feet[side].copy()

    def move_foot(self, side: SupportPhase, position: FloatArray) -> None:
        """Put a standing foot elsewhere before the next chunk (a step adjustment).

        The last chunk planned landed ``side``'s foot where this planner placed it; a step
        adjustment moved that landing (:func:`cipm_core.gait.step_adjustment.move_landing`),
        so the next chunk must start from the foot where it now lands.

        Args:
            side: ``LEFT`` or ``RIGHT``.
            position: Sole position in the plan frame (3,) [m].

        Raises:
            ParameterError: Not a foot, or a bad position.
        """
        if side not in self._feet:
            raise ParameterError(f"side {side!r} must be SupportPhase.LEFT or RIGHT")
        self._feet[side] = float_array("position", position, (3,)).copy()

    def land_early(self, chunk: WalkTrajectory, side: SupportPhase, position: FloatArray) -> None:
        """The last chunk planned was cut short (step timing): continue from its new end.

        ``chunk`` is that chunk as it now is (:func:`cipm_core.gait.step_adjustment.
        move_landing` with an earlier touchdown): the next chunk starts one sample after its
        last, from the single support's state there (the COM's position, velocity and
        acceleration at the new touchdown, on the arc), with ``side``'s foot at
        ``position``. Flat feet only (a heel-strike window would be cut).

        Args:
            chunk: The shortened chunk.
            side: The foot that landed.
            position: Where it landed, plan frame (3,) [m].

        Raises:
            ParameterError: Foot rotation is on, or the chunk does not end where this
                planner's last chunk's single support lies.
        """
        if not self._rotation.flat:
            raise ParameterError("step timing needs flat feet (the heel-strike would be cut)")
        phase = next((p for p in reversed(self.phases) if p.pivot_in_world is not None), None)
        t_land = float(chunk.time[-1]) + chunk.dt
        if phase is None or not (phase.start_time - 1e-9 <= t_land - self.start_time
                                 <= phase.start_time + phase.duration + 1e-9):
            raise ParameterError(f"the chunk's new touchdown {t_land:.4f} s is not in the last "
                                 "single support this planner planned")
        com = phase.evaluate(np.array([t_land - self.start_time - phase.start_time]))
        self._com_end = (com[0][0], com[1][0], com[2][0])
        self._k_next = int(round(t_land / chunk.dt - self.start_time / chunk.dt))
        self._t_next = self._k_next * chunk.dt
        self._feet[side] = float_array("position", position, (3,)).copy()
        self._landing_windows = []
        self.phases[-1] = dataclasses.replace(phase, duration=self._t_next - phase.start_time)

    def _in_walk(self) -> bool:
        """Whether a walk is under way: a chunk of it planned, its stop not yet."""
        if self.standing:
            return False
        return self._next > self._set_off and self._next <= self._last + 1

    def request_stop(self) -> None:
        """Make the next unplanned step the closing one (the walk then comes to rest).

        In velocity mode a start not planned yet is cancelled instead (the robot keeps
        standing).
        """
        with self._logged():
            if self.continuous and self.standing:
                self._start_gait = None
                return
            self._stop_requested = True
            self._transition = _TRANSITION_CHUNKS
            self._last = max(min(self._last, self._next), self._set_off + 1)

    def command(self, gait: GaitParameters | None) -> str:
        """Velocity mode: walk with ``gait`` from the next unplanned chunk, or stop (None).

        Standing, a gait sets off (after the standing chunk in progress); walking, it
        changes the step (:meth:`change`), or, in the other direction, closes the walk and
        sets off again the other way; a stop closes the walk (the next unplanned step lands
        beside the stance foot), then the planner stands. A new gait is checked
        (:meth:`change`) before anything changes.

        Args:
            gait: The walk parameters to walk with; None stops.

        Returns:
            What happens, for the log: ``"setting off"``, ``"changed"``, ``"reversing"``,
            ``"stopping"``, ``"standing"``.

        Raises:
            ParameterError: Not in velocity mode, or the change is refused (:meth:`change`).
            InfeasibleStepError: The model or the robot cannot realise ``gait``.
        """
        if not self.continuous:
            raise ParameterError("command() needs a velocity-mode planner (continuous=True)")
        with self._logged():
            if gait is None:
                if self.standing:
                    self._start_gait = None
                    return "standing"
                if self._next > self._last:  # the closing step is planned: only the start goes
                    self._start_gait = None
                    return "stopping"
                self.request_stop()
                self._start_gait = None
                return "stopping"
            walking = not self.standing and not self._next > self._last
            reverse = walking and (gait.step_length < 0.0) != (self.gait.step_length < 0.0)
            if walking and not reverse and not self._stop_requested:
                self.change(gait=gait)
                return "changed"
            # Set off with it once standing: checked now, on its own template walk.
            self._checked(gait, None, None, may_reverse=True)
            if walking and not reverse:  # a stop asked for but not planned yet: walk on
                self.change(gait=gait)
                self._stop_requested = False
                self._last = _FOREVER
                return "changed"
            if walking:
                self.request_stop()
            self._start_gait = gait
            return "reversing" if walking else "setting off"

    def _checked(
        self,
        gait: GaitParameters | None,
        model: PendulumModel | ModelParameters | None,
        foot_rotation: FootRotationParameters | None,
        *,
        may_reverse: bool,
    ) -> tuple[GaitParameters, PendulumModel, FootRotationParameters]:
        """The combination :meth:`change` would use (None: the current one), checked whole.

        Raises:
            ParameterError: As :meth:`change`; a reversal unless ``may_reverse``.
            InfeasibleStepError: As :meth:`change`.
        """
        current = self.gait
        new_gait = current if gait is None else gait
        if not isinstance(new_gait, GaitParameters):
            raise ParameterError(
                f"gait {gait!r} ({type(gait).__name__}) is not allowed; it must be "
                "GaitParameters"
            )
        for name in ("dt", "gravity", "foot_separation"):
            if getattr(new_gait, name) != getattr(current, name):
                raise ParameterError(
                    f"{name} cannot change during a walk ({getattr(current, name)} -> "
                    f"{getattr(new_gait, name)})"
                )
        built = self.model if model is None else make_model(model, new_gait.gravity)
        validate_reach(built, new_gait)
        rotation = _check_rotation(
            self.foot_rotation if foot_rotation is None else foot_rotation, new_gait
        )
        if not may_reverse and (new_gait.step_length < 0.0) != (current.step_length < 0.0):
            raise ParameterError(
                f"step_length {current.step_length} -> {new_gait.step_length} m reverses the "
                "walk: a walk cannot turn round within one double support; stop first (in "
                "velocity mode command() closes the walk and sets off the other way)"
            )
        self._check_template(new_gait, built, rotation)
        return new_gait, built, rotation

    def plan_next_chunk(self) -> WalkTrajectory:
        """Plan the next step (see the module docstring for what a chunk covers).

        Returns:
            The chunk, sampled on the global dt grid; consecutive chunks join exactly.

        Raises:
            ParameterError: The walk is finished.
            InfeasibleStepError: The step cannot be realised (the planner state is unchanged).
        """
        if self.finished:
            raise ParameterError("the walk is finished; create a new GaitPlanner")
        check_time_resolution("the next chunk's start", self.next_chunk_start_time,
                              self._gait.dt)
        gait = self._pending_gait if self._pending_gait is not None else self._gait
        model = self._pending_model if self._pending_model is not None else self._model
        rotation = self.foot_rotation
        if self.standing:
            if self._start_gait is None:
                chunk = self._plan_stand(gait, model)
            else:
                gait = self._start_gait
                with _overflow_is_infeasible(model):
                    chunk = self._plan_step(gait, model, rotation, set_off=True)
                self._start_gait = None
        elif self._next > self._last:
            chunk = self._plan_stop(gait)
            if self.continuous:
                self.standing = True
            else:
                self.finished = True
        else:
            with _overflow_is_infeasible(model):
                chunk = self._plan_step(gait, model, rotation)
        self._gait, self._model, self._rotation = gait, model, rotation
        self._pending_gait = self._pending_model = self._pending_rotation = None
        return chunk

    def _indices(self, samples: int) -> NDArray[np.int64]:
        """The sample indices of the next ``samples`` samples of the walk."""
        return np.arange(self._k_next, self._k_next + samples, dtype=np.int64)

    def _plan_step(
        self, gait: GaitParameters, model: PendulumModel, rotation: FootRotationParameters,
        set_off: bool = False,
    ) -> WalkTrajectory:
        i = self._next
        first = set_off or i == 0
        set_off_index = i if first else self._set_off
        stance = SupportPhase.LEFT if (i - set_off_index) % 2 == 0 else SupportPhase.RIGHT
        swing = _OTHER[stance]
        sign = _SIDE_SIGN[stance]
        t_ssp = gait.single_support_duration
        steady = steady_step_of(model, gait)
        a, d = steady.half_excursion, steady.lateral_offset
        arc: SingleSupportArc
        if first:
            arc = _oriented(model.solve((0.0, -d), (a, -d), t_ssp), gait)
        elif i == self._last:
            arc = _oriented(model.solve((-a, -d), (0.0, -d), t_ssp), gait)
        else:
            arc = steady.arc
        if stance == SupportPhase.RIGHT:
            arc = arc.mirrored()
        pivot = self._feet[stance]
        ssp_start = arc.start_state
        ssp_start = (ssp_start[0] + pivot, ssp_start[1], ssp_start[2])
        zero = np.zeros(3)
        if first and self._com_end is not None:  # setting off after standing: from rest
            dsp_start: State = self._com_end
            t_dsp = gait.start_duration
        elif first:
            mid = 0.5 * (self._feet[SupportPhase.LEFT] + self._feet[SupportPhase.RIGHT])
            rest = np.array([mid[0], mid[1], ssp_start[0][2]])
            dsp_start = (rest, zero, zero)
            t_dsp = gait.start_duration
        else:
            assert self._com_end is not None
            dsp_start = self._com_end
            t_dsp = gait.double_support_duration
        landing = pivot + np.array(
            [0.0 if i == self._last else gait.step_length,
             -sign * (gait.foot_separation + side_step_widening(gait, swing, i == self._last)),
             0.0]
        )
        dt = gait.dt
        # Every boundary is a sample index, whole samples from the chunk's first one, and
        # each phase is evaluated at its own time since its first sample, (k - k_start) dt:
        # nothing accumulates in floats, however long the walk.
        k0 = self._k_next
        n_dsp = gait.start_samples if first else gait.double_support_samples
        n_ssp = gait.single_support_samples
        k_dsp = self._indices(n_dsp)
        k_all = self._indices(n_dsp + n_ssp)
        k_ssp = k_all[k_dsp.size:]
        n = k_all.size
        t0 = k0 * dt  # walk time of the chunk's first sample [s]
        t_lift = (k0 + n_dsp) * dt
        tau_dsp = np.asarray((k_dsp - k0) * dt, dtype=np.float64)
        tau_ssp = np.clip((k_ssp - (k0 + n_dsp)) * dt, 0.0, t_ssp)
        feet_pos = {s: np.tile(self._feet[s], (n, 1)) for s in self._feet}
        feet_vel = {s: np.zeros((n, 3)) for s in self._feet}
        sw_pos, sw_vel = _swing(self._feet[swing], landing, gait.swing_height, t_ssp, tau_ssp)
        feet_pos[swing][k_dsp.size:] = sw_pos
        feet_vel[swing][k_dsp.size:] = sw_vel
        # Heel-strike and toe-off (flat feet when the angles are zero): the stance foot ends
        # the heel-strike of its landing, the swing foot takes off from its toe if it is
        # behind and lands on its heel if it lands ahead. Event times on the sample grid, so
        # that a walk planned chunk by chunk equals plan_foot_motion of the whole walk.
        time = np.asarray(self.start_time + k_all * dt, dtype=np.float64)
        lift_time = self.start_time + (k0 + n_dsp) * dt
        land_time = self.start_time + (k0 + n) * dt
        windows = {stance: self._landing_windows, swing: []}
        landing_windows: list[PitchWindow] = []
        if toe_off_applies(rotation, self._feet[swing][0], pivot[0]):
            windows[swing] += toe_off_windows(rotation, self._sole, lift_time)
        if heel_strike_applies(rotation, landing[0], pivot[0]):
            landing_windows = heel_strike_windows(rotation, self._sole, land_time)
            windows[swing] += landing_windows
        feet = {
            s: pitched_foot_motion(time, feet_pos[s], feet_vel[s], windows[s]) for s in windows
        }
        dsp_eval = _quintic_phase(dsp_start, ssp_start, t_dsp)
        if not rotation.flat:
            lower, upper = _edge_bounds(
                feet[swing], feet[stance], k_dsp.size, self._sole,
                rotation.min_support_margin + _MARGIN_TARGET,
            )
            dsp_eval = _edge_aware_phase(
                dsp_start, ssp_start, t_dsp, tau_dsp, gait.gravity, lower, upper
            )
        ssp_eval = _arc_in_world(arc, pivot)
        p1, v1, a1 = dsp_eval(tau_dsp)
        p2, v2, a2 = ssp_eval(tau_ssp)
        com = (np.vstack([p1, p2]), np.vstack([v1, v2]), np.vstack([a1, a2]))
        zmp = np.vstack([point_mass_zmp(p1, a1, gait.gravity), np.tile(pivot, (k_ssp.size, 1))])
        phase = np.full(n, SupportPhase.DOUBLE, dtype=np.int8)
        phase[k_dsp.size:] = stance
        self._check_chunk_reach(gait, com[0], feet_pos, phase, stance, model)
        _check_com(com, i, model)
        self._check_support_margin(gait, rotation, feet, zmp, time, i)
        end = arc.end_state
        footsteps: list[Footstep] = []
        if not self._sent_start_feet:
            footsteps += [
                Footstep(-2, SupportPhase.LEFT, self._feet[SupportPhase.LEFT].copy(),
                         self.start_time),
                Footstep(-1, SupportPhase.RIGHT, self._feet[SupportPhase.RIGHT].copy(),
                         self.start_time),
            ]
        footsteps.append(Footstep(i, swing, landing.copy(), land_time))
        chunk = self._make_chunk(gait, model, k_all, com, zmp, feet, phase, i, footsteps)
        self._require_feasible(chunk, i)
        # Commit only after everything succeeded.
        self._sent_start_feet = True
        if first:
            self._set_off = i
            self.standing = False
            self._stop_requested = False
            if self.continuous:
                self._last = _FOREVER
        self.phases.append(Phase(SupportPhase.DOUBLE, i, t0, t_dsp, None, dsp_eval))
        self.phases.append(Phase(stance, i, t_lift, t_ssp, pivot.copy(), ssp_eval))
        self._com_end = (end[0] + pivot, end[1], end[2])
        self._feet[swing] = landing
        self._landing_windows = landing_windows
        self._t_next = (k0 + n) * dt
        self._k_next = int(k_all[-1]) + 1 if n else self._k_next
        self._next = i + 1
        return chunk

    def _plan_stop(self, gait: GaitParameters) -> WalkTrajectory:
        assert self._com_end is not None
        i = self._next
        mid = 0.5 * (self._feet[SupportPhase.LEFT] + self._feet[SupportPhase.RIGHT])
        rest = np.array([mid[0], mid[1], self._com_end[0][2]])
        zero = np.zeros(3)
        duration = gait.stop_duration
        evaluate = _quintic_phase(self._com_end, (rest, zero, zero), duration)
        k0 = self._k_next
        t0 = k0 * gait.dt
        k = self._indices(gait.stop_samples + 1)  # the walk's last sample, at rest
        tau = np.clip((k - k0) * gait.dt, 0.0, duration)
        com = evaluate(tau)
        _check_com(com, i, self._model)
        n = k.size
        time = np.asarray(self.start_time + k * gait.dt, dtype=np.float64)
        feet = {
            s: pitched_foot_motion(time, np.tile(self._feet[s], (n, 1)), np.zeros((n, 3)), [])
            for s in self._feet
        }
        phase = np.full(n, SupportPhase.DOUBLE, dtype=np.int8)
        chunk = self._make_chunk(gait, self._model, k, com,
                                 point_mass_zmp(com[0], com[2], gait.gravity),
                                 feet, phase, i, [])
        self._require_feasible(chunk, i)
        self.phases.append(Phase(SupportPhase.DOUBLE, i, t0, duration, None, evaluate))
        self._com_end = (rest, zero, zero)  # where a velocity-mode planner stands
        self._k_next = int(k[-1]) + 1
        self._t_next = self._k_next * gait.dt
        self._next = i + 1
        return chunk

    def _rest_state(self, gait: GaitParameters, model: PendulumModel) -> State:
        """Where the COM stands: at rest after a walk, else mid-feet at the set-off height."""
        if self._com_end is not None:
            return self._com_end
        steady = steady_step_of(model, gait)
        d = steady.lateral_offset
        height = float(model.solve((0.0, -d), (steady.half_excursion, -d),
                                   gait.single_support_duration).start_state[0][2])
        mid = 0.5 * (self._feet[SupportPhase.LEFT] + self._feet[SupportPhase.RIGHT])
        zero = np.zeros(3)
        return (np.array([mid[0], mid[1], height]), zero, zero)

    def _plan_stand(self, gait: GaitParameters, model: PendulumModel) -> WalkTrajectory:
        """A standing chunk (velocity mode): one step period on both feet, the COM at rest."""
        i = self._next
        rest = self._rest_state(gait, model)
        rest = (rest[0].copy(), np.zeros(3), np.zeros(3))

        def evaluate(t: FloatArray) -> State:
            n = np.shape(t)[0]
            return np.tile(rest[0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))

        k0 = self._k_next
        t0 = k0 * gait.dt
        duration = gait.step_period
        k = self._indices(gait.step_samples)
        com = evaluate(np.asarray((k - k0) * gait.dt, dtype=np.float64))
        _check_com(com, i, model)
        n = k.size
        time = np.asarray(self.start_time + k * gait.dt, dtype=np.float64)
        feet = {
            s: pitched_foot_motion(time, np.tile(self._feet[s], (n, 1)), np.zeros((n, 3)), [])
            for s in self._feet
        }
        footsteps: list[Footstep] = []
        if not self._sent_start_feet:
            footsteps = [
                Footstep(-2, SupportPhase.LEFT, self._feet[SupportPhase.LEFT].copy(),
                         self.start_time),
                Footstep(-1, SupportPhase.RIGHT, self._feet[SupportPhase.RIGHT].copy(),
                         self.start_time),
            ]
        phase = np.full(n, SupportPhase.DOUBLE, dtype=np.int8)
        chunk = self._make_chunk(gait, model, k, com, point_mass_zmp(com[0], com[2],
                                 gait.gravity), feet, phase, i, footsteps)
        self._sent_start_feet = True
        self.phases.append(Phase(SupportPhase.DOUBLE, i, t0, duration, None, evaluate))
        self._com_end = rest
        self._k_next = int(k[-1]) + 1
        self._t_next = self._k_next * gait.dt
        self._next = i + 1
        return chunk

    def _check_chunk_reach(
        self,
        gait: GaitParameters,
        com: FloatArray,
        feet_pos: dict[SupportPhase, FloatArray],
        phase: NDArray[np.int8],
        stance: SupportPhase,
        model: PendulumModel,
    ) -> None:
        double = phase == SupportPhase.DOUBLE
        lengths = [np.linalg.norm(com - feet_pos[stance], axis=1)]
        other = _OTHER[stance]
        lengths.append(np.linalg.norm(com[double] - feet_pos[other][double], axis=1))
        longest = max(float(np.max(x)) if x.size else 0.0 for x in lengths)
        if not longest <= gait.max_leg_length:
            raise InfeasibleStepError(
                f"step {self._next}: a leg of {longest:.4f} m is needed (model {model.name}, "
                f"size {model.size} m), beyond max_leg_length {gait.max_leg_length} m"
            )

    def _require_feasible(self, chunk: WalkTrajectory, step: int) -> None:
        """Refuse a chunk the robot cannot do (with a robot-true check; else no-op).

        The gait's template walk (checked when the gait was set) holds every chunk a walk of
        that gait plans, up to a translation along the ground (and the mirror image, the
        robot being left-right symmetric): setting off, the first transition, the steady
        step, the closing step, the stop. So a chunk is checked again only where it can
        differ from them: the two chunks after a change of gait, model, foot rotation or
        the closing step (a double support that starts from the old gait's arc).
        """
        if self.feasibility is None or self._transition <= 0:
            return
        result = self.feasibility.check_walk(chunk)
        if not result.feasible:
            raise InfeasibleStepError(f"step {step}: {result.message}")
        self._transition -= 1

    def _check_support_margin(
        self,
        gait: GaitParameters,
        rotation: FootRotationParameters,
        feet: dict[SupportPhase, FootMotion],
        zmp: FloatArray,
        time: FloatArray,
        step: int,
    ) -> None:
        """Refuse a heel-toe chunk whose planned ZMP comes too close to the support edge.

        With foot rotation a foot on its toe or heel edge supports along that edge only; the
        point-mass ZMP of the plan must stay ``rotation.min_support_margin`` inside the
        region. The flat-foot gait is not checked here (its preset keeps its results).
        """
        if rotation.flat or not time.size:
            return
        left, right = feet[SupportPhase.LEFT], feet[SupportPhase.RIGHT]
        # Only samples with a foot on an edge: elsewhere the support is the flat-foot gait's.
        edges = np.flatnonzero(
            np.isin(left.contact, _EDGE_CONTACTS) | np.isin(right.contact, _EDGE_CONTACTS)
        )
        if not edges.size:
            return
        margin = support_region_margin(
            zmp[edges], left.position[edges], right.position[edges], left.contact[edges],
            right.contact[edges], self._sole, left_rotation=left.rotation[edges],
            right_rotation=right.rotation[edges],
        )
        k = int(np.argmin(margin))
        if not margin[k] >= rotation.min_support_margin:
            at = edges[k]
            contacts = (
                f"left foot {_CONTACT_NAMES[int(left.contact[at])]}, right foot "
                f"{_CONTACT_NAMES[int(right.contact[at])]}"
            )
            raise InfeasibleStepError(
                f"step {step}: the planned ZMP comes within {margin[k] * 1e3:.2f} mm of the "
                f"support region's edge at t = {time[at]:.4f} s ({contacts}); "
                f"min_support_margin is {rotation.min_support_margin * 1e3:.1f} mm. A foot "
                "on its toe or heel edge supports along that edge only: shorten "
                f"toe_off_before ({rotation.toe_off_before} s) or heel_strike_after "
                f"({rotation.heel_strike_after} s) so that the two do not overlap in the "
                f"{gait.double_support_duration:.3f} s double support"
            )

    def _make_chunk(
        self,
        gait: GaitParameters,
        model: PendulumModel,
        k: NDArray[np.int64],
        com: State,
        zmp: FloatArray,
        feet: dict[SupportPhase, FootMotion],
        phase: NDArray[np.int8],
        step: int,
        footsteps: list[Footstep],
    ) -> WalkTrajectory:
        zmp = zmp.copy()
        zmp[:, 2] = 0.0
        left, right = feet[SupportPhase.LEFT], feet[SupportPhase.RIGHT]
        return WalkTrajectory(
            dt=gait.dt,
            time=np.asarray(self.start_time + k * gait.dt, dtype=np.float64),
            com_position=com[0],
            com_velocity=com[1],
            com_acceleration=com[2],
            zmp_reference=zmp,
            left_foot_position=left.position,
            right_foot_position=right.position,
            left_foot_velocity=left.velocity,
            right_foot_velocity=right.velocity,
            support_phase=phase.astype(np.int8),
            step_index=np.full(k.size, step, dtype=np.int64),
            footsteps=tuple(footsteps),
            model=model.name,
            left_foot_pitch=left.pitch,
            right_foot_pitch=right.pitch,
            left_foot_pitch_rate=left.pitch_rate,
            right_foot_pitch_rate=right.pitch_rate,
            left_contact=left.contact,
            right_contact=right.contact,
        )


def plan_walk(
    gait: GaitParameters,
    model: PendulumModel | ModelParameters,
    start_time: float = 0.0,
    foot_rotation: FootRotationParameters | None = None,
    feasibility: FeasibilityChoice = ROBOT,
) -> WalkTrajectory:
    """Plan a whole walk: the chunks of a :class:`GaitPlanner`, concatenated.

    Args:
        gait: Walk parameters.
        model: Pendulum model or its parameters.
        start_time: Time of the first sample [s].
        foot_rotation: Heel-strike and toe-off; flat feet if None.
        feasibility: The robot-true check of the gait and every chunk (:class:`GaitPlanner`):
            the project's robot by default (ROBOT), none with POINT_MASS_ONLY.

    Returns:
        The walk from rest to rest.

    Raises:
        ParameterError: Invalid arguments, a walk of more than
            :data:`~cipm_core.validation.MAX_SAMPLES` samples, or ``feasibility=ROBOT`` with
            no robot check registered (import :mod:`cipm_core.wholebody`).
        InfeasibleStepError: A step cannot be realised (by the model, or by the robot).
    """
    if isinstance(gait, GaitParameters):
        samples = walk_samples(gait)
        if not samples <= MAX_SAMPLES:
            raise ParameterError(
                f"the walk of {gait.num_steps} steps at dt {gait.dt} s would have "
                f"{samples:.3g} samples, more than the {MAX_SAMPLES} a walk may have; use "
                f"dt >= {gait.dt * samples / MAX_SAMPLES:.3g} s or fewer num_steps "
                "(or plan it step by step with GaitPlanner)"
            )
    planner = GaitPlanner(
        gait, model, start_time, foot_rotation=foot_rotation, feasibility=feasibility
    )
    chunks = []
    while not planner.finished:
        chunks.append(planner.plan_next_chunk())
    return WalkTrajectory.concatenate(chunks)

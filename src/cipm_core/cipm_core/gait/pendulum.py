"""The inverted-pendulum interface shared by LIPM, CIPM and IPM.

A model solves the single-support boundary-value problem: the COM (a point mass) moves from a
start to an end position, both given relative to the pivot (the stance-foot ZMP) in the
horizontal plane, in a given time, with zero moment about the pivot. The height follows from
the model's constraint. The result is a :class:`SingleSupportArc` that samples position,
velocity and acceleration; accelerations come from the model's own equations.

Relative coordinates: x forward, y left, z up, origin at the pivot. The steady step is given
for a LEFT stance foot (the COM passes to its right, ``y < 0``); :meth:`SingleSupportArc.mirrored`
gives the right-foot version.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike

from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.types import FloatArray
from cipm_core.validation import float_array

State = tuple[FloatArray, FloatArray, FloatArray]

_MIRROR = np.array([1.0, -1.0, 1.0])
_BACKWARD = np.array([-1.0, 1.0, 1.0])


class SingleSupportArc(ABC):
    """COM motion over one single support, relative to the pivot.

    Attributes:
        duration: Length of the single support [s].
    """

    duration: float

    @abstractmethod
    def sample(self, t: FloatArray) -> State:
        """Position, velocity and acceleration of the COM relative to the pivot.

        Args:
            t: Times from the start of the single support, in [0, duration], shape (N,) [s].

        Returns:
            Position [m], velocity [m/s] and acceleration [m/s^2], each shape (N, 3).
        """

    def state_at(self, t: float) -> State:
        """Position, velocity and acceleration at one time, each shape (3,).

        Args:
            t: Time from the start of the single support [s].

        Returns:
            Position [m], velocity [m/s], acceleration [m/s^2].
        """
        pos, vel, acc = self.sample(np.array([t]))
        return pos[0], vel[0], acc[0]

    @property
    def start_state(self) -> State:
        """State at t = 0 (a copy, each shape (3,))."""
        return self._boundary_state(False)

    @property
    def end_state(self) -> State:
        """State at t = duration (a copy, each shape (3,))."""
        return self._boundary_state(True)

    def _boundary_state(self, at_end: bool) -> State:
        # An arc is never modified after construction, so each end is evaluated once: a
        # planner asks for both ends of the same arc every chunk.
        states: dict[bool, State] = self.__dict__.setdefault("_boundary_states", {})
        state = states.get(at_end)
        if state is None:
            state = states[at_end] = self._evaluate_boundary(at_end)
        return state[0].copy(), state[1].copy(), state[2].copy()

    def _evaluate_boundary(self, at_end: bool) -> State:
        """``state_at`` of one end (t = duration if ``at_end``, else 0)."""
        return self.state_at(self.duration if at_end else 0.0)

    def mirrored(self) -> SingleSupportArc:
        """The same motion reflected in the sagittal plane (y -> -y).

        Returns:
            An arc for the other stance foot.
        """
        return MirroredArc(self)

    def backward(self) -> SingleSupportArc:
        """The same motion reflected in the frontal plane (x -> -x): walking backward.

        Every model is symmetric under x -> -x about its pivot (LIPM's plane, CIPM's
        cylinder and IPM's sphere all are), so the reflection of a solution is a solution.

        Returns:
            The arc of the same step taken backward.
        """
        return ReflectedArc(self, _BACKWARD)


class ReflectedArc(SingleSupportArc):
    """An arc with its coordinates scaled by +-1 per axis (a reflection of the motion).

    Args:
        inner: The arc to reflect.
        factors: Shape (3,), each +1 or -1.
    """

    def __init__(self, inner: SingleSupportArc, factors: FloatArray) -> None:
        self.inner = inner
        self.factors = np.asarray(factors, dtype=float)
        self.duration = inner.duration

    def sample(self, t: FloatArray) -> State:
        """Samples of the inner arc, reflected (see :meth:`SingleSupportArc.sample`).

        Args:
            t: Times from the start of the single support, shape (N,) [s].

        Returns:
            Position, velocity and acceleration, each shape (N, 3).
        """
        pos, vel, acc = self.inner.sample(t)
        f = self.factors
        return pos * f, vel * f, acc * f

    def _evaluate_boundary(self, at_end: bool) -> State:
        """The inner arc's end, reflected (the inner arc keeps it for its other reflections)."""
        pos, vel, acc = self.inner._boundary_state(at_end)
        f = self.factors
        return pos * f, vel * f, acc * f


class MirroredArc(ReflectedArc):
    """An arc reflected in the sagittal plane; every model is symmetric under y -> -y.

    Args:
        inner: The arc to reflect.
    """

    def __init__(self, inner: SingleSupportArc) -> None:
        super().__init__(inner, _MIRROR)

    def mirrored(self) -> SingleSupportArc:
        """The original arc.

        Returns:
            The inner arc.
        """
        return self.inner


@dataclass(frozen=True)
class SteadyStep:
    """The symmetric single support of steady walking, for a LEFT stance foot.

    The COM goes from ``(-a, -d)`` to ``(+a, -d)`` relative to the pivot, symmetric about
    mid-stance, with ``S - 2a = v_x T_dsp`` and ``w - 2d = |v_y| T_dsp`` (constant-velocity
    consistency with the double support, docs/design.md section 3).

    Attributes:
        arc: The single-support motion.
        half_excursion: a [m].
        lateral_offset: d, lateral distance of the COM from the pivot at both ends [m].
        end_velocity: COM velocity at the end of single support, shape (3,) [m/s].
    """

    arc: SingleSupportArc
    half_excursion: float
    lateral_offset: float
    end_velocity: FloatArray


@dataclass(frozen=True)
class OrbitStart:
    """Where a single support of the nominal walk starts: the target of a step adjustment.

    The steady step's start relative to its pivot (for the stance foot it is meant for:
    mirror it for a right stance foot), with the data each model's capture rule needs.

    Attributes:
        position_in_pivot: Horizontal COM position (x, y) relative to the pivot [m].
        velocity: Horizontal COM velocity (vx, vy) [m/s].
        end_position_in_pivot: Where the nominal single support ends (x, y) [m].
        single_support_duration: T_ssp [s].
    """

    position_in_pivot: FloatArray
    velocity: FloatArray
    end_position_in_pivot: FloatArray
    single_support_duration: float

    @classmethod
    def of_steady(cls, steady: SteadyStep, mirrored: bool = False) -> OrbitStart:
        """The start of a steady step (left stance; ``mirrored`` for a right stance foot).

        Args:
            steady: The steady step.
            mirrored: Reflect y for a right stance foot.

        Returns:
            The orbit start.
        """
        arc = steady.arc.mirrored() if mirrored else steady.arc
        start, velocity, _ = arc.start_state
        end = arc.end_state[0]
        return cls(
            np.array(start[:2]), np.array(velocity[:2]), np.array(end[:2]), arc.duration
        )


class PendulumModel(ABC):
    """A point-mass inverted pendulum with zero moment about its pivot.

    Attributes:
        name: Short name, "lipm", "cipm" or "ipm".
        gravity: g [m/s^2].
    """

    name: str
    gravity: float

    @abstractmethod
    def solve(
        self, start_in_pivot: ArrayLike, end_in_pivot: ArrayLike, duration: float
    ) -> SingleSupportArc:
        """Solve the single-support boundary-value problem.

        Args:
            start_in_pivot: Horizontal COM position (x, y) relative to the pivot at t = 0 [m].
            end_in_pivot: Horizontal COM position (x, y) at t = duration [m].
            duration: Single-support duration [s].

        Returns:
            The arc joining the two positions.

        Raises:
            InfeasibleStepError: The model cannot realise the motion.
        """

    @abstractmethod
    def steady_step(
        self,
        step_length: float,
        foot_separation: float,
        single_support_duration: float,
        double_support_duration: float,
    ) -> SteadyStep:
        """The symmetric single support of steady walking (left stance foot).

        Args:
            step_length: S [m].
            foot_separation: w, lateral distance between the footholds [m].
            single_support_duration: T_ssp [s].
            double_support_duration: T_dsp [s].

        Returns:
            The steady step.

        Raises:
            InfeasibleStepError: The model cannot realise the step.
        """

    @abstractmethod
    def constraint_residual(self, position_in_pivot: FloatArray) -> FloatArray:
        """Residual of the model's geometric constraint, zero on the constraint surface.

        Args:
            position_in_pivot: COM positions relative to the pivot, shape (N, 3) [m].

        Returns:
            Residual, shape (N,) [m^2 or m, see the model].
        """

    @property
    @abstractmethod
    def size(self) -> float:
        """The model's length parameter, h or r [m]."""

    @abstractmethod
    def predict(
        self, position_in_pivot: FloatArray, velocity: FloatArray, duration: float
    ) -> tuple[FloatArray, FloatArray]:
        """The COM state after ``duration`` of single support, by the model's own dynamics.

        The initial-value problem (the boundary-value one is :meth:`solve`): from a measured
        horizontal state, on the model's constraint surface, with zero moment about the pivot.

        Args:
            position_in_pivot: Horizontal COM position (x, y) relative to the pivot [m].
            velocity: Horizontal COM velocity (vx, vy) [m/s].
            duration: Time ahead, >= 0 [s].

        Returns:
            Position (x, y) relative to the pivot [m] and velocity (vx, vy) [m/s].

        Raises:
            InfeasibleStepError: The state is off the model (beyond its reach).
        """

    @abstractmethod
    def capture(self, velocity: FloatArray, orbit: OrbitStart) -> FloatArray:
        """Where the COM must be relative to a new pivot so that its motion is on the orbit.

        The step-adjustment rule of the model, by its own dynamics: given the COM velocity
        at the start of the next single support, the COM position relative to the pivot of
        that support (so the pivot is the COM minus the result) that puts the motion on the
        nominal orbit ``orbit``. LIPM matches the divergent component of motion (capture
        point), CIPM the first integral ``r phi'^2 / 2 + g cos(phi) = C`` of the exact arc,
        IPM the end of the shooting solution.

        Args:
            velocity: Horizontal COM velocity (vx, vy) at the start of the support [m/s].
            orbit: The nominal start of that support (for its stance foot).

        Returns:
            COM position (x, y) relative to the new pivot [m].
        """


def check_boundary(
    start_in_pivot: ArrayLike, end_in_pivot: ArrayLike, duration: float
) -> tuple[FloatArray, FloatArray, float]:
    """Validate the arguments of :meth:`PendulumModel.solve`.

    Args:
        start_in_pivot: Start (x, y) [m].
        end_in_pivot: End (x, y) [m].
        duration: Duration [s].

    Returns:
        The start and end as float arrays of shape (2,), and the duration.

    Raises:
        ParameterError: Wrong shape, non-finite values or non-positive duration.
        InfeasibleStepError: The COM does not move forward.
    """
    start = np.asarray(start_in_pivot, dtype=float).reshape(-1)
    end = np.asarray(end_in_pivot, dtype=float).reshape(-1)
    if start.shape != (2,) or end.shape != (2,):
        raise ParameterError(
            f"start_in_pivot and end_in_pivot must be (x, y) pairs; got shapes "
            f"{start.shape} and {end.shape}"
        )
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(end))):
        raise ParameterError(f"boundary positions must be finite; got {start} and {end}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ParameterError(f"duration {duration} s is not allowed; it must be > 0 s")
    if not end[0] > start[0]:
        raise InfeasibleStepError(
            f"the COM must move forward over the pivot: start x {start[0]:.6g} m, "
            f"end x {end[0]:.6g} m"
        )
    return start, end, float(duration)


def check_prediction(
    position_in_pivot: ArrayLike, velocity: ArrayLike, duration: float
) -> tuple[FloatArray, FloatArray, float]:
    """Validate the arguments of :meth:`PendulumModel.predict`.

    Args:
        position_in_pivot: (x, y) [m].
        velocity: (vx, vy) [m/s].
        duration: [s].

    Returns:
        Position and velocity as float arrays of shape (2,), and the duration.

    Raises:
        InfeasibleStepError: Wrong shape or a non-finite value (a state no step can start
            from), or a negative duration.
    """
    position = float_array("position_in_pivot", position_in_pivot, (2,), InfeasibleStepError)
    speed = float_array("velocity", velocity, (2,), InfeasibleStepError)
    if not (math.isfinite(duration) and duration >= 0.0):
        raise InfeasibleStepError(f"prediction duration {duration} s must be finite and >= 0")
    return position, speed, float(duration)


def check_steady_arguments(
    step_length: float,
    foot_separation: float,
    single_support_duration: float,
    double_support_duration: float,
) -> None:
    """Validate the arguments of :meth:`PendulumModel.steady_step`.

    Args:
        step_length: S [m].
        foot_separation: w [m].
        single_support_duration: T_ssp [s].
        double_support_duration: T_dsp [s].

    Raises:
        ParameterError: A value is not finite or not positive.
    """
    for name, value, unit in (
        ("step_length", step_length, "m"),
        ("foot_separation", foot_separation, "m"),
        ("single_support_duration", single_support_duration, "s"),
        ("double_support_duration", double_support_duration, "s"),
    ):
        if not (math.isfinite(value) and value > 0.0):
            raise ParameterError(f"{name} {value} {unit} is not allowed; it must be > 0 {unit}")


def sinh_bvp(
    y0: float, y1: float, rate: float, duration: float, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Solution of y'' = rate^2 y with y(0) = y0, y(duration) = y1.

    Args:
        y0: Start value.
        y1: End value.
        rate: Growth rate [1/s], > 0.
        duration: Interval [s].
        t: Times, shape (N,) [s].

    Returns:
        y, y', y'' at ``t``, each shape (N,).
    """
    return sinh_bvp_of_basis(y0, y1, rate, sinh_basis(rate, duration, t))


_Values = TypeVar("_Values", FloatArray, float)


def sinh_basis(
    rate: float, duration: float, t: FloatArray
) -> tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]:
    """The functions :func:`sinh_bvp` combines, shared by the problems of one rate and time.

    Args:
        rate: Growth rate [1/s], > 0.
        duration: Interval [s].
        t: Times, shape (N,) [s].

    Returns:
        sinh(rate T), then sinh(rate (T - t)), sinh(rate t), cosh(rate (T - t)) and
        cosh(rate t), each shape (N,).
    """
    a = rate * (duration - t)
    b = rate * t
    return math.sinh(rate * duration), np.sinh(a), np.sinh(b), np.cosh(a), np.cosh(b)


def sinh_basis_at(
    rate: float, duration: float, t: float
) -> tuple[float, float, float, float, float]:
    """:func:`sinh_basis` at one time, as floats: the functions on one-element arrays.

    With it :func:`sinh_bvp_of_basis` gives ``sinh_bvp`` of ``np.array([t])`` bit for bit.
    """
    s, sinh_a, sinh_b, cosh_a, cosh_b = sinh_basis(rate, duration, np.array([float(t)]))
    return s, float(sinh_a[0]), float(sinh_b[0]), float(cosh_a[0]), float(cosh_b[0])


def sinh_bvp_of_basis(
    y0: float, y1: float, rate: float, basis: tuple[float, _Values, _Values, _Values, _Values]
) -> tuple[_Values, _Values, _Values]:
    """:func:`sinh_bvp` from its :func:`sinh_basis` (or :func:`sinh_basis_at`)."""
    s, sinh_a, sinh_b, cosh_a, cosh_b = basis
    y = (y0 * sinh_a + y1 * sinh_b) / s
    dy = rate * (-y0 * cosh_a + y1 * cosh_b) / s
    return y, dy, rate * rate * y

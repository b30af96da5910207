"""Linear inverted pendulum (Kajita): constant COM height, closed-form cosh/sinh solution."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from cipm_core.constants import GRAVITY
from cipm_core.errors import InfeasibleStepError
from cipm_core.gait.parameters import LipmParameters
from cipm_core.gait.pendulum import (
    OrbitStart,
    PendulumModel,
    SingleSupportArc,
    State,
    SteadyStep,
    check_boundary,
    check_prediction,
    check_steady_arguments,
    sinh_basis,
    sinh_basis_at,
    sinh_bvp_of_basis,
)
from cipm_core.types import FloatArray
from cipm_core.validation import float_array


class LipmArc(SingleSupportArc):
    """x'' = w^2 x, y'' = w^2 y, z = h, relative to the pivot.

    Args:
        start: Start (x, y) [m].
        end: End (x, y) [m].
        duration: [s].
        height: h [m].
        omega: w = sqrt(g / h) [1/s].
    """

    def __init__(
        self, start: FloatArray, end: FloatArray, duration: float, height: float, omega: float
    ) -> None:
        self.start = start
        self.end = end
        self.duration = duration
        self.height = height
        self.omega = omega

    def sample(self, t: FloatArray) -> State:
        """See :meth:`SingleSupportArc.sample`.

        Args:
            t: Times from the start of the single support, shape (N,) [s].

        Returns:
            Position, velocity and acceleration, each shape (N, 3).
        """
        t = np.asarray(t, dtype=float)
        basis = sinh_basis(self.omega, self.duration, t)  # the same for x and y
        n = t.shape[0]
        pos, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for axis in (0, 1):
            pos[:, axis], vel[:, axis], acc[:, axis] = sinh_bvp_of_basis(
                self.start[axis], self.end[axis], self.omega, basis
            )
        pos[:, 2] = self.height
        vel[:, 2] = 0.0
        acc[:, 2] = 0.0
        return pos, vel, acc

    def state_at(self, t: float) -> State:
        """See :meth:`SingleSupportArc.state_at`: ``sample(np.array([t]))``, bit for bit.

        Args:
            t: Time from the start of the single support [s].

        Returns:
            Position [m], velocity [m/s], acceleration [m/s^2], each shape (3,).
        """
        basis = sinh_basis_at(self.omega, self.duration, t)
        (x0, y0), (x1, y1) = self.start.tolist(), self.end.tolist()
        x, vx, ax = sinh_bvp_of_basis(x0, x1, self.omega, basis)
        y, vy, ay = sinh_bvp_of_basis(y0, y1, self.omega, basis)
        return (
            np.array([x, y, self.height]), np.array([vx, vy, 0.0]), np.array([ax, ay, 0.0])
        )


class Lipm(PendulumModel):
    """The linear inverted pendulum model.

    Args:
        parameters: COM height.
        gravity: g [m/s^2].
    """

    name = "lipm"

    def __init__(self, parameters: LipmParameters | None = None, gravity: float = GRAVITY) -> None:
        self.parameters = parameters if parameters is not None else LipmParameters()
        self.gravity = float(gravity)
        self.omega = math.sqrt(self.gravity / self.parameters.com_height)

    @property
    def size(self) -> float:
        """COM height h [m]."""
        return self.parameters.com_height

    def solve(
        self, start_in_pivot: ArrayLike, end_in_pivot: ArrayLike, duration: float
    ) -> LipmArc:
        """Closed-form boundary-value solution (see :meth:`PendulumModel.solve`).

        Args:
            start_in_pivot: Start (x, y) relative to the pivot [m].
            end_in_pivot: End (x, y) [m].
            duration: [s].

        Returns:
            The arc.
        """
        start, end, duration = check_boundary(start_in_pivot, end_in_pivot, duration)
        return LipmArc(start, end, duration, self.parameters.com_height, self.omega)

    def steady_step(
        self,
        step_length: float,
        foot_separation: float,
        single_support_duration: float,
        double_support_duration: float,
    ) -> SteadyStep:
        """Steady step in closed form.

        a = S / (2 + w T_dsp coth(w T_ssp / 2)), d = W / (2 + w T_dsp tanh(w T_ssp / 2)).

        Args:
            step_length: S [m].
            foot_separation: W [m].
            single_support_duration: T_ssp [s].
            double_support_duration: T_dsp [s].

        Returns:
            The steady step (see :meth:`PendulumModel.steady_step`).
        """
        check_steady_arguments(
            step_length, foot_separation, single_support_duration, double_support_duration
        )
        w = self.omega
        half = w * single_support_duration / 2.0
        a = step_length / (2.0 + w * double_support_duration / math.tanh(half))
        d = foot_separation / (2.0 + w * double_support_duration * math.tanh(half))
        arc = LipmArc(
            np.array([-a, -d]),
            np.array([a, -d]),
            single_support_duration,
            self.parameters.com_height,
            w,
        )
        return SteadyStep(arc, a, d, arc.end_state[1])

    def predict(
        self, position_in_pivot: FloatArray, velocity: FloatArray, duration: float
    ) -> tuple[FloatArray, FloatArray]:
        """Closed form: x(t) = x0 cosh(w t) + v0 / w sinh(w t) (see :meth:`PendulumModel.predict`).

        Args:
            position_in_pivot: (x, y) relative to the pivot [m].
            velocity: (vx, vy) [m/s].
            duration: Time ahead [s].

        Returns:
            Position (x, y) [m] and velocity (vx, vy) [m/s] after ``duration``.
        """
        x0, v0, t = check_prediction(position_in_pivot, velocity, duration)
        w = self.omega
        c, s = math.cosh(w * t), math.sinh(w * t)
        return x0 * c + v0 * (s / w), x0 * (w * s) + v0 * c

    def capture(self, velocity: FloatArray, orbit: OrbitStart) -> FloatArray:
        """Match the divergent component of motion ``xi = x + v / w`` to the orbit's.

        The capture-point rule: the pivot goes where the COM's divergent component lies
        relative to the orbit's, ``x = x_orbit + (v_orbit - v) / w`` per axis.

        Args:
            velocity: (vx, vy) at the start of the support [m/s].
            orbit: The nominal start.

        Returns:
            COM position (x, y) relative to the new pivot [m].
        """
        v = float_array("velocity", velocity, (2,), InfeasibleStepError)
        return np.asarray(orbit.position_in_pivot + (orbit.velocity - v) / self.omega)

    def constraint_residual(self, position_in_pivot: FloatArray) -> FloatArray:
        """Height residual z - h [m].

        Args:
            position_in_pivot: Shape (N, 3) [m].

        Returns:
            Shape (N,) [m].
        """
        return np.asarray(position_in_pivot[:, 2] - self.parameters.com_height)

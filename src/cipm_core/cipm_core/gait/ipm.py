"""Spherical inverted pendulum with zero moment about the pivot (exact, not the paper's eq. 5).

Constraint |c - p| = r. Zero moment about the pivot means the leg force is along the leg:
``a = lambda (c - p) - g e_z`` with ``lambda = (g z - |v|^2) / r^2`` (differentiate
|c - p|^2 = r^2 twice). The leg force per unit mass is ``F / m = lambda r``.

The state integrated is (x, y, vx, vy) relative to the pivot; z = sqrt(r^2 - x^2 - y^2) and
vz = -(x vx + y vy) / z, so every sample lies exactly on the sphere with a tangent velocity.
A step is planned by shooting: on the initial (vx, vy) for a general boundary-value problem,
and on the mid-stance forward speed and lateral offset for the symmetric steady step. This is
the coupled, nonlinear, iterative computation the paper argues against; it is reported as it is.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.optimize import root

from cipm_core.constants import GRAVITY
from cipm_core.errors import InfeasibleStepError
from cipm_core.gait.parameters import IpmParameters
from cipm_core.gait.pendulum import (
    OrbitStart,
    PendulumModel,
    SingleSupportArc,
    State,
    SteadyStep,
    check_boundary,
    check_prediction,
    check_steady_arguments,
)
from cipm_core.types import FloatArray
from cipm_core.validation import float_array

_RTOL = 1e-12
_ATOL = 1e-14
EVALUATION_BUDGET = 100_000
"""Most evaluations of the pendulum equations one shooting (solve or steady step) may use.

The paper walks need fewer than 5000 per shooting (about 6 us each); a step the sphere
cannot realise otherwise makes the integrator crawl for minutes (radius 0.1 m: over 120 s
for a 3-step walk), so the budget turns it into an :class:`InfeasibleStepError` within a
second or so.
"""


def _full_state(
    radius: float, gravity: float, states: FloatArray
) -> State:
    """Positions, velocities, accelerations (N, 3) from (x, y, vx, vy) rows (N, 4)."""
    x, y, vx, vy = states[:, 0], states[:, 1], states[:, 2], states[:, 3]
    z = np.sqrt(radius * radius - x * x - y * y)
    vz = -(x * vx + y * vy) / z
    lam = (gravity * z - (vx * vx + vy * vy + vz * vz)) / (radius * radius)
    pos = np.stack([x, y, z], axis=1)
    vel = np.stack([vx, vy, vz], axis=1)
    acc = np.stack([lam * x, lam * y, lam * z - gravity], axis=1)
    return pos, vel, acc


class IpmArc(SingleSupportArc):
    """Spherical-pendulum single support from a dense ODE solution.

    With ``symmetric`` the solution covers mid-stance to the end, [0, duration / 2], and the
    first half follows from the symmetry x(-s) = -x(s), y(-s) = y(s) about mid-stance.

    Args:
        radius: r [m].
        gravity: g [m/s^2].
        solution: Dense output of solve_ivp over the (x, y, vx, vy) state.
        duration: [s].
        symmetric: Whether ``solution`` starts at mid-stance.
    """

    def __init__(
        self,
        radius: float,
        gravity: float,
        solution: object,
        duration: float,
        symmetric: bool,
    ) -> None:
        self.radius = radius
        self.gravity = gravity
        self.solution = solution
        self.duration = duration
        self.symmetric = symmetric

    def sample(self, t: FloatArray) -> State:
        """See :meth:`SingleSupportArc.sample`.

        Args:
            t: Times from the start of the single support, shape (N,) [s].

        Returns:
            Position, velocity and acceleration, each shape (N, 3).
        """
        t = np.asarray(t, dtype=float)
        if self.symmetric:
            s = t - 0.5 * self.duration
            sign = np.where(s < 0.0, -1.0, 1.0)
            states = self.solution(np.abs(s)).T.copy()  # type: ignore[operator]
            states[:, 0] *= sign
            states[:, 3] *= sign
        else:
            states = self.solution(t).T  # type: ignore[operator]
        return _full_state(self.radius, self.gravity, states)


class Ipm(PendulumModel):
    """The spherical inverted pendulum model.

    Args:
        parameters: Leg length r.
        gravity: g [m/s^2].
    """

    name = "ipm"

    def __init__(self, parameters: IpmParameters | None = None, gravity: float = GRAVITY) -> None:
        self.parameters = parameters if parameters is not None else IpmParameters()
        self.gravity = float(gravity)
        self.radius = self.parameters.radius
        self._evaluations = 0

    @property
    def size(self) -> float:
        """Leg length r [m]."""
        return self.radius

    def _rhs(self, _t: float, s: FloatArray) -> list[float]:
        self._evaluations += 1
        if self._evaluations > EVALUATION_BUDGET:
            raise InfeasibleStepError(
                f"IPM shooting with r = {self.radius} m gave up after {EVALUATION_BUDGET} "
                "evaluations of the pendulum equations (the budget of one step; the paper "
                "walks need < 5000): the sphere cannot realise this step; use a larger "
                "radius, a longer step_period or a shorter step_length"
            )
        x, y, vx, vy = s
        r2 = self.radius * self.radius
        z2 = r2 - x * x - y * y
        if z2 <= 0.0:
            return [vx, vy, 0.0, 0.0]  # off the sphere: shooting will reject this guess
        z = math.sqrt(z2)
        vz = -(x * vx + y * vy) / z
        lam = (self.gravity * z - (vx * vx + vy * vy + vz * vz)) / r2
        return [vx, vy, lam * x, lam * y]

    def _integrate(self, initial: FloatArray, duration: float, dense: bool) -> object:
        return solve_ivp(
            self._rhs,
            (0.0, duration),
            initial,
            method="DOP853",
            rtol=_RTOL,
            atol=_ATOL,
            dense_output=dense,
        )

    def _check_start(self, x: float, y: float) -> None:
        if not x * x + y * y < self.radius * self.radius:
            raise InfeasibleStepError(
                f"IPM needs the COM within the leg length: |({x:.4g}, {y:.4g})| m is not below "
                f"r = {self.radius} m"
            )

    def solve(
        self, start_in_pivot: ArrayLike, end_in_pivot: ArrayLike, duration: float
    ) -> IpmArc:
        """Shooting on the initial horizontal velocity (see :meth:`PendulumModel.solve`).

        Args:
            start_in_pivot: Start (x, y) relative to the pivot [m].
            end_in_pivot: End (x, y) [m].
            duration: [s].

        Returns:
            The arc.

        Raises:
            InfeasibleStepError: The shooting does not converge, leaves the sphere or
                exceeds :data:`EVALUATION_BUDGET`.
        """
        start, end, duration = check_boundary(start_in_pivot, end_in_pivot, duration)
        self._evaluations = 0
        self._check_start(float(start[0]), float(start[1]))
        self._check_start(float(end[0]), float(end[1]))
        # Guess: LIPM at the mean height.
        z0 = math.sqrt(self.radius**2 - start @ start)
        w = math.sqrt(self.gravity / z0)
        sh = math.sinh(w * duration)
        guess = w * (end - start * math.cosh(w * duration)) / sh

        def residual(v0: FloatArray) -> FloatArray:
            sol = self._integrate(np.concatenate([start, v0]), duration, False)
            final = sol.y[:2, -1]  # type: ignore[attr-defined]
            return np.asarray(final - end)

        result = root(residual, guess, method="hybr", tol=1e-13)
        # The residual decides: hybr reports "not making good progress" when it has
        # already converged to round-off (step_length 0.06 m at T = 0.8 s: 1e-17).
        if not np.max(np.abs(result.fun)) <= 1e-10:
            raise InfeasibleStepError(
                f"IPM shooting from {start} to {end} m in {duration} s did not converge: "
                f"{result.message}"
            )
        sol = self._integrate(np.concatenate([start, result.x]), duration, True)
        return IpmArc(self.radius, self.gravity, sol.sol, duration, False)  # type: ignore[attr-defined]

    def steady_step(
        self,
        step_length: float,
        foot_separation: float,
        single_support_duration: float,
        double_support_duration: float,
    ) -> SteadyStep:
        """Symmetric steady step by shooting from mid-stance.

        Unknowns: forward speed u and lateral offset b at mid-stance (x = 0, vy = 0).
        Equations at the end of single support: S - 2x - vx T_dsp = 0 and
        W + 2y + vy T_dsp = 0 (left stance, y < 0).

        Args:
            step_length: S [m].
            foot_separation: W [m].
            single_support_duration: T_ssp [s].
            double_support_duration: T_dsp [s].

        Returns:
            The steady step (see :meth:`PendulumModel.steady_step`).

        Raises:
            InfeasibleStepError: The shooting does not converge or exceeds
                :data:`EVALUATION_BUDGET`.
        """
        check_steady_arguments(
            step_length, foot_separation, single_support_duration, double_support_duration
        )
        self._evaluations = 0
        half = 0.5 * single_support_duration
        t_dsp = double_support_duration
        w = math.sqrt(self.gravity / self.radius)
        a = step_length / (2.0 + w * t_dsp / math.tanh(w * half))
        d = foot_separation / (2.0 + w * t_dsp * math.tanh(w * half))
        guess = np.array([w * a / math.sinh(w * half), d / math.cosh(w * half)])

        def residual(unknown: FloatArray) -> FloatArray:
            u, b = unknown
            self._check_start(0.0, float(b))
            sol = self._integrate(np.array([0.0, -b, u, 0.0]), half, False)
            x, y, vx, vy = sol.y[:, -1]  # type: ignore[attr-defined]
            return np.array([step_length - 2.0 * x - vx * t_dsp,
                             foot_separation + 2.0 * y + vy * t_dsp])

        try:
            result = root(residual, guess, method="hybr", tol=1e-13)
        except InfeasibleStepError as exc:
            raise InfeasibleStepError(f"step_length {step_length} m: {exc}") from exc
        # The residual decides: hybr reports "not making good progress" when it has
        # already converged to round-off (step_length 0.06 m at T = 0.8 s: 1e-17).
        if not np.max(np.abs(result.fun)) <= 1e-10:
            raise InfeasibleStepError(
                f"IPM steady step (step_length {step_length} m, T_ssp "
                f"{single_support_duration} s) did not converge: {result.message}"
            )
        u, b = result.x
        sol = self._integrate(np.array([0.0, -b, u, 0.0]), half, True)
        arc = IpmArc(self.radius, self.gravity, sol.sol, single_support_duration, True)  # type: ignore[attr-defined]
        end_pos, end_vel, _ = arc.end_state
        return SteadyStep(arc, float(end_pos[0]), float(-end_pos[1]), end_vel)

    def predict(
        self, position_in_pivot: FloatArray, velocity: FloatArray, duration: float
    ) -> tuple[FloatArray, FloatArray]:
        """Integrate the spherical pendulum from a measured state (:meth:`PendulumModel.predict`).

        Args:
            position_in_pivot: (x, y) relative to the pivot [m].
            velocity: (vx, vy) [m/s].
            duration: Time ahead [s].

        Returns:
            Position (x, y) [m] and velocity (vx, vy) [m/s] after ``duration``.

        Raises:
            InfeasibleStepError: The COM is beyond the leg length, or the integration leaves
                the sphere or exceeds the evaluation budget.
        """
        position, speed, t = check_prediction(position_in_pivot, velocity, duration)
        self._evaluations = 0
        self._check_start(float(position[0]), float(position[1]))
        if t == 0.0:
            return position, speed
        sol = self._integrate(np.concatenate([position, speed]), t, False)
        final = sol.y[:, -1]  # type: ignore[attr-defined]
        self._check_start(float(final[0]), float(final[1]))
        return np.array(final[:2]), np.array(final[2:])

    def capture(self, velocity: FloatArray, orbit: OrbitStart) -> FloatArray:
        """The IPM's shooting solution: the start from which the sphere ends on the orbit.

        Two unknowns, the COM position (x, y) relative to the new pivot; two conditions: with
        the given velocity, the spherical pendulum reaches the orbit's end position
        ``orbit.end_position_in_pivot`` after ``orbit.single_support_duration``. Newton-type
        root find (MINPACK hybrd), started from the sphere's small-angle divergent component.

        Args:
            velocity: (vx, vy) at the start of the support [m/s].
            orbit: The nominal start.

        Returns:
            COM position (x, y) relative to the new pivot [m].

        Raises:
            InfeasibleStepError: The shooting does not converge (no start on the sphere ends
                on the orbit).
        """
        v = float_array("velocity", velocity, (2,), InfeasibleStepError)
        self._evaluations = 0
        target = np.asarray(orbit.end_position_in_pivot, dtype=float)
        duration = float(orbit.single_support_duration)
        start = np.asarray(orbit.position_in_pivot, dtype=float)
        z0 = math.sqrt(max(self.radius**2 - float(start @ start), 1e-12))
        guess = start + (np.asarray(orbit.velocity, dtype=float) - v) / math.sqrt(
            self.gravity / z0
        )

        def residual(position: FloatArray) -> FloatArray:
            if not float(position @ position) < self.radius**2:
                return np.asarray(position - guess) * 1e3  # off the sphere: push back
            sol = self._integrate(np.concatenate([position, v]), duration, False)
            return np.asarray(sol.y[:2, -1] - target)  # type: ignore[attr-defined]

        try:
            result = root(residual, guess, method="hybr", tol=1e-10)
        except InfeasibleStepError as exc:
            raise InfeasibleStepError(f"IPM capture shooting: {exc}") from exc
        # The residual decides: hybr reports "not making good progress" when it has
        # already converged to round-off (step_length 0.06 m at T = 0.8 s: 1e-17).
        if not np.max(np.abs(result.fun)) <= 1e-7:
            raise InfeasibleStepError(
                f"IPM capture shooting with velocity {v} m/s did not reach the orbit's end "
                f"{target} m in {duration} s: {result.message}"
            )
        return np.asarray(result.x, dtype=float)

    def constraint_residual(self, position_in_pivot: FloatArray) -> FloatArray:
        """|c - p|^2 - r^2 [m^2].

        Args:
            position_in_pivot: Shape (N, 3) [m].

        Returns:
            Shape (N,) [m^2].
        """
        p = np.asarray(position_in_pivot)
        return np.asarray(np.einsum("ij,ij->i", p, p) - self.radius**2)

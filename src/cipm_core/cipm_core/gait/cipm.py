"""Cylindrical inverted pendulum (the paper, eq. 11-17).

Constraint (x - xp)^2 + z^2 = r^2 with x - xp = r sin(phi), z = r cos(phi).

Exact model (eq. 12, 13): r phi'' = g sin(phi), first integral r phi'^2 / 2 + g cos(phi) = C,
lateral Hill equation r y'' = (3 g cos(phi) - 2C) y (y relative to the pivot).

The sagittal equation is the inverted simple pendulum above its separatrix (C > g). With
theta = phi + pi it is the ordinary pendulum in rotation, whose exact solution is
``theta = 2 am(beta (t - t_mid) + K(kappa) | kappa)``, ``kappa = 2 / (k + 1)``, ``k = C / g``,
``beta^2 = g (k + 1) / (2 r)`` (phi = 0 at t_mid). Travel times are incomplete elliptic integrals
of the first kind, so a boundary-value problem is a scalar root find on ``s = k - 1``. The
lateral equation is linear with a coefficient known in closed form; it is solved by Chebyshev
collocation (:mod:`cipm_core.gait.chebyshev`), exact to rounding.

Linearised model (eq. 14-17): r phi'' = g phi and r y'' = (3 g - 2C) y, with the COM kept on
the cylinder (x = r sin(phi), z = r cos(phi)) and C = g + r phi'^2 / 2 - g phi^2 / 2, the
small-angle first integral.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import cython_special, ellipj

from cipm_core.constants import GRAVITY
from cipm_core.errors import InfeasibleStepError, ParameterError
from cipm_core.gait.chebyshev import HillSolution
from cipm_core.gait.parameters import CipmParameters
from cipm_core.gait.pendulum import (
    OrbitStart,
    PendulumModel,
    SingleSupportArc,
    State,
    SteadyStep,
    check_boundary,
    check_prediction,
    check_steady_arguments,
    sinh_basis_at,
    sinh_bvp,
    sinh_bvp_of_basis,
)
from cipm_core.types import FloatArray
from cipm_core.validation import float_array

_HALF_PI = 0.5 * math.pi
#: Intervals of the piecewise-constant lateral coefficient in :meth:`Cipm.predict` [-]
#: (second order: 48 pieces keep the slow steady step within 30 um of the exact arc).
LATERAL_PIECES = 48
#: Largest |phi| a capture places the COM at, behind the new pivot [rad] (~53 deg).
MAX_CAPTURE_ANGLE = 0.92


def _hill_piece(coefficient: float, duration: float, y: float, vy: float) -> tuple[float, float]:
    """Y'' = k y over ``duration`` from (y, vy), k constant (either sign) [m, m/s]."""
    if coefficient > 1e-12:
        mu = math.sqrt(coefficient)
        c, s = math.cosh(mu * duration), math.sinh(mu * duration)
        return y * c + vy / mu * s, y * mu * s + vy * c
    if coefficient < -1e-12:
        nu = math.sqrt(-coefficient)
        c, s = math.cos(nu * duration), math.sin(nu * duration)
        return y * c + vy / nu * s, -y * nu * s + vy * c
    return y + vy * duration, vy


def _elliptic(excess: float) -> tuple[float, float]:
    """Parameter kappa and the complete integral K(kappa) for s = k - 1 > 0."""
    kappa = 2.0 / (excess + 2.0)
    # cython_special: the ufunc's function on one float, without the ufunc's call overhead
    # (the steady step's root find calls this a few tens of times).
    return kappa, float(cython_special.ellipkm1(excess / (excess + 2.0)))


def _time_from_top(phi: float, excess: float, radius: float, gravity: float) -> float:
    """Time to go from phi = 0 to ``phi`` (negative for phi < 0) on the exact CIPM [s]."""
    kappa, k_complete = _elliptic(excess)
    beta = math.sqrt(gravity * (excess + 2.0) / (2.0 * radius))
    return (float(cython_special.ellipkinc(0.5 * phi + _HALF_PI, kappa)) - k_complete) / beta


def _check_lateral(coefficient: float, phi: float, c_value: float, gravity: float) -> None:
    if not coefficient > 0.0:
        raise InfeasibleStepError(
            f"CIPM lateral coefficient 3 g cos(phi) - 2C = {coefficient:.6g} m/s^2 at "
            f"phi = {phi:.6g} rad (C = {c_value:.6g} m/s^2, g = {gravity} m/s^2) is not "
            "positive: the step is too fast for this radius (the foot would unload); "
            "use a longer step_period, a shorter step_length or a larger radius"
        )


class CipmArc(SingleSupportArc):
    """Exact CIPM single support.

    Args:
        radius: r [m].
        gravity: g [m/s^2].
        excess: s = C / g - 1 > 0.
        t_mid: Time at which phi = 0, from the start of the arc [s].
        duration: [s].
        lateral: Solution of the lateral Hill equation (y relative to the pivot) [m].
    """

    def __init__(
        self,
        radius: float,
        gravity: float,
        excess: float,
        t_mid: float,
        duration: float,
        lateral: HillSolution,
    ) -> None:
        self.radius = radius
        self.gravity = gravity
        self.excess = excess
        self.t_mid = t_mid
        self.duration = duration
        self.lateral = lateral
        self.kappa, self.k_complete = _elliptic(excess)
        self.one_minus_kappa = excess / (excess + 2.0)
        self.beta = math.sqrt(gravity * (excess + 2.0) / (2.0 * radius))

    @property
    def energy_constant(self) -> float:
        """C = r phi'^2 / 2 + g cos(phi) [m/s^2]."""
        return self.gravity * (1.0 + self.excess)

    def angle(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Pitch angle of the COM about the cylinder axis and its derivatives.

        Args:
            t: Times from the start of the arc, shape (N,) [s].

        Returns:
            phi [rad], phi' [rad/s], phi'' [rad/s^2] (phi'' from eq. 12), each shape (N,).
        """
        phi, dphi, ddphi, _ = self._angle_and_sine(t)
        return phi, dphi, ddphi

    def _amplitude(self, t: FloatArray) -> FloatArray:
        """Jacobi amplitude am(beta (t - t_mid) + K), shape of ``t`` [rad]."""
        u = self.beta * (np.asarray(t, dtype=float) - self.t_mid) + self.k_complete
        return np.asarray(ellipj(u, self.kappa)[3])

    def _angle_and_sine(
        self, t: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """:meth:`angle` and sin(phi), each shape (N,)."""
        amplitude = self._amplitude(t)
        phi = 2.0 * amplitude - math.pi
        cos_amp = np.cos(amplitude)
        # dn^2 = 1 - kappa sn^2 = (1 - kappa) + kappa cn^2, written without cancellation.
        dphi = 2.0 * self.beta * np.sqrt(self.one_minus_kappa + self.kappa * cos_amp * cos_amp)
        sin_phi = np.sin(phi)
        return phi, dphi, self.gravity / self.radius * sin_phi, sin_phi

    def lateral_coefficient(self, phi: FloatArray) -> FloatArray:
        """(3 g cos(phi) - 2C) / r [1/s^2], the lateral Hill coefficient.

        Args:
            phi: Pitch angles [rad].

        Returns:
            Coefficient, same shape.
        """
        return self._coefficient_of_cosine(np.cos(phi))

    def _coefficient_of_cosine(self, cos_phi: FloatArray) -> FloatArray:
        return (3.0 * self.gravity * cos_phi - 2.0 * self.energy_constant) / self.radius

    def sample(self, t: FloatArray) -> State:
        """See :meth:`SingleSupportArc.sample`.

        Args:
            t: Times from the start of the single support, shape (N,) [s].

        Returns:
            Position, velocity and acceleration, each shape (N, 3).
        """
        t = np.asarray(t, dtype=float)
        phi, dphi, ddphi, sin_phi = self._angle_and_sine(t)
        cos_phi = np.cos(phi)
        y, vy = self.lateral.evaluate(t)
        return _cylinder_state(
            self.radius, sin_phi, cos_phi, dphi, ddphi, y, vy,
            self._coefficient_of_cosine(cos_phi),
        )

    def state_at(self, t: float) -> State:
        """See :meth:`SingleSupportArc.state_at`: ``sample(np.array([t]))``, bit for bit.

        The arithmetic of :meth:`sample` on floats (correctly rounded either way), the
        elliptic functions, sin and cos on one-element arrays as ``sample`` has them.

        Args:
            t: Time from the start of the single support [s].

        Returns:
            Position [m], velocity [m/s], acceleration [m/s^2], each shape (3,).
        """
        t = float(t)
        amplitude = self._amplitude(np.array([t]))
        phi = 2.0 * float(amplitude[0]) - math.pi
        cos_amp = float(np.cos(amplitude)[0])
        dphi = 2.0 * self.beta * math.sqrt(self.one_minus_kappa + self.kappa * cos_amp * cos_amp)
        phis = np.array([phi])
        sin_phi, cos_phi = float(np.sin(phis)[0]), float(np.cos(phis)[0])
        ddphi = self.gravity / self.radius * sin_phi
        coefficient = (3.0 * self.gravity * cos_phi - 2.0 * self.energy_constant) / self.radius
        y, vy = self.lateral.evaluate_one(t)
        return _cylinder_state_at(self.radius, sin_phi, cos_phi, dphi, ddphi, y, vy, coefficient)


def _cylinder_state_at(
    radius: float,
    sin_phi: float,
    cos_phi: float,
    dphi: float,
    ddphi: float,
    y: float,
    vy: float,
    coefficient: float,
) -> State:
    """:func:`_cylinder_state` at one time, on floats, each result shape (3,)."""
    r, dphi2 = radius, dphi * dphi
    return (
        np.array([r * sin_phi, y, r * cos_phi]),
        np.array([r * cos_phi * dphi, vy, -r * sin_phi * dphi]),
        np.array([
            r * (cos_phi * ddphi - sin_phi * dphi2),
            coefficient * y,
            -r * (sin_phi * ddphi + cos_phi * dphi2),
        ]),
    )


def _cylinder_state(
    radius: float,
    sin_phi: FloatArray,
    cos_phi: FloatArray,
    dphi: FloatArray,
    ddphi: FloatArray,
    y: FloatArray,
    vy: FloatArray,
    coefficient: FloatArray | float,
) -> State:
    """COM state on the cylinder from phi(t) (its sine and cosine) and y(t), each (N,)."""
    n = sin_phi.shape[0]
    pos, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    r_sin, r_cos = pos[:, 0], pos[:, 2]
    np.multiply(radius, sin_phi, out=r_sin)
    pos[:, 1] = y
    np.multiply(radius, cos_phi, out=r_cos)
    np.multiply(r_cos, dphi, out=vel[:, 0])
    vel[:, 1] = vy
    # -r sin(phi) phi': negating r sin(phi) is exact, so this is (-r) sin(phi) phi' bit for bit.
    np.multiply(r_sin, dphi, out=vel[:, 2])
    np.negative(vel[:, 2], out=vel[:, 2])
    dphi2 = dphi * dphi
    np.multiply(radius, cos_phi * ddphi - sin_phi * dphi2, out=acc[:, 0])
    np.multiply(coefficient, y, out=acc[:, 1])
    np.multiply(-radius, sin_phi * ddphi + cos_phi * dphi2, out=acc[:, 2])
    return pos, vel, acc


class LinearizedCipmArc(SingleSupportArc):
    """CIPM single support with the linearised equations 14-17 (see module docstring).

    Args:
        radius: r [m].
        gravity: g [m/s^2].
        phi_start: Pitch angle at t = 0 [rad].
        phi_end: Pitch angle at t = duration [rad].
        y_start: Lateral position relative to the pivot at t = 0 [m].
        y_end: Lateral position at t = duration [m].
        duration: [s].
    """

    def __init__(
        self,
        radius: float,
        gravity: float,
        phi_start: float,
        phi_end: float,
        y_start: float,
        y_end: float,
        duration: float,
    ) -> None:
        self.radius = radius
        self.gravity = gravity
        self.omega = math.sqrt(gravity / radius)
        self.phi_start = phi_start
        self.phi_end = phi_end
        self.y_start = y_start
        self.y_end = y_end
        self.duration = duration
        _, dphi0, _ = sinh_bvp(phi_start, phi_end, self.omega, duration, np.array([0.0]))
        linear_energy = 0.5 * radius * float(dphi0[0]) ** 2 - 0.5 * gravity * phi_start**2
        self.energy_constant = gravity + linear_energy
        self.coefficient = (3.0 * gravity - 2.0 * self.energy_constant) / radius
        _check_lateral(
            self.coefficient * radius, 0.0, self.energy_constant, gravity
        )
        self.lateral_rate = math.sqrt(self.coefficient)

    def sample(self, t: FloatArray) -> State:
        """See :meth:`SingleSupportArc.sample`.

        Args:
            t: Times from the start of the single support, shape (N,) [s].

        Returns:
            Position, velocity and acceleration, each shape (N, 3).
        """
        t = np.asarray(t, dtype=float)
        phi, dphi, ddphi = sinh_bvp(self.phi_start, self.phi_end, self.omega, self.duration, t)
        y, vy, _ = sinh_bvp(self.y_start, self.y_end, self.lateral_rate, self.duration, t)
        return _cylinder_state(
            self.radius, np.sin(phi), np.cos(phi), dphi, ddphi, y, vy, self.coefficient
        )

    def state_at(self, t: float) -> State:
        """See :meth:`SingleSupportArc.state_at`: ``sample(np.array([t]))``, bit for bit.

        Args:
            t: Time from the start of the single support [s].

        Returns:
            Position [m], velocity [m/s], acceleration [m/s^2], each shape (3,).
        """
        phi, dphi, ddphi = sinh_bvp_of_basis(
            self.phi_start, self.phi_end, self.omega,
            sinh_basis_at(self.omega, self.duration, t),
        )
        y, vy, _ = sinh_bvp_of_basis(
            self.y_start, self.y_end, self.lateral_rate,
            sinh_basis_at(self.lateral_rate, self.duration, t),
        )
        phis = np.array([phi])
        sin_phi, cos_phi = float(np.sin(phis)[0]), float(np.cos(phis)[0])
        return _cylinder_state_at(
            self.radius, sin_phi, cos_phi, dphi, ddphi, y, vy, self.coefficient
        )


class Cipm(PendulumModel):
    """The cylindrical inverted pendulum model (exact or linearised).

    Args:
        parameters: Radius and the linearisation switch.
        gravity: g [m/s^2].
    """

    name = "cipm"

    def __init__(self, parameters: CipmParameters | None = None, gravity: float = GRAVITY) -> None:
        self.parameters = parameters if parameters is not None else CipmParameters()
        self.gravity = float(gravity)
        self.radius = self.parameters.radius
        self.omega = math.sqrt(self.gravity / self.radius)

    @property
    def size(self) -> float:
        """Cylinder radius r [m]."""
        return self.radius

    def _angle(self, x: float, what: str) -> float:
        if not abs(x) < self.radius:
            raise InfeasibleStepError(
                f"CIPM needs |x - xp| < r: {what} {x:.6g} m is not below the radius "
                f"{self.radius} m"
            )
        return math.asin(x / self.radius)

    def solve(
        self, start_in_pivot: ArrayLike, end_in_pivot: ArrayLike, duration: float
    ) -> SingleSupportArc:
        """Solve the boundary-value problem (see :meth:`PendulumModel.solve`).

        The COM must pass over or start/end at the top (x_start <= 0 <= x_end).

        Args:
            start_in_pivot: Start (x, y) relative to the pivot [m].
            end_in_pivot: End (x, y) [m].
            duration: [s].

        Returns:
            A :class:`CipmArc` or :class:`LinearizedCipmArc`.

        Raises:
            InfeasibleStepError: |x| >= r, the COM does not pass the top, or the lateral
                coefficient is not positive.
        """
        start, end, duration = check_boundary(start_in_pivot, end_in_pivot, duration)
        phi_a = self._angle(float(start[0]), "start x")
        phi_b = self._angle(float(end[0]), "end x")
        if self.parameters.linearized:
            return LinearizedCipmArc(
                self.radius, self.gravity, phi_a, phi_b, float(start[1]), float(end[1]), duration
            )
        if not (phi_a <= 0.0 <= phi_b):
            raise InfeasibleStepError(
                f"the CIPM single support must pass over the pivot: start x {start[0]:.6g} m "
                f"must be <= 0 and end x {end[0]:.6g} m >= 0"
            )
        excess = self._solve_excess(phi_a, phi_b, duration)
        return self._arc(phi_a, phi_b, excess, duration, float(start[1]), float(end[1]), None)

    def _travel_time(self, phi_a: float, phi_b: float, excess: float) -> float:
        r, g = self.radius, self.gravity
        return _time_from_top(phi_b, excess, r, g) - _time_from_top(phi_a, excess, r, g)

    def _solve_excess(self, phi_a: float, phi_b: float, duration: float) -> float:
        """Find s = C/g - 1 such that the COM goes from phi_a to phi_b in ``duration``."""
        # Initial guess from the linearised pendulum: phi'(t_mid)^2 r / (2 g) at phi = 0.
        w = self.omega
        span = math.sinh(w * duration)
        guess_rate = w * math.sqrt(max(phi_a * phi_b * -2.0 * math.cosh(w * duration)
                                       + phi_a**2 + phi_b**2, 1e-300)) / span
        guess = max(self.radius * guess_rate**2 / (2.0 * self.gravity), 1e-14)

        def residual(log_excess: float) -> float:
            return self._travel_time(phi_a, phi_b, math.exp(log_excess)) - duration

        lo, hi = math.log(guess) - 1.0, math.log(guess) + 1.0
        f_lo, f_hi = residual(lo), residual(hi)
        if not (f_lo > 0.0 > f_hi):
            lo, hi = math.log(1e-15), math.log(1e4)
            f_lo, f_hi = residual(lo), residual(hi)
            if not (f_lo > 0.0 > f_hi):
                raise InfeasibleStepError(
                    f"no CIPM arc goes from phi = {phi_a:.6g} to {phi_b:.6g} rad in "
                    f"{duration:.6g} s with radius {self.radius} m"
                )
        log_s = brentq(residual, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200)
        return math.exp(float(log_s))

    def _arc(
        self,
        phi_a: float,
        phi_b: float,
        excess: float,
        duration: float,
        y_start: float,
        y_end: float,
        foot_separation_rule: tuple[float, float] | None,
    ) -> CipmArc:
        r, g = self.radius, self.gravity
        t_mid = -_time_from_top(phi_a, excess, r, g)
        c_value = g * (1.0 + excess)
        phi_max = max(abs(phi_a), abs(phi_b))
        _check_lateral(3.0 * g * math.cos(phi_max) - 2.0 * c_value, phi_max, c_value, g)
        probe = CipmArc(r, g, excess, t_mid, duration, _DUMMY_LATERAL)

        def coefficient(t: FloatArray) -> FloatArray:
            return probe.lateral_coefficient(2.0 * probe._amplitude(t) - math.pi)

        if foot_separation_rule is None:
            lateral = HillSolution(coefficient, duration, y_start, y_end)
        else:
            foot_separation, double_support = foot_separation_rule
            unit = HillSolution(coefficient, duration, 1.0, 1.0)
            offset = foot_separation / (2.0 + double_support * unit.end_derivative)
            lateral = unit.scaled(-offset)
        return CipmArc(r, g, excess, t_mid, duration, lateral)

    def steady_step(
        self,
        step_length: float,
        foot_separation: float,
        single_support_duration: float,
        double_support_duration: float,
    ) -> SteadyStep:
        """Steady step by a scalar root find on the half-excursion a.

        Given a, the end velocity follows from S - 2a = v T_dsp, hence C; the residual is the
        elliptic travel time from -a to a minus T_ssp (increasing in a).

        Args:
            step_length: S [m].
            foot_separation: W [m].
            single_support_duration: T_ssp [s].
            double_support_duration: T_dsp [s].

        Returns:
            The steady step (see :meth:`PendulumModel.steady_step`).

        Raises:
            InfeasibleStepError: a >= r would be needed, or the lateral coefficient is not
                positive.
        """
        check_steady_arguments(
            step_length, foot_separation, single_support_duration, double_support_duration
        )
        r, g = self.radius, self.gravity
        t_ssp, t_dsp = single_support_duration, double_support_duration
        w = self.omega
        a_guess = step_length / (2.0 + w * t_dsp / math.tanh(0.5 * w * t_ssp))
        if a_guess >= r:
            raise InfeasibleStepError(
                f"step_length {step_length} m needs a half-excursion of about {a_guess:.4g} m, "
                f"but the CIPM needs a < r = {r} m"
            )
        if self.parameters.linearized:
            return self._linearized_steady(step_length, foot_separation, t_ssp, t_dsp)

        def excess_of(a: float) -> tuple[float, float]:
            phi0 = math.asin(a / r)
            rate = (step_length - 2.0 * a) / (t_dsp * r * math.cos(phi0))
            return phi0, r * rate * rate / (2.0 * g) - 2.0 * math.sin(0.5 * phi0) ** 2

        known: dict[float, float] = {}  # brentq evaluates the checked bracket's ends again

        def residual(a: float) -> float:
            value = known.get(a)
            if value is None:
                phi0, excess = excess_of(a)
                if excess <= 0.0:
                    value = t_ssp  # the COM would not pass the top: "infinitely slow"
                else:
                    value = 2.0 * _time_from_top(phi0, excess, r, g) - t_ssp
                known[a] = value
            return value

        a_max = min(0.5 * step_length, r) * (1.0 - 1e-12)
        lo, hi = 0.9 * a_guess, min(1.1 * a_guess, a_max)
        if not (residual(lo) < 0.0 < residual(hi)):
            lo, hi = 1e-9 * step_length, a_max
            if not (residual(lo) < 0.0 < residual(hi)):
                raise InfeasibleStepError(
                    f"step_length {step_length} m with T_ssp {t_ssp} s: no CIPM half-excursion "
                    f"a < r = {r} m satisfies S - 2a = v T_dsp"
                )
        a = float(brentq(residual, lo, hi, xtol=1e-16, rtol=1e-15, maxiter=200))
        phi0, excess = excess_of(a)
        arc = self._arc(-phi0, phi0, excess, t_ssp, 0.0, 0.0, (foot_separation, t_dsp))
        offset = -float(arc.lateral.values[0])
        return SteadyStep(arc, a, offset, arc.end_state[1])

    def _linearized_steady(
        self, step_length: float, foot_separation: float, t_ssp: float, t_dsp: float
    ) -> SteadyStep:
        r, g, w = self.radius, self.gravity, self.omega
        half = 0.5 * w * t_ssp
        coth = 1.0 / math.tanh(half)

        def residual(phi0: float) -> float:
            return (
                2.0 * r * math.sin(phi0) + t_dsp * r * math.cos(phi0) * phi0 * w * coth
                - step_length
            )

        hi = min(math.asin(min(0.5 * step_length / r, 1.0)), _HALF_PI) * (1.0 - 1e-12)
        if not residual(hi) > 0.0:
            raise InfeasibleStepError(
                f"step_length {step_length} m: no linearised CIPM half-excursion a < r = {r} m"
            )
        phi0 = float(brentq(residual, 1e-12, hi, xtol=1e-16, rtol=1e-15))
        amplitude = phi0 / math.sinh(half)
        c_value = g + 0.5 * r * (amplitude * w) ** 2
        coefficient = (3.0 * g - 2.0 * c_value) / r
        _check_lateral(coefficient * r, 0.0, c_value, g)
        mu = math.sqrt(coefficient)
        offset = foot_separation / (2.0 + t_dsp * mu * math.tanh(0.5 * mu * t_ssp))
        a = r * math.sin(phi0)
        arc = LinearizedCipmArc(r, g, -phi0, phi0, -offset, -offset, t_ssp)
        return SteadyStep(arc, a, offset, arc.end_state[1])

    def _first_integral(self, phi: float, rate: float) -> float:
        """C of the model: exact ``r phi'^2 / 2 + g cos(phi)``, or its small-angle form."""
        r, g = self.radius, self.gravity
        if self.parameters.linearized:
            return g + 0.5 * r * rate * rate - 0.5 * g * phi * phi
        return 0.5 * r * rate * rate + g * math.cos(phi)

    def _lateral_coefficient(self, phi: FloatArray | float, c_value: float) -> FloatArray:
        """(3 g cos(phi) - 2C) / r, or (3 g - 2C) / r linearised [1/s^2], shaped as ``phi``."""
        angle = np.asarray(phi, dtype=float)
        cos_phi = np.ones_like(angle) if self.parameters.linearized else np.cos(angle)
        return np.asarray((3.0 * self.gravity * cos_phi - 2.0 * c_value) / self.radius)

    def _sagittal_angles(
        self, phi0: float, rate0: float, c_value: float, times: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Phi and phi' at ``times`` from (phi0, phi0'), on the model's sagittal equation."""
        r, g = self.radius, self.gravity
        if self.parameters.linearized:
            w = self.omega
            c, s = np.cosh(w * times), np.sinh(w * times)
            return phi0 * c + rate0 / w * s, phi0 * w * s + rate0 * c
        excess = c_value / g - 1.0
        if excess > 1e-12 and rate0 > 0.0:  # passes the top: the elliptic closed form
            t_mid = -_time_from_top(phi0, excess, r, g)
            arc = CipmArc(r, g, excess, t_mid, float(times[-1]), _DUMMY_LATERAL)
            phi, dphi, _ = arc.angle(times)
            return phi, dphi
        # Falls back (or starts moving backwards): integrate r phi'' = g sin(phi).
        solution = solve_ivp(
            lambda _t, u: [u[1], g / r * math.sin(u[0])], (0.0, float(times[-1])),
            [phi0, rate0], t_eval=times, rtol=1e-10, atol=1e-12,
        )
        return solution.y[0], solution.y[1]

    def predict(
        self, position_in_pivot: FloatArray, velocity: FloatArray, duration: float
    ) -> tuple[FloatArray, FloatArray]:
        """The CIPM from a measured state (see :meth:`PendulumModel.predict`).

        Sagittal: ``phi0 = asin(x / r)``, ``phi0' = vx / (r cos(phi0))`` fix C, and the exact
        arc (elliptic functions) gives phi(t). Lateral: the Hill equation
        ``r y'' = (3 g cos(phi) - 2C) y`` with the coefficient held at its value in the middle
        of each of :data:`LATERAL_PIECES` equal intervals (exact cosh/sinh per piece).

        Args:
            position_in_pivot: (x, y) relative to the pivot [m].
            velocity: (vx, vy) [m/s].
            duration: Time ahead [s].

        Returns:
            Position (x, y) [m] and velocity (vx, vy) [m/s] after ``duration``.

        Raises:
            InfeasibleStepError: |x| >= r.
        """
        (x0, y0), (vx0, vy0), t = check_prediction(position_in_pivot, velocity, duration)
        r = self.radius
        phi0 = self._angle(float(x0), "the COM's x")
        rate0 = float(vx0) / (r * math.cos(phi0))
        c_value = self._first_integral(phi0, rate0)
        if t == 0.0:
            return np.array([x0, y0]), np.array([vx0, vy0])
        piece = t / LATERAL_PIECES
        times = np.concatenate([(np.arange(LATERAL_PIECES) + 0.5) * piece, [t]])
        phi, dphi = self._sagittal_angles(phi0, rate0, c_value, times)
        y, vy = float(y0), float(vy0)
        for k in self._lateral_coefficient(phi[:-1], c_value).tolist():
            y, vy = _hill_piece(k, piece, y, vy)
        phi_t, rate_t = float(phi[-1]), float(dphi[-1])
        return (
            np.array([r * math.sin(phi_t), y]),
            np.array([r * math.cos(phi_t) * rate_t, vy]),
        )

    def capture(self, velocity: FloatArray, orbit: OrbitStart) -> FloatArray:
        """Match the orbit's first integral C, and the lateral divergent component.

        Sagittal (the CIPM's own rule): the start angle phi with ``r phi'^2 / 2 + g cos(phi)
        = C_orbit`` for ``phi' = vx / (r cos(phi))``, on the side behind the pivot
        (phi <= 0); the exact arc from it is the orbit's. A COM too slow to reach C
        starts on the top (phi = 0: nothing placed behind it); one too fast for any angle
        up to :data:`MAX_CAPTURE_ANGLE` (and 95 % of the angle where the orbit's lateral
        coefficient vanishes) starts at that angle. Lateral: the Hill equation's
        divergent component at the chosen angle, ``y = y_orbit + (vy_orbit - vy) / mu``,
        ``mu^2 = (3 g cos(phi) - 2C) / r``.

        Args:
            velocity: (vx, vy) at the start of the support [m/s].
            orbit: The nominal start.

        Returns:
            COM position (x, y) relative to the new pivot [m].

        Raises:
            InfeasibleStepError: The orbit's lateral coefficient is not positive.
        """
        v = float_array("velocity", velocity, (2,), InfeasibleStepError)
        r = self.radius
        phi_orbit = self._angle(float(orbit.position_in_pivot[0]), "the orbit's x")
        c_orbit = self._first_integral(
            phi_orbit, float(orbit.velocity[0]) / (r * math.cos(phi_orbit))
        )
        vx = float(v[0])

        def excess(phi: float) -> float:
            return self._first_integral(phi, vx / (r * math.cos(phi))) - c_orbit

        # The deepest start angle: MAX_CAPTURE_ANGLE, and short of where the orbit's lateral
        # coefficient 3 g cos(phi) - 2C would vanish (the foot would unload sideways).
        deepest = MAX_CAPTURE_ANGLE
        if not self.parameters.linearized:
            ratio = 2.0 * c_orbit / (3.0 * self.gravity)
            if ratio < 1.0:
                deepest = min(deepest, 0.95 * math.acos(ratio))
        if not excess(0.0) > 0.0:
            phi = 0.0
        elif excess(-deepest) >= 0.0:
            phi = -deepest
        else:
            phi = float(brentq(excess, -deepest, 0.0, xtol=1e-14, rtol=1e-14))
        mu2 = float(self._lateral_coefficient(phi, c_orbit))
        if not mu2 > 0.0:
            raise InfeasibleStepError(
                f"CIPM capture: the lateral coefficient {mu2:.6g} 1/s^2 at phi = {phi:.4g} rad "
                f"(C = {c_orbit:.6g} m/s^2) is not positive; no lateral capture exists"
            )
        mu = math.sqrt(mu2)
        y = float(orbit.position_in_pivot[1]) + (float(orbit.velocity[1]) - float(v[1])) / mu
        return np.array([r * math.sin(phi), y])

    def constraint_residual(self, position_in_pivot: FloatArray) -> FloatArray:
        """(x - xp)^2 + z^2 - r^2 [m^2].

        Args:
            position_in_pivot: Shape (N, 3) [m].

        Returns:
            Shape (N,) [m^2].
        """
        p = np.asarray(position_in_pivot)
        return np.asarray(p[:, 0] ** 2 + p[:, 2] ** 2 - self.radius**2)


class _NoLateral(HillSolution):
    """Placeholder lateral solution used while the coefficient is evaluated."""

    def __init__(self) -> None:  # noqa: D107 - nothing to set up
        pass


_DUMMY_LATERAL = _NoLateral()


def validate_cipm_radius(radius: float, max_leg_length: float) -> None:
    """Raise ParameterError if the leg cannot reach the cylinder radius.

    Args:
        radius: r [m].
        max_leg_length: Reach limit [m].

    Raises:
        ParameterError: r >= max_leg_length.
    """
    if not radius < max_leg_length:
        raise ParameterError(
            f"radius {radius} m is not reachable: it must be below max_leg_length "
            f"{max_leg_length} m"
        )

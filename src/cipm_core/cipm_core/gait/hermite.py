"""Quintic Hermite interpolation: position, velocity and acceleration matched at both ends."""

from __future__ import annotations

import numpy as np

from cipm_core.types import FloatArray


def minimum_jerk(tau: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The minimum-jerk blend from 0 to 1: ``10 tau^3 - 15 tau^4 + 6 tau^5``, and its slope.

    Rate and acceleration vanish at both ends (the swing foot lifts off and lands at rest).

    Args:
        tau: Normalised time, in [0, 1], any shape.

    Returns:
        The blend and its slope ``d blend / d tau`` (divide by the duration for a rate [1/s]),
        each of the shape of ``tau``.
    """
    blend = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    slope = 30.0 * tau * tau * (1.0 - tau) ** 2
    return blend, slope


def quintic_hermite(
    start: tuple[FloatArray, FloatArray, FloatArray],
    end: tuple[FloatArray, FloatArray, FloatArray],
    duration: float,
    t: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Evaluate the quintic that joins two states with C2 continuity.

    Args:
        start: Position, velocity, acceleration at ``t = 0``, each shape (D,).
        end: Position, velocity, acceleration at ``t = duration``, each shape (D,).
        duration: Length of the interval [s], > 0.
        t: Sample times from the start of the interval, shape (N,) [s].

    Returns:
        Position, velocity and acceleration at ``t``, each shape (N, D).
    """
    p0, v0, a0 = (np.asarray(x, dtype=float) for x in start)
    p1, v1, a1 = (np.asarray(x, dtype=float) for x in end)
    h = float(duration)
    # Polynomial p0 + v0 t + a0 t^2/2 + c3 t^3 + c4 t^4 + c5 t^5 (closed-form coefficients).
    dp = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    dv = v1 - v0 - a0 * h
    da = a1 - a0
    c3 = (10.0 * dp - 4.0 * dv * h + 0.5 * da * h * h) / h**3
    c4 = (-15.0 * dp + 7.0 * dv * h - da * h * h) / h**4
    c5 = (6.0 * dp - 3.0 * dv * h + 0.5 * da * h * h) / h**5
    tt = np.asarray(t, dtype=float)[:, None]
    pos = p0 + tt * (v0 + tt * (0.5 * a0 + tt * (c3 + tt * (c4 + tt * c5))))
    vel = v0 + tt * (a0 + tt * (3.0 * c3 + tt * (4.0 * c4 + tt * 5.0 * c5)))
    acc = a0 + tt * (6.0 * c3 + tt * (12.0 * c4 + tt * 20.0 * c5))
    return pos, vel, acc

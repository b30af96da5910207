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

_COEFFICIENTS = 11  # [-] rows of _coefficients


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
    ends = [np.asarray(x, dtype=float).reshape(-1) for x in (*start, *end)]
    if any(x.shape != ends[0].shape for x in ends):
        ends = list(np.broadcast_arrays(*ends))
    h = float(duration)
    # The coefficients per component on floats: the same IEEE operations as on arrays of D.
    components = zip(*(x.tolist() for x in ends), strict=True)
    rows = [_coefficients(p0, v0, a0, p1, v1, a1, h) for p0, v0, a0, p1, v1, a1 in components]
    tt = np.asarray(t, dtype=float)
    n, d = tt.shape[0], len(rows)
    # Every coefficient and the time per sample and component, contiguous (N, D) each:
    # numpy's broadcasting of (D,) or (N, 1) against (N, D) costs two to three times more.
    table = np.array(rows, dtype=np.float64).reshape(d, _COEFFICIENTS).T
    p0, v0, half_a0, c3, c4, c5, a0, c3x3, c4x4, c3x6, c4x12 = table.reshape(
        _COEFFICIENTS, 1, d
    ).repeat(n, axis=1)
    tt = tt.repeat(d).reshape(n, d)
    # Polynomial p0 + v0 t + a0 t^2/2 + c3 t^3 + c4 t^4 + c5 t^5.
    pos = p0 + tt * (v0 + tt * (half_a0 + tt * (c3 + tt * (c4 + tt * c5))))
    vel = v0 + tt * (a0 + tt * (c3x3 + tt * (c4x4 + tt * 5.0 * c5)))
    acc = a0 + tt * (c3x6 + tt * (c4x12 + tt * 20.0 * c5))
    return pos, vel, acc


def _coefficients(
    p0: float, v0: float, a0: float, p1: float, v1: float, a1: float, h: float
) -> tuple[float, float, float, float, float, float, float, float, float, float, float]:
    """p0, v0, a0 / 2, c3, c4, c5 (closed form), a0, 3 c3, 4 c4, 6 c3, 12 c4 of one component."""
    dp = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    dv = v1 - v0 - a0 * h
    da = a1 - a0
    c3 = (10.0 * dp - 4.0 * dv * h + 0.5 * da * h * h) / h**3
    c4 = (-15.0 * dp + 7.0 * dv * h - da * h * h) / h**4
    c5 = (6.0 * dp - 3.0 * dv * h + 0.5 * da * h * h) / h**5
    return p0, v0, 0.5 * a0, c3, c4, c5, a0, 3.0 * c3, 4.0 * c4, 6.0 * c3, 12.0 * c4

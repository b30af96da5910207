"""Spectral (Chebyshev collocation) solution of the linear equation y'' = q(t) y.

Used for the lateral CIPM equation r y'' = (3 g cos(phi) - 2C) y, a Hill equation whose
coefficient is known in closed form: with 25-33 nodes the solution is exact to rounding
(the coefficient is analytic on the interval), at the cost of one small dense solve.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np

from cipm_core.types import FloatArray

DEFAULT_NODES = 20


@lru_cache(maxsize=8)
def _chebyshev(n: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Lobatto nodes x_j = cos(pi j / n), first/second differentiation matrices, weights."""
    j = np.arange(n + 1)
    x: FloatArray = np.asarray(np.cos(np.pi * j / n), dtype=np.float64)
    c = np.where((j == 0) | (j == n), 2.0, 1.0) * (-1.0) ** j
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    d -= np.diag(d.sum(axis=1))
    weights: FloatArray = np.asarray(
        (-1.0) ** j * np.where((j == 0) | (j == n), 0.5, 1.0), dtype=np.float64
    )
    for arr in (x, d, weights):
        arr.setflags(write=False)
    d2 = d @ d
    d2.setflags(write=False)
    return x, d, d2, weights


@lru_cache(maxsize=8)
def _node_index(n: int) -> dict[float, int]:
    """Index of each node of :func:`_chebyshev` by its value (the nodes are distinct)."""
    return {float(value): j for j, value in enumerate(_chebyshev(n)[0])}


class HillSolution:
    """Solution of y'' = q(t) y on [0, duration] with y(0) = y0, y(duration) = y1.

    Args:
        coefficient: q(t) [1/s^2], vectorised over a time array.
        duration: Interval length [s], > 0.
        y0: Value at t = 0.
        y1: Value at t = duration.
        nodes: Chebyshev polynomial degree.
    """

    def __init__(
        self,
        coefficient: Callable[[FloatArray], FloatArray],
        duration: float,
        y0: float,
        y1: float,
        nodes: int = DEFAULT_NODES,
    ) -> None:
        x, d, d2, weights = _chebyshev(nodes)
        self.duration = float(duration)
        self._x = x
        self._weights = weights
        scale = -2.0 / self.duration  # dx/dt for t = duration (1 - x) / 2
        self.node_times: FloatArray = np.asarray(self.duration * (1.0 - x) / 2.0, dtype=float)
        q = coefficient(self.node_times)
        system = d2 * scale**2 - np.diag(q)
        rhs = np.zeros(nodes + 1)
        system[0, :] = 0.0
        system[0, 0] = 1.0  # x = 1 is t = 0
        system[-1, :] = 0.0
        system[-1, -1] = 1.0
        rhs[0] = y0
        rhs[-1] = y1
        self.values: FloatArray = np.asarray(np.linalg.solve(system, rhs), dtype=np.float64)
        self.derivatives: FloatArray = np.asarray(scale * (d @ self.values), dtype=float)

    def scaled(self, factor: float) -> HillSolution:
        """The same solution multiplied by ``factor`` (the equation is linear).

        Args:
            factor: Multiplier.

        Returns:
            A new solution object.
        """
        new = object.__new__(HillSolution)
        new.duration = self.duration
        new._x = self._x
        new._weights = self._weights
        new.node_times = self.node_times
        new.values = self.values * factor
        new.derivatives = self.derivatives * factor
        return new

    def evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Value and derivative at times ``t`` by barycentric interpolation.

        Args:
            t: Times in [0, duration], shape (N,) [s].

        Returns:
            y(t) and y'(t), each shape (N,).
        """
        xs = 1.0 - 2.0 * np.asarray(t, dtype=float) / self.duration
        diff = xs[:, None] - self._x[None, :]
        hits = np.flatnonzero(diff == 0.0)  # flat indices of (time, node) pairs that coincide
        if hits.size:
            diff.flat[hits] = 1.0
        kernel = self._weights / diff
        if hits.size:  # those times take the node's value: a one-hot kernel row
            kernel[hits // diff.shape[1]] = 0.0
            kernel.flat[hits] = 1.0
        denom = kernel.sum(axis=1)
        y = (kernel @ self.values) / denom
        dy = (kernel @ self.derivatives) / denom
        return y, dy

    def evaluate_one(self, t: float) -> tuple[float, float]:
        """:meth:`evaluate` at one time, bit for bit.

        At a node (t = 0 and t = duration are nodes) the barycentric kernel is one-hot, so
        the interpolant is the node's value itself; elsewhere, or where a zero's sign or a
        non-finite value could differ from the kernel's sum, :meth:`evaluate` does it.

        Args:
            t: Time in [0, duration] [s].

        Returns:
            y(t) and y'(t).
        """
        j = _node_index(self._x.shape[0] - 1).get(1.0 - 2.0 * t / self.duration)
        if j is not None and self._finite():
            y, dy = float(self.values[j]), float(self.derivatives[j])
            if y != 0.0 and dy != 0.0:
                return y, dy
        ys, dys = self.evaluate(np.array([t]))
        return float(ys[0]), float(dys[0])

    def _finite(self) -> bool:
        finite = self.__dict__.get("_all_finite")
        if finite is None:
            finite = self._all_finite = bool(
                np.isfinite(self.values).all() and np.isfinite(self.derivatives).all()
            )
        return finite

    @property
    def end_derivative(self) -> float:
        """y'(duration)."""
        return float(self.derivatives[-1])

    @property
    def start_derivative(self) -> float:
        """y'(0)."""
        return float(self.derivatives[0])

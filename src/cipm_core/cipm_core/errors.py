"""The project's exception hierarchy, rooted in :class:`CipmError`.

Every error raised on purpose by cipm derives from :class:`CipmError`, so a user can catch
them all at once; each message says what was wrong and what is allowed.
"""

from __future__ import annotations


class CipmError(Exception):
    """Root of every error that cipm raises on purpose."""


class ParameterError(CipmError, ValueError):
    """A parameter is out of its allowed range, not finite, or inconsistent with another."""


class InfeasibleStepError(CipmError):
    """A pendulum model cannot realise the requested step (boundary-value problem unsolvable)."""


class UnreachableError(CipmError):
    """A kinematic target lies outside a leg's workspace."""


class JointLimitError(CipmError):
    """A joint angle, velocity or effort leaves its limit."""


class MessageError(CipmError):
    """A ROS message is malformed (NaN, wrong joint names or count, stamp in the past)."""


class SimulationError(CipmError):
    """The simulator backend failed or was used out of order."""

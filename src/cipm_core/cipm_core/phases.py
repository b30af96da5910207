"""Support phases and contact states: the integer codes every part of cipm shares (no deps).

A leaf module (numpy-free, imports nothing of cipm), so that both the gait package and the
robot package can use the codes without importing each other.
"""

from __future__ import annotations

import enum

__all__ = ["FOOT_AT_REST", "ContactState", "SupportPhase"]


class SupportPhase(enum.IntEnum):
    """Which feet carry the robot. Values are stable: they go on the wire as integers."""

    DOUBLE = 0
    LEFT = 1  # single support on the left foot, right foot swinging
    RIGHT = 2  # single support on the right foot, left foot swinging


class ContactState(enum.IntEnum):
    """How a foot touches the ground. Values are stable: they go on the wire as integers.

    FLAT: the whole sole is on the ground; the foot supports over its sole rectangle.
    TOE: the foot is on its toe edge, heel raised (toe-off); it supports along that edge.
    HEEL: the foot is on its heel edge, toe raised (heel-strike); it supports along that edge.
    SWING: the foot is off the ground; it supports nothing.
    """

    FLAT = 0
    TOE = 1
    HEEL = 2
    SWING = 3


FOOT_AT_REST = 1e-9  # [m], [m/s] a reference foot lower and slower than this supports

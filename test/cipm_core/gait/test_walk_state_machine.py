"""Random command sequences cannot break the online walk (hypothesis state machines).

``CIPM_WALK_MACHINE_EXAMPLES`` scales the number of examples (default: the suite's).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, Phase, settings
from walk_machine import OnlineWalkMachine

from cipm_core.robot import RobotKinematics, load_robot_description
from cipm_core.wholebody.feasibility import RobotFeasibility

_SCALE = float(os.environ.get("CIPM_WALK_MACHINE_EXAMPLES", "1"))


def _settings(examples: int, steps: int) -> settings:
    return settings(
        max_examples=max(1, int(examples * _SCALE)), stateful_step_count=steps,
        deadline=None, derandomize=False,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
        phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink),
    )


class PointMassWalk(OnlineWalkMachine):
    """LIPM and CIPM, both gaits and both modes, dt 10 ms, the point-mass reach check only."""

    models = ("lipm", "cipm")


class PointMassWalkWithIpm(OnlineWalkMachine):
    """Every model, IPM among them (its values on a grid: its steps are solved by shooting)."""


class PointMassWalkAtThePhysicsStep(OnlineWalkMachine):
    """LIPM and CIPM at the simulator's 2 ms sample period."""

    dt = 0.002
    models = ("lipm", "cipm")


class RobotCheckedWalk(OnlineWalkMachine):
    """With the robot check on: every chunk passes the whole-body IK within every limit."""

    dt = 0.002
    feasibility = RobotFeasibility(RobotKinematics(load_robot_description()))


TestPointMassWalk = PointMassWalk.TestCase
TestPointMassWalk.settings = _settings(400, 25)
TestPointMassWalkWithIpm = PointMassWalkWithIpm.TestCase
TestPointMassWalkWithIpm.settings = _settings(50, 20)
TestPointMassWalkAtThePhysicsStep = PointMassWalkAtThePhysicsStep.TestCase
TestPointMassWalkAtThePhysicsStep.settings = _settings(50, 20)
TestRobotCheckedWalk = RobotCheckedWalk.TestCase
TestRobotCheckedWalk.settings = _settings(10, 12)

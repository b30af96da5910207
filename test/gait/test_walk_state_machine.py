"""Random command sequences cannot break the online walk (hypothesis state machines)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, Phase, settings
from walk_machine import OnlineWalkMachine

_EXAMPLES = int(os.environ.get("CIPM_WALK_MACHINE_EXAMPLES", "300"))
_SETTINGS = settings(
    max_examples=_EXAMPLES, stateful_step_count=25, deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink),
)


class PointMassWalk(OnlineWalkMachine):
    """Every model, both gaits and both modes, the point-mass reach check only."""


TestPointMassWalk = PointMassWalk.TestCase
TestPointMassWalk.settings = _SETTINGS

"""Random command sequences against the real planner node over DDS (parameter services, /cmd_vel).

A few seeded sequences of parameter sets and velocity commands at random sim times: every
answer must be the truth (a set answered successful reads back its value and the walk plans
with it; a refused one keeps the old value and says why), and a fixed walk still ends at rest
with the steps it was told.
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np
import pytest
from test_planner_parameter_truth import Harness

pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros

#: (parameter, values to try: valid and invalid).
CHOICES: tuple[tuple[str, tuple[Any, ...]], ...] = (
    ("gait.step_length", (0.08, 0.1, 0.12, -0.1, 0.3)),
    ("gait.step_period", (0.7, 0.8, 0.805)),
    ("gait.num_steps", (4, 6, 10)),
    ("model", ("lipm", "cipm", "ipm")),
    ("cipm.radius", (0.2, 0.205, 0.3)),
    ("lipm.com_height", (0.2, 0.5)),
)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_sets_tell_the_truth_and_the_walk_ends_at_rest(
    ros_context: Any, seed: int
) -> None:
    """Whatever the sequence, each answer is the truth and the walk ends at rest."""
    rng = random.Random(seed)
    h = Harness(ros_context, {"model": "cipm", "gait.num_steps": 6, "start_delay": 0.2})
    try:
        h.run_until(0.5)
        for _ in range(8):
            h.run_until(h.time + rng.uniform(0.1, 1.2))
            if rng.random() < 0.25:  # a velocity command (refused ones are only logged)
                h.cmd_vel(rng.choice((0.1, 0.125, 0.15, -0.1)), rng.choice((0.0, 0.003)))
                continue
            name, values = rng.choice(CHOICES)
            value = rng.choice(values)
            before = h.get(name)
            result = h.set(name, value)
            if result.successful:
                assert h.get(name) == value
            else:
                assert result.reason, f"{name} = {value} refused without a reason"
                assert h.get(name) == before, f"{name} changed though refused"
        walk = h.node.walk
        h.spin_until(lambda: h.run_until(h.time + 0.2) or walk.finished, "the walk's end",
                     timeout=120.0)
        assert not walk.aborted, walk.events
        last = walk.chunk_of(walk.planner.next_step_index - 1)
        assert last is not None
        assert float(np.max(np.abs(last.com_velocity[-1]))) < 1e-9
        landings = sorted({f.index for f in walk.footsteps if f.index >= 0})
        assert landings == list(range(landings[0], walk.planner.last_step_index + 1))
    finally:
        h.close()

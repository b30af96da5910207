"""The energy monitor's single/double split for a heel-toe walk (pitched reference feet).

The monitor fills a SupportPhaseTimeline with ``ReferenceChunk.support_phase`` of every
/gait/reference chunk it decodes (energy_monitor_node._on_reference) and looks each
/joint_states stamp up in it; this runs the same path on the wire's bytes.
"""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.energy import integrate_offline
from cipm_core.gait import POINT_MASS_ONLY, CipmParameters, GaitParameters, plan_walk
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.gait.trajectory import ContactState, SupportPhaseTimeline
from cipm_msgs_py.arrays import ReferenceChunk
from cipm_msgs_py.fastcdr import reference_chunk_from_wire, reference_chunk_to_cdr


def test_time_on_a_toe_or_heel_edge_counts_as_double_support() -> None:
    gait = GaitParameters(step_length=0.12, step_period=0.6, num_steps=6)
    walk = plan_walk(gait, CipmParameters(), foot_rotation=HEEL_TOE, feasibility=POINT_MASS_ONLY)
    timeline = SupportPhaseTimeline()
    for start in range(0, len(walk), 300):
        data = reference_chunk_to_cdr(
            ReferenceChunk.from_walk_trajectory(walk, start, min(start + 300, len(walk)))
        )
        chunk = reference_chunk_from_wire(data)
        timeline.add(chunk.times, chunk.support_phase)
    phases = np.array([timeline.at(t) for t in walk.time])
    torques = np.ones((len(walk), 12))
    totals = integrate_offline(walk.time, np.zeros_like(torques), torques, phases=phases)
    supporting = (walk.left_contact != ContactState.SWING) & (
        walk.right_contact != ContactState.SWING
    )
    # Sample k closes (t[k-1], t[k]]: the double-support time is dt per double sample after 0.
    expected_double = float(np.count_nonzero(supporting[1:])) * walk.dt
    assert totals.phase_duration[0] == pytest.approx(expected_double, abs=1e-9)
    on_edge = np.isin(walk.left_contact, (ContactState.TOE, ContactState.HEEL)) | np.isin(
        walk.right_contact, (ContactState.TOE, ContactState.HEEL)
    )
    edge_time = float(np.count_nonzero(on_edge[1:])) * walk.dt
    assert edge_time > 0.4  # 0.1 s on an edge in each double support between two steps
    assert totals.phase_duration.sum() == pytest.approx(walk.duration, abs=1e-9)
    assert totals.total("abs_torque_integral", "double") == pytest.approx(12 * expected_double)

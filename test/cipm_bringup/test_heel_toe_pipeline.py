"""The four nodes walk the heel-toe gait: every model at both paper speeds, 20 steps.

The heel-toe gait through the four-node pipeline: ``walk_specs(..., feet="heeltoe")`` (the
planner's ``planner_heeltoe.yaml``, the simulator's ``sim_bridge_heeltoe.yaml``), lockstep,
from standing to standing. A probe records /odom and /gait/reference; the walk must complete
(the runner's rule), stay within the offline fall criteria (pelvis tilt under 15 degrees,
height over 70 %, distance within 15 % of the plan's), rotate its feet (the reference carries
toe and heel contacts), and the energy monitor must split its time by those contacts.
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from ros_harness import CONFIG_DIR, Probe
from trajectory_msgs.msg import MultiDOFJointTrajectory

from cipm_core.gait import POINT_MASS_ONLY, GaitParameters, model_parameters, plan_walk
from cipm_core.gait.foot_motion import HEEL_TOE
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_msgs_py import convert, names
from cipm_msgs_py.qos import qos_for
from cipm_tools.runner import run_walk, walk_specs

pytestmark = pytest.mark.slow

SPEEDS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}
CASES = [(model, speed) for speed in SPEEDS for model in ("lipm", "cipm", "ipm")]
STEPS = 20


@pytest.mark.parametrize(("model", "speed"), CASES)
def test_the_four_nodes_walk_twenty_heel_toe_steps(
    model: str, speed: str, ros_env: dict[str, str], tmp_path: Path
) -> None:
    probe = Probe()
    odom = probe.collect(Odometry, names.ODOM_TOPIC, qos_for(names.ODOM_TOPIC))
    references = probe.collect(
        MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, qos_for(names.GAIT_REFERENCE_TOPIC)
    )
    summary = tmp_path / "energy.json"
    extra = {names.SIM_BRIDGE_NODE: {"startup_wait": 3.0, "min_state_subscribers": 1}}
    specs = walk_specs(
        model, speed, CONFIG_DIR, steps=STEPS, summary_path=summary,
        extra_parameters=extra, feet="heeltoe",
    )
    [bridge] = [spec for spec in specs if spec.name == names.SIM_BRIDGE_NODE]
    assert [f.name for f in bridge.params_files][-1] == "sim_bridge_heeltoe.yaml"
    done = threading.Event()
    # The probe spins beside the run: /odom keeps only its last samples for a late reader.
    def spin() -> None:
        while not done.is_set():
            probe.executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        result = run_walk(specs, ros_env, tmp_path / "logs", idle=3.0, timeout=300.0)
    finally:
        done.set()
        spinner.join()
        probe.close()
    assert result.ok, (result.reason, result.incomplete, result.exit_codes)

    # The reference the planner sent: heel-toe, toe and heel contacts, a whole walk.
    chunks = [convert.reference_chunk_from_msg(m) for m in references]
    contacts = np.concatenate([np.stack([c.left_contact, c.right_contact], 1) for c in chunks])
    assert {int(ContactState.TOE), int(ContactState.HEEL)} <= set(np.unique(contacts).tolist())
    assert chunks[-1].ends_at_rest

    # The walk: upright, tall, as far as planned (offline criteria).
    step_length, step_period = SPEEDS[speed]
    gait = GaitParameters(step_length=step_length, step_period=step_period, num_steps=STEPS)
    plan = plan_walk(gait, model_parameters(model), foot_rotation=HEEL_TOE,
                     feasibility=POINT_MASS_ONLY)
    planned = float(plan.com_position[-1, 0] - plan.com_position[0, 0])
    position = np.array([[m.pose.pose.position.x, m.pose.pose.position.z] for m in odom])
    quaternion = np.array(
        [[m.pose.pose.orientation.x, m.pose.pose.orientation.y] for m in odom]
    )
    tilt = 2.0 * np.arcsin(np.clip(np.hypot(quaternion[:, 0], quaternion[:, 1]), 0.0, 1.0))
    assert np.max(tilt) < math.radians(15.0)
    assert np.min(position[:, 1]) > 0.7 * position[0, 1]
    walked = float(position[-1, 0] - position[0, 0])
    assert abs(walked - planned) < 0.15 * planned, (walked, planned)

    # The energy monitor's split: the time with a foot on its edge counts as double support.
    energy = json.loads(summary.read_text())
    assert energy["gaps"] == 0 and energy["phase_duration_s"]["unknown"] == 0.0
    double = float(np.count_nonzero(plan.support_phase == SupportPhase.DOUBLE)) * plan.dt
    assert energy["phase_duration_s"]["double"] == pytest.approx(double, abs=0.05 * double)

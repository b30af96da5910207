"""The sim bridge's stepping policy without DDS: start-up clock, start, lockstep, pacing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cipm_core.errors import ParameterError, SimulationError
from cipm_core.gait.trajectory import ContactState, SupportPhase
from cipm_core.robot.support import support_phase_of_contacts
from cipm_msgs_py.arrays import JointTrajectoryArrays
from cipm_sim_bridge.backend import JointCommand
from cipm_sim_bridge.mock_backend import MockBackend
from cipm_sim_bridge.stepping import (
    BridgeSettings,
    CommandBuffer,
    StartupClock,
    StepBlock,
    SteppingPolicy,
)

DT = 0.002  # [s]
N = 12
FLAT, TOE, HEEL, SWING = (int(c) for c in ContactState)


def chunk(start_time: float, points: int, value: float = 0.0) -> JointTrajectoryArrays:
    """``points`` commands every DT from ``start_time``, all joints at ``value`` [rad]."""
    return JointTrajectoryArrays(
        start_time, np.arange(points) * DT, np.full((points, N), value), np.zeros((points, N))
    )


def phases(policy: SteppingPolicy, start_time: float, points: int) -> None:
    times = start_time + np.arange(points) * DT
    policy.add_phases(times, np.full(points, int(SupportPhase.DOUBLE), dtype=np.int8))


def started(settings: BridgeSettings | None = None, start: float = 1.0) -> SteppingPolicy:
    policy = SteppingPolicy(settings or BridgeSettings(startup_wait=0.0), DT, N)
    assert policy.startup_clock(0.0, 0) is StartupClock.JUMP
    assert not policy.start(start, wall_time=100.0)
    return policy


def block(policy: SteppingPolicy, steps: int, **kw: object) -> StepBlock:
    args = {"wall_time": 0.0, "stabilizer_enabled": True, "monitor_present": False, **kw}
    return policy.block(steps, **args)  # type: ignore[arg-type]


# ------------------------------------------------------------------ start-up clock


def test_startup_clock_jumps_once_after_the_wait_and_the_subscribers() -> None:
    """0 until startup_wait and min_state_subscribers, then one jump to startup_time."""
    settings = BridgeSettings(startup_wait=2.0, min_state_subscribers=1, startup_time=0.1003)
    policy = SteppingPolicy(settings, DT, N)
    assert policy.sim_time(0) == 0.0
    assert policy.startup_clock(1.9, 5) is StartupClock.WAIT
    assert policy.startup_clock(2.1, 0) is StartupClock.WAIT_FOR_SUBSCRIBERS
    assert policy.sim_time(0) == 0.0
    assert policy.startup_clock(2.2, 1) is StartupClock.JUMP
    assert policy.clock_before_start == pytest.approx(0.102)  # up to the physics grid
    assert policy.startup_clock(3.0, 1) is StartupClock.WAIT  # only once
    assert policy.sim_time(0) == pytest.approx(0.102)


def test_startup_clock_gives_up_waiting_for_subscribers_after_the_timeout() -> None:
    policy = SteppingPolicy(
        BridgeSettings(startup_wait=0.0, min_state_subscribers=2, startup_timeout=5.0), DT, N
    )
    assert policy.startup_clock(4.9, 1) is StartupClock.WAIT_FOR_SUBSCRIBERS
    assert policy.startup_clock(5.0, 1) is StartupClock.JUMP_WITHOUT_SUBSCRIBERS
    assert policy.clock_before_start == pytest.approx(0.1)


def test_start_rounds_up_to_the_grid_and_a_late_command_starts_at_the_clock() -> None:
    """The robot's time is the first command's (on the grid), never before the clock."""
    policy = started(start=0.6001)
    assert policy.time_offset == pytest.approx(0.602)
    assert policy.sim_time(10) == pytest.approx(0.602 + 10 * DT)
    late = SteppingPolicy(BridgeSettings(startup_wait=0.0), DT, N)
    late.startup_clock(0.0, 0)
    assert late.start(0.05, wall_time=0.0)  # before the 0.1 s clock: late
    assert late.time_offset == pytest.approx(0.1)
    with pytest.raises(SimulationError, match="once"):
        late.start(1.0, wall_time=0.0)


# ------------------------------------------------------------------ lockstep


def test_a_missing_chunk_is_a_hole_the_lockstep_waits_at() -> None:
    """Chunks 1 and 3 without 2: no step across the hole (no interpolation over a step)."""
    policy = started(BridgeSettings(startup_wait=0.0))
    policy.add_commands(chunk(1.0, 100))  # 1.000 .. 1.198 s
    policy.add_commands(chunk(1.4, 100))  # 1.400 .. 1.598 s; 1.2 .. 1.398 s never came
    phases(policy, 1.0, 300)
    assert block(policy, 98) is StepBlock.READY  # ends at 1.198 s
    assert block(policy, 99) is StepBlock.COMMANDS  # ends at 1.200 s, inside the hole
    assert policy.commands.hole_around(1.2) == pytest.approx((1.198, 1.4))
    # The missing chunk arrives late: stepping resumes (a chunk replaces the points from its
    # first one on, so the buffer now ends with it).
    policy.add_commands(chunk(1.2, 100))
    assert policy.commands.hole_around(1.2) is None
    assert block(policy, 99) is StepBlock.READY
    assert block(policy, 198) is StepBlock.READY
    assert block(policy, 199) is StepBlock.COMMANDS


def test_lockstep_steps_only_while_the_commands_and_the_phase_cover_the_step() -> None:
    policy = started()
    assert (
        SteppingPolicy(BridgeSettings(), DT, N).block(
            0, 0.0, stabilizer_enabled=True, monitor_present=False
        )
        is StepBlock.NO_ROBOT
    )
    assert block(policy, 0) is StepBlock.COMMANDS
    policy.add_commands(chunk(1.0, 11))  # 1.000 .. 1.020 s: steps 0 .. 9
    assert block(policy, 0) is StepBlock.SUPPORT_PHASE
    assert block(policy, 0, stabilizer_enabled=False) is StepBlock.READY
    phases(policy, 1.0, 11)
    assert block(policy, 9) is StepBlock.READY
    assert block(policy, 10) is StepBlock.COMMANDS
    command = policy.command(9)
    assert command.end_time == pytest.approx(1.02) and not command.held
    assert command.support_phase == int(SupportPhase.DOUBLE)


def test_lockstep_is_paced_by_the_monitor_report() -> None:
    """With a monitor present, the step's end stays within monitor_max_lag of its report."""
    policy = started(BridgeSettings(startup_wait=0.0, monitor_max_lag=0.1))
    policy.add_commands(chunk(1.0, 1001))
    phases(policy, 1.0, 1001)
    assert block(policy, 49, monitor_present=True) is StepBlock.READY  # ends at 1.1 s
    assert block(policy, 50, monitor_present=True) is StepBlock.MONITOR
    assert block(policy, 50, monitor_present=False) is StepBlock.READY  # no monitor, no pace
    assert not policy.monitor_reported(1.3, 1.1)
    assert block(policy, 199, monitor_present=True) is StepBlock.READY
    assert block(policy, 200, monitor_present=True) is StepBlock.MONITOR
    unpaced = started(BridgeSettings(startup_wait=0.0, monitor_max_lag=0.0))
    unpaced.add_commands(chunk(1.0, 1001))
    phases(unpaced, 1.0, 1001)
    assert block(unpaced, 900, monitor_present=True) is StepBlock.READY


def test_a_restarted_monitor_does_not_freeze_the_run() -> None:
    """A report back in time (a new monitor, stamped 0) paces from the current time."""
    policy = started(BridgeSettings(startup_wait=0.0, monitor_max_lag=0.1))
    policy.add_commands(chunk(1.0, 1001))
    phases(policy, 1.0, 1001)
    assert not policy.monitor_reported(1.3, 1.35)
    assert block(policy, 200, monitor_present=True) is StepBlock.MONITOR  # ends at 1.402 s
    assert policy.monitor_reported(0.0, 1.4)  # the restarted monitor has no samples yet
    assert policy.monitor_time == 1.4
    assert block(policy, 200, monitor_present=True) is StepBlock.READY
    assert block(policy, 250, monitor_present=True) is StepBlock.MONITOR  # 1.502 > 1.4 + 0.1
    assert not policy.monitor_reported(0.0, 1.5)  # it announces itself again: no change
    assert policy.monitor_time == 1.4
    assert not policy.monitor_reported(1.35, 1.5)  # its first samples: still from 1.4
    assert policy.monitor_time == 1.4
    assert not policy.monitor_reported(1.45, 1.5)  # it has caught up: its own stamps pace
    assert policy.monitor_time == 1.45


def test_real_time_follows_the_wall_clock_and_holds_the_last_command() -> None:
    settings = BridgeSettings(startup_wait=0.0, lockstep=False, real_time_factor=2.0)
    policy = started(settings, start=0.2)
    policy.add_commands(chunk(0.2, 3))  # to 0.204 s
    # The step from t to t + DT is due once (wall - wall_start) * 2 reaches t + DT (the
    # sim time itself, which starts at the 0.2 s offset, not the time since the start).
    assert block(policy, 0, wall_time=100.1) is StepBlock.WALL_CLOCK
    assert block(policy, 0, wall_time=100.101) is StepBlock.READY
    assert block(policy, 9, wall_time=100.109) is StepBlock.WALL_CLOCK
    assert block(policy, 9, wall_time=100.111) is StepBlock.READY
    assert not policy.command(1).held
    command = policy.command(5)
    assert command.held and policy.held_steps == 1
    assert command.positions == pytest.approx(np.zeros(N))


def test_discard_keeps_what_the_next_steps_interpolate() -> None:
    policy = started()
    policy.add_commands(chunk(1.0, 101))
    phases(policy, 1.0, 101)
    before = policy.command(50).positions.copy()
    policy.discard_done(50)
    assert len(policy.commands) < 101
    assert np.array_equal(policy.command(50).positions, before)


def test_policy_refuses_a_bad_time_step() -> None:
    with pytest.raises(ParameterError, match="dt"):
        SteppingPolicy(BridgeSettings(), math.nan, N)
    with pytest.raises(SimulationError, match="no robot"):
        SteppingPolicy(BridgeSettings(), DT, N).command(0)


# ------------------------------------------------------------------ command buffer


def test_command_buffer_refuses_another_joint_count() -> None:
    buffer = CommandBuffer(N - 1)
    with pytest.raises(SimulationError, match="11 joints"):
        buffer.add(chunk(0.0, 2))


# ------------------------------------------------------------------ policy + mock backend


def test_policy_drives_the_mock_backend_to_the_end_of_the_commands() -> None:
    """A lockstep loop of policy and backend takes exactly the commanded steps, exactly."""
    runs = []
    for _ in range(2):
        backend = MockBackend(DT)
        policy = started()
        policy.add_commands(chunk(1.0, 51, value=0.1))
        phases(policy, 1.0, 51)
        observation = backend.reset(np.zeros(N))
        torques = []
        while block(policy, observation.step_count) is StepBlock.READY:
            command = policy.command(observation.step_count)
            observation = backend.step(JointCommand(command.positions, command.velocities))
            torques.append(observation.joint_torques)
        assert observation.step_count == 50 and len(backend.commands) == 50
        assert policy.sim_time(observation.step_count) == pytest.approx(1.1)
        runs.append(np.array(torques))
    assert np.array_equal(runs[0], runs[1])
    assert runs[0][0] == pytest.approx(np.full(N, 1.0))  # stiffness 10 x error 0.1


def test_mock_backend_refuses_use_out_of_order() -> None:
    backend = MockBackend(DT)
    with pytest.raises(SimulationError, match="before reset"):
        backend.step(JointCommand(np.zeros(N)))
    backend.reset(np.zeros(N))
    with pytest.raises(SimulationError, match="12 finite"):
        backend.step(JointCommand(np.full(N, math.nan)))
    backend.close()
    with pytest.raises(SimulationError, match="closed"):
        backend.reset(np.zeros(N))
    with pytest.raises(ParameterError, match="position_gain"):
        MockBackend(DT, position_gain=0.0)


# ------------------------------------------------------------------ the feet for the stabiliser


def test_each_step_carries_both_feet_contact_states_and_pitches() -> None:
    """The step's command has the contact states and pitches of the same reference sample."""
    policy = started()
    policy.add_commands(chunk(1.0, 11))
    times = 1.0 + np.arange(11) * DT
    contacts = np.array([(FLAT, TOE)] * 5 + [(FLAT, SWING)] * 6, dtype=np.int8)
    pitch = np.column_stack([np.zeros(11), np.linspace(0.0, 0.2, 11)])
    policy.add_phases(
        times, support_phase_of_contacts(contacts[:, 0], contacts[:, 1]), contacts, pitch
    )
    toe = policy.command(2)  # ends at 1.006 s, sample 3
    assert toe.support_phase == int(SupportPhase.DOUBLE)
    assert toe.contacts == (FLAT, TOE) and toe.foot_pitch == (0.0, pytest.approx(0.06))
    swing = policy.command(7)  # sample 8
    assert swing.support_phase == int(SupportPhase.LEFT)
    assert swing.contacts == (FLAT, SWING) and swing.foot_pitch[1] == pytest.approx(0.16)
    # A later chunk replaces the feet from its first sample on, as it does the phase.
    policy.add_phases(times[6:], np.zeros(5, dtype=np.int8), np.full((5, 2), HEEL), pitch[6:])
    assert policy.command(7).contacts == (HEEL, HEEL)
    policy.discard_done(7)
    assert policy.command(7).contacts == (HEEL, HEEL)
    with pytest.raises(ParameterError, match="foot references"):
        policy.add_phases(times, np.zeros(11, dtype=np.int8), contacts[:3], pitch)


def test_phases_without_feet_are_the_flat_foot_gait() -> None:
    """Phases alone (a flat-foot reference): FLAT stance feet, the swing foot SWING, no pitch."""
    policy = started()
    policy.add_commands(chunk(1.0, 4))
    policy.add_phases(
        1.0 + np.arange(4) * DT, np.array([0, 1, 2, 0], dtype=np.int8)
    )
    assert [policy.command(k).contacts for k in range(3)] == [
        (FLAT, SWING), (SWING, FLAT), (FLAT, FLAT)
    ]
    assert policy.command(0).foot_pitch == (0.0, 0.0)
    fresh = SteppingPolicy(BridgeSettings(), DT, N)
    assert fresh.feet.at(0.5) == ((FLAT, FLAT), (0.0, 0.0))  # standing before any reference

"""A hypothesis state machine that drives an OnlineWalk with random commands at random times.

After every command and every planning step it checks what must always hold: the chunks
join on the dt grid, COM and feet are continuous, no foot lands on the other foot or where it
already stands, a fixed walk has the steps it was told, a stopped walk ends at rest, an
accepted command is applied at the step it named, and a refusal changes nothing. Test modules
subclass :class:`OnlineWalkMachine` with their settings (robot check, examples).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from cipm_core.errors import CipmError
from cipm_core.gait import GaitParameters
from cipm_core.gait.foot_motion import HEEL_TOE, FootRotationParameters
from cipm_core.gait.online import OnlineWalk
from cipm_core.gait.registry import model_parameters
from cipm_core.gait.trajectory import SupportPhase, WalkTrajectory
from cipm_core.gait.walk_state import (
    RULES,
    Adjustment,
    Change,
    Command,
    CommandKind,
    Decision,
    Effect,
    Rejection,
    Stop,
    Velocity,
)

FLAT = FootRotationParameters()
PRESETS = {"slow": (0.10, 0.8), "fast": (0.12, 0.6)}
#: The models with the heights the robot walks at both speeds (the defaults).
MODELS = ("lipm", "cipm", "ipm")

step_lengths = st.one_of(
    st.sampled_from([0.05, 0.08, 0.10, 0.12, -0.06]),  # valid forward and a reversal
    st.floats(-0.3, 0.3, allow_nan=False),  # anything, reach and sign included
    st.just(0.0),  # refused: stepping in place
)
step_periods = st.sampled_from([0.6, 0.7, 0.8, 0.805])  # 0.805 s is off the 2 ms grid
num_steps = st.integers(0, 16)  # < 2 is refused
sizes = st.one_of(st.sampled_from([0.195, 0.2, 0.205, 0.2075]), st.floats(0.05, 0.5))
speeds = st.one_of(st.sampled_from([0.0, 0.05, 0.1, 0.125, 0.15, -0.08]),
                   st.floats(-0.4, 0.4, allow_nan=False))
lateral_speeds = st.one_of(st.just(0.0), st.floats(-0.05, 0.05, allow_nan=False))


def _snapshot(walk: OnlineWalk) -> tuple[Any, ...]:
    """What a refused command must leave as it was."""
    p = walk.planner
    return (
        id(p), p.next_step_index, p.last_step_index, p.gait, p.model.name, p.model.size,
        p.foot_rotation, p.finished, p.standing, p.start_pending, p.stop_requested,
        p.feasibility, walk.aborted, len(walk.events), walk.steps_ahead,
        walk._target, walk._last_command,  # noqa: SLF001 (the ramp's state)
    )


class OnlineWalkMachine(RuleBasedStateMachine):
    """Random command sequences against one online walk (module docstring)."""

    feasibility: Any = None  # the robot check every chunk must pass (None: point mass only)
    dt = 0.01  # [s] sample period: the rules do not depend on it, the cost does
    models: tuple[str, ...] = MODELS
    #: IPM's steps are solved by shooting (tens of ms each): with IPM in the walk, step
    #: lengths snap to 1 cm and sizes to 2.5 mm, so that its solutions are reused.
    ipm_grid = True

    def _model(self, drawn: str) -> str:
        return self.models[MODELS.index(drawn) % len(self.models)]

    def _snapped(self, value: float, grid: float, model: str | None = None) -> float:
        walk = self.walk
        ipm = model == "ipm" or (walk is not None and walk.planner.model.name == "ipm")
        if not (self.ipm_grid and ipm) or value == 0.0:
            return value
        return round(value / grid) * grid or grid

    def __init__(self) -> None:
        super().__init__()
        self.walk: OnlineWalk | None = None
        self.now = 0.0
        self.chunks: list[WalkTrajectory] = []  # the walk as it stands, in time order
        self.expected: dict[int, tuple[str, object]] = {}  # step -> what it must use
        self.decisions: list[Decision] = []

    # ----------------------------------------------------------------- set-up
    @initialize(
        model=st.sampled_from(MODELS), preset=st.sampled_from(sorted(PRESETS)),
        heel_toe=st.booleans(), continuous=st.booleans(), steps=st.integers(2, 10),
    )
    def start(self, model: str, preset: str, heel_toe: bool, continuous: bool,
              steps: int) -> None:
        model = self._model(model)
        length, period = PRESETS[preset]
        gait = GaitParameters(step_length=length, step_period=period, num_steps=steps,
                              dt=self.dt)
        self.walk = OnlineWalk(
            gait, model_parameters(model), 0.0, steps_ahead=1,
            foot_rotation=HEEL_TOE if heel_toe else None, feasibility=self.feasibility,
            continuous=continuous,
        )
        self.foot_width = gait.foot_width
        self.foot_length = gait.foot_length

    # ----------------------------------------------------------------- commands
    def _command(self, command: Command) -> Decision:
        walk = self.walk
        assert walk is not None
        before = _snapshot(walk)
        state = walk.state
        decision = walk.handle(command, self.now)
        self.decisions.append(decision)
        assert decision.state is state
        rule_effect = RULES[(state, command.kind)].effect
        if not decision.accepted:
            assert decision.effect is Effect.REFUSED and decision.message
            assert _snapshot(walk) == before, f"a refusal changed the walk: {decision}"
            return decision
        assert rule_effect is not Effect.REFUSED, decision
        assert decision.effect in (rule_effect, Effect.NOTHING), decision
        return decision

    def _forget_from(self, step: int) -> None:
        self.chunks = [c for c in self.chunks if int(c.step_index[0]) < step]
        self.expected = {k: v for k, v in self.expected.items() if k < step}

    @rule(length=step_lengths, period=step_periods, steps=num_steps)
    def change_gait(self, length: float, period: float, steps: int) -> None:
        assert self.walk is not None
        length = self._snapped(length, 0.01)
        try:
            gait = dataclasses.replace(self.walk.planner.gait, step_length=length,
                                       step_period=period, num_steps=steps)
        except CipmError:
            return  # refused by the parameters themselves
        decision = self._command(Change(gait=gait))
        if decision.accepted and decision.step is not None:
            self.expected = {k: v for k, v in self.expected.items() if k < decision.step}
            kind = "period" if self.walk.continuous else "gait"  # velocity mode: its speed
            self.expected[decision.step] = (kind, self.walk.planner.gait)

    @rule(model=st.sampled_from(MODELS), size=sizes)
    def change_model(self, model: str, size: float) -> None:
        model = self._model(model)
        size = self._snapped(size, 0.0025, model)
        try:
            parameters = model_parameters(model, size)
        except CipmError:
            return
        decision = self._command(Change(model=parameters))
        if decision.accepted and decision.step is not None:
            self.expected = {k: v for k, v in self.expected.items() if k < decision.step}
            self.expected[decision.step] = ("model", (model, size))

    @rule(heel_toe=st.booleans())
    def change_feet(self, heel_toe: bool) -> None:
        self._command(Change(foot_rotation=HEEL_TOE if heel_toe else FLAT))

    @rule(forward=speeds, lateral=lateral_speeds)
    def velocity(self, forward: float, lateral: float) -> None:
        forward = self._snapped(forward, 0.0125)
        decision = self._command(Velocity(forward, lateral))
        if decision.accepted and decision.step is not None:
            self.expected = {k: v for k, v in self.expected.items() if k < decision.step}

    @rule()
    def stop(self) -> None:
        self._command(Stop())

    @rule(ahead=st.integers(0, 2), reason=st.sampled_from(["beyond the knee limit", "x"]))
    def reject(self, ahead: int, reason: str) -> None:
        assert self.walk is not None
        if not self.chunks:
            return
        step = int(self.chunks[-1].step_index[0]) - ahead
        decision = self._command(Rejection(step, reason))
        if decision.accepted and decision.step is not None:
            self._forget_from(step)

    @precondition(lambda self: bool(self.chunks))
    @rule(dx=st.floats(-0.01, 0.01), dy=st.floats(-0.005, 0.005))
    def adjust(self, dx: float, dy: float) -> None:
        assert self.walk is not None
        chunk = self.walk.chunk_at(self.now)
        if chunk is None:
            return
        step = int(chunk.step_index[0])
        own = [f for f in chunk.footsteps if f.index == step]
        if not own:
            return
        landing = own[0].position_in_world + np.array([dx, dy, 0.0])
        decision = self._command(Adjustment(step, landing))
        if decision.accepted:
            moved = decision.result
            assert isinstance(moved, list) and moved
            self._forget_from(step)
            self.chunks.extend(moved)

    # ----------------------------------------------------------------- time
    @rule(periods=st.floats(0.05, 2.0))
    def advance(self, periods: float) -> None:
        walk = self.walk
        assert walk is not None
        self.now += periods * walk.planner.gait.step_period
        for chunk in walk.advance(self.now):
            self._forget_from(int(chunk.step_index[0]))
            self._check_chunk(chunk)
            self.chunks.append(chunk)
        for event in walk.events:
            if event.step_index in self.expected:
                self._forget_from(event.step_index)  # replanned: the command may be undone

    def _check_chunk(self, chunk: WalkTrajectory) -> None:
        walk = self.walk
        assert walk is not None
        dt = chunk.dt
        k = (chunk.time - walk.planner.start_time) / dt
        assert np.all(np.abs(k - np.round(k)) < 1e-6), "a sample off the dt grid"
        assert np.allclose(np.diff(chunk.time), dt, atol=1e-9)
        step = int(chunk.step_index[0])
        if self.chunks:
            prev = self.chunks[-1]
            assert int(prev.step_index[0]) == step - 1, (int(prev.step_index[0]), step)
            gap = float(chunk.time[0] - prev.time[-1])
            assert abs(gap - dt) < 1e-9, f"chunks do not join on the grid: gap {gap} s"
            speed = max(float(np.max(np.abs(prev.com_velocity[-1]))),
                        float(np.max(np.abs(chunk.com_velocity[0]))))
            jump = float(np.max(np.abs(chunk.com_position[0] - prev.com_position[-1])))
            accel = max(float(np.max(np.abs(prev.com_acceleration[-1]))),
                        float(np.max(np.abs(chunk.com_acceleration[0]))))
            assert jump <= speed * dt * 1.5 + accel * dt * dt + 1e-9, (
                f"COM jumps {jump} m at step {step}")
            dv = float(np.max(np.abs(chunk.com_velocity[0] - prev.com_velocity[-1])))
            assert dv <= accel * dt * 1.5 + 1e-6, f"COM velocity jumps {dv} m/s at {step}"
            for side in ("left", "right"):
                a = getattr(prev, f"{side}_foot_position")[-1]
                b = getattr(chunk, f"{side}_foot_position")[0]
                v = max(float(np.max(np.abs(getattr(prev, f"{side}_foot_velocity")[-1]))),
                        float(np.max(np.abs(getattr(chunk, f"{side}_foot_velocity")[0]))))
                moved = float(np.max(np.abs(b - a)))
                # A swing ends at rest one sample after the chunk's last: within a micrometre
                assert moved <= v * dt * 1.5 + 1e-6, (side, moved)
        for footstep in chunk.footsteps:
            if footstep.index < 0:
                continue
            side = "left" if footstep.side == SupportPhase.LEFT else "right"
            other = "right" if side == "left" else "left"
            before = getattr(chunk, f"{side}_foot_position")[0]
            assert float(np.max(np.abs(footstep.position_in_world - before))) > 1e-6, (
                f"step {footstep.index} lands where the {side} foot already stands")
            stance = getattr(chunk, f"{other}_foot_position")[-1]
            gap = np.abs(footstep.position_in_world - stance)
            assert gap[1] >= self.foot_width - 1e-9 or gap[0] >= self.foot_length - 1e-9, (
                f"step {footstep.index} lands on the other foot")
        expected = self.expected.pop(step, None)
        if expected is not None:
            what, value = expected
            used = walk._used.get(step)  # noqa: SLF001 (what the step was planned with)
            if used is not None:
                if what in ("gait", "period"):
                    assert isinstance(value, GaitParameters)
                    assert used[0].step_period == value.step_period, (used[0], value)
                    if what == "gait":
                        assert used[0].step_length == value.step_length
                else:
                    name, size = value  # type: ignore[misc]
                    assert (used[1].name, used[1].size) == (name, size), (used, value)
        if self.feasibility is not None:
            result = self.feasibility.check_walk(chunk)
            assert result.feasible, f"step {step}: {result.message}"

    # ----------------------------------------------------------------- always
    @invariant()
    def a_fixed_walk_has_its_steps_and_ends_at_rest(self) -> None:
        walk = self.walk
        if walk is None or walk.continuous or not walk.planner.finished or walk.aborted:
            return
        if not self.chunks or int(self.chunks[0].step_index[0]) != 0:
            return
        landings = [f.index for c in self.chunks for f in c.footsteps if f.index >= 0]
        assert landings == list(range(walk.planner.last_step_index + 1)), landings
        last = self.chunks[-1]
        assert float(np.max(np.abs(last.com_velocity[-1]))) < 1e-9
        assert math.isclose(float(np.max(np.abs(last.com_acceleration[-1]))), 0.0,
                            abs_tol=1e-6)

    @invariant()
    def a_velocity_walk_never_ends(self) -> None:
        walk = self.walk
        if walk is not None and walk.continuous and not walk.aborted:
            assert not walk.finished

    @invariant()
    def every_decision_names_its_command(self) -> None:
        for decision in self.decisions[-1:]:
            assert decision.command in CommandKind
            assert (decision.step is None) == (decision.effect in (Effect.REFUSED,
                                                                   Effect.NOTHING))

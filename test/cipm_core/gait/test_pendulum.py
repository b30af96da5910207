"""The PendulumModel contract, checked identically for LIPM, CIPM (exact, linearised), IPM."""

from __future__ import annotations

import numpy as np
import pytest

from cipm_core.gait import (
    Cipm,
    CipmParameters,
    Ipm,
    Lipm,
    PendulumModel,
    point_mass_zmp,
)

MODELS = {
    "lipm": lambda: Lipm(),
    "cipm": lambda: Cipm(),
    "cipm_linearized": lambda: Cipm(CipmParameters(linearized=True)),
    "ipm": lambda: Ipm(),
}
EXACT = ("lipm", "cipm", "ipm")
T_SSP, T_DSP = 0.64, 0.16


@pytest.fixture(params=sorted(MODELS))
def model(request: pytest.FixtureRequest) -> PendulumModel:
    return MODELS[request.param]()


@pytest.fixture(params=EXACT)
def exact_model(request: pytest.FixtureRequest) -> PendulumModel:
    return MODELS[request.param]()


def test_solve_meets_boundary_positions(model: PendulumModel) -> None:
    """An arc from solve() starts and ends at the requested horizontal positions."""
    start, end = np.array([-0.03, -0.02]), np.array([0.035, -0.018])
    arc = model.solve(start, end, T_SSP)
    assert arc.duration == T_SSP
    np.testing.assert_allclose(arc.start_state[0][:2], start, atol=1e-10)
    np.testing.assert_allclose(arc.end_state[0][:2], end, atol=1e-10)


def test_samples_lie_on_the_constraint(model: PendulumModel) -> None:
    """Every sample satisfies the model's geometric constraint to rounding."""
    arc = model.solve((-0.03, -0.02), (0.03, -0.02), T_SSP)
    pos, _, _ = arc.sample(np.linspace(0.0, T_SSP, 97))
    assert np.max(np.abs(model.constraint_residual(pos))) < 1e-12


def test_sample_shapes(model: PendulumModel) -> None:
    """sample() returns three (N, 3) arrays for N times."""
    arc = model.solve((-0.03, -0.02), (0.03, -0.02), T_SSP)
    out = arc.sample(np.linspace(0.0, T_SSP, 13))
    assert [x.shape for x in out] == [(13, 3)] * 3


def test_velocity_and_acceleration_are_derivatives(model: PendulumModel) -> None:
    """Velocity and acceleration agree with central differences of the samples (h = 1e-5 s)."""
    arc = model.solve((-0.03, -0.02), (0.03, -0.02), T_SSP)
    t = np.linspace(0.01, T_SSP - 0.01, 23)
    h = 1e-5
    p_plus, v_plus, _ = arc.sample(t + h)
    p_minus, v_minus, _ = arc.sample(t - h)
    _, vel, acc = arc.sample(t)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), vel, atol=1e-8)
    np.testing.assert_allclose((v_plus - v_minus) / (2 * h), acc, atol=1e-6)


def test_zero_moment_about_the_pivot(exact_model: PendulumModel) -> None:
    """The point-mass ZMP of the sampled motion is the pivot (origin) within 1e-9 m."""
    arc = exact_model.solve((-0.03, -0.02), (0.035, -0.015), T_SSP)
    pos, _, acc = arc.sample(np.linspace(0.0, T_SSP, 97))
    assert np.max(np.abs(point_mass_zmp(pos, acc, exact_model.gravity))) < 1e-9


def test_steady_step_is_symmetric_and_consistent(model: PendulumModel) -> None:
    """The steady step runs -a -> +a at equal end speeds, y returns, S - 2a = v T_dsp."""
    step_length, width = 0.10, 0.06
    steady = model.steady_step(step_length, width, T_SSP, T_DSP)
    (p0, v0, _), (p1, v1, _) = steady.arc.start_state, steady.arc.end_state
    a, d = steady.half_excursion, steady.lateral_offset
    np.testing.assert_allclose([p0[0], p1[0], p0[1], p1[1]], [-a, a, -d, -d], atol=1e-10)
    np.testing.assert_allclose(v1[0], v0[0], rtol=1e-9)
    np.testing.assert_allclose(v1[1], -v0[1], rtol=1e-9)
    assert abs(step_length - 2 * a - v1[0] * T_DSP) < 1e-10
    assert abs(width - 2 * d - abs(v1[1]) * T_DSP) < 1e-10
    np.testing.assert_allclose(steady.end_velocity, v1, atol=1e-12)


def test_lateral_motion_turns_at_mid_stance(model: PendulumModel) -> None:
    """In the steady step the COM comes toward the stance foot and turns at mid-stance."""
    steady = model.steady_step(0.10, 0.06, T_SSP, T_DSP)
    _, vel, _ = steady.arc.sample(np.array([0.0, T_SSP / 2, T_SSP]))
    assert vel[0, 1] > 0.0 > vel[2, 1]
    assert abs(vel[1, 1]) < 1e-9


def test_mirrored_arc_reflects_y(model: PendulumModel) -> None:
    """mirrored() flips y, vy and ay and leaves x and z alone."""
    arc = model.solve((-0.03, -0.02), (0.03, -0.02), T_SSP)
    t = np.linspace(0.0, T_SSP, 9)
    for original, mirrored in zip(arc.sample(t), arc.mirrored().sample(t), strict=True):
        np.testing.assert_allclose(mirrored * [1, -1, 1], original, atol=0.0)
    assert arc.mirrored().mirrored() is arc


def test_state_at_is_sample_at_one_time(model: PendulumModel) -> None:
    """state_at(t) and the cached ends are sample(np.array([t])) bit for bit, as copies."""
    for start, end in (((-0.03, -0.02), (0.03, -0.02)), ((-0.02, 0.0), (0.035, 0.01))):
        arc = model.solve(start, end, T_SSP)
        for variant in (arc, arc.mirrored(), arc.backward()):
            for t in (0.0, T_SSP, 0.3 * T_SSP, 0.5 * T_SSP):
                sampled = variant.sample(np.array([t]))
                for one, row in zip(variant.state_at(t), sampled, strict=True):
                    assert one.shape == (3,)
                    assert one.tobytes() == row[0].tobytes()
            for state, t in ((variant.start_state, 0.0), (variant.end_state, T_SSP)):
                for one, row in zip(state, variant.sample(np.array([t])), strict=True):
                    assert one.tobytes() == row[0].tobytes()
            variant.end_state[0][:] = np.nan  # a copy: the arc keeps its end
            assert np.all(np.isfinite(variant.end_state[0]))

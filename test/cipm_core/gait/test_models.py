"""Model equations in the single supports of the paper's walks."""

from __future__ import annotations

import numpy as np
import pytest
from gait_walks import planned_walk

from cipm_core.gait import (
    GaitParameters,
    SupportPhase,
    WalkTrajectory,
    leg_force,
    leg_length,
    point_mass_zmp,
    stance_pivot,
)
from cipm_core.gait.analysis import phase_segments
from cipm_core.gait.parameters import (
    CipmParameters,
    IpmParameters,
    LipmParameters,
    ModelParameters,
)
from cipm_core.gait.registry import make_model

G = 9.81


def single_supports(walk: WalkTrajectory) -> list[slice]:
    return [s for s in phase_segments(walk) if walk.support_phase[s.start] != SupportPhase.DOUBLE]


def relative(walk: WalkTrajectory) -> np.ndarray:
    return walk.com_position - stance_pivot(walk)


@pytest.mark.parametrize("model", ["lipm", "cipm", "ipm"])
def test_zmp_is_the_pivot_in_single_support(case: str, model: str) -> None:
    """Point-mass ZMP from the sampled accelerations equals the pivot within 1e-6 m."""
    _, _, walk = planned_walk(case, model)
    mask = walk.single_support_mask()
    zmp = point_mass_zmp(walk.com_position, walk.com_acceleration, G)
    error = np.abs(zmp - stance_pivot(walk))[mask][:, :2]
    assert error.max() < 1e-6


def test_cipm_on_cylinder(case: str) -> None:
    """CIPM: |(x - xp)^2 + z^2 - r^2| / r^2 < 1e-9 in every single-support sample."""
    gait, planner, walk = planned_walk(case, "cipm")
    r = planner.model.size
    rel = relative(walk)[walk.single_support_mask()]
    assert np.max(np.abs(rel[:, 0] ** 2 + rel[:, 2] ** 2 - r * r)) / r**2 < 1e-9


def test_cipm_first_integral_constant(case: str) -> None:
    """CIPM: r phi'^2 / 2 + g cos(phi) is constant (= C) within 1e-9 relative per support."""
    gait, planner, walk = planned_walk(case, "cipm")
    r = planner.model.size
    rel = relative(walk)
    for seg in single_supports(walk):
        x, z = rel[seg, 0], rel[seg, 2]
        vx, vz = walk.com_velocity[seg, 0], walk.com_velocity[seg, 2]
        phi = np.arctan2(x, z)
        dphi = (vx * z - x * vz) / r**2
        energy = r * dphi**2 / 2 + G * np.cos(phi)
        assert np.ptp(energy) / energy.mean() < 1e-9
        assert energy.mean() > G  # C > g: the COM passes over the top


def test_cipm_lateral_equation(case: str) -> None:
    """CIPM: r y'' = (3 g cos(phi) - 2C)(y - yp), with a positive coefficient."""
    gait, planner, walk = planned_walk(case, "cipm")
    r = planner.model.size
    rel = relative(walk)
    for seg in single_supports(walk):
        x, y, z = rel[seg].T
        vx, vz = walk.com_velocity[seg, 0], walk.com_velocity[seg, 2]
        phi = np.arctan2(x, z)
        c_value = np.mean(r * ((vx * z - x * vz) / r**2) ** 2 / 2 + G * np.cos(phi))
        coefficient = 3 * G * np.cos(phi) - 2 * c_value
        assert coefficient.min() > 0.0
        residual = r * walk.com_acceleration[seg, 1] - coefficient * y
        assert np.max(np.abs(residual)) < 1e-12


def test_lipm_height_constant(case: str) -> None:
    """LIPM: the COM height is h everywhere (single and double support)."""
    _, planner, walk = planned_walk(case, "lipm")
    assert np.max(np.abs(walk.com_position[:, 2] - planner.model.size)) < 1e-15
    assert np.max(np.abs(walk.com_acceleration[:, 2])) < 1e-12


def test_ipm_on_sphere(case: str) -> None:
    """IPM: |COM - pivot| = r within 1e-9 relative in single support."""
    _, planner, walk = planned_walk(case, "ipm")
    mask = walk.single_support_mask()
    length = leg_length(walk.com_position[mask], stance_pivot(walk)[mask])
    assert np.max(np.abs(length / planner.model.size - 1.0)) < 1e-9


def test_leg_force_matches_paper_formulas(case: str) -> None:
    """Projected leg force equals eq. 7 (LIPM) and eq. 18 (CIPM) in single support."""
    gait: GaitParameters
    for model in ("lipm", "cipm"):
        gait, planner, walk = planned_walk(case, model)
        pivot = stance_pivot(walk)
        for seg in single_supports(walk):
            c, a, p = walk.com_position[seg], walk.com_acceleration[seg], pivot[seg]
            force = leg_force(c, a, p, gait.mass, G)
            length = leg_length(c, p)
            rel = c - p
            if model == "lipm":
                paper = gait.mass * a[:, 1] * length / rel[:, 1]
            else:
                r = planner.model.size
                phi = np.arctan2(rel[:, 0], rel[:, 2])
                v = walk.com_velocity[seg]
                c_value = np.mean(r * ((v[:, 0] * rel[:, 2] - rel[:, 0] * v[:, 2]) / r**2) ** 2
                                  / 2 + G * np.cos(phi))
                paper = gait.mass * (3 * G * np.cos(phi) - 2 * c_value) * length / r
            np.testing.assert_allclose(force, paper, rtol=1e-9)


def test_linearized_cipm_position_error_is_bounded(case: str) -> None:
    """Linearised vs exact CIPM walk: COM position error < 0.2 mm, ZMP off the pivot < 2 mm.

    Measured (recorded in docs/results.md): slow 0.082 mm / 0.68 mm, fast 0.124 mm / 1.33 mm.
    """
    _, _, exact = planned_walk(case, "cipm")
    _, _, linear = planned_walk(case, "cipm_linearized")
    error = np.linalg.norm(exact.com_position - linear.com_position, axis=1)
    mask = linear.single_support_mask()
    zmp = point_mass_zmp(linear.com_position, linear.com_acceleration, G)
    zmp_error = np.linalg.norm((zmp - stance_pivot(linear))[mask][:, :2], axis=1)
    print(f"\n{case}: linearised CIPM position error max {error.max() * 1e3:.4f} mm, "
          f"ZMP off pivot max {zmp_error.max() * 1e3:.3f} mm")
    assert 1e-6 < error.max() < 2e-4
    assert zmp_error.max() < 2e-3


@pytest.mark.parametrize(
    "parameters", [LipmParameters(), CipmParameters(), IpmParameters()],
    ids=lambda p: type(p).__name__,
)
def test_steady_step_solves_every_velocity_command_step(parameters: ModelParameters) -> None:
    """Every step length a /cmd_vel sweep asks for (1-12 cm at T = 0.8 s) has a steady step.

    (IPM's shooting once refused 6 cm: hybr said "not making good progress" at a residual of
    1e-17; the residual, not the solver's flag, decides.)
    """
    gait = GaitParameters()
    model = make_model(parameters, gait.gravity)
    for step_length in np.arange(0.01, 0.125, 0.005):
        steady = model.steady_step(float(step_length), gait.foot_separation,
                                   gait.single_support_duration, gait.double_support_duration)
        assert 0.0 < steady.half_excursion < step_length

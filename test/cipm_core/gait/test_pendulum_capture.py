"""PendulumModel.predict and .capture, checked identically for LIPM, CIPM (exact, linearised), IPM.

The paper's slow case: S = 0.10 m, w = 0.06 m, T_ssp = 0.64 s, T_dsp = 0.16 s. The orbit a
capture aims at is the next (right-stance) single support: the steady step mirrored.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cipm_core.errors import InfeasibleStepError
from cipm_core.gait import Cipm, CipmParameters, Ipm, Lipm, PendulumModel
from cipm_core.gait.pendulum import OrbitStart, SteadyStep

MODELS = {
    "lipm": lambda: Lipm(),
    "cipm": lambda: Cipm(),
    "cipm_linearized": lambda: Cipm(CipmParameters(linearized=True)),
    "ipm": lambda: Ipm(),
}
T_SSP, T_DSP = 0.64, 0.16
STEP_LENGTH, WIDTH = 0.10, 0.06
#: Predict vs the boundary-value arc: position [m], velocity [m/s]. The exact CIPM's lateral
#: Hill equation is integrated with 48 pieces of constant coefficient (second order).
PREDICT_TOL = {
    "lipm": (1e-9, 1e-9),
    "cipm": (4e-5, 3e-4),
    "cipm_linearized": (1e-9, 1e-9),
    "ipm": (1e-9, 1e-9),
}
#: A velocity error at touchdown: faster forward, and further left [m/s].
VELOCITY_ERROR = np.array([0.03, 0.02])


@pytest.fixture(params=sorted(MODELS))
def name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture
def model(name: str) -> PendulumModel:
    return MODELS[name]()


def _steady(model: PendulumModel) -> SteadyStep:
    return model.steady_step(STEP_LENGTH, WIDTH, T_SSP, T_DSP)


def _orbit(model: PendulumModel) -> tuple[SteadyStep, OrbitStart]:
    steady = _steady(model)
    return steady, OrbitStart.of_steady(steady, mirrored=True)


def test_predict_over_the_single_support_reproduces_the_arc(
    name: str, model: PendulumModel
) -> None:
    """From a steady step's start state, predict(T_ssp) lands on the arc's end state.

    LIPM, linearised CIPM and IPM to 1e-9; the exact CIPM's sagittal part to 1e-9 and its
    lateral part to 40 um / 0.3 mm/s (piecewise-constant Hill coefficient).
    """
    arc = _steady(model).arc
    (p0, v0, _), (p1, v1, _) = arc.start_state, arc.end_state
    position, velocity = model.predict(p0[:2], v0[:2], T_SSP)
    pos_tol, vel_tol = PREDICT_TOL[name]
    assert abs(position[0] - p1[0]) < 1e-9
    assert abs(velocity[0] - v1[0]) < 1e-9
    assert abs(position[1] - p1[1]) < pos_tol
    assert abs(velocity[1] - v1[1]) < vel_tol


def test_predict_returns_two_pairs(model: PendulumModel) -> None:
    """The prediction is a position (2,) and a velocity (2,)."""
    arc = _steady(model).arc
    p0, v0, _ = arc.start_state
    position, velocity = model.predict(p0[:2], v0[:2], 0.2)
    assert position.shape == (2,) and velocity.shape == (2,)


def test_predict_over_zero_time_is_the_state(model: PendulumModel) -> None:
    """predict(state, 0 s) returns the state itself."""
    position, velocity = model.predict(np.array([-0.02, 0.015]), np.array([0.2, -0.1]), 0.0)
    np.testing.assert_allclose(position, [-0.02, 0.015], atol=1e-15)
    np.testing.assert_allclose(velocity, [0.2, -0.1], atol=1e-15)


def test_predict_is_a_semigroup(name: str, model: PendulumModel) -> None:
    """predict(0.3 s) then predict(T_ssp - 0.3 s) equals predict(T_ssp) (CIPM lateral: 40 um)."""
    p0, v0, _ = _steady(model).arc.start_state
    whole = model.predict(p0[:2], v0[:2], T_SSP)
    middle = model.predict(p0[:2], v0[:2], 0.3)
    halves = model.predict(middle[0], middle[1], T_SSP - 0.3)
    pos_tol, vel_tol = PREDICT_TOL[name]
    np.testing.assert_allclose(halves[0], whole[0], atol=pos_tol)
    np.testing.assert_allclose(halves[1], whole[1], atol=vel_tol)
    assert abs(halves[0][0] - whole[0][0]) < 1e-9  # sagittal: exact for every model


def test_capture_at_the_nominal_velocity_is_the_orbit_start(model: PendulumModel) -> None:
    """capture(steady end velocity) is the mirrored orbit's start: no adjustment (1e-9 m)."""
    steady, orbit = _orbit(model)
    captured = model.capture(steady.end_velocity[:2], orbit)
    assert captured.shape == (2,)
    np.testing.assert_allclose(captured, orbit.position_in_pivot, atol=1e-9)


def test_capture_of_a_faster_com_puts_it_further_behind_the_pivot(
    model: PendulumModel,
) -> None:
    """+0.05 m/s forward: the COM starts at least 5 mm further behind the new pivot (x smaller)."""
    steady, orbit = _orbit(model)
    nominal = model.capture(steady.end_velocity[:2], orbit)
    faster = model.capture(steady.end_velocity[:2] + [0.05, 0.0], orbit)
    slower = model.capture(steady.end_velocity[:2] - [0.05, 0.0], orbit)
    assert faster[0] < nominal[0] - 0.005
    assert slower[0] > nominal[0] + 0.005


def test_capture_of_a_lateral_velocity_error_shifts_y_against_it(model: PendulumModel) -> None:
    """+0.05 m/s to the left: the COM starts >= 5 mm further right of the pivot (it steps left)."""
    steady, orbit = _orbit(model)
    nominal = model.capture(steady.end_velocity[:2], orbit)
    left = model.capture(steady.end_velocity[:2] + [0.0, 0.05], orbit)
    right = model.capture(steady.end_velocity[:2] - [0.0, 0.05], orbit)
    assert left[1] < nominal[1] - 0.005
    assert right[1] > nominal[1] + 0.005
    assert abs(left[0] - nominal[0]) < 2e-4  # a lateral error hardly moves x


@pytest.mark.parametrize("cipm_name", ["cipm", "cipm_linearized"])
def test_cipm_capture_matches_the_orbits_first_integral(cipm_name: str) -> None:
    """The captured CIPM state has the orbit's first integral C and lateral divergent part.

    Exact CIPM: C = r phi'^2/2 + g cos phi; linearised: its small-angle form
    g + r phi'^2/2 - g phi^2/2. Lateral: y + vy / mu equals the orbit's.
    """
    model = MODELS[cipm_name]()
    assert isinstance(model, Cipm)
    steady, orbit = _orbit(model)
    velocity = steady.end_velocity[:2] + VELOCITY_ERROR
    x, y = model.capture(velocity, orbit)
    r, g = model.size, model.gravity
    linearized = cipm_name == "cipm_linearized"

    def first_integral(x_pos: float, vx: float) -> float:
        phi = math.asin(x_pos / r)
        rate = vx / (r * math.cos(phi))
        if linearized:
            return g + 0.5 * r * rate**2 - 0.5 * g * phi**2
        return 0.5 * r * rate**2 + g * math.cos(phi)

    c_orbit = first_integral(float(orbit.position_in_pivot[0]), float(orbit.velocity[0]))
    assert abs(first_integral(float(x), float(velocity[0])) - c_orbit) < 1e-9
    phi = math.asin(x / r)
    mu = math.sqrt((3 * g * (1.0 if linearized else math.cos(phi)) - 2 * c_orbit) / r)
    divergent_orbit = orbit.position_in_pivot[1] + orbit.velocity[1] / mu
    assert abs(y + velocity[1] / mu - divergent_orbit) < 1e-12


def test_lipm_capture_matches_the_divergent_component() -> None:
    """LIPM: x + v / w of the captured state equals the orbit's, per axis (1e-12 m)."""
    model = Lipm()
    steady, orbit = _orbit(model)
    velocity = steady.end_velocity[:2] + VELOCITY_ERROR
    captured = model.capture(velocity, orbit)
    w = math.sqrt(model.gravity / model.size)
    np.testing.assert_allclose(
        captured + velocity / w, orbit.position_in_pivot + orbit.velocity / w, atol=1e-12
    )


def test_ipm_capture_reaches_the_orbits_end_on_the_sphere() -> None:
    """IPM: from the captured position the sphere ends on the orbit's end after T_ssp.

    The spherical pendulum is integrated here, independently of Ipm, from the captured
    position with the measured velocity; it ends at orbit.end_position_in_pivot (1e-7 m).
    """
    model = Ipm()
    steady, orbit = _orbit(model)
    velocity = steady.end_velocity[:2] + VELOCITY_ERROR
    captured = model.capture(velocity, orbit)
    r, g = model.size, model.gravity

    def sphere(_t: float, u: np.ndarray) -> list[float]:
        x, y, vx, vy = u
        z = math.sqrt(r * r - x * x - y * y)
        vz = -(x * vx + y * vy) / z
        lam = (g * z - (vx * vx + vy * vy + vz * vz)) / (r * r)  # leg force / (m r)
        return [vx, vy, lam * x, lam * y]

    solution = solve_ivp(
        sphere, (0.0, orbit.single_support_duration), [*captured, *velocity],
        rtol=1e-12, atol=1e-14, method="DOP853",
    )
    np.testing.assert_allclose(solution.y[:2, -1], orbit.end_position_in_pivot, atol=1e-7)
    assert not np.allclose(captured, orbit.position_in_pivot, atol=1e-3)  # it did move


@pytest.mark.parametrize(
    ("position", "velocity", "duration"),
    [
        ((math.nan, 0.0), (0.2, 0.0), 0.3),
        ((0.0, 0.0), (0.2, math.inf), 0.3),
        ((0.0, 0.0, 0.0), (0.2, 0.0), 0.3),
        ((0.0, 0.0), (0.2,), 0.3),
        ((0.0, 0.0), (0.2, 0.0), -0.1),
        ((0.0, 0.0), (0.2, 0.0), math.nan),
    ],
    ids=["nan-position", "inf-velocity", "3d-position", "1d-velocity", "negative-time",
         "nan-time"],
)
def test_predict_refuses_bad_input(
    model: PendulumModel, position: tuple, velocity: tuple, duration: float
) -> None:
    """NaN/inf, a wrong shape or a negative duration raises InfeasibleStepError."""
    with pytest.raises(InfeasibleStepError):
        model.predict(np.array(position), np.array(velocity), duration)


@pytest.mark.parametrize("velocity", [(math.nan, 0.0), (0.2, 0.0, 0.0)], ids=["nan", "3d"])
def test_capture_refuses_bad_velocity(model: PendulumModel, velocity: tuple) -> None:
    """A NaN or wrongly shaped velocity raises InfeasibleStepError."""
    _, orbit = _orbit(model)
    with pytest.raises(InfeasibleStepError):
        model.capture(np.array(velocity), orbit)


@pytest.mark.parametrize("model_name", ["cipm", "ipm"])
def test_predict_refuses_a_com_beyond_the_radius(model_name: str) -> None:
    """CIPM and IPM: a COM further from the pivot than r raises InfeasibleStepError."""
    model = MODELS[model_name]()
    with pytest.raises(InfeasibleStepError):
        model.predict(np.array([model.size + 0.01, 0.0]), np.array([0.2, 0.0]), 0.1)

"""Property-based fuzz of cipm_core's public entry points ("nothing freezes, nothing lies").

Every call either returns a result without NaN or inf, or raises a
:class:`~cipm_core.errors.CipmError` subclass; no call takes longer than
:data:`CALL_LIMIT`. Arguments of every kind are drawn: floats (NaN, inf, huge, tiny), ints,
bools, strings, None, lists and arrays of wrong shapes. The runs are derandomised, so CI
sees the same cases every time. ``pytest -s`` prints how many calls returned and how many
were refused.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
import robot_model
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cipm_core.energy import EnergyConfig, EnergyIntegrator, MotorModel, integrate_offline
from cipm_core.errors import CipmError
from cipm_core.gait import (
    POINT_MASS_ONLY,
    CipmParameters,
    GaitParameters,
    GaitPlanner,
    IpmParameters,
    LipmParameters,
    analyze_single_supports,
    leg_force,
    leg_length,
    leg_length_rate,
    make_model,
    model_parameters,
    plan_walk,
    point_mass_zmp,
    support_margin,
    work_integral,
)
from cipm_core.robot.support import foot_contact_states
from cipm_core.robot.zmp import multibody_zmp
from cipm_core.wholebody.feasibility import check_walk_feasibility
from cipm_core.wholebody.walk_ik import solve_walk_ik

CALL_LIMIT = 5.0  # [s] the longest any one call may take (a bound on hangs, not a benchmark)


def fuzz(examples: int) -> settings:
    """Reproducible settings: derandomised, no deadline (the call limit bounds hangs)."""
    return settings(
        max_examples=examples,
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
    )


COUNTS: Counter[str] = Counter()
KINEMATICS = robot_model.kinematics()
SHORT_GAIT = {"num_steps": 2, "dt": 0.01}  # a short walk that the analysis calls reuse
FEASIBILITY_WALK = plan_walk(GaitParameters(**SHORT_GAIT), LipmParameters(com_height=0.2),
                             feasibility=POINT_MASS_ONLY)

# ---------------------------------------------------------------------------- strategies
floats_any = st.floats(allow_nan=True, allow_infinity=True)
floats_edge = st.sampled_from(
    [0.0, -0.0, 1e-300, 1e-9, 1e-6, 0.01, 0.2, 0.9, 1.0, 1e6, 1e200, 1e308, -1.0,
     float("nan"), float("inf"), -float("inf")]
)
garbage = st.one_of(
    st.booleans(),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.text(max_size=4),
    st.none(),
    st.lists(st.floats(), max_size=3),
    st.just(np.zeros(2)),
)
anything = st.one_of(floats_any, floats_edge, garbage)


def near(low: float, high: float) -> st.SearchStrategy[Any]:
    """Mostly a plausible value in [low, high], sometimes anything at all."""
    return st.one_of(
        st.floats(min_value=low, max_value=high), st.floats(min_value=low, max_value=high),
        st.floats(min_value=low, max_value=high), anything,
    )


def float_arrays(max_n: int = 6, dims: int = 3) -> st.SearchStrategy[Any]:
    """Arrays of any small shape with any float (NaN/inf/huge), or not an array at all."""
    shapes = hnp.array_shapes(min_dims=0, max_dims=dims, min_side=0, max_side=max_n)
    return st.one_of(
        hnp.arrays(np.float64, shapes, elements=st.floats(allow_nan=True, allow_infinity=True)),
        hnp.arrays(np.float64, shapes, elements=st.floats(-1.0, 1.0)),
        garbage,
    )


def shaped(shape: tuple[int, ...], scale: float = 0.3) -> st.SearchStrategy[Any]:
    """Mostly an array of the right shape with moderate values, sometimes any values."""
    return st.one_of(
        hnp.arrays(np.float64, shape, elements=st.floats(-scale, scale)),
        hnp.arrays(np.float64, shape, elements=st.floats(-scale, scale)),
        hnp.arrays(np.float64, shape, elements=st.floats(allow_nan=True, allow_infinity=True)),
        float_arrays(),
    )


# ---------------------------------------------------------------------------- the property
def _non_finite(value: Any, path: str = "result") -> Iterator[str]:
    """Paths of every NaN or inf in a result (arrays, floats, dataclasses, sequences)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.all(np.isfinite(value)):
            yield path
    elif isinstance(value, float):
        if not np.isfinite(value):
            yield path
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            if f.name in ("first_time", "last_time") and getattr(value, "samples", 1) == 0:
                continue  # documented: an empty record has no first or last stamp (NaN)
            yield from _non_finite(getattr(value, f.name), f"{path}.{f.name}")
    elif isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            yield from _non_finite(item, f"{path}[{i}]")


def check_call(name: str, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Call ``fn``: it must return a finite result or raise a CipmError, within CALL_LIMIT.

    Returns:
        The result, or None if the call was refused.
    """
    start = time.monotonic()
    try:
        result = fn(*args, **kwargs)
    except CipmError:
        result = None
        COUNTS[f"{name} refused"] += 1
    except Exception as exc:  # noqa: BLE001 - the property: no bare exception
        pytest.fail(f"{name}{args!r:.300}{kwargs!r:.300} raised bare {type(exc).__name__}: {exc}")
    else:
        COUNTS[f"{name} returned"] += 1
        bad = list(_non_finite(result))
        assert not bad, f"{name}{args!r:.300}{kwargs!r:.300} returned NaN/inf in {bad}"
    elapsed = time.monotonic() - start
    assert elapsed < CALL_LIMIT, f"{name}{args!r:.300}{kwargs!r:.300} took {elapsed:.1f} s"
    return result


@pytest.fixture(scope="module", autouse=True)
def report_counts() -> Iterator[None]:
    """Print the returned / refused counts of the module (visible with ``pytest -s``)."""
    yield
    returned = sum(v for k, v in COUNTS.items() if k.endswith("returned"))
    refused = sum(v for k, v in COUNTS.items() if k.endswith("refused"))
    print(f"\nlibrary fuzz: {returned + refused} calls, {returned} returned, {refused} refused")
    for key in sorted(COUNTS):
        print(f"  {key}: {COUNTS[key]}")


def short_walk() -> Any:
    """A valid two-step walk for the calls that analyse one."""
    return plan_walk(GaitParameters(**SHORT_GAIT), LipmParameters(), feasibility=POINT_MASS_ONLY)


# ---------------------------------------------------------------------------- tests
GAIT_FIELDS = {
    "step_length": near(0.0, 0.5),
    "step_period": near(0.0, 10.0),
    "double_support_ratio": near(0.0, 1.0),
    "foot_separation": near(0.0, 0.3),
    "swing_height": near(0.0, 0.2),
    "num_steps": st.one_of(st.integers(-3, 100000), anything),
    "dt": st.one_of(st.floats(1e-12, 0.1), anything),
    "max_leg_length": near(0.0, 1.0),
    "gravity": near(0.0, 30.0),
    "mass": near(0.0, 10.0),
    "start_duration": near(0.0, 10.0),
    "stop_duration": near(0.0, 10.0),
    "lateral_step": near(-0.2, 0.2),
}


@fuzz(80)
@given(st.fixed_dictionaries({}, optional=GAIT_FIELDS))
def test_gait_parameters_accept_or_refuse(fields: dict[str, Any]) -> None:
    """GaitParameters with any field values returns or raises a CipmError."""
    check_call("GaitParameters", GaitParameters, **fields)


@fuzz(60)
@given(
    st.sampled_from(["lipm", "cipm", "ipm", "LIPM", "", "zmp"]) | anything,
    st.one_of(st.none(), near(0.0, 1.0)),
    near(0.0, 30.0),
    anything,
)
def test_model_parameters_accept_or_refuse(
    name: Any, size: Any, gravity: Any, linearized: Any
) -> None:
    """The model parameter classes, model_parameters and make_model return or refuse."""
    check_call("LipmParameters", LipmParameters, com_height=size)
    check_call("CipmParameters", CipmParameters, radius=size, linearized=linearized)
    check_call("IpmParameters", IpmParameters, radius=size)
    parameters = check_call("model_parameters", model_parameters, name, size)
    if parameters is not None:
        check_call("make_model", make_model, parameters, gravity)


@fuzz(40)
@given(
    st.fixed_dictionaries(
        {
            "num_steps": st.integers(2, 4),
            "dt": st.sampled_from([0.002, 0.005, 0.01]),
        },
        optional={
            "step_length": st.floats(0.01, 0.3),
            "step_period": st.floats(0.3, 1.5),
            "double_support_ratio": st.floats(0.05, 0.95),
            "foot_separation": st.one_of(st.floats(0.01, 0.3), st.just(1e308)),
            "lateral_step": st.floats(-0.01, 0.01),
        },
    ),
    st.sampled_from(["lipm", "cipm", "ipm"]),
    st.one_of(st.floats(0.005, 0.3), st.sampled_from([0.01, 0.1, 0.2075])),
    st.floats(-1e6, 1e6) | anything,
)
def test_walks_plan_or_refuse(
    gait_fields: dict[str, Any], model: str, size: float, start_time: Any
) -> None:
    """plan_walk and GaitPlanner finish quickly with a finite walk or a CipmError."""
    gait = check_call("GaitParameters", GaitParameters, **gait_fields)
    parameters = check_call("model_parameters", model_parameters, model, size)
    if gait is None or parameters is None:
        return
    check_call("plan_walk", plan_walk, gait, parameters, start_time, feasibility=POINT_MASS_ONLY)
    planner = check_call("GaitPlanner", GaitPlanner, gait, parameters, start_time,
                         feasibility=POINT_MASS_ONLY)
    if planner is not None:
        check_call("GaitPlanner.plan_next_chunk", planner.plan_next_chunk)


@fuzz(60)
@given(
    st.sampled_from(["l", "r"]) | st.sampled_from(["left", "L", "", "x"]) | anything,
    st.integers(1, 4).flatmap(
        lambda n: st.tuples(
            st.one_of(shaped((n, 3), 0.3), st.just(np.tile([0.0, 0.0, 0.25], (n, 1)))),
            st.one_of(shaped((n, 3), 0.3), st.just(np.tile([0.0, 0.05, 0.0], (n, 1)))),
            st.one_of(st.none(), shaped((n, 3, 3), 1.0)),
            shaped((n, 12), 1.0),
        )
    ),
    st.floats(0.0, 1e-3) | anything,
)
def test_leg_ik_and_fk_accept_or_refuse(side: Any, arrays: tuple[Any, ...], yaw: Any) -> None:
    """Leg IK, FK, the COM and the joint-limit check return finite values or refuse."""
    pelvis, sole, rotation, joints = arrays
    check_call("leg_ik", KINEMATICS.leg_ik, side, pelvis, sole, rotation, yaw_tolerance=yaw)
    check_call("forward_kinematics", KINEMATICS.forward_kinematics, pelvis, joints, rotation)
    check_call("center_of_mass_of", KINEMATICS.center_of_mass_of, pelvis, joints)
    check_call("check_joint_limits", KINEMATICS.check_joint_limits, joints)
    check_call("solve_ik", KINEMATICS.solve_ik, pelvis, sole, sole)


def _walk_references(n: int, height: float) -> tuple[Any, Any, Any]:
    com = np.tile([0.0, 0.0, height], (n, 1))
    left = np.tile([0.0, 0.05, 0.0], (n, 1))
    right = np.tile([0.0, -0.05, 0.0], (n, 1))
    return com, left, right


@fuzz(30)
@given(
    st.integers(0, 5).flatmap(
        lambda n: st.tuples(
            st.one_of(shaped((n, 3), 0.3), st.floats(0.1, 0.3).map(
                lambda h, n=n: _walk_references(n, h)[0])),
            st.just(_walk_references(n, 0.2)[1]) | shaped((n, 3), 0.1),
            st.just(_walk_references(n, 0.2)[2]) | shaped((n, 3), 0.1),
        )
    ),
    st.sampled_from([0.002, 0.01]) | anything,
    st.integers(1, 40) | anything,
)
def test_solve_walk_ik_accepts_or_refuses(
    references: tuple[Any, Any, Any], dt: Any, iterations: Any
) -> None:
    """solve_walk_ik returns a finite joint plan or a CipmError."""
    com, left, right = references
    check_call("solve_walk_ik", solve_walk_ik, KINEMATICS, com, left, right, dt,
               max_iterations=iterations)


@fuzz(30)
@given(
    st.integers(3, 5).flatmap(
        lambda n: st.tuples(
            st.floats(0.15, 0.25).map(lambda h, n=n: _walk_references(n, h)),
            st.none() | shaped((n,), 0.5) | st.just(np.full(n, 0.2)),
            st.none() | shaped((n,), 0.5),
            st.none() | shaped((n,), 0.05),
        )
    ),
)
def test_solve_walk_ik_with_pitched_soles_accepts_or_refuses(
    case: tuple[tuple[Any, Any, Any], Any, Any, Any]
) -> None:
    """solve_walk_ik with sole pitches and pivots returns a finite plan or a CipmError."""
    (com, left, right), left_pitch, right_pitch, pivot = case
    check_call("solve_walk_ik pitched", solve_walk_ik, KINEMATICS, com, left, right, 0.002,
               left_foot_pitch=left_pitch, right_foot_pitch=right_pitch,
               right_pivot_x=None if right_pitch is None else pivot)


@fuzz(30)
@given(
    st.floats(0.0, 0.6) | anything,
    st.booleans() | anything,
    st.floats(1e-12, 1e-3) | anything,
    st.integers(1, 40) | anything,
    st.floats(-0.3, 0.3) | anything,
)
def test_the_feasibility_check_accepts_or_refuses(
    margin: Any, velocities: Any, tolerance: Any, iterations: Any, trunk: Any
) -> None:
    """check_walk_feasibility returns a finite verdict or a CipmError, whatever its settings."""
    check_call("check_walk_feasibility", check_walk_feasibility, KINEMATICS, FEASIBILITY_WALK,
               margin, check_velocity_limits=velocities, com_tolerance=tolerance,
               max_iterations=iterations, trunk_pitch=trunk)


@fuzz(30)
@given(
    st.integers(0, 6).flatmap(
        lambda n: st.tuples(
            st.one_of(shaped((n, 3), 0.3), st.just(np.tile([0.0, 0.0, 0.25], (n, 1)))),
            st.one_of(shaped((n, 12), 0.5), st.just(np.zeros((n, 12)))),
        )
    ),
    st.sampled_from([0.002, 0.01]) | anything,
    st.booleans() | anything,
    st.floats(-1.0, 1.0) | anything,
)
def test_multibody_zmp_accepts_or_refuses(
    arrays: tuple[Any, Any], dt: Any, angular: Any, ground: Any
) -> None:
    """multibody_zmp returns a finite ZMP or a CipmError."""
    pelvis, joints = arrays
    check_call("multibody_zmp", multibody_zmp, KINEMATICS, pelvis, joints, dt,
               include_angular_momentum=angular, ground_height=ground)


@fuzz(40)
@given(
    st.integers(0, 5).flatmap(
        lambda n: st.tuples(shaped((n, 3), 0.3), shaped((n, 3), 10.0), shaped((n,), 1.0))
    ),
    st.one_of(shaped((3,), 0.1), float_arrays()),
    near(0.0, 10.0),
    near(0.0, 30.0),
)
def test_analysis_functions_accept_or_refuse(
    arrays: tuple[Any, Any, Any], pivot: Any, mass: Any, gravity: Any
) -> None:
    """The point-mass analysis functions return finite values or a CipmError."""
    com, vector, scalars = arrays
    check_call("point_mass_zmp", point_mass_zmp, com, vector, gravity)
    check_call("leg_length", leg_length, com, pivot)
    check_call("leg_length_rate", leg_length_rate, com, vector, pivot)
    check_call("leg_force", leg_force, com, vector, pivot, mass, gravity)
    check_call("work_integral", work_integral, scalars, scalars, scalars)


@fuzz(20)
@given(st.floats(0.5, 10.0) | anything, st.floats(1.0, 30.0) | anything, float_arrays(),
       near(0.0, 0.2))
def test_walk_analysis_accepts_or_refuses(mass: Any, gravity: Any, zmp: Any, foot: Any) -> None:
    """analyze_single_supports and support_margin of a walk return or refuse."""
    walk = short_walk()
    check_call("analyze_single_supports", analyze_single_supports, walk, mass, gravity)
    check_call("support_margin", support_margin, walk, zmp, foot, foot)
    check_call("support_margin", support_margin, walk, walk.zmp_reference)


ENERGY_FIELDS = {
    "joint_count": st.integers(-1, 13) | anything,
    "expected_dt": near(0.0, 0.01),
    "gap_tolerance": near(0.0, 1.0),
    "integrate_gaps": st.booleans() | anything,
    "robot_mass": near(0.0, 10.0),
    "gravity": near(0.0, 30.0),
}


@fuzz(50)
@given(
    st.fixed_dictionaries({}, optional=ENERGY_FIELDS),
    st.fixed_dictionaries({}, optional={"resistance": near(0.0, 5.0),
                                        "gear_ratio": near(0.0, 300.0)}),
    st.integers(0, 5).flatmap(
        lambda n: st.tuples(
            st.one_of(st.just(np.arange(n) * 0.002), shaped((n,), 1e3)),
            shaped((n, 12), 5.0),
            st.one_of(shaped((n, 12), 5.0), st.just(np.full((n, 12), 1e200))),
            st.one_of(st.none(), st.just(np.zeros(n, dtype=np.int64)), float_arrays()),
        )
    ),
    float_arrays(),
)
def test_energy_integration_accepts_or_refuses(
    config_fields: dict[str, Any],
    motor_fields: dict[str, Any],
    samples: tuple[Any, Any, Any, Any],
    position: Any,
) -> None:
    """EnergyConfig, EnergyIntegrator and integrate_offline give finite totals or refuse."""
    times, velocities, efforts, phases = samples
    motor = check_call("MotorModel", MotorModel, **motor_fields)
    config = check_call("EnergyConfig", EnergyConfig, **config_fields,
                        **({} if motor is None else {"motor": motor}))
    integrator = check_call("EnergyIntegrator", EnergyIntegrator, config)
    if integrator is not None:
        check_call("EnergyIntegrator.add_samples", integrator.add_samples, times, velocities,
                   efforts, phases)
        check_call("EnergyIntegrator.update_position", integrator.update_position, position)
        totals = integrator.totals()
        assert np.all(np.isfinite(totals.by_phase)), "the integrator's totals hold NaN/inf"
    check_call("integrate_offline", integrate_offline, times, velocities, efforts, None,
               phases)


@fuzz(30)
@given(
    st.integers(0, 5).flatmap(lambda n: st.tuples(
        shaped((n, 3), 0.01), shaped((n, 3), 0.01), shaped((n,), 0.3), shaped((n,), 2.0))),
    st.floats(0.0, 1e-3) | anything,
)
def test_foot_contact_states_accepts_or_refuses(
    foot: tuple[Any, Any, Any, Any], tolerance: Any
) -> None:
    """foot_contact_states (the one support rule) returns states or a CipmError for any foot."""
    check_call("foot_contact_states", foot_contact_states, *foot, None, tolerance)


def test_known_hangs_now_refused_quickly() -> None:
    """IPM radii of 0.1 / 0.01 m (too short to plan) end in an InfeasibleStepError within 5 s."""
    for radius in (0.1, 0.01):
        assert check_call("plan_walk", plan_walk, GaitParameters(num_steps=3),
                          IpmParameters(radius=radius), feasibility=POINT_MASS_ONLY) is None


def test_tiny_model_size_is_refused_not_overflowing() -> None:
    """A height or radius of 1e-6 m (sinh overflow before) ends in a CipmError."""
    for parameters in (LipmParameters(com_height=1e-6), IpmParameters(radius=1e-6),
                       CipmParameters(radius=1e-6)):
        assert check_call("plan_walk", plan_walk, GaitParameters(), parameters,
                          feasibility=POINT_MASS_ONLY) is None

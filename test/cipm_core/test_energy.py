"""Energy integration (cipm_core.energy): rule, measures, anomalies, phases, CoT."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cipm_core.energy import (
    MEASURES,
    PHASE_UNKNOWN,
    EnergyConfig,
    EnergyIntegrator,
    MotorModel,
    integrate_offline,
    power_integrands,
)
from cipm_core.errors import MessageError, ParameterError

J = 12
DT = 0.002


def _record(n: int = 500, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    times = DT * np.arange(n)
    velocities = rng.normal(scale=2.0, size=(n, J))
    efforts = rng.normal(scale=1.0, size=(n, J))
    return times, velocities, efforts


def test_constant_torque_integral_is_torque_times_duration() -> None:
    """|tau| held constant integrates to |tau| * (t_last - t_first) for every joint."""
    times = DT * np.arange(101)
    tau = np.linspace(-2.0, 2.0, J)
    totals = integrate_offline(times, np.zeros((101, J)), np.tile(tau, (101, 1)))
    np.testing.assert_allclose(totals.joint("abs_torque_integral"), np.abs(tau) * 0.2, rtol=1e-12)
    assert totals.duration == pytest.approx(0.2, rel=1e-12)


def test_backward_rectangle_rule_weights_each_sample_by_the_interval_it_closes() -> None:
    """Sample k is weighted by t_k - t_{k-1}; the first sample only starts the clock."""
    integrator = EnergyIntegrator()
    integrator.add_sample(0.0, np.zeros(J), np.full(J, 100.0))
    integrator.add_sample(0.002, np.zeros(J), np.full(J, 1.0))
    integrator.add_sample(0.004, np.zeros(J), np.full(J, 3.0))
    totals = integrator.totals()
    np.testing.assert_allclose(totals.joint("abs_torque_integral"), 0.002 * 4.0, rtol=1e-12)


def test_mechanical_work_and_its_positive_part() -> None:
    """tau*omega alternating in sign: |work| counts both halves, positive work one half."""
    n = 201
    times = DT * np.arange(n)
    sign = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    efforts = np.tile(2.0 * sign[:, None], (1, J))
    velocities = np.full((n, J), 1.5)
    totals = integrate_offline(times, velocities, efforts)
    # samples 1..200 carry weight DT: 100 with tau*omega = -3 W, 100 with +3 W
    assert totals.total("abs_mechanical_work") == pytest.approx(J * 200 * DT * 3.0, rel=1e-12)
    assert totals.total("positive_mechanical_work") == pytest.approx(J * 100 * DT * 3.0, rel=1e-12)


def test_electrical_power_is_mechanical_plus_copper_loss() -> None:
    """P = tau*omega + R (tau / (k_t N))^2; max(P, 0) and net P differ when braking."""
    motor = MotorModel(resistance=2.0, torque_constant=0.01, gear_ratio=100.0)
    tau = np.array([1.0, -1.0])
    omega = np.array([1.0, 2.0])
    integrand = power_integrands(omega, tau, motor)
    copper = 2.0 * (tau / 1.0) ** 2
    np.testing.assert_allclose(integrand[MEASURES.index("copper_loss")], copper)
    net = tau * omega + copper
    np.testing.assert_allclose(integrand[MEASURES.index("electrical_energy_net")], net)
    np.testing.assert_allclose(integrand[MEASURES.index("electrical_energy")], [3.0, 0.0])


def test_default_motor_costs_plausible_copper_loss() -> None:
    """The default servo (MX-64 class) dissipates about 1.4 W to hold 1 N·m."""
    motor = MotorModel()
    assert motor.output_torque_constant == pytest.approx(1.46, rel=1e-9)
    assert motor.resistance * float(motor.current(1.0)) ** 2 == pytest.approx(1.36, abs=0.01)


def test_duplicates_are_skipped_and_counted() -> None:
    """Repeating every tenth sample changes no total and counts each repeat."""
    times, velocities, efforts = _record()
    clean = integrate_offline(times, velocities, efforts)
    idx = np.sort(np.concatenate([np.arange(len(times)), np.arange(0, len(times), 10)]))
    integrator = EnergyIntegrator()
    for k in idx:
        integrator.add_sample(times[k], velocities[k], efforts[k])
    dirty = integrator.totals()
    assert dirty.duplicates == 50
    assert (dirty.samples, dirty.gaps, dirty.out_of_order) == (500, 0, 0)
    np.testing.assert_allclose(dirty.per_joint, clean.per_joint, rtol=1e-12)


def test_out_of_order_samples_are_skipped_and_counted() -> None:
    """A stale sample arriving late is skipped: totals as if it never came."""
    times, velocities, efforts = _record(50)
    integrator = EnergyIntegrator()
    integrator.add_samples(times, velocities, efforts)
    report = integrator.add_sample(times[20], velocities[20] * 99, efforts[20] * 99)
    assert (report.accepted, report.out_of_order) == (0, 1)
    totals = integrator.totals()
    assert totals.out_of_order == 1
    np.testing.assert_allclose(
        totals.per_joint, integrate_offline(times, velocities, efforts).per_joint, rtol=1e-12
    )


def test_gap_is_counted_and_integrated_over_the_whole_interval() -> None:
    """Two lost samples make one gap of 4 ms beyond dt; the next sample holds over 6 ms."""
    keep = np.ones(20, dtype=bool)
    keep[[8, 9]] = False
    times = DT * np.arange(20)[keep]
    efforts = np.ones((keep.sum(), J))
    totals = integrate_offline(times, np.zeros_like(efforts), efforts)
    assert totals.gaps == 1
    assert totals.gap_time == pytest.approx(0.004, rel=1e-9)
    assert totals.total("abs_torque_integral") == pytest.approx(J * 19 * DT, rel=1e-12)


def test_gap_without_integration_weights_only_one_period() -> None:
    """With integrate_gaps off, the sample after a gap counts for expected_dt only."""
    keep = np.ones(20, dtype=bool)
    keep[[8, 9]] = False
    times = DT * np.arange(20)[keep]
    efforts = np.ones((keep.sum(), J))
    config = EnergyConfig(integrate_gaps=False)
    totals = integrate_offline(times, np.zeros_like(efforts), efforts, config)
    assert totals.gaps == 1
    assert totals.total("abs_torque_integral") == pytest.approx(J * 17 * DT, rel=1e-12)


def test_no_gap_on_a_regular_grid() -> None:
    """A complete 2 ms record reports zero gaps, duplicates and out-of-order samples."""
    totals = integrate_offline(*_record(5000))
    assert (totals.gaps, totals.duplicates, totals.out_of_order) == (0, 0, 0)
    assert totals.samples == 5000


def test_batch_equals_one_by_one() -> None:
    """add_samples on a batch with anomalies equals add_sample in a loop."""
    times, velocities, efforts = _record(300)
    order = np.concatenate([np.arange(100), [50, 99], np.arange(100, 300), [299]])
    batch = EnergyIntegrator()
    batch.add_samples(times[order[:150]], velocities[order[:150]], efforts[order[:150]])
    batch.add_samples(times[order[150:]], velocities[order[150:]], efforts[order[150:]])
    single = EnergyIntegrator()
    for k in order:
        single.add_sample(times[k], velocities[k], efforts[k])
    a, b = batch.totals(), single.totals()
    np.testing.assert_allclose(a.by_phase, b.by_phase, rtol=1e-12)
    assert (a.samples, a.duplicates, a.out_of_order) == (b.samples, b.duplicates, b.out_of_order)
    assert (a.duplicates, a.out_of_order) == (2, 1)


def test_phase_split_adds_up_to_the_total() -> None:
    """Double, single and unknown buckets sum to the total; each gets its samples' share."""
    times, velocities, efforts = _record(400)
    phases = np.repeat([0, 1, 0, 2], 100)
    phases[-10:] = PHASE_UNKNOWN
    totals = integrate_offline(times, velocities, efforts, phases=phases)
    for measure in MEASURES:
        parts = sum(totals.total(measure, p) for p in ("double", "single", "unknown"))
        assert parts == pytest.approx(totals.total(measure), rel=1e-12)
    assert totals.phase_duration.tolist() == pytest.approx([199 * DT, 190 * DT, 10 * DT])
    single = np.abs(efforts[(phases == 1) | (phases == 2)]).sum() * DT
    assert totals.total("abs_torque_integral", "single") == pytest.approx(single, rel=1e-12)


def test_reset_zeroes_everything_and_restarts_the_clock() -> None:
    """After reset the totals are zero and the next sample only starts the clock again."""
    integrator = EnergyIntegrator()
    integrator.add_samples(*_record(100))
    integrator.update_position([0.0, 0.0, 0.2])
    integrator.reset()
    totals = integrator.totals()
    assert totals.samples == 0 and totals.distance == 0.0
    assert not totals.per_joint.any()
    integrator.add_sample(5.0, np.ones(J), np.ones(J))
    assert integrator.totals().duration == 0.0


def test_cost_of_transport() -> None:
    """CoT = E / (m g d) with d the straight-line horizontal displacement of the base."""
    config = EnergyConfig(robot_mass=2.0, gravity=10.0)
    integrator = EnergyIntegrator(config)
    integrator.add_samples(DT * np.arange(501), np.ones((501, J)), np.ones((501, J)))
    integrator.update_position([0.0, 0.0, 0.2])
    integrator.update_position([0.05, 0.3, 0.2])
    integrator.update_position([0.3, 0.4, 0.21])
    totals = integrator.totals()
    assert totals.distance == pytest.approx(0.5)
    expected = totals.total("positive_mechanical_work") / (2.0 * 10.0 * 0.5)
    assert totals.cost_of_transport("positive_mechanical_work") == pytest.approx(expected)
    with pytest.raises(KeyError):
        totals.cost_of_transport("abs_torque_integral")


def test_cost_of_transport_without_distance_is_nan() -> None:
    """No distance walked gives NaN, not a division by zero."""
    totals = integrate_offline(*_record(10))
    assert math.isnan(totals.cost_of_transport())


def test_non_finite_sample_is_rejected_and_not_integrated() -> None:
    """A NaN torque raises MessageError and leaves the totals unchanged."""
    integrator = EnergyIntegrator()
    integrator.add_samples(*_record(10))
    before = integrator.totals()
    effort = np.ones(J)
    effort[4] = np.nan
    with pytest.raises(MessageError):
        integrator.add_sample(1.0, np.zeros(J), effort)
    with pytest.raises(MessageError):
        integrator.add_sample(1.0, np.zeros(J - 1), np.zeros(J - 1))
    after = integrator.totals()
    np.testing.assert_array_equal(after.by_phase, before.by_phase)
    assert after.samples == before.samples


@pytest.mark.parametrize(
    "kwargs",
    [{"expected_dt": 0.0}, {"robot_mass": -1.0}, {"gap_tolerance": float("nan")}],
)
def test_invalid_config_raises(kwargs: dict[str, float]) -> None:
    """Non-positive or non-finite settings raise ParameterError."""
    with pytest.raises(ParameterError):
        EnergyConfig(**kwargs)  # type: ignore[arg-type]


def test_invalid_motor_raises() -> None:
    """A zero torque constant is refused with a message naming it."""
    with pytest.raises(ParameterError, match="torque_constant"):
        MotorModel(torque_constant=0.0)


def test_summary_is_json_and_names_joints() -> None:
    """to_dict serialises to JSON with per-joint totals under the joint names."""
    names = tuple(f"j{k}" for k in range(J))
    integrator = EnergyIntegrator(joint_names=names)
    integrator.add_samples(*_record(20))
    summary = json.loads(json.dumps(integrator.totals().to_dict()))
    assert set(summary["per_joint"]["abs_torque_integral"]) == set(names)
    assert summary["samples"] == 20
    assert summary["cost_of_transport"]["electrical_energy"] is None


def test_zero_order_hold_sine_is_integrated_exactly() -> None:
    """A torque held per step integrates to the sum of |tau_k| dt (the offline rule)."""
    n = 2001
    times = DT * np.arange(n)
    tau = np.sin(2 * np.pi * 1.25 * times)[:, None] * np.linspace(0.1, 3.0, J)
    online = EnergyIntegrator()
    for k in range(n):
        online.add_sample(times[k], np.zeros(J), tau[k])
    exact = np.abs(tau[1:]).sum(axis=0) * DT
    np.testing.assert_allclose(online.totals().joint("abs_torque_integral"), exact, rtol=1e-12)

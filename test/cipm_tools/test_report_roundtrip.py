"""Round trip: a synthetic bag written with BagWriter, read back, integrals by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import report_synth as synth
from rosbags.highlevel import AnyReader

from cipm_core.gait.trajectory import SupportPhase
from cipm_core.robot import load_robot_description
from cipm_msgs_py import names
from cipm_tools.report import JOINT_GROUPS, load_run, phase_at, summarize


def _hand_integrals() -> dict[tuple[str, str], float]:
    """Integral of |effort| per group and phase, by plain loops over the synthetic samples."""
    samples = synth.joint_samples()
    out: dict[tuple[str, str], float] = {}
    for group, joints in JOINT_GROUPS.items():
        columns = [names.JOINT_NAMES.index(j) for j in joints]
        for phase in ("ssp", "dsp", "all"):
            total = 0.0
            for prev, k in zip(samples[:-1], samples[1:], strict=True):
                single = 150 < k <= 300
                if phase == "ssp" and not single or phase == "dsp" and single:
                    continue
                dt = (k - prev) * synth.DT
                total += sum(abs(synth.effort(k, j)) for j in columns) * dt
            out[(group, phase)] = total
    return out


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return synth.write_run_bag(tmp_path_factory.mktemp("bags") / "run_cipm")


def test_bag_opens_with_anyreader(bag: Path) -> None:
    """The bag is a rosbag2 mcap bag that AnyReader opens, with every message written."""
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert (bag / "metadata.yaml").is_file()
    assert list(bag.glob("*.mcap"))
    assert counts[names.JOINT_STATES_TOPIC] == synth.SAMPLES - 1
    assert counts[names.ODOM_TOPIC] == synth.SAMPLES
    assert counts[names.GAIT_REFERENCE_TOPIC] == 2


def test_torque_integrals_match_hand_computation(bag: Path) -> None:
    """Every group x phase integral equals the hand computation within 1e-9 N·m·s."""
    summary = summarize(load_run(bag))
    expected = _hand_integrals()
    for key, value in expected.items():
        assert summary.torque_integral[key] == pytest.approx(value, abs=1e-9), key


def test_phases_add_up_to_total(bag: Path) -> None:
    """Single-support plus double-support integral is the whole-run integral."""
    summary = summarize(load_run(bag))
    for group in JOINT_GROUPS:
        ssp, dsp, whole = (summary.torque_integral[(group, p)] for p in ("ssp", "dsp", "all"))
        assert ssp + dsp == pytest.approx(whole, rel=1e-12)


def test_phase_rule_from_reference_feet(bag: Path) -> None:
    """Samples with 0.3 s < t <= 0.6 s are left single support, all others double."""
    run = load_run(bag)
    phase = phase_at(run, run.joint_time)
    k = np.round(run.joint_time / synth.DT).astype(int)
    single = (k > 150) & (k <= 300)
    assert np.all(phase[single] == SupportPhase.LEFT)
    assert np.all(phase[~single] == SupportPhase.DOUBLE)


def test_mechanical_work_matches_hand_computation(bag: Path) -> None:
    """Integral of |tau * qdot| over all joints equals the hand computation."""
    samples = synth.joint_samples()
    expected = sum(
        sum(abs(synth.effort(k, j) * synth.velocity(k, j)) for j in range(12))
        * (k - prev)
        * synth.DT
        for prev, k in zip(samples[:-1], samples[1:], strict=True)
    )
    assert summarize(load_run(bag)).mechanical_work == pytest.approx(expected, abs=1e-9)


def test_joint_order_by_name(tmp_path: Path) -> None:
    """JointStates with the joints in another order give the same integrals."""
    a = summarize(load_run(synth.write_run_bag(tmp_path / "a")))
    b = summarize(load_run(synth.write_run_bag(tmp_path / "b", shuffled_joints=True)))
    for key, value in a.torque_integral.items():
        assert b.torque_integral[key] == pytest.approx(value, abs=1e-12)


def test_gap_counted(bag: Path) -> None:
    """The one dropped joint state shows as one gap."""
    summary = summarize(load_run(bag))
    assert summary.samples == synth.SAMPLES - 1
    assert summary.gaps == 1


def test_walk_quantities(bag: Path) -> None:
    """Distance, fall flag and mass come from /odom and /robot_description."""
    summary = summarize(load_run(bag))
    last = (synth.SAMPLES - 1) * synth.DT
    assert summary.distance == pytest.approx(synth.BASE_SPEED * last, abs=1e-12)
    assert summary.fell is False
    assert summary.max_tilt == pytest.approx(0.0, abs=1e-12)
    assert summary.robot_mass == pytest.approx(load_robot_description().total_mass)


def test_metadata_names_the_run(bag: Path) -> None:
    """Model, step length and period come from the bag's custom_data."""
    summary = summarize(load_run(bag))
    assert (summary.model, summary.step_length, summary.step_period) == ("cipm", 0.1, 0.8)

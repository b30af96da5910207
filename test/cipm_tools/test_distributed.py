"""WalkExecutor: ordered results, serial == 1 worker == 2 workers bit for bit, failures, checks.

One local cluster of each size is shared by the module (starting one takes ~1-2 s), and so
are the short walks run serially that the distributed runs are compared with.
"""

from __future__ import annotations

import hashlib
import math
import sys
import time
from collections.abc import Iterator

import cloudpickle
import numpy as np
import pytest

from cipm_core.errors import CipmError, ParameterError
from cipm_core.gait import GaitParameters, model_parameters
from cipm_core.robot.kinematics import RobotKinematics
from cipm_tools.distributed import (
    MAX_DEFAULT_WORKERS,
    ClusterError,
    WalkExecutor,
    WalkTaskError,
    default_workers,
)
from cipm_tools.offline_walk import run_walk

# The workers are spawned processes that cannot import this test module by name: send its
# functions by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

SHORT_WALKS = (("cipm", 0.2075), ("lipm", 0.205), ("cipm", 0.2), ("lipm", 0.2))


def slow_square(x: int) -> int:
    time.sleep(0.05 * (4 - x))  # the first items finish last
    return x * x


def fail_on_odd_above_two(x: int) -> int:
    if x > 2 and x % 2:
        raise ValueError(f"odd {x}")
    return x


def short_walk(item: tuple[str, float]) -> tuple[object, str, float]:
    """A 4-step offline walk: its summary, a hash of every torque sample, the |tau| sum."""
    model, size = item
    result = run_walk(model_parameters(model, size), GaitParameters(num_steps=4))
    digest = hashlib.sha256(result.joint_torques.tobytes()).hexdigest()
    return result.summary, digest, float(np.abs(result.joint_torques).sum())


@pytest.fixture(scope="module")
def serial_walks() -> list[tuple[object, str, float]]:
    """The short walks run serially, once for the tests that compare with them."""
    return WalkExecutor(0).map(short_walk, SHORT_WALKS)


@pytest.fixture(scope="module")
def one_worker() -> Iterator[WalkExecutor]:
    with WalkExecutor(1) as executor:
        yield executor


@pytest.fixture(scope="module")
def two_workers() -> Iterator[WalkExecutor]:
    with WalkExecutor(2) as executor:
        yield executor


def test_map_returns_results_in_input_order(two_workers: WalkExecutor) -> None:
    seen: list[tuple[int, int]] = []
    assert two_workers.map(slow_square, range(5), lambda i, r: seen.append((i, r))) == [
        0, 1, 4, 9, 16,
    ]
    assert sorted(seen) == [(i, i * i) for i in range(5)]
    assert two_workers.mode == "local" and two_workers.workers == 2


def test_serial_map_calls_in_order() -> None:
    seen: list[int] = []
    with WalkExecutor(0) as serial:
        assert serial.mode == "serial"
        assert serial.map(slow_square, [3, 1], lambda i, r: seen.append(i)) == [9, 1]
        assert serial.map(slow_square, []) == []
    assert seen == [0, 1]


def test_serial_one_and_two_workers_agree_bit_for_bit(
    one_worker: WalkExecutor, two_workers: WalkExecutor,
    serial_walks: list[tuple[object, str, float]],
) -> None:
    serial = serial_walks
    assert one_worker.map(short_walk, SHORT_WALKS) == serial
    assert two_workers.map(short_walk, SHORT_WALKS) == serial
    assert two_workers.map(short_walk, SHORT_WALKS[::-1]) == serial[::-1]
    assert len({digest for _, digest, _ in serial}) == len(SHORT_WALKS)  # distinct walks
    assert all(not summary.fell for summary, _, _ in serial)  # type: ignore[attr-defined]


@pytest.mark.parametrize("executor", ["serial", "two_workers"])
def test_task_error_names_the_lowest_failed_item(
    executor: str, request: pytest.FixtureRequest
) -> None:
    runner = WalkExecutor(0) if executor == "serial" else request.getfixturevalue(executor)
    with pytest.raises(WalkTaskError, match=r"task 3 \(3\) failed: ValueError: odd 3") as info:
        runner.map(fail_on_odd_above_two, range(8))
    assert (info.value.index, info.value.item) == (3, 3)
    assert isinstance(info.value.__cause__, ValueError)
    assert isinstance(info.value, CipmError)
    assert runner.map(fail_on_odd_above_two, [0, 2, 4]) == [0, 2, 4]  # still usable


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"workers": -1}, "workers"),
        ({"workers": 1.5}, "workers"),
        ({"workers": True}, "workers"),
        ({"workers": "2"}, "workers"),
        ({"scheduler_address": ""}, "scheduler address"),
        ({"scheduler_address": "tcp://host :8786"}, "scheduler address"),
        ({"workers": 2, "scheduler_address": "tcp://127.0.0.1:8786"}, "both given"),
        ({"timeout": 0.0}, "timeout"),
        ({"timeout": math.nan}, "timeout"),
    ],
)
def test_bad_parameters_raise(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        WalkExecutor(**kwargs)  # type: ignore[arg-type]


def test_defaults() -> None:
    assert 0 <= default_workers() <= MAX_DEFAULT_WORKERS
    assert WalkExecutor().workers == default_workers()
    remote = WalkExecutor(scheduler_address="tcp://127.0.0.1:8786")
    assert remote.mode == "remote" and "tcp://127.0.0.1:8786" in remote.describe()
    remote.close()  # never connected: nothing to close


def test_unreachable_scheduler_is_a_cluster_error() -> None:
    with WalkExecutor(scheduler_address="tcp://127.0.0.1:9", timeout=1.0) as executor:
        with pytest.raises(ClusterError, match="127.0.0.1:9"):
            executor.map(slow_square, [1])


def test_simulated_sweep_identical_serial_and_distributed(
    two_workers: WalkExecutor, kinematics: RobotKinematics
) -> None:
    from cipm_core.fairness import fair_heights
    from cipm_tools.experiment import PAPER_CONFIG, Walk, simulated_sweep

    walk = Walk(0.10, 0.8)
    fair = fair_heights(
        GaitParameters(step_length=0.10, step_period=0.8, num_steps=3),
        kinematics, PAPER_CONFIG.rule, ("lipm", "cipm"),
    )
    lines: list[str] = []
    serial = simulated_sweep(walk, fair, 2, 3, kinematics, lines.append)
    spread = simulated_sweep(walk, fair, 2, 3, kinematics, lines.append, two_workers)
    for name in ("heights", "lipm", "radii", "cipm"):
        np.testing.assert_array_equal(getattr(spread, name), getattr(serial, name), name)
    assert np.isfinite(serial.lipm).any() and np.isfinite(serial.cipm).any()
    assert sum("sweep S100mm_T800ms" in line for line in lines) == 2 * (
        serial.heights.size + serial.radii.size
    )


def test_rotation_sweep_identical_serial_and_distributed(
    two_workers: WalkExecutor, kinematics: RobotKinematics
) -> None:
    from cipm_tools.experiment import PAPER_CONFIG, Walk, rotation_sweep

    walk = Walk(0.10, 0.8)
    serial = rotation_sweep(walk, PAPER_CONFIG, kinematics, 3, lambda line: None, (0.0, 1.0))
    spread = rotation_sweep(
        walk, PAPER_CONFIG, kinematics, 3, lambda line: None, (0.0, 1.0), two_workers
    )
    for name in (
        "toe_off_deg", "lipm_height", "cipm_radius", "lipm_stance_knee", "cipm_stance_knee",
        "knee_ssp_ratio", "total_ratio",
    ):
        np.testing.assert_array_equal(getattr(spread, name), getattr(serial, name), name)
    assert np.all(np.isfinite(serial.total_ratio))


def test_experiment_cli_and_config_take_the_executor() -> None:
    from cipm_tools.experiment import PAPER_CONFIG, build_parser, config_from_mapping

    args = build_parser().parse_args(["--workers", "0"])
    assert (args.workers, args.scheduler) == (0, None)
    args = build_parser().parse_args(["--scheduler", "tcp://127.0.0.1:8786"])
    assert (args.workers, args.scheduler) == (None, "tcp://127.0.0.1:8786")
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"])
    config = config_from_mapping({"workers": 3})
    assert config.executor().workers == 3 and config.executor().mode == "local"
    assert config_from_mapping({"scheduler": "tcp://h:8786"}).executor().mode == "remote"
    assert PAPER_CONFIG.executor().workers == default_workers()
    with pytest.raises(ParameterError, match="workers"):
        config_from_mapping({"workers": -2})
    with pytest.raises(ParameterError, match="both given"):
        config_from_mapping({"workers": 2, "scheduler": "tcp://h:8786"})


def test_scheduler_address_runs_on_that_cluster(
    two_workers: WalkExecutor, serial_walks: list[tuple[object, str, float]]
) -> None:
    two_workers.map(slow_square, [0])  # make sure its cluster is up
    address = two_workers._cluster.scheduler_address  # a scheduler on the loopback interface
    assert address.startswith("tcp://127.0.0.1:")
    with WalkExecutor(scheduler_address=address) as remote:
        assert remote.map(short_walk, SHORT_WALKS[:2]) == serial_walks[:2]
        assert remote.mode == "remote"


def test_a_long_item_is_cut_in_the_message() -> None:
    error = WalkTaskError(7, "x" * 1000, ValueError("bad"))
    assert len(str(error)) < 400 and str(error).endswith("...) failed: ValueError: bad")
    assert error.item == "x" * 1000

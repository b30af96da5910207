"""ROS 2 test harness: node processes and a probe node, for every test that needs DDS.

Loaded by the repository's conftest.py (``pytest_plugins``); the DDS isolation itself is
``ros_env`` there (one flock-claimed ROS_DOMAIN_ID per test process).

* ``nodes``: a :class:`cipm_tools.runner.ProcessGroup`; every process it started is
  stopped with SIGINT at teardown and must exit 0 (the test fails otherwise, with its log).
* ``probe``: an in-process rclpy node in its own context, with helpers to spin until a
  condition holds, wait for topics, call services and collect messages.
* ``lockstep_walk`` (session): the energy summary of one lockstep walk through the four
  nodes (:func:`run_lockstep_walk`: CIPM, fast preset, 6 steps), run once for the tests that
  compare another run of the same configuration with it (read it, do not change it).
* :data:`CONFIG_DIR`, :func:`python_node`, :func:`run_lockstep_walk` and :class:`Probe` for
  the test modules (``from ros_harness import ...``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from cipm_tools.runner import NodeSpec, ProcessGroup, run_walk, walk_specs

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / "config"


@pytest.fixture
def nodes(ros_env: dict[str, str], tmp_path: Path) -> Iterator[ProcessGroup]:
    """Start node processes; at teardown SIGINT them and require exit code 0."""
    group = ProcessGroup(ros_env, log_dir=tmp_path / "logs")
    yield group
    codes = group.stop(timeout=15.0)
    failed = {name: code for name, code in codes.items() if code != 0}
    if failed:
        logs = "\n".join(
            f"--- {name} (exit {code}) ---\n{group.processes[name].log_text()[-4000:]}"
            for name, code in failed.items()
        )
        pytest.fail(f"nodes did not exit 0 on SIGINT: {failed}\n{logs}")


def run_lockstep_walk(ros_env: dict[str, str], out: Path) -> dict[str, Any]:
    """Walk CIPM, fast preset, 6 steps, lockstep through the four nodes; the energy summary.

    The runner must report the walk complete, with its default freeze detection (``cipm_walk
    --idle 3``: progress judged in sim time), also under a flood of messages on a loaded
    machine.
    """
    summary = out / "energy.json"
    specs = walk_specs("cipm", "fast", CONFIG_DIR, steps=6, summary_path=summary)
    result = run_walk(specs, ros_env, out / "logs", timeout=300.0)
    assert result.ok, (result.reason, result.incomplete, result.exit_codes)
    return dict(json.loads(summary.read_text()))


@pytest.fixture(scope="session")
def lockstep_walk(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory
                  ) -> dict[str, Any]:
    """The energy summary of :func:`run_lockstep_walk`, run once per test process."""
    return run_lockstep_walk(ros_env, tmp_path_factory.mktemp("lockstep_walk"))


def python_node(name: str, script: Path, *args: str) -> NodeSpec:
    """A NodeSpec that runs a Python script of the test tree with the test's interpreter."""
    return NodeSpec(name=name, command=(sys.executable, str(script), *args))


class Probe:
    """An rclpy node in its own context for observing and poking the nodes under test."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node(f"test_probe_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(
        self, condition: Callable[[], bool], timeout: float, what: str = "condition"
    ) -> None:
        """Spin until ``condition()`` is true; fail the test after ``timeout`` wall seconds."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                pytest.fail(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def spin_for(self, duration: float) -> None:
        """Spin for ``duration`` wall seconds."""
        self._spin_until_or(lambda: False, duration)

    def topic_types(self) -> dict[str, list[str]]:
        """Topic name -> types as the graph reports them."""
        return dict(self.node.get_topic_names_and_types())

    def wait_for_topics(self, expected: dict[str, str], timeout: float = 30.0) -> None:
        """Wait until every topic of ``expected`` is in the graph with that type."""

        def present() -> bool:
            types = self.topic_types()
            return all(t in types.get(name, []) for name, t in expected.items())

        self.spin_until(present, timeout, f"topics {sorted(expected)}")

    def collect(self, msg_type: Any, topic: str, qos: Any) -> list[Any]:
        """Subscribe and return the list the messages are appended to."""
        received: list[Any] = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def call(
        self,
        srv_type: Any,
        name: str,
        request: Any,
        timeout: float = 30.0,
        resend_every: float | None = None,
    ) -> Any:
        """Call a service and return its response (fails the test on timeout).

        Fast DDS drops a response when the client's response reader has not matched the
        server's writer within 100 ms of the reply (rmw_fastrtps: "client will not receive
        response"), which a loaded machine can exceed right after discovery. For a request
        whose repetition changes nothing (``resend_every``), the call sends it again at that
        period [s] until one answer arrives or ``timeout`` [s] has passed.
        """
        client = self.node.create_client(srv_type, name)
        deadline = time.monotonic() + timeout
        self.spin_until(lambda: client.service_is_ready(), timeout, f"service {name}")
        try:
            while True:
                future = client.call_async(request)
                period = deadline - time.monotonic()
                if resend_every is not None:
                    period = min(period, resend_every)
                self._spin_until_or(future.done, period)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
                if time.monotonic() >= deadline:
                    pytest.fail(f"timed out after {timeout} s waiting for response of {name}")
        finally:
            self.node.destroy_client(client)

    def _spin_until_or(self, condition: Callable[[], bool], duration: float) -> None:
        """Spin until ``condition()`` is true or ``duration`` wall seconds have passed."""
        end = time.monotonic() + duration
        while not condition() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def set_parameters(self, node_name: str, parameters: list[Any]) -> list[Any]:
        """Set parameters of a remote node through its rcl_interfaces/SetParameters service."""
        from rcl_interfaces.srv import SetParameters

        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in parameters])
        response = self.call(
            SetParameters, f"/{node_name}/set_parameters", request, resend_every=5.0
        )
        return list(response.results)

    def get_parameters(self, node_name: str, names: list[str]) -> list[Any]:
        """Read parameter values of a remote node (rcl_interfaces/GetParameters)."""
        from rcl_interfaces.srv import GetParameters

        request = GetParameters.Request(names=names)
        response = self.call(
            GetParameters, f"/{node_name}/get_parameters", request, resend_every=5.0
        )
        return list(response.values)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        import rclpy

        self.executor.shutdown(timeout_sec=0.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe(ros_env: dict[str, str]) -> Iterator[Probe]:
    """An in-process probe node on the test run's domain."""
    p = Probe()
    yield p
    p.close()

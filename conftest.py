"""Fixtures and collection rules of the whole test suite (test/).

test/ mirrors src/: ``test/<package>/`` holds the tests of ``src/<package>/``;
test/workspace/ the tests of the repository as a whole (package boundaries, node attributes,
the colcon build, the vendored tf2_msgs, the README); test/helpers/ the helper modules the
packages' tests share (on pytest's ``pythonpath``). This file sits at the repository root, not
in test/, so that test/ is never on ``sys.path``: its ``cipm_*`` folders would shadow the
installed packages of the same names.

* ``ros_env`` (session, autouse): the suite's one ROS isolation, for every test: a
  ROS_DOMAIN_ID claimed with :func:`cipm_tools.runner.claim_domain_id` (1..101, held by an
  flock for the whole run, so two concurrent runs, and the pytest-xdist workers of one run,
  never share a domain), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
  RMW_IMPLEMENTATION=rmw_fastrtps_cpp, applied to this process and returned for child
  processes. Session scope is per test process: each xdist worker claims its own domain.
* ``ros_context``: a fresh rclpy context in that domain, shut down after the test.
* ``kinematics`` (session): the project's robot model (the URDF's
  :class:`~cipm_core.robot.kinematics.RobotKinematics`), built once per test process; code
  outside fixtures (module constants, cached helpers) gets the same object from
  test/helpers/robot_model.py.
* ``nodes`` and ``probe``: the node processes and the probe node of
  test/helpers/ros_harness.py.
* ``paper_walks`` (session): the paper's 20-step offline walks, each simulated once
  (test/helpers/paper_walks.py).

Collection rules (:func:`pytest_collection_modifyitems`):

* A test that reaches ``ros_env``, ``ros_context``, ``nodes`` or ``probe`` through its own
  arguments and fixtures, or whose code uses rclpy, is marked ``ros``.
* Tests that share a non-function-scoped fixture of the test tree (a walk run once and read
  by several tests) get one ``xdist_group``, so ``--dist loadgroup`` runs them in one worker
  and the fixture is built once: a fixture of a test module groups that module's tests, a
  fixture of a conftest or helper module under test/ groups by the fixture's name.
* pytest-xdist 3.8's ``loadgroup`` tells the scheduler a test's group by appending
  ``@<group>`` to its node id, through an attribute pytest 9 no longer reads (the node id is
  ``Node._id``, a structured ``NodeId``); :func:`_group_node_ids` appends it where pytest 9
  keeps it, so that the groups do reach the scheduler.
* Test modules with a ``slow`` test are collected first (each module's tests together and in
  their order), so the parallel run hands out the long walks before the short tests.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import robot_model

from cipm_core.robot.kinematics import RobotKinematics
from cipm_tools.runner import claim_domain_id, ros_environment

pytest_plugins = ("ros_harness", "paper_walks")

_REPO = Path(__file__).resolve().parent
_TESTS = _REPO / "test"

_ISOLATION_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")
_ROS_FIXTURES = frozenset({"ros_env", "ros_context", "nodes", "probe"})
# Shared fixtures that cost nothing worth a group (every worker builds its own).
_UNGROUPED = frozenset({"ros_env", "kinematics", "model"})


@pytest.fixture(scope="session", autouse=True)
def ros_env() -> Iterator[dict[str, str]]:
    """Environment of an isolated DDS domain, also applied to this process."""
    domain, lock = claim_domain_id()
    saved = {k: os.environ.get(k) for k in (*_ISOLATION_KEYS, "ROS_LOCALHOST_ONLY")}
    env = ros_environment(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["RMW_IMPLEMENTATION"] = "rmw_fastrtps_cpp"
    env.pop("ROS_LOCALHOST_ONLY", None)
    for key in _ISOLATION_KEYS:
        os.environ[key] = env[key]
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    try:
        yield env
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        lock.close()


@pytest.fixture
def ros_context(ros_env: dict[str, str]) -> Iterator[Any]:
    """An rclpy context in the isolated domain."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        yield context
    finally:
        rclpy.shutdown(context=context)


@pytest.fixture(scope="session")
def kinematics() -> RobotKinematics:
    """The project's robot model, one per test process."""
    return robot_model.kinematics()


def _reached(item: pytest.Item) -> dict[str, Any]:
    """Fixture name -> definition of every fixture the test reaches from its own arguments."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return {}
    reached: dict[str, Any] = {}
    todo = list(info.argnames)
    while todo:
        name = todo.pop()
        if name in reached:
            continue
        definitions = info.name2fixturedefs.get(name)
        reached[name] = definitions[-1] if definitions else None
        if definitions:
            todo.extend(definitions[-1].argnames)
    return reached


def _uses_rclpy(item: pytest.Item) -> bool:
    function = getattr(item, "function", None)
    code = getattr(function, "__code__", None)
    if code is not None and "rclpy" in code.co_names:
        return True
    module = getattr(item, "module", None)
    return module is not None and "rclpy" in vars(module)


def _groups(reached: dict[str, Any]) -> set[str]:
    groups = set()
    for name, definition in reached.items():
        if definition is None or name in _UNGROUPED or definition.scope == "function":
            continue
        source = Path(inspect.getfile(definition.func)).resolve()
        if not source.is_relative_to(_TESTS):
            continue  # pytest's own (tmp_path_factory and the like) or the repository's
        if source.name.startswith("test_"):
            groups.add(source.relative_to(_REPO).as_posix())  # the module's tests
        else:
            groups.add(name)  # a conftest's or a helper module's: every test that reads it
    return groups


def _group_node_ids(items: list[pytest.Item]) -> None:
    """Give each grouped test the node id ``<id>@<group>`` that loadgroup schedules by."""
    from _pytest.nodeid import NodeId

    for item in items:
        names = sorted({str(m.args[0]) for m in item.iter_markers("xdist_group") if m.args})
        if names and "@" not in item.nodeid and isinstance(getattr(item, "_id", None), NodeId):
            item._id = NodeId.parse(f"{item.nodeid}@{'_'.join(names)}")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark ``ros`` tests, group tests that share a costly fixture, collect slow ones first."""
    for item in items:
        reached = _reached(item)
        if _ROS_FIXTURES & reached.keys() or _uses_rclpy(item):
            item.add_marker(pytest.mark.ros)
        for group in sorted(_groups(reached)):
            item.add_marker(pytest.mark.xdist_group(group))
    if getattr(config.option, "loadgroup", False):  # a worker of --dist loadgroup
        _group_node_ids(items)
    slow = {item.nodeid.split("::")[0] for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.nodeid.split("::")[0] not in slow)


"""The one ROS isolation of the test suite, shared by every test that touches DDS.

* ``ros_env`` (session): a ROS_DOMAIN_ID claimed with :func:`cipm_tools.runner.claim_domain_id`
  (1..101, held by an flock for the whole run, so two concurrent runs never share a domain),
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and RMW_IMPLEMENTATION=rmw_fastrtps_cpp, applied to
  this process and returned for child processes. test/ros makes it autouse.
* ``ros_context``: a fresh rclpy context in that domain, shut down after the test.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest

from cipm_tools.runner import claim_domain_id, ros_environment

_ISOLATION_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")


@pytest.fixture(scope="session")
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

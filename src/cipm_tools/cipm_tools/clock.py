"""The one /clock follower of the tools: an rclpy node in its own context that follows sim time.

The runner (:mod:`cipm_tools.runner`) uses it to see when a walk is over, the experiment
(:mod:`cipm_tools.experiment`) to print a progress bar, and ``bench/pipeline_bench.py`` to
record the wall time of every /clock advance. What it keeps:

* the first and the latest sim time seen, and the number of /clock messages;
* the wall time (``time.monotonic``) of the latest advance, hence idle detection: the clock
  has *moved* once it has gone past its first value (a simulator waiting for its first
  command repeats the same time), and it is idle for as long as it has not advanced since;
* optionally every advance as ``(sim time [s], wall time [s])``, and a callback per advance.

An advance is a message with a later time than every earlier one (the first message is one);
a repeated or older time (best-effort delivery may reorder) is counted but changes nothing.

It spins in the caller's thread (:meth:`ClockFollower.spin`) or in a background thread of its
own (:meth:`ClockFollower.start`). Its context never installs signal handlers, so SIGINT
reaches the caller as ``KeyboardInterrupt``.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from types import TracebackType
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from cipm_core.errors import ParameterError
from cipm_msgs_py import names
from cipm_msgs_py.convert import time_msg_to_seconds

#: Environment keys copied into this process before the context starts (rmw reads them).
ROS_ISOLATION_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")


class ClockFollower:
    """Follows /clock in an rclpy node of its own context.

    Args:
        env: Environment whose ROS_DOMAIN_ID, discovery range and RMW it uses (they are also
            set in this process's environment, where rmw reads them).
        node_name: Name of the node in the ROS graph.
        reliable: Subscribe reliably (every message, acknowledged) instead of best effort.
            Best effort does not slow the clock master down; reliable with a deep queue
            misses no advance.
        depth: Subscription queue depth (keep last) [messages], >= 1.
        record: Keep every advance in :attr:`advances`.
        on_advance: Called with the sim time [s] of every advance, in the spinning thread.
        wall_clock: Source of wall time [s] (``time.monotonic``; tests pass their own).

    Attributes:
        first_time: First /clock time seen [s] (NaN before the first message).
        latest_time: Latest (largest) /clock time seen [s] (NaN before the first message).
        messages: /clock messages received.
        advance_count: Advances seen (the first message is one).
        last_advance_wall: Wall time of the latest advance [s] (NaN before the first).
        advances: ``(sim time [s], wall time [s])`` of every advance, if ``record``.
    """

    def __init__(
        self,
        env: Mapping[str, str],
        node_name: str,
        *,
        reliable: bool = False,
        depth: int = 1,
        record: bool = False,
        on_advance: Callable[[float], None] | None = None,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if depth < 1:
            raise ParameterError(f"/clock queue depth {depth} is not allowed; it must be >= 1")
        self.first_time = math.nan
        self.latest_time = math.nan
        self.messages = 0
        self.advance_count = 0
        self.last_advance_wall = math.nan
        self.advances: list[tuple[float, float]] = []
        self._record = record
        self._on_advance = on_advance
        self._wall_clock = wall_clock
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        for key in ROS_ISOLATION_KEYS:
            if key in env:
                os.environ[key] = env[key]
        domain = env.get("ROS_DOMAIN_ID")
        self._context = Context()
        rclpy.init(
            context=self._context,
            args=[],
            domain_id=int(domain) if domain else None,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self._closed = False
        try:
            self.node = rclpy.create_node(
                node_name, context=self._context, start_parameter_services=False
            )
            self._executor = SingleThreadedExecutor(context=self._context)
            self._executor.add_node(self.node)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST,
                depth=depth,
                reliability=(
                    ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
                ),
            )
            self.node.create_subscription(Clock, names.CLOCK_TOPIC, self._on_clock, qos)
        except BaseException:
            rclpy.try_shutdown(context=self._context)
            raise

    def _on_clock(self, msg: Any) -> None:
        wall = self._wall_clock()
        t = time_msg_to_seconds(msg.clock)
        self.messages += 1
        if math.isnan(self.first_time):
            self.first_time = t
        if math.isnan(self.latest_time) or t > self.latest_time:
            self.latest_time = t
            self.last_advance_wall = wall
            self.advance_count += 1
            if self._record:
                self.advances.append((t, wall))
            if self._on_advance is not None:
                self._on_advance(t)

    @property
    def has_moved(self) -> bool:
        """The clock has gone past its first value."""
        return self.latest_time > self.first_time

    def idle_seconds(self) -> float:
        """Wall seconds since the latest advance [s] (NaN before the first message)."""
        return self._wall_clock() - self.last_advance_wall

    def spin(self, duration: float) -> None:
        """Process callbacks in this thread for about ``duration`` wall seconds.

        Args:
            duration: How long to spin [s].
        """
        deadline = time.monotonic() + duration
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            self._executor.spin_once(timeout_sec=min(remaining, 0.05))

    def start(self) -> ClockFollower:
        """Spin in a background thread until :meth:`close`; returns the follower."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._spin_thread, name=self.node.get_name(),
                                            daemon=True)
            self._thread.start()
        return self

    def _spin_thread(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.05)

    def node_names(self) -> set[str]:
        """Names of the nodes currently in the ROS graph."""
        return set(self.node.get_node_names())

    def wait_for_nodes(self, wanted: Iterable[str], timeout: float) -> set[str]:
        """Spin until every wanted node is in the graph; returns the ones still missing.

        Args:
            wanted: Node names.
            timeout: Wall seconds to wait at most [s].
        """
        deadline = time.monotonic() + timeout
        missing = set(wanted) - self.node_names()
        while missing and time.monotonic() < deadline:
            self.spin(0.1)
            missing -= self.node_names()
        return missing

    def close(self) -> None:
        """Stop the background thread, destroy the node and shut its context down (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._executor.shutdown(timeout_sec=0.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._context)

    def __enter__(self) -> ClockFollower:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

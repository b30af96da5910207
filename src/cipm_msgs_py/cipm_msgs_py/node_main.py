"""The one ``main()`` every cipm node runs: init, spin until SIGINT/SIGTERM, clean up, exit 0.

Each node module calls :func:`run_node` with its factory and, where it needs one, its own
spin loop (the simulator's lockstep loop, the energy monitor's drain) and a finishing step
(the energy monitor's summary). SIGINT and SIGTERM set a stop event instead of raising, so a
spin loop ends between two callbacks, never inside one; ``KeyboardInterrupt`` and
``ExternalShutdownException`` (rclpy shut down from elsewhere) also end the node with exit
code 0.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

#: ``spin(node, executor, stop)``: process callbacks until ``stop`` is set or rclpy stops.
SpinLoop = Callable[[Any, Any, threading.Event], None]


def spin_until_stopped(node: Any, executor: Any, stop: threading.Event) -> None:
    """The default spin loop: handle callbacks until a stop is requested.

    Args:
        node: The node (unused: the executor holds it).
        executor: A rclpy executor with the node added.
        stop: Set by SIGINT / SIGTERM.
    """
    del node
    while not stop.is_set() and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)


def run_node(
    make_node: Callable[[], Any],
    args: Sequence[str] | None = None,
    *,
    spin: SpinLoop = spin_until_stopped,
    finish: Callable[[Any], None] | None = None,
    executor_factory: Callable[[], Any] | None = None,
) -> int:
    """Run one node until SIGINT, SIGTERM or an external shutdown; return 0.

    Args:
        make_node: Creates the node, called once rclpy is initialised: the node class itself
            (each node's constructor takes ``context`` and ``parameter_overrides``).
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).
        spin: The loop that processes callbacks until the stop event is set.
        finish: Called with the node before it is destroyed, also after an error in
            ``spin`` (e.g. to write a summary).
        executor_factory: Creates the executor (after ``rclpy.init``); a
            ``SingleThreadedExecutor`` if None. A node with one callback per high-rate message
            (the energy monitor) passes rclpy's ``EventsExecutor``, which wakes once per batch
            of ready events instead of once per message.

    Returns:
        0 on a clean shutdown.
    """
    rclpy.init(
        args=list(args) if args is not None else None,
        signal_handler_options=SignalHandlerOptions.NO,
    )
    stop = threading.Event()

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = executor_factory() if executor_factory is not None else SingleThreadedExecutor()
    try:
        node = make_node()
        executor.add_node(node)
        spin(node, executor, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if finish is not None:
                finish(node)
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=0.0)
        rclpy.try_shutdown()
        # A stop signal from now on finds the node finished: it must not kill the exiting
        # process (a node that ends by itself, exit_after_walk, races its runner's SIGINT;
        # the default handler would end it by the signal, exit code -2). Python's handler is
        # not enough: interpreter finalization puts SIG_DFL back for every signal with a
        # Python handler, but leaves an ignored signal ignored. Callers that set their own
        # handlers get them back.
        for s, handler in previous.items():
            if handler in (signal.default_int_handler, signal.SIG_DFL, None):
                signal.signal(s, signal.SIG_IGN)
            else:
                signal.signal(s, handler)
    return 0

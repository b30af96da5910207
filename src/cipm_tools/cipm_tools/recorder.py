"""rosbag2 recorder node for environments without ``ros2 bag`` (console script ``cipm_record``).

It subscribes to a list of topics with ``raw=True`` (the serialized CDR bytes, no
deserialisation) and writes them with :class:`cipm_tools.bagio.BagWriter`: a rosbag2
directory, metadata version 9, storage ``mcap``, readable by ``ros2 bag``, Foxglove and
``rosbags``.

Usage::

    python -m cipm_tools.recorder -o bags/cipm_slow [--topics /joint_states /odom ...]
        [--meta cipm.model=cipm --meta cipm.step_length=0.10] [--ready-file FILE]

Behaviour:
    * Topics of known type (the contract's topics, :data:`cipm_tools.bagio.DEFAULT_TOPICS`,
      or ``/topic:pkg/msg/Type`` on the command line) are subscribed at start-up, before the
      publishers exist, so that the first messages of a lockstep run are not missed. Other
      topics are subscribed as soon as discovery shows their type.
    * QoS: the contract's profile of the topic (:data:`cipm_msgs_py.qos.TOPIC_QOS`: reliable,
      transient local for the latched and chunked topics), otherwise reliable volatile; always
      keep-last with a deep queue (``--depth``, default 10000). When discovery shows
      publishers the subscription would not match (a best-effort publisher, or a volatile one
      on a transient-local subscription), the subscription is recreated to match them, as
      ``ros2 bag record`` does.
    * Bag timestamp of a message: the recorder's ROS clock at receipt. ``use_sim_time`` is on
      by default, so this is the simulation time of the latest ``/clock`` (0 before the first
      one), the same rule as ``ros2 bag record --use-sim-time``. Stamped messages keep their
      own ``header.stamp``, which is what :mod:`cipm_tools.report` uses.
    * SIGINT or SIGTERM: the node stops taking new work, drains what is queued, closes the bag
      (``metadata.yaml`` written) and the process exits 0.
    * SIGKILL (or a crash): the bag is flushed to disk every ``--flush-period`` (0.5 s wall),
      so ``cipm_bag_recover <bag>`` (:mod:`cipm_tools.bag_recover`) makes it readable with
      every message up to the last flush.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
import rclpy.utilities
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription

from cipm_core.errors import CipmError, ParameterError
from cipm_msgs_py.qos import TOPIC_QOS
from cipm_tools.bagio import DEFAULT_TOPICS, BagWriter, TopicQos

_DRAIN_BATCH = 1000  # [messages] taken per topic per wake-up at most (keeps topics fair)


def message_class(msgtype: str) -> Any:
    """The rclpy message class of a ROS 2 type name such as ``sensor_msgs/msg/JointState``.

    Raises:
        ParameterError: The name is not ``package/msg/Type`` or the class cannot be imported.
    """
    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ParameterError(f"message type {msgtype!r} is not of the form package/msg/Type")
    try:
        module = importlib.import_module(f"{parts[0]}.msg")
        return getattr(module, parts[2])
    except (ImportError, AttributeError) as err:
        raise ParameterError(f"message type {msgtype} cannot be imported: {err}") from err


def to_rclpy_qos(qos: TopicQos) -> QoSProfile:
    """The rclpy profile of a :class:`~cipm_tools.bagio.TopicQos`."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local else DurabilityPolicy.VOLATILE
        ),
    )


def parse_topics(specs: Sequence[str]) -> dict[str, str | None]:
    """Topic specs ``/name`` or ``/name:pkg/msg/Type`` -> name -> type (None: discover it).

    A topic of the contract without a type gets its contract type.

    Raises:
        ParameterError: A name does not start with ``/``.
    """
    topics: dict[str, str | None] = {}
    for spec in specs:
        name, _, msgtype = spec.partition(":")
        if not name.startswith("/"):
            raise ParameterError(f"topic {name!r} must be an absolute name starting with '/'")
        topics[name] = msgtype or DEFAULT_TOPICS.get(name)
    return topics


def parse_meta(items: Sequence[str]) -> dict[str, str]:
    """``key=value`` strings -> dict (the bag's ``custom_data``).

    Raises:
        ParameterError: An item has no ``=`` or an empty key.
    """
    meta: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ParameterError(f"metadata item {item!r} must be key=value")
        meta[key] = value
    return meta


class RecorderNode(Node):
    """Subscribes raw to topics and writes every message to a :class:`BagWriter`.

    Args:
        writer: The open bag.
        topics: Topic name -> message type, None for a type to be discovered.
        depth: Subscription queue depth [messages].
        use_sim_time: Stamp bag messages with sim time (``/clock``) instead of system time.
        discovery_period: Period of the discovery / QoS-matching check [s] (steady clock).
        flush_period: Wall time between two flushes of the bag to disk [s]: what a SIGKILL
            can lose at most (:mod:`cipm_tools.bag_recover` reads the rest); 0 never flushes.
    """

    def __init__(
        self,
        writer: BagWriter,
        topics: Mapping[str, str | None],
        *,
        depth: int = 10000,
        use_sim_time: bool = True,
        discovery_period: float = 0.2,
        flush_period: float = 0.5,
    ) -> None:
        super().__init__(
            "cipm_recorder",
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, use_sim_time)],
            start_parameter_services=False,  # fewer entities in the wait set: faster wake-ups
        )
        self._writer = writer
        self._wanted = dict(topics)
        self._depth = depth
        self._raw_subscriptions: dict[str, Subscription] = {}
        self._qos: dict[str, TopicQos] = {}
        for topic, msgtype in self._wanted.items():
            if msgtype is not None:
                self._subscribe(topic, msgtype, self._initial_qos(topic))
        self._discovery_timer = self.create_timer(
            discovery_period, self._discover, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        if flush_period > 0.0:
            self._flush_timer = self.create_timer(
                flush_period, self._writer.flush, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    @property
    def message_count(self) -> int:
        """Number of messages written so far, all topics together."""
        return sum(self._writer.message_counts.values())

    @property
    def pending_topics(self) -> list[str]:
        """Wanted topics not subscribed yet (type still unknown)."""
        return [t for t in self._wanted if t not in self._raw_subscriptions]

    def _initial_qos(self, topic: str) -> TopicQos:
        profile = TOPIC_QOS.get(topic)
        if profile is None:
            return TopicQos(depth=self._depth)
        return TopicQos(
            reliable=profile.reliability == ReliabilityPolicy.RELIABLE,
            transient_local=profile.durability == DurabilityPolicy.TRANSIENT_LOCAL,
            depth=self._depth,
        )

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        def on_message(data: bytes) -> None:
            stamp = self.get_clock().now().nanoseconds
            self._writer.write(topic, data, stamp)
            # The executor takes one message per wake-up, and a wake-up costs far more than a
            # message (it rebuilds the wait set): take what else is queued on this topic now.
            sub = self._raw_subscriptions.get(topic)
            if sub is None:
                return
            for _ in range(_DRAIN_BATCH):
                taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    return
                self._writer.write(topic, taken[0], stamp)

        return on_message

    def _subscribe(self, topic: str, msgtype: str, qos: TopicQos) -> None:
        self._writer.add_topic(topic, msgtype, qos)
        old = self._raw_subscriptions.pop(topic, None)
        if old is not None:
            self.destroy_subscription(old)
        self._raw_subscriptions[topic] = self.create_subscription(
            message_class(msgtype), topic, self._callback(topic), to_rclpy_qos(qos), raw=True
        )
        self._qos[topic] = qos

    def _discover(self) -> None:
        types = dict(self.get_topic_names_and_types())
        for topic in self.pending_topics:
            candidates = types.get(topic, [])
            if not candidates:
                continue
            if len(candidates) > 1:
                self.get_logger().warning(
                    f"{topic} has several types {candidates}; recording {candidates[0]}"
                )
            infos = self.get_publishers_info_by_topic(topic)
            latched = bool(infos) and all(
                i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
            )
            qos = TopicQos(reliable=True, transient_local=latched, depth=self._depth)
            self._subscribe(topic, candidates[0], self._compatible_qos(topic, qos))
        for topic, qos in list(self._qos.items()):
            compatible = self._compatible_qos(topic, qos)
            if compatible != qos:
                self.get_logger().info(
                    f"{topic}: publishers offer reliable={compatible.reliable} "
                    f"transient_local={compatible.transient_local}; resubscribing to match"
                )
                self._subscribe(topic, self._writer.topics[topic], compatible)

    def _compatible_qos(self, topic: str, qos: TopicQos) -> TopicQos:
        """``qos`` weakened just enough to match every current publisher of ``topic``.

        A reliable subscription does not match a best-effort publisher, a transient-local
        subscription does not match a volatile publisher; the other way round works.
        """
        infos = self.get_publishers_info_by_topic(topic)
        reliable = qos.reliable and all(
            i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos
        )
        latched = qos.transient_local and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos
        )
        return TopicQos(reliable=reliable, transient_local=latched, depth=qos.depth)


def _spin_until_stopped(
    executor: SingleThreadedExecutor, node: RecorderNode, stop: Callable[[], bool]
) -> None:
    while not stop() and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
    # Drain: keep taking messages until three consecutive 50 ms spins bring nothing (2 s cap).
    quiet = 0
    for _ in range(40):
        before = node.message_count
        executor.spin_once(timeout_sec=0.05)
        quiet = quiet + 1 if node.message_count == before else 0
        if quiet >= 3:
            break


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface of the recorder."""
    parser = argparse.ArgumentParser(
        prog="cipm_record", description="Record ROS 2 topics into a rosbag2 bag (mcap, v9)."
    )
    parser.add_argument("-o", "--output", required=True, help="bag directory to create")
    parser.add_argument(
        "--topics",
        nargs="+",
        default=list(DEFAULT_TOPICS),
        help="topics, '/name' or '/name:pkg/msg/Type' (default: the contract's topics)",
    )
    parser.add_argument("--depth", type=int, default=10000, help="subscription queue depth")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument(
        "--meta",
        action="append",
        default=[],
        help="key=value stored in the bag's custom_data (repeatable)",
    )
    parser.add_argument(
        "--no-sim-time",
        action="store_true",
        help="stamp bag messages with system time instead of /clock",
    )
    parser.add_argument(
        "--ready-file", help="file created once the topics of known type are subscribed"
    )
    parser.add_argument(
        "--flush-period",
        type=float,
        default=0.5,
        help="wall seconds between flushes to disk: the most a SIGKILL loses (0: never)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT or SIGTERM; returns the process exit code."""
    raw_args = list(sys.argv if argv is None else ["cipm_record", *argv])
    stopping = False

    def request_stop(signum: int, frame: FrameType | None) -> None:
        nonlocal stopping
        stopping = True

    rclpy.init(args=raw_args, signal_handler_options=SignalHandlerOptions.NO)
    args = build_parser().parse_args(rclpy.utilities.remove_ros_args(raw_args)[1:])
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        topics = parse_topics(args.topics)
        writer = BagWriter(args.output, custom_data=parse_meta(args.meta), storage=args.storage)
    except CipmError as err:
        print(f"cipm_record: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    node: RecorderNode | None = None
    try:
        node = RecorderNode(
            writer,
            topics,
            depth=args.depth,
            use_sim_time=not args.no_sim_time,
            flush_period=args.flush_period,
        )
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if args.ready_file:
            Path(args.ready_file).touch()
        node.get_logger().info(f"recording {len(topics)} topics to {args.output}")
        _spin_until_stopped(executor, node, lambda: stopping)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        writer.close()
        if node is not None:
            counts = writer.message_counts
            print(
                f"cipm_record: wrote {sum(counts.values())} messages to {args.output}: "
                + ", ".join(f"{t} {n}" for t, n in counts.items()),
                file=sys.stderr,
            )
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Input subscriptions that any publisher can reach, latched history included.

A topic whose profile is transient local (``/gait/reference``, ``/joint_commands``,
``/gait/support_phase``, ``/energy/totals``) is published latched so that a node that starts
or restarts late still receives what was sent before it. A subscriber that asks for transient
local, however, never matches a volatile publisher such as ``ros2 topic pub`` or an rclpy
publisher with the default QoS profile (DDS matches a reader only with writers that offer at
least the durability it requests). :func:`subscribe_input` therefore opens two readers on such
a topic:

* the transient-local reader, which matches the suite's latched publishers and receives their
  history;
* a volatile twin (same reliability and depth), which matches every reliable publisher,
  volatile ones included.

A message from a latched publisher reaches both readers; the second copy is dropped. Copies are
paired by their serialized bytes: a message taken on one reader cancels one identical message
still expected on the other, so a message is handed to the callback exactly once however the
executor orders the two readers, and a volatile publisher's message (which reaches only the
twin) is never mistaken for a copy. Both readers take serialized messages; the callback gets the
bytes (``raw=True``) or the deserialized message. The latched reader's "incompatible QoS" event
for a volatile publisher (which rclpy logs as a warning by default) is logged at debug level:
the twin reads that publisher.
"""

from __future__ import annotations

import zlib
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription

from cipm_msgs_py.qos import reader_qos_for

_PENDING_LIMIT = 1024  # copies remembered per reader; a latched history is at most 64 deep

_Key = tuple[int, int, int]


def _key(data: bytes) -> _Key:
    return len(data), zlib.crc32(data), zlib.adler32(data)


class CopyPairing:
    """Hands each message on to its callback once when it may arrive on two readers.

    Args:
        callback: Called with each message's serialized bytes once.
    """

    def __init__(self, callback: Callable[[bytes], None]) -> None:
        self._callback = callback
        # reader -> copies the other reader has handed on and this reader has yet to see
        self._expected: tuple[OrderedDict[_Key, int], OrderedDict[_Key, int]] = (
            OrderedDict(),
            OrderedDict(),
        )
        self.dropped = 0

    def receive(self, reader: int, data: bytes) -> None:
        """A message taken on ``reader`` (0 or 1).

        Args:
            reader: Which of the two readers took it.
            data: Its serialized bytes.
        """
        key = _key(data)
        mine = self._expected[reader]
        count = mine.get(key, 0)
        if count:
            if count == 1:
                del mine[key]
            else:
                mine[key] = count - 1
            self.dropped += 1
            return
        other = self._expected[1 - reader]
        other[key] = other.get(key, 0) + 1
        other.move_to_end(key)
        while len(other) > _PENDING_LIMIT:
            other.popitem(last=False)  # a copy that never came (volatile publisher)
        self._callback(data)


def subscribe_input(
    node: Node,
    msg_type: Any,
    topic: str,
    callback: Callable[[Any], None],
    *,
    raw: bool = False,
    qos: QoSProfile | None = None,
    on_take: Callable[[], None] | None = None,
) -> list[Subscription]:
    """Subscribe to an input topic so that every reliable publisher reaches the callback.

    Args:
        node: The subscribing node.
        msg_type: Message class of the topic.
        topic: Topic name (a cipm topic unless ``qos`` is given).
        callback: Called once per message, with its bytes (``raw``) or the message.
        raw: Hand over serialized bytes instead of a message object.
        qos: The reader profile; by default :func:`cipm_msgs_py.qos.reader_qos_for` of
            ``topic``.
        on_take: Called for every message either reader takes, dropped copies included
            (a node that drains its queues counts with it).

    Returns:
        The subscriptions: one for a volatile topic, the latched reader and its volatile twin
        for a transient-local one.
    """
    profile = qos if qos is not None else reader_qos_for(topic)
    if profile.durability != DurabilityPolicy.TRANSIENT_LOCAL:
        take = callback
        if on_take is not None:
            counted = on_take

            def take(msg: Any) -> None:
                counted()
                callback(msg)

        return [node.create_subscription(msg_type, topic, take, profile, raw=raw)]

    def hand_on(data: bytes) -> None:
        callback(data if raw else deserialize_message(data, msg_type))

    pairing = CopyPairing(hand_on)
    logger = node.get_logger()

    def volatile_publisher(_info: Any) -> None:
        # Not a fault (rclpy's default handler warns): the twin takes this publisher's messages.
        logger.debug(f"a volatile publisher on {topic} is read through the volatile twin")

    def receive(reader: int, data: Any) -> None:  # bytes: both readers are raw
        if on_take is not None:
            on_take()
        pairing.receive(reader, data)

    twin = QoSProfile(
        history=profile.history,
        depth=profile.depth,
        reliability=profile.reliability,
        durability=DurabilityPolicy.VOLATILE,
    )
    return [
        node.create_subscription(
            msg_type, topic, lambda data: receive(0, data), profile, raw=True,
            event_callbacks=SubscriptionEventCallbacks(incompatible_qos=volatile_publisher),
        ),
        node.create_subscription(
            msg_type, topic, lambda data: receive(1, data), twin, raw=True
        ),
    ]

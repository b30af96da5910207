"""Writing rosbag2 bags from serialized messages, without rclpy (the ``rosbags`` library).

The recorder node (:mod:`cipm_tools.recorder`) hands the CDR bytes an rclpy
subscription with ``raw=True`` delivers to a :class:`BagWriter`; tests and tools can do the
same with bytes from ``rosbags`` serialisation. The bags are rosbag2 directories, metadata
version 9, storage ``mcap`` (the Jazzy default), so ``ros2 bag info``, Foxglove and
``rosbags.highlevel.AnyReader`` open them.

Timestamps: the bag timestamp of a message is chosen by the caller (the recorder uses its ROS
clock at receipt, which is sim time under ``use_sim_time``, exactly as
``ros2 bag record --use-sim-time`` does). The analysis in :mod:`cipm_tools.report` never
relies on bag timestamps for stamped messages: it uses ``header.stamp``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import yaml
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from cipm_core.errors import ParameterError, SimulationError
from cipm_msgs_py import names

#: Topics recorded by default and their types: every topic of the contract (docs/contract.md).
#: Knowing the types lets the recorder subscribe before the publishers exist, so that no
#: message of a lockstep run is missed.
DEFAULT_TOPICS: Mapping[str, str] = dict(names.TOPIC_TYPES)

_INFINITE_TIME = QosTime(sec=9223372036, nsec=854775807)  # RMW_DURATION_INFINITE

#: Written next to the storage file when the bag opens: its ``custom_data``, so a bag whose
#: writer was killed (no ``metadata.yaml``) keeps it for :mod:`cipm_tools.bag_recover`.
CUSTOM_DATA_FILE = "cipm_custom_data.yaml"


def jazzy_typestore() -> Typestore:
    """The ``rosbags`` type store of ROS 2 Jazzy (message definitions and type hashes)."""
    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class TopicQos:
    """The QoS a topic is recorded with, stored in the bag as its offered QoS.

    Attributes:
        reliable: Reliable (True) or best-effort (False) delivery.
        transient_local: Transient-local (latched) durability instead of volatile.
        depth: Queue depth of the subscription (keep-last history) [messages].
    """

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10000  # [messages]

    def __post_init__(self) -> None:
        if self.depth < 1:
            raise ParameterError(f"QoS depth {self.depth} is not allowed; it must be >= 1")

    def to_rosbags(self) -> Qos:
        """The same profile as a ``rosbags`` :class:`Qos` (for the bag metadata)."""
        return Qos(
            history=QosHistory.KEEP_LAST,
            depth=self.depth,
            reliability=QosReliability.RELIABLE if self.reliable else QosReliability.BEST_EFFORT,
            durability=(
                QosDurability.TRANSIENT_LOCAL if self.transient_local else QosDurability.VOLATILE
            ),
            deadline=_INFINITE_TIME,
            lifespan=_INFINITE_TIME,
            liveliness=QosLiveliness.AUTOMATIC,
            liveliness_lease_duration=_INFINITE_TIME,
            avoid_ros_namespace_conventions=False,
        )


class BagWriter:
    """A rosbag2 bag (mcap storage, metadata version 9) written from serialized messages.

    Use it as a context manager, or call :meth:`close` (idempotent). A topic is added once
    with its type and QoS; messages are CDR bytes with a bag timestamp in nanoseconds.

    Args:
        path: Bag directory to create; it must not exist.
        custom_data: String key/values stored in ``metadata.yaml`` (``custom_data``), e.g. the
            model and step parameters of the run (see :data:`cipm_tools.report.META_KEYS`).
        storage: ``"mcap"`` (default, the Jazzy default) or ``"sqlite3"``.

    Raises:
        SimulationError: The bag directory exists already.
        ParameterError: Unknown storage.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        custom_data: Mapping[str, str] | None = None,
        storage: str = "mcap",
    ) -> None:
        plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise ParameterError(f"storage {storage!r} is unknown; allowed: mcap, sqlite3")
        self.path = Path(path)
        if self.path.exists():
            raise SimulationError(f"bag {self.path} exists already; choose a new directory")
        self._typestore = jazzy_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=plugins[storage])
        custom = {str(k): str(v) for k, v in (custom_data or {}).items()}
        for key, value in custom.items():
            self._writer.set_custom_data(key, value)
        self._writer.open()
        (self.path / CUSTOM_DATA_FILE).write_text(yaml.safe_dump(custom), encoding="utf-8")
        self._storage = storage
        self._connections: dict[str, Connection] = {}
        self._counts: dict[str, int] = {}
        self._closed = False

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of every topic added so far."""
        return {topic: conn.msgtype for topic, conn in self._connections.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        """Topic name -> number of messages written so far."""
        return dict(self._counts)

    def has_topic(self, topic: str) -> bool:
        """Whether ``topic`` was added."""
        return topic in self._connections

    def add_topic(self, topic: str, msgtype: str, qos: TopicQos | None = None) -> None:
        """Add a topic (a connection) to the bag.

        Args:
            topic: Topic name, e.g. ``/joint_states``.
            msgtype: ROS 2 type name, e.g. ``sensor_msgs/msg/JointState``.
            qos: QoS stored as the topic's offered QoS; reliable, volatile if None.

        Raises:
            ParameterError: The topic exists with another type, or the type is not a ROS 2
                Jazzy message type known to ``rosbags``.
        """
        if topic in self._connections:
            have = self._connections[topic].msgtype
            if have != msgtype:
                raise ParameterError(f"topic {topic} is recorded as {have}; cannot add {msgtype}")
            return
        if msgtype not in self._typestore.fielddefs:
            raise ParameterError(
                f"message type {msgtype} of {topic} is not a ROS 2 Jazzy standard type; "
                "the recorder only knows the standard types (rosbags ROS2_JAZZY store)"
            )
        qos = qos if qos is not None else TopicQos()
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self._typestore, offered_qos_profiles=[qos.to_rosbags()]
        )
        self._counts[topic] = 0

    def write(self, topic: str, data: bytes | memoryview, timestamp_ns: int) -> None:
        """Write one serialized (CDR) message.

        Args:
            topic: A topic added with :meth:`add_topic`.
            data: The CDR bytes, encapsulation header included.
            timestamp_ns: Bag timestamp [ns].

        Raises:
            ParameterError: Unknown topic or negative timestamp.
            SimulationError: The bag is closed.
        """
        if self._closed:
            raise SimulationError(f"bag {self.path} is closed; cannot write to {topic}")
        conn = self._connections.get(topic)
        if conn is None:
            raise ParameterError(f"topic {topic} was not added to bag {self.path}")
        if timestamp_ns < 0:
            raise ParameterError(f"bag timestamp {timestamp_ns} ns is negative; must be >= 0")
        self._writer.write(conn, int(timestamp_ns), bytes(data))
        self._counts[topic] += 1

    def flush(self) -> None:
        """Put every message written so far on disk as complete records.

        With mcap storage the pending chunk is closed (a chunk record with its message
        index) and the file flushed, so a writer killed after this call loses nothing written
        before it: :mod:`cipm_tools.bag_recover` reads the file up to its last complete
        record. A no-op for a closed bag and for sqlite3 (which commits per message).

        Raises:
            SimulationError: If the storage file cannot be written.
        """
        if self._closed or self._storage != "mcap":
            return
        # rosbags (0.11) has no public flush: close its pending chunk and flush its file.
        storage: Any = self._writer.storage
        try:
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
        except OSError as error:
            raise SimulationError(f"cannot flush bag {self.path}: {error}") from error

    def close(self) -> None:
        """Flush and close the bag, writing ``metadata.yaml``. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self._writer.close()

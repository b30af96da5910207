"""Recover a rosbag2 mcap bag whose writer died (console script ``cipm_bag_recover``).

A recorder killed with SIGKILL leaves its bag directory without ``metadata.yaml`` and its
mcap file without summary and footer, so no reader opens it, although every chunk written
before the kill is complete in the file. :func:`recover_bag` does what ``ros2 bag reindex``
does for such a bag, for this project's bags: it reads the mcap file record by record up to
the last complete record (schemas, channels and messages, inside chunks or not; a truncated
last record is dropped), writes them in file order to a new bag with the same topics, types,
offered QoS and ``custom_data`` (kept in :data:`cipm_tools.bagio.CUSTOM_DATA_FILE`), and puts
it in place of the damaged one, which is kept as ``<bag>.damaged``. The recorder flushes its
chunks every ``--flush-period`` (0.5 s), so at most that much is lost.

Usage::

    cipm_bag_recover results/my_bag [more bags ...]

Exit codes: 0 every bag recovered (or already complete), 2 an error (the reason on stderr).
"""

from __future__ import annotations

import argparse
import struct
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cipm_core.errors import CipmError, MessageError
from cipm_tools.bagio import CUSTOM_DATA_FILE, BagWriter, TopicQos

_MAGIC = b"\x89MCAP0\r\n"
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END = 1, 2, 3, 4, 5, 6, 15


@dataclass
class McapContent:
    """What the complete records of an mcap file hold.

    Attributes:
        schemas: Schema id -> message type name (``pkg/msg/Type``).
        channels: Channel id -> (topic, schema id, channel metadata).
        messages: ``(channel id, log time [ns], CDR bytes)`` in file order.
        complete: Whether the file ended with its footer (it was closed properly).
        dropped_bytes: Bytes after the last complete record (a record cut by the kill).
    """

    schemas: dict[int, str] = field(default_factory=dict)
    channels: dict[int, tuple[str, int, dict[str, str]]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)
    complete: bool = False
    dropped_bytes: int = 0


class _Reader:
    """Little-endian fields of an mcap record."""

    def __init__(self, data: bytes) -> None:
        self.data, self.offset = data, 0

    def take(self, size: int) -> bytes:
        if self.offset + size > len(self.data):
            raise MessageError("mcap record is shorter than its fields")
        out = self.data[self.offset : self.offset + size]
        self.offset += size
        return out

    def uint(self, size: int) -> int:
        return int.from_bytes(self.take(size), "little")

    def string(self) -> str:
        return self.take(self.uint(4)).decode("utf-8")


def _channel_metadata(reader: _Reader) -> dict[str, str]:
    block = _Reader(reader.take(reader.uint(4)))
    pairs: dict[str, str] = {}
    while block.offset < len(block.data):
        key = block.string()
        pairs[key] = block.string()
    return pairs


def _records(data: bytes, content: McapContent, nested: bool) -> int:
    """Read the records of ``data`` into ``content``; return where the complete ones end."""
    offset = 0
    while offset + 9 <= len(data):
        opcode = data[offset]
        (length,) = struct.unpack_from("<Q", data, offset + 1)
        end = offset + 9 + length
        if end > len(data):
            break  # cut by the kill
        body = _Reader(data[offset + 9 : end])
        if opcode == _SCHEMA:
            schema_id = body.uint(2)
            content.schemas[schema_id] = body.string()
        elif opcode == _CHANNEL:
            channel_id, schema_id = body.uint(2), body.uint(2)
            topic = body.string()
            body.string()  # message encoding: cdr
            content.channels[channel_id] = (topic, schema_id, _channel_metadata(body))
        elif opcode == _MESSAGE:
            channel_id = body.uint(2)
            body.take(4)  # sequence
            log_time = body.uint(8)
            body.take(8)  # publish time
            content.messages.append((channel_id, log_time, body.data[body.offset :]))
        elif opcode == _CHUNK and not nested:
            body.take(8 + 8 + 8 + 4)  # start, end, uncompressed size, crc
            compression = body.string()
            if compression:
                raise MessageError(
                    f"mcap chunk compression {compression!r} is not supported; the recorder"
                    " writes uncompressed chunks"
                )
            records = body.take(body.uint(8))
            _records(records, content, nested=True)
        elif opcode == _FOOTER and not nested:
            content.complete = True
        offset = end
    return offset


def read_mcap(path: str | Path) -> McapContent:
    """The complete records of an mcap file, also of one whose writer died.

    Raises:
        MessageError: Not an mcap file, or compressed chunks.
    """
    data = Path(path).read_bytes()
    if not data.startswith(_MAGIC):
        raise MessageError(f"{path} is not an mcap file (no mcap magic)")
    content = McapContent()
    body = data[len(_MAGIC) :]
    if body.endswith(_MAGIC):
        body = body[: -len(_MAGIC)]
    end = _records(body, content, nested=False)
    content.dropped_bytes = len(body) - end
    return content


def _qos(metadata: dict[str, str]) -> TopicQos:
    """The offered QoS a channel was recorded with (reliable volatile if unreadable)."""
    try:
        profiles: Any = yaml.safe_load(metadata.get("offered_qos_profiles", "")) or []
        profile = profiles[0]
        # rosbag2 writes the policies by name (Jazzy) or by number (1 reliable, 1 latched).
        reliability = str(profile.get("reliability", "reliable")).lower()
        durability = str(profile.get("durability", "volatile")).lower()
        return TopicQos(
            reliable=reliability in ("reliable", "1"),
            transient_local=durability in ("transient_local", "1"),
            depth=max(1, int(profile.get("depth", 10000))),
        )
    except (yaml.YAMLError, IndexError, KeyError, TypeError, ValueError, AttributeError):
        return TopicQos()


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_bag` did.

    Attributes:
        bag: The bag directory (now readable).
        damaged: Where the original directory was kept, None if the bag was complete.
        messages: Messages in the recovered bag.
        dropped_bytes: Bytes of the damaged file after its last complete record.
    """

    bag: Path
    damaged: Path | None
    messages: int
    dropped_bytes: int


def recover_bag(bag: str | Path) -> Recovery:
    """Make a bag whose writer died readable again, in place.

    Args:
        bag: The bag directory (one ``*.mcap`` file, no ``metadata.yaml``).

    Returns:
        What was recovered. A bag that has its ``metadata.yaml`` is left as it is.

    Raises:
        MessageError: No mcap file, several, or an unreadable one.
        CipmError: The new bag cannot be written.
    """
    bag = Path(bag)
    if (bag / "metadata.yaml").is_file():
        return Recovery(bag, None, -1, 0)
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise MessageError(f"{bag} must hold exactly one .mcap file to recover; found {files}")
    content = read_mcap(files[0])
    custom_file = bag / CUSTOM_DATA_FILE
    custom = yaml.safe_load(custom_file.read_text()) if custom_file.is_file() else {}
    # Written under the bag's own name (the storage file is named after its directory).
    staging = bag.parent / f".{bag.name}.recovering" / bag.name
    damaged = bag.with_name(bag.name + ".damaged")
    for path in (staging.parent, damaged):
        if path.exists():
            raise MessageError(f"{path} exists already; move it away before recovering {bag}")
    staging.parent.mkdir()
    with BagWriter(staging, custom_data=custom or {}) as writer:
        for topic, schema_id, metadata in content.channels.values():
            writer.add_topic(topic, content.schemas[schema_id], _qos(metadata))
        for channel_id, log_time, data in content.messages:
            writer.write(content.channels[channel_id][0], data, log_time)
    bag.rename(damaged)
    staging.rename(bag)
    staging.parent.rmdir()
    return Recovery(bag, damaged, len(content.messages), content.dropped_bytes)


def main(argv: Sequence[str] | None = None) -> int:
    """Recover the bags given on the command line; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="cipm_bag_recover",
        description="Make rosbag2 mcap bags whose recorder died readable (like ros2 bag reindex).",
    )
    parser.add_argument("bags", nargs="+", help="bag directories")
    args = parser.parse_args(argv)
    for bag in args.bags:
        try:
            result = recover_bag(bag)
        except (CipmError, OSError) as error:
            print(f"cipm_bag_recover: {bag}: {error}", file=sys.stderr)
            return 2
        if result.damaged is None:
            print(f"{bag}: complete (metadata.yaml present), left as it is")
        else:
            print(
                f"{bag}: recovered {result.messages} messages ({result.dropped_bytes} bytes of a"
                f" cut record dropped); the original is in {result.damaged}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""MCAP files written the way rosbag2 writes them, and read back (no rclpy).

Writing (:class:`Ros2McapWriter`) follows ``rosbag2_storage_mcap`` (ROS 2 Jazzy):

* header profile ``ros2``; messages are the serialized CDR bytes (``cdr``);
* one schema per message type, encoding ``ros2msg``, whose data is the *complete*
  message definition: the type's ``.msg`` text, then every dependency (depth
  first, each once) preceded by a line of 80 ``=`` and ``MSG: pkg/Name``, as
  ``rosbag2_cpp::LocalMessageDefinitionSource`` builds it from the installed
  ``share/<pkg>/msg/*.msg`` files (found through ``AMENT_PREFIX_PATH``);
* channel metadata ``offered_qos_profiles`` (YAML sequence of the publishers'
  QoS, rosbag2 metadata version 9: policies as strings, durations as
  ``{sec, nsec}``) and ``topic_type_hash``;
* a ``rosbag2`` metadata record (``serialized_metadata``: the bag metadata YAML,
  and ``ROS_DISTRO``) written when the file is closed;
* small chunks written through to the OS at once, so a recorder killed with
  SIGKILL loses at most the chunk it was filling (the complete chunks before it
  stay readable with :func:`iter_messages`, which stops at a truncated tail).

Reading: :func:`iter_messages` (decoded with ``mcap_ros2``), :func:`read_channels`
(topic, type, QoS, message count), :func:`parse_qos_profiles`.

Recovery: :func:`recover` rewrites a file cut by a crash (no summary, no footer,
a partial last chunk; ``rosbags`` refuses it: "File end magic is invalid") as a
complete one: schemas, channels with their QoS metadata, every complete message,
the ``rosbag2`` record, summary and footer (``reactive-stepping recover``).
:func:`is_cut` tells such a file.
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.timing import NS_PER_S

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"
ROS_DISTRO = "jazzy"
ROSBAG2_METADATA_NAME = "rosbag2"
ROSBAG2_METADATA_VERSION = 9  # rosbag2 Jazzy: QoS policies serialized as strings
LIBRARY = "reactive_stepping.recording.mcap_io"
DEFAULT_CHUNK_SIZE = 256 * 1024  # [bytes] ~1 s of the bridge's topics
DEFINITION_DELIMITER = "=" * 80 + "\n"
_MAX_DEFINITION_DEPTH = 50  # as ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH
_RECORD_PREFIX = struct.Struct("<BQ")  # opcode, record length [bytes]
_MAGIC_SIZE = 8  # [bytes]
INFINITE_DURATION_NS = 2**63 - 1  # RMW_DURATION_INFINITE [ns]

_PRIMITIVE_TYPES = frozenset(
    ["bool", "byte", "char", "float32", "float64", "string"]
    + [f"{sign}int{bits}" for sign in ("", "u") for bits in (8, 16, 32, 64)]
)
# Field types of a .msg file ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), as rosbag2 parses them.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_TYPE_NAME = re.compile(
    r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:([a-zA-Z][a-zA-Z0-9_]*)/)?([a-zA-Z][a-zA-Z0-9_]*)$"
)


# --------------------------------------------------------------------------- definitions


def _split_type_name(type_name: str) -> tuple[str, str, str]:
    """``"pkg/msg/Name"`` or ``"pkg/Name"`` -> (package, namespace, name)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise InvalidInputError("type_name", type_name, "expected 'pkg/msg/Name' or 'pkg/Name'")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def _share_dir(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, LookupError) as exc:
        prefixes = os.environ.get("AMENT_PREFIX_PATH", "")
        raise InvalidInputError(
            "package", package, f"not found in AMENT_PREFIX_PATH={prefixes!r}"
        ) from exc


def _msg_text(type_name: str) -> tuple[str, str]:
    """The ``.msg`` text of a type and its package name."""
    package, namespace, name = _split_type_name(type_name)
    path = _share_dir(package) / namespace / f"{name}.msg"
    if not path.is_file():
        raise InvalidInputError("type_name", type_name, f"no message definition file {path}")
    return path.read_text(), package


def _msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types, sorted (rosbag2's std::set); bare names get the package."""
    deps: set[str] = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        type_name = match.group(1)
        if type_name in _PRIMITIVE_TYPES:
            continue
        deps.add(type_name if "/" in type_name else f"{package}/{type_name}")
    return sorted(deps)


def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of a type, exactly as rosbag2 stores it.

    Args:
        type_name: ``"sensor_msgs/msg/JointState"`` (or ``"sensor_msgs/JointState"``).

    Returns:
        The type's ``.msg`` text followed by each dependency, depth first and
        once, each preceded by ``"\\n" + 80 "=" + "\\nMSG: pkg/Name\\n"``.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise InvalidInputError("type_name", type_name, "message definition nests too deep")
        text, package = _msg_text(name)
        result = text
        for dep in _msg_dependencies(text, package):
            if dep in seen:
                continue
            seen.add(dep)
            result += "\n" + DEFINITION_DELIMITER + f"MSG: {dep}\n" + append(dep, depth - 1)
        return result

    return append(type_name, _MAX_DEFINITION_DEPTH)


# --------------------------------------------------------------------------- QoS


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile, as rosbag2 serializes it (policy names of rmw).

    Durations are in nanoseconds; :data:`INFINITE_DURATION_NS` is "infinite"
    and 0 is "unspecified/default".
    """

    history: str = "keep_last"  # keep_last | keep_all | system_default | unknown
    depth: int = 10
    reliability: str = "reliable"  # reliable | best_effort | system_default | best_available
    durability: str = "volatile"  # volatile | transient_local | system_default | best_available
    deadline_ns: int = INFINITE_DURATION_NS  # [ns]
    lifespan_ns: int = INFINITE_DURATION_NS  # [ns]
    liveliness: str = "automatic"  # automatic | manual_by_topic | system_default
    liveliness_lease_duration_ns: int = INFINITE_DURATION_NS  # [ns]
    avoid_ros_namespace_conventions: bool = False


def _duration_yaml(ns: int) -> dict[str, int]:
    sec, nsec = divmod(int(ns), NS_PER_S)
    return {"sec": sec, "nsec": nsec}


def _duration_ns(node: Any, key: str) -> int:
    if not isinstance(node, dict) or "sec" not in node or "nsec" not in node:
        raise InvalidInputError(key, node, "expected {sec: .., nsec: ..}")
    return int(node["sec"]) * NS_PER_S + int(node["nsec"])


def qos_profiles_to_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` channel metadata string (rosbag2 metadata version 9)."""
    nodes = [
        {
            "history": p.history,
            "depth": int(p.depth),
            "reliability": p.reliability,
            "durability": p.durability,
            "deadline": _duration_yaml(p.deadline_ns),
            "lifespan": _duration_yaml(p.lifespan_ns),
            "liveliness": p.liveliness,
            "liveliness_lease_duration": _duration_yaml(p.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(p.avoid_ros_namespace_conventions),
        }
        for p in profiles
    ]
    return yaml.safe_dump(nodes, sort_keys=False, default_flow_style=False) if nodes else ""


# Integer policy values of rosbag2 metadata versions < 9 (rmw enums).
_LEGACY_POLICIES = {
    "history": ("system_default", "keep_last", "keep_all"),
    "reliability": ("system_default", "reliable", "best_effort"),
    "durability": ("system_default", "transient_local", "volatile"),
    "liveliness": ("system_default", "automatic", "manual_by_node", "manual_by_topic"),
}


def _policy(node: dict[str, Any], key: str) -> str:
    value = node.get(key)
    if isinstance(value, int) and not isinstance(value, bool):
        names = _LEGACY_POLICIES[key]
        return names[value] if 0 <= value < len(names) else "unknown"
    if not isinstance(value, str):
        raise InvalidInputError(f"offered_qos_profiles.{key}", value, "expected a policy name")
    return value


def parse_qos_profiles(text: str) -> list[QosProfile]:
    """Parse an ``offered_qos_profiles`` string (both string and legacy integer policies)."""
    if not text.strip():
        return []
    try:
        nodes = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InvalidInputError("offered_qos_profiles", text, f"malformed YAML: {exc}") from exc
    if not isinstance(nodes, list):
        raise InvalidInputError("offered_qos_profiles", text, "expected a YAML sequence")
    out = []
    for node in nodes:
        if not isinstance(node, dict):
            raise InvalidInputError("offered_qos_profiles", node, "expected a mapping per profile")
        out.append(
            QosProfile(
                history=_policy(node, "history"),
                depth=int(node.get("depth", 0)),
                reliability=_policy(node, "reliability"),
                durability=_policy(node, "durability"),
                deadline_ns=_duration_ns(node.get("deadline"), "deadline"),
                lifespan_ns=_duration_ns(node.get("lifespan"), "lifespan"),
                liveliness=_policy(node, "liveliness"),
                liveliness_lease_duration_ns=_duration_ns(
                    node.get("liveliness_lease_duration"), "liveliness_lease_duration"
                ),
                avoid_ros_namespace_conventions=bool(
                    node.get("avoid_ros_namespace_conventions", False)
                ),
            )
        )
    return out


# --------------------------------------------------------------------------- writing


class _WriteThroughFile:
    """A binary file whose every write goes straight to the OS (no user-space buffer).

    ``mcap.writer.Writer`` writes a chunk as a few large writes when it is
    complete, so a process killed mid-chunk leaves every earlier chunk on disk.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered."""

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str
    count: int = 0


_COMPRESSION = {
    "none": CompressionType.NONE,
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
}


class Ros2McapWriter:
    """Writes serialized ROS 2 messages to an MCAP file, as rosbag2's MCAP storage does.

    Args:
        path: Output file (``run.mcap``); parent directories are created.
        chunk_size: Uncompressed chunk size [bytes] after which a chunk is written.
        compression: ``"none"`` (rosbag2's default), ``"zstd"`` or ``"lz4"``.
        custom_data: Strings stored in the ``rosbag2`` metadata record's ``custom_data``.

    Use :meth:`add_topic` once per topic, :meth:`write` per message, :meth:`close`
    (or the context manager) to write the summary and the ``rosbag2`` record.
    """

    def __init__(
        self,
        path: str | Path,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "none",
        custom_data: dict[str, str] | None = None,
    ) -> None:
        if compression not in _COMPRESSION:
            raise InvalidInputError(
                "compression", compression, f"must be one of {sorted(_COMPRESSION)}"
            )
        if chunk_size <= 0:
            raise InvalidInputError("chunk_size", chunk_size, "must be > 0 [bytes]")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = _WriteThroughFile(self.path)
        self._writer = Writer(
            self._file,  # type: ignore[arg-type]  # duck-typed stream
            chunk_size=chunk_size,
            compression=_COMPRESSION[compression],
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._custom_data = dict(custom_data or {})
        self._start_ns: int | None = None
        self._end_ns = 0
        self._closed = False

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> type name of the registered topics."""
        return {t.name: t.type_name for t in self._topics.values()}

    def message_count(self, topic: str | None = None) -> int:
        """Messages written so far (on one topic, or all)."""
        if topic is not None:
            return self._topics[topic].count if topic in self._topics else 0
        return sum(t.count for t in self._topics.values())

    def add_topic(
        self,
        topic: str,
        type_name: str,
        offered_qos: Sequence[QosProfile] = (),
        type_hash: str = "",
        definition: str | None = None,
    ) -> None:
        """Register a topic (schema once per type, one channel per topic).

        Args:
            topic: Fully qualified topic name.
            type_name: ``"pkg/msg/Name"``.
            offered_qos: The QoS profiles its publishers offer.
            type_hash: ``RIHS01_...`` type hash, when known.
            definition: Complete ros2msg definition; built from the installed
                ``.msg`` files when None.
        """
        self._check_open()
        if topic in self._topics:
            return
        _split_type_name(type_name)
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            text = message_definition(type_name) if definition is None else definition
            schema_id = self._writer.register_schema(type_name, SCHEMA_ENCODING, text.encode())
            self._schemas[type_name] = schema_id
        qos_yaml = qos_profiles_to_yaml(offered_qos)
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding=MESSAGE_ENCODING,
            schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash},
        )
        self._topics[topic] = _Topic(topic, type_name, channel_id, qos_yaml, type_hash)

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialized (CDR) message of a registered topic.

        Args:
            topic: A topic registered with :meth:`add_topic`.
            data: CDR bytes, as received by a raw subscription.
            log_time_ns: Receive time [ns].
            publish_time_ns: Send time [ns] (defaults to the receive time).
            sequence: Publisher sequence number, if known.
        """
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise InvalidInputError("topic", topic, "not registered with add_topic()")
        if log_time_ns < 0:
            raise InvalidInputError("log_time_ns", log_time_ns, "must be >= 0 [ns]")
        self._writer.add_message(
            channel_id=entry.channel_id,
            log_time=int(log_time_ns),
            data=bytes(data),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=sequence,
        )
        entry.count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = int(log_time_ns)
        self._end_ns = max(self._end_ns, int(log_time_ns))

    def bag_metadata(self) -> dict[str, Any]:
        """The rosbag2 ``BagMetadata`` (version 9) of what was written so far."""
        start = self._start_ns or 0
        duration = self._end_ns - start if self._start_ns is not None else 0
        count = self.message_count()
        topics = [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type_name,
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": yaml.safe_load(t.qos_yaml) if t.qos_yaml else [],
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in self._topics.values()
        ]
        return {
            "version": ROSBAG2_METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [
                {
                    "path": self.path.name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": self._custom_data,
            "ros_distro": ROS_DISTRO,
        }

    def set_custom_data(self, custom_data: dict[str, str]) -> None:
        """Replace the ``custom_data`` of the ``rosbag2`` record written at close."""
        self._custom_data = dict(custom_data)

    def close(self) -> None:
        """Write the last chunk, the ``rosbag2`` metadata record and the summary. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            serialized = yaml.safe_dump(
                self.bag_metadata(), sort_keys=False, default_flow_style=False
            )
            self._writer.add_metadata(
                ROSBAG2_METADATA_NAME, {"serialized_metadata": serialized, "ROS_DISTRO": ROS_DISTRO}
            )
            self._writer.finish()
        finally:
            self._file.close()

    def _check_open(self) -> None:
        if self._closed:
            raise InvalidInputError("writer", str(self.path), "already closed")

    def __enter__(self) -> Ros2McapWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class ChannelInfo:
    """A recorded topic."""

    topic: str
    type_name: str
    message_encoding: str
    schema_encoding: str
    schema_text: str
    offered_qos: list[QosProfile]
    metadata: dict[str, str]
    message_count: int


@dataclass(frozen=True)
class RecordedMessage:
    """One message read back: raw bytes, timestamps, and the decoded object (if decoded)."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    decoded: Any = field(default=None, compare=False)


@dataclass
class McapContents:
    """Everything of a (possibly truncated) MCAP file except the messages."""

    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    message_counts: dict[int, int] = field(default_factory=dict)
    complete: bool = False  # True when the footer (and trailing magic) was read
    truncated_bytes: int = 0  # bytes after the last complete record


def _complete_prefix(data: bytes) -> tuple[bytes, bool]:
    """``data`` cut after its last complete top-level record; whether the file is complete."""
    pos = _MAGIC_SIZE
    while pos + _RECORD_PREFIX.size <= len(data):
        _, length = _RECORD_PREFIX.unpack_from(data, pos)
        end = pos + _RECORD_PREFIX.size + length
        if end > len(data):
            break
        pos = end
    complete = (
        len(data) >= pos + _MAGIC_SIZE and data[pos : pos + _MAGIC_SIZE] == data[:_MAGIC_SIZE]
    )
    return (data if complete else data[:pos]), complete


def _records(path: Path, contents: McapContents) -> Iterator[Message]:
    raw = path.read_bytes()
    if len(raw) < _MAGIC_SIZE:
        raise InvalidInputError("mcap", str(path), f"only {len(raw)} bytes: not an MCAP file")
    data, complete = _complete_prefix(raw)
    contents.complete = complete
    contents.truncated_bytes = len(raw) - len(data)
    import io

    reader = StreamReader(io.BytesIO(data), skip_magic=False)
    try:
        for record in reader.records:
            if isinstance(record, Header):
                contents.profile, contents.library = record.profile, record.library
            elif isinstance(record, Schema):
                contents.schemas[record.id] = record
            elif isinstance(record, Channel):
                contents.channels[record.id] = record
            elif isinstance(record, Metadata):
                contents.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Message):
                contents.message_counts[record.channel_id] = (
                    contents.message_counts.get(record.channel_id, 0) + 1
                )
                yield record
    except McapError:
        if complete:
            raise
        # a truncated file: the records up to the last complete one were read


def read_contents(path: str | Path) -> McapContents:
    """Header, schemas, channels, metadata and per-channel message counts (reads the whole file)."""
    contents = McapContents()
    for _ in _records(Path(path), contents):
        pass
    return contents


def read_channels(path: str | Path) -> list[ChannelInfo]:
    """The recorded topics with their type, QoS and message count."""
    contents = read_contents(path)
    out = []
    for cid, ch in sorted(contents.channels.items()):
        schema = contents.schemas.get(ch.schema_id)
        out.append(
            ChannelInfo(
                topic=ch.topic,
                type_name=schema.name if schema else "",
                message_encoding=ch.message_encoding,
                schema_encoding=schema.encoding if schema else "",
                schema_text=schema.data.decode() if schema else "",
                offered_qos=parse_qos_profiles(ch.metadata.get("offered_qos_profiles", "")),
                metadata=dict(ch.metadata),
                message_count=contents.message_counts.get(cid, 0),
            )
        )
    return out


def iter_messages(
    path: str | Path, topics: Iterable[str] | None = None, decode: bool = True
) -> Iterator[RecordedMessage]:
    """Messages in file order, optionally only of ``topics``, decoded with ``mcap_ros2``.

    Works on a truncated file (a killed recorder): it yields the messages of
    every complete chunk and stops.
    """
    from mcap_ros2.decoder import DecoderFactory

    wanted = set(topics) if topics is not None else None
    contents = McapContents()
    factory = DecoderFactory()
    for msg in _records(Path(path), contents):
        channel = contents.channels.get(msg.channel_id)
        if channel is None:
            raise InvalidInputError(
                "mcap", str(path), f"message on unknown channel {msg.channel_id}"
            )
        if wanted is not None and channel.topic not in wanted:
            continue
        schema = contents.schemas.get(channel.schema_id)
        decoded = None
        if decode and schema is not None:
            decoder = factory.decoder_for(channel.message_encoding, schema)
            decoded = decoder(msg.data) if decoder is not None else None
        yield RecordedMessage(
            topic=channel.topic,
            type_name=schema.name if schema else "",
            log_time_ns=msg.log_time,
            publish_time_ns=msg.publish_time,
            sequence=msg.sequence,
            data=bytes(msg.data),
            decoded=decoded,
        )


def bag_metadata(path: str | Path) -> dict[str, Any] | None:
    """The parsed ``serialized_metadata`` of the ``rosbag2`` record, or None if absent."""
    record = read_contents(path).metadata.get(ROSBAG2_METADATA_NAME)
    if record is None or "serialized_metadata" not in record:
        return None
    doc = yaml.safe_load(record["serialized_metadata"])
    return doc if isinstance(doc, dict) else None


# --------------------------------------------------------------------------- recovery


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` kept of a recording (times from the messages' log times)."""

    source: Path
    output: Path
    was_complete: bool  # the source already had its summary and footer
    messages: int  # complete messages kept
    topics: int  # channels kept
    start_ns: int  # first log time [ns] (0 when no message)
    end_ns: int  # last log time [ns]
    dropped_bytes: int  # bytes after the last complete record (the cut chunk)

    @property
    def duration(self) -> float:
        """Time span of the kept messages [s]."""
        return (self.end_ns - self.start_ns) * 1e-9

    def describe(self) -> str:
        """One line for people."""
        state = "was already complete" if self.was_complete else "was cut"
        return (
            f"{self.source} {state}: kept {self.messages} messages on {self.topics} topics, "
            f"{self.duration:.3f} s (log time {self.start_ns * 1e-9:.3f} .. "
            f"{self.end_ns * 1e-9:.3f} s), dropped {self.dropped_bytes} bytes of an "
            f"incomplete tail -> {self.output}"
        )


def recovered_path(path: str | Path) -> Path:
    """Default output of :func:`recover`: ``CUT.mcap`` -> ``CUT.recovered.mcap``."""
    p = Path(path)
    return p.with_name(f"{p.stem}.recovered{p.suffix or '.mcap'}")


def is_cut(path: str | Path) -> bool:
    """True when an MCAP file lacks its summary and footer (its writer was killed)."""
    raw = Path(path).read_bytes()
    if len(raw) < _MAGIC_SIZE:
        return True
    return not _complete_prefix(raw)[1]


def cut_notice(path: str | Path) -> str:
    """The line ``replay`` and ``report`` print for a cut file."""
    return (
        f"{path} is cut (no summary or footer: its recorder was killed); reading its complete "
        f"messages. `reactive-stepping recover {path}` rewrites it as a complete MCAP that "
        "any reader opens"
    )


def recover(
    path: str | Path, out: str | Path | None = None, chunk_size: int = DEFAULT_CHUNK_SIZE
) -> RecoveryReport:
    """Rewrite a recording cut by a crash as a complete rosbag2-profile MCAP.

    Every schema and channel (with its ``offered_qos_profiles`` and type hash) and
    every complete message of the source are written, in order, with their log and
    publish times and sequence numbers, then the ``rosbag2`` metadata record, the
    summary and the footer. A chunk cut in the middle is dropped (its bytes are
    reported); nothing else is.

    Args:
        path: The cut (or complete) ``.mcap`` file.
        out: Output file (default :func:`recovered_path`); never the source itself.

    Raises:
        InvalidInputError: not an MCAP file, or ``out`` is the source.
    """
    src = Path(path)
    dst = recovered_path(src) if out is None else Path(out)
    if dst.resolve() == src.resolve():
        raise InvalidInputError("out", str(dst), "must differ from the recording to recover")
    contents = McapContents()
    written: dict[int, str] = {}  # channel id -> topic registered in the output
    start_ns: int | None = None
    end_ns = 0
    messages = 0
    tmp = dst.with_name(dst.name + ".part")
    try:
        with Ros2McapWriter(tmp, chunk_size=chunk_size) as writer:
            for msg in _records(src, contents):
                topic = written.get(msg.channel_id)
                if topic is None:
                    channel = contents.channels.get(msg.channel_id)
                    if channel is None:
                        continue  # its channel record was in the cut tail
                    schema = contents.schemas.get(channel.schema_id)
                    if schema is None:
                        continue
                    writer.add_topic(
                        channel.topic,
                        schema.name,
                        parse_qos_profiles(channel.metadata.get("offered_qos_profiles", "")),
                        type_hash=channel.metadata.get("topic_type_hash", ""),
                        definition=schema.data.decode(),
                    )
                    topic = written[msg.channel_id] = channel.topic
                writer.write(topic, msg.data, msg.log_time, msg.publish_time, msg.sequence)
                messages += 1
                start_ns = msg.log_time if start_ns is None else min(start_ns, msg.log_time)
                end_ns = max(end_ns, msg.log_time)
            # Channels without a complete message stay listed (a rosbag2 topic with 0 messages).
            for cid, channel in sorted(contents.channels.items()):
                schema = contents.schemas.get(channel.schema_id)
                if cid not in written and schema is not None:
                    writer.add_topic(
                        channel.topic,
                        schema.name,
                        parse_qos_profiles(channel.metadata.get("offered_qos_profiles", "")),
                        type_hash=channel.metadata.get("topic_type_hash", ""),
                        definition=schema.data.decode(),
                    )
                    written[cid] = channel.topic
            old = bag_metadata_of(contents)
            custom = dict(old.get("custom_data") or {}) if old else {}
            custom["recovered_from"] = src.name
            writer.set_custom_data({str(k): str(v) for k, v in custom.items()})
        os.replace(tmp, dst)
    finally:
        if tmp.exists():
            tmp.unlink()
    return RecoveryReport(
        source=src,
        output=dst,
        was_complete=contents.complete,
        messages=messages,
        topics=len(written),
        start_ns=start_ns or 0,
        end_ns=end_ns,
        dropped_bytes=contents.truncated_bytes,
    )


def bag_metadata_of(contents: McapContents) -> dict[str, Any] | None:
    """The parsed ``rosbag2`` metadata record of read contents, or None if absent."""
    record = contents.metadata.get(ROSBAG2_METADATA_NAME)
    if record is None or "serialized_metadata" not in record:
        return None
    doc = yaml.safe_load(record["serialized_metadata"])
    return doc if isinstance(doc, dict) else None

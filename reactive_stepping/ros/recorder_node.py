"""``recorder_node``: records topics to MCAP the way ``ros2 bag record -s mcap`` does.

Topics (default: all, discovered while running) are received with raw
subscriptions (``create_subscription(..., raw=True)``), so messages are stored
as the serialized CDR bytes that were sent, and written through
:class:`reactive_stepping.recording.mcap_io.Ros2McapWriter` (schemas with the full
``ros2msg`` definitions, ``offered_qos_profiles`` per channel, a ``rosbag2``
metadata record). SIGINT/SIGTERM finalize the file; a SIGKILL loses at most the
chunk being filled.

Usage::

    recorder_node -o run.mcap [TOPIC ...] [--ros-args -p use_sim_time:=true]

Parameters (also settable with ``-p``): ``output`` (file), ``topics`` (list,
empty = all), ``exclude`` (list), ``chunk_size`` [bytes], ``compression``
(none|zstd|lz4), ``discovery_period`` [s], ``depth`` (subscription queue).
The subscription QoS adapts to the publishers' offers as rosbag2 does: reliable
if every publisher is reliable, transient_local if every one is.

:class:`Recorder` is the same recorder for use inside another process (the
``run --transport ros`` runner).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.utilities import remove_ros_args

from reactive_stepping.recording.mcap_io import DEFAULT_CHUNK_SIZE, QosProfile, Ros2McapWriter
from reactive_stepping.ros.node_main import (
    init_without_signal_handlers,
    spin_until_shutdown,
    stop_on_signals,
)

NODE_NAME = "recorder_node"
DEFAULT_DEPTH = 1000  # subscription queue: a lockstep burst must not be dropped
DEFAULT_DISCOVERY_PERIOD = 0.1  # [s]
SPIN_TIMEOUT = 0.05  # [s] longest executor wait: a stop request is seen this fast


def _policy_name(policy: Any) -> str:
    name = getattr(policy, "name", str(policy))
    return str(name).lower()


def qos_profile_from_rclpy(qos: QoSProfile) -> QosProfile:
    """The serializable form of an rclpy QoS profile (policy names of rmw, durations in ns)."""
    return QosProfile(
        history=_policy_name(qos.history),
        depth=int(qos.depth),
        reliability=_policy_name(qos.reliability),
        durability=_policy_name(qos.durability),
        deadline_ns=int(qos.deadline.nanoseconds),
        lifespan_ns=int(qos.lifespan.nanoseconds),
        liveliness=_policy_name(qos.liveliness),
        liveliness_lease_duration_ns=int(qos.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(qos.avoid_ros_namespace_conventions),
    )


def rclpy_qos_from_profile(profile: QosProfile) -> QoSProfile:
    """An rclpy QoS profile from a recorded one (for republishing, like ``ros2 bag play``).

    A recorded depth of 0 (depth is not part of DDS discovery) becomes
    :data:`DEFAULT_DEPTH`; zero durations stay "unspecified".
    """
    from rclpy.duration import Duration
    from rclpy.qos import LivelinessPolicy

    def policy(enum: Any, name: str) -> Any:
        try:
            return enum[name.upper()]
        except KeyError:
            return enum.SYSTEM_DEFAULT

    return QoSProfile(
        history=policy(HistoryPolicy, profile.history),
        depth=profile.depth if profile.depth > 0 else DEFAULT_DEPTH,
        reliability=policy(ReliabilityPolicy, profile.reliability),
        durability=policy(DurabilityPolicy, profile.durability),
        deadline=Duration(nanoseconds=profile.deadline_ns),
        lifespan=Duration(nanoseconds=profile.lifespan_ns),
        liveliness=policy(LivelinessPolicy, profile.liveliness),
        liveliness_lease_duration=Duration(nanoseconds=profile.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def request_qos_for_offers(offers: Sequence[QoSProfile], depth: int = DEFAULT_DEPTH) -> QoSProfile:
    """A subscription QoS compatible with every offer (rosbag2's adapt_request_to_offers)."""
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def message_class(type_name: str) -> Any:
    """The Python class of ``"pkg/msg/Name"``."""
    parts = type_name.split("/")
    if len(parts) != 3:
        raise ValueError(f"type name {type_name!r}: expected 'pkg/msg/Name'")
    module = importlib.import_module(f"{parts[0]}.{parts[1]}")
    return getattr(module, parts[2])


class Recorder:
    """Records topics of ``node``'s graph to ``writer`` (thread-safe; close() finalizes).

    Args:
        node: The node that owns the subscriptions (its clock stamps log times:
            use ``use_sim_time`` to record in simulated time).
        writer: Where messages go.
        topics: Topics to record; None records every topic discovered.
        exclude: Topics never recorded.
        discovery_period: How often the graph is scanned for new topics [s].
        depth: Subscription queue depth.
    """

    def __init__(
        self,
        node: Node,
        writer: Ros2McapWriter,
        topics: Sequence[str] | None = None,
        exclude: Sequence[str] = (),
        discovery_period: float = DEFAULT_DISCOVERY_PERIOD,
        depth: int = DEFAULT_DEPTH,
    ) -> None:
        self._node = node
        self._writer = writer
        self._wanted = set(topics) if topics else None
        self._exclude = set(exclude)
        self._depth = depth
        self._lock = threading.Lock()
        self._subscriptions: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._closed = False
        self._warned_types: set[str] = set()
        self.discover()
        # Discovery runs on wall time: with use_sim_time the node's clock stands still until /clock.
        self._timer = node.create_timer(
            discovery_period, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    @property
    def subscribed_topics(self) -> list[str]:
        """Topics currently recorded."""
        with self._lock:
            return sorted(self._subscriptions)

    def counts(self) -> dict[str, int]:
        """Messages recorded per topic."""
        with self._lock:
            return dict(self._counts)

    def matched_publishers(self, topic: str) -> int:
        """Publishers matched to the recorder's subscription of ``topic`` (0 if not subscribed)."""
        with self._lock:
            sub = self._subscriptions.get(topic)
        return int(sub.get_publisher_count()) if sub is not None else 0

    def discover(self) -> None:
        """Subscribe to topics that appeared since the last scan."""
        if self._closed:
            return
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._exclude:
                continue
            if self._wanted is not None and topic not in self._wanted:
                continue
            if len(types) != 1:
                self._warn_once(
                    topic, f"topic {topic} has {len(types)} types {types}: not recorded"
                )
                continue
            infos: list[TopicEndpointInfo] = self._node.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            self._subscribe(topic, types[0], infos)

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned_types:
            self._warned_types.add(key)
            self._node.get_logger().warning(text)

    def _subscribe(self, topic: str, type_name: str, infos: list[TopicEndpointInfo]) -> None:
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            self._warn_once(
                topic, f"topic {topic}: type {type_name} not importable ({exc}): not recorded"
            )
            return
        offers = [info.qos_profile for info in infos]
        type_hash = str(infos[0].topic_type_hash) if infos else ""
        with self._lock:
            if self._closed:
                return
            try:
                self._writer.add_topic(
                    topic,
                    type_name,
                    [qos_profile_from_rclpy(q) for q in offers],
                    type_hash=type_hash,
                )
            except Exception as exc:
                self._warn_once(topic, f"topic {topic}: cannot register {type_name}: {exc}")
                return
            self._counts[topic] = 0

        def on_message(data: bytes, info: dict[str, Any], topic: str = topic) -> None:
            self._on_message(topic, data, info)

        # rclpy passes (data, message_info) to a two-argument callback; its stub knows one.
        callback = cast(Callable[[bytes], None], on_message)
        sub = self._node.create_subscription(
            cls, topic, callback, request_qos_for_offers(offers, self._depth), raw=True
        )
        with self._lock:
            self._subscriptions[topic] = sub
        self._node.get_logger().debug(f"recording {topic} [{type_name}]")

    def _on_message(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        log_time = self._node.get_clock().now().nanoseconds
        publish_time = (
            int(info.get("source_timestamp", log_time)) if isinstance(info, dict) else log_time
        )
        with self._lock:
            if self._closed:
                return
            self._writer.write(topic, data, log_time, publish_time)
            self._counts[topic] += 1

    def close(self) -> None:
        """Stop recording and finalize the file (summary, rosbag2 metadata). Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._writer.close()
        self._timer.cancel()
        for sub in list(self._subscriptions.values()):
            self._node.destroy_subscription(sub)


def _parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog=NODE_NAME, description="record topics to MCAP (rosbag2 layout)"
    )
    parser.add_argument("-o", "--output", default=None, help="output MCAP file")
    parser.add_argument("topics", nargs="*", help="topics to record (default: all)")
    return parser.parse_args(list(argv))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``recorder_node``."""
    args_in = list(sys.argv if argv is None else argv)
    init_without_signal_handlers(args_in)
    cli = _parse_args(remove_ros_args(args_in)[1:])
    node = Node(NODE_NAME)
    output = node.declare_parameter("output", cli.output or "recording.mcap").value
    topics = node.declare_parameter("topics", list(cli.topics) or [""]).value
    exclude = node.declare_parameter("exclude", [""]).value
    chunk_size = node.declare_parameter("chunk_size", DEFAULT_CHUNK_SIZE).value
    compression = node.declare_parameter("compression", "none").value
    period = node.declare_parameter("discovery_period", DEFAULT_DISCOVERY_PERIOD).value
    depth = node.declare_parameter("depth", DEFAULT_DEPTH).value
    stop = stop_on_signals()  # the file is finalized between callbacks, never inside one
    writer = Ros2McapWriter(Path(output), chunk_size=int(chunk_size), compression=str(compression))
    recorder = Recorder(
        node,
        writer,
        topics=[t for t in topics if t] or None,
        exclude=[t for t in exclude if t],
        discovery_period=float(period),
        depth=int(depth),
    )
    node.get_logger().info(f"recording to {output}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        spin_until_shutdown(executor, stop, timeout=SPIN_TIMEOUT)
    finally:
        recorder.close()
        counts = recorder.counts()
        node.get_logger().info(f"closed {output}: {sum(counts.values())} messages {counts}")
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

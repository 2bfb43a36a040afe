"""Republish an MCAP recording over ROS 2, like ``ros2 bag play`` (a node-level tool: uses rclpy).

What is published
    Every recorded channel of encoding ``cdr`` that has messages (optionally only
    the ``topics`` asked for), as the recorded serialized bytes (``publish(bytes)``:
    no decode, no re-encode), with a publisher per topic whose QoS is the one the
    recording's publishers offered (channel metadata ``offered_qos_profiles``,
    see :func:`replay_qos`). The message class is imported from the schema name
    (``"pkg/msg/Name"`` -> ``pkg.msg.Name``); a topic whose type does not import
    is skipped with a warning.

Timing
    A message logged at ``log_time`` is published at wall time
    ``wall_start + (log_time - first_log_time) / rate`` (:func:`wall_offset_s`),
    messages in log-time order (stable for equal times). When the player falls
    behind it publishes at once without moving the anchor, so the average rate
    stays exact. ``loop`` restarts at the first message once the last is out
    (``/clock`` then jumps back to the start, as with ``ros2 bag play --loop``).
    The messages to play are held in memory (the MCAP reader reads the whole file).

``/clock`` (default on; the choice documented here)
    Like ``ros2 bag play --clock``, the player publishes ``/clock``
    (rosgraph_msgs/Clock) with the *playback time*, i.e. the recording's log
    time: once at every recorded instant, just before that instant's messages
    (a ``use_sim_time`` subscriber never receives a message from its future),
    and at ``clock_rate`` [Hz, wall] while the recording has a longer gap.
    A recorded ``/clock`` channel is then **not** republished: two publishers
    of ``/clock`` with different values would make time jump back and forth.
    In a recording made with ``use_sim_time`` (``reactive-stepping run``) the
    log times are the recorder's simulated time when it received each
    message, so the generated clock is the recorded one delayed by the
    recorder's receive latency (a stand run: median 5 ms, at most 70 ms). With
    ``clock=False`` nothing is generated and a recorded ``/clock`` is
    republished as an ordinary topic (exactly one ``/clock`` either way). The
    generated ``/clock`` uses the recorded ``/clock`` QoS when there is one,
    else reliable / volatile / keep_last :data:`DEFAULT_DEPTH` (reliable is
    matched by both reliable and best-effort subscribers, e.g. rclpy's
    time source).

Before playing, the player can wait until every publisher has
``wait_for_subscribers`` matched subscriptions (discovery takes 1-2 s) and,
after the first instant, until reliable subscribers acknowledged it (a matched
count only proves that the player found the readers, not that they found the
player: see :meth:`Player.play`); the schedule starts after that handshake.
After the last message it waits (bounded) for the acknowledgements, so a short
replay is not cut off by the process exiting. Limitations: the recording is
held in memory; messages of non-``cdr`` channels or of types that do not import
are skipped with a warning.
"""

from __future__ import annotations

import importlib
import logging
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.recording.mcap_io import (
    INFINITE_DURATION_NS,
    MESSAGE_ENCODING,
    ChannelInfo,
    QosProfile,
    iter_messages,
    read_channels,
)
from reactive_stepping.timing import NS_PER_S

LOG = logging.getLogger(__name__)

NODE_NAME = "replay"
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
# Depth used when the recording does not know it: DDS discovery does not carry
# history/depth, so recorders store history "unknown" and depth 0. 100 samples
# hold 0.1 s of a 1 kHz topic for a subscriber that lags.
DEFAULT_DEPTH = 100
DEFAULT_RATE = 1.0  # playback speed factor [-]
DEFAULT_CLOCK_RATE = 40.0  # [Hz] /clock during gaps of the recording (ros2 bag play's default)
DEFAULT_WAIT_TIMEOUT = 30.0  # [s] waiting for subscribers, then play anyway
MIN_LOOP_PERIOD = 0.1  # [s] wall: shortest pass with --loop (a recording of one instant)
HANDSHAKE_TIMEOUT = 5.0  # [s] > Fast DDS's heartbeat period (3 s): a late reader asks by then
ACK_TIMEOUT = 2.0  # [s] waiting for reliable subscribers to acknowledge the last messages
_MAX_SLEEP = 0.05  # [s] longest single sleep: stop requests are seen within this

_RELIABILITY = {
    "reliable": ReliabilityPolicy.RELIABLE,
    "best_effort": ReliabilityPolicy.BEST_EFFORT,
    "system_default": ReliabilityPolicy.SYSTEM_DEFAULT,
    "best_available": ReliabilityPolicy.BEST_AVAILABLE,
}
_DURABILITY = {
    "volatile": DurabilityPolicy.VOLATILE,
    "transient_local": DurabilityPolicy.TRANSIENT_LOCAL,
    "system_default": DurabilityPolicy.SYSTEM_DEFAULT,
    "best_available": DurabilityPolicy.BEST_AVAILABLE,
}
_LIVELINESS = {
    "automatic": LivelinessPolicy.AUTOMATIC,
    "manual_by_topic": LivelinessPolicy.MANUAL_BY_TOPIC,
    "system_default": LivelinessPolicy.SYSTEM_DEFAULT,
    "best_available": LivelinessPolicy.BEST_AVAILABLE,
}


# --------------------------------------------------------------------------- pure helpers


def message_class(type_name: str) -> Any:
    """The Python message class of a schema name: ``"pkg/msg/Name"`` (or ``"pkg/Name"``).

    Raises:
        InvalidInputError: The name is malformed or the class does not import.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise InvalidInputError("type_name", type_name, "expected 'pkg/msg/Name'")
    package, namespace, name = parts
    try:
        module = importlib.import_module(f"{package}.{namespace}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise InvalidInputError("type_name", type_name, f"cannot import: {exc}") from exc


def _duration(ns: int) -> Duration:
    return Duration(nanoseconds=min(int(ns), INFINITE_DURATION_NS))


def _to_rclpy(profile: QosProfile) -> QoSProfile:
    if profile.history == "keep_all":
        history, depth = HistoryPolicy.KEEP_ALL, DEFAULT_DEPTH  # depth unused by keep_all
    elif profile.history == "keep_last" and profile.depth > 0:
        history, depth = HistoryPolicy.KEEP_LAST, int(profile.depth)
    else:  # "unknown" / "system_default" or depth 0: not known (DDS discovery does not carry it)
        history, depth = HistoryPolicy.KEEP_LAST, DEFAULT_DEPTH
    return QoSProfile(
        history=history,
        depth=depth,
        reliability=_RELIABILITY.get(profile.reliability, ReliabilityPolicy.RELIABLE),
        durability=_DURABILITY.get(profile.durability, DurabilityPolicy.VOLATILE),
        deadline=_duration(profile.deadline_ns),
        lifespan=_duration(profile.lifespan_ns),
        liveliness=_LIVELINESS.get(profile.liveliness, LivelinessPolicy.AUTOMATIC),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def default_qos() -> QoSProfile:
    """The QoS of a topic recorded without ``offered_qos_profiles``: reliable, volatile."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=DEFAULT_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


def replay_qos(offered: Sequence[QosProfile]) -> QoSProfile:
    """The QoS the player offers for a topic recorded with publishers that offered ``offered``.

    * no recorded profile: :func:`default_qos`;
    * one profile, or all equal: that profile (history ``unknown`` / depth 0, as
      recorded from DDS discovery, become keep_last :data:`DEFAULT_DEPTH`);
    * differing profiles (several publishers): the first one, strengthened so
      that every subscriber that matched one of the recorded publishers matches
      the player: reliable if any was reliable, transient_local if any was,
      the largest depth.
    """
    if not offered:
        return default_qos()
    qos = _to_rclpy(offered[0])
    if all(p == offered[0] for p in offered[1:]):
        return qos
    if any(p.reliability == "reliable" for p in offered):
        qos.reliability = ReliabilityPolicy.RELIABLE
    if any(p.durability == "transient_local" for p in offered):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    qos.depth = max(_to_rclpy(p).depth for p in offered)
    return qos


def check_rates(rate: float, clock_rate: float) -> None:
    """Refuse a playback rate [-] or ``/clock`` rate [Hz] that is not finite and > 0."""
    if not (math.isfinite(rate) and rate > 0.0):
        raise InvalidInputError("rate", rate, "must be finite and > 0 [-]")
    if not (math.isfinite(clock_rate) and clock_rate > 0.0):
        raise InvalidInputError("clock_rate", clock_rate, "must be finite and > 0 [Hz]")


def wall_offset_s(log_time_ns: int, start_ns: int, rate: float) -> float:
    """Wall time [s] after the start at which a message logged at ``log_time_ns`` is due."""
    return (log_time_ns - start_ns) / NS_PER_S / rate


# --------------------------------------------------------------------------- the recording


@dataclass(frozen=True)
class ReplayTopic:
    """A topic to republish: its channel and the QoS the player offers."""

    channel: ChannelInfo
    qos: QoSProfile


@dataclass
class Recording:
    """The messages to play, in log-time order, and their topics."""

    topics: dict[str, ReplayTopic]
    messages: list[tuple[int, str, bytes]]  # (log_time [ns], topic, CDR bytes)
    clock_qos: QoSProfile | None  # QoS of a generated /clock; None: no /clock generated

    @property
    def start_ns(self) -> int:
        """First log time [ns]."""
        return self.messages[0][0] if self.messages else 0

    @property
    def end_ns(self) -> int:
        """Last log time [ns]."""
        return self.messages[-1][0] if self.messages else 0

    @property
    def duration_s(self) -> float:
        """Recorded span [s] between the first and the last message."""
        return (self.end_ns - self.start_ns) / NS_PER_S


def load_recording(
    path: str | Path, topics: Sequence[str] | None = None, clock: bool = True
) -> Recording:
    """Read the channels and messages of ``path`` to replay.

    Args:
        path: MCAP file written the rosbag2 way (:mod:`reactive_stepping.recording.mcap_io`).
        topics: Only these topics (None: every recorded topic).
        clock: Whether the player generates ``/clock``; then a recorded
            ``/clock`` is left out (see the module docstring).

    Raises:
        InvalidInputError: A requested topic is not in the recording, or
            nothing is left to play.
    """
    channels = {c.topic: c for c in read_channels(path)}
    if topics:
        missing = sorted(set(topics) - set(channels))
        if missing:
            raise InvalidInputError(
                "topics", missing, f"not in {path}; recorded: {sorted(channels)}"
            )
        wanted = set(topics)
    else:
        wanted = set(channels)
    recorded_clock = channels.get(CLOCK_TOPIC)
    clock_qos = None
    if clock:
        wanted.discard(CLOCK_TOPIC)
        clock_qos = replay_qos(recorded_clock.offered_qos) if recorded_clock else default_qos()
    selected: dict[str, ReplayTopic] = {}
    for name in sorted(wanted):
        channel = channels[name]
        if channel.message_count == 0:
            LOG.debug("%s: no messages recorded, not advertised", name)
            continue
        if channel.message_encoding != MESSAGE_ENCODING:
            LOG.warning(
                "%s: message encoding %r is not %r: skipped",
                name,
                channel.message_encoding,
                MESSAGE_ENCODING,
            )
            continue
        selected[name] = ReplayTopic(channel, replay_qos(channel.offered_qos))
    messages = [
        (m.log_time_ns, m.topic, m.data)
        for m in iter_messages(path, topics=list(selected), decode=False)
    ]
    messages.sort(key=lambda entry: entry[0])  # stable: file order among equal log times
    if not messages:
        hint = (
            " (a recorded /clock is replaced by the generated one; --no-clock republishes it)"
            if clock and recorded_clock is not None
            else ""
        )
        raise InvalidInputError(
            "mcap", str(path), f"no messages to replay on {sorted(wanted)}{hint}"
        )
    return Recording(selected, messages, clock_qos)


# --------------------------------------------------------------------------- the player


@dataclass
class ReplayStats:
    """What a replay published."""

    published: dict[str, int] = field(default_factory=dict)  # per topic
    clock_ticks: int = 0
    passes: int = 0  # complete passes through the recording
    wall_duration_s: float = 0.0  # [s] first to last publication
    recorded_duration_s: float = 0.0  # [s] log-time span played
    late_max_s: float = 0.0  # [s] largest delay of a publication behind its due time
    handshake_s: float = 0.0  # [s] wait for the first messages' acknowledgement

    @property
    def achieved_rate(self) -> float:
        """Recorded time played per wall second [-] (nan before two publications)."""
        if self.wall_duration_s <= 0.0:
            return math.nan
        return self.recorded_duration_s / self.wall_duration_s


class Player:
    """Publishes a :class:`Recording` from ``node`` (create, optionally wait, then :meth:`play`).

    Args:
        node: The node that owns the publishers.
        recording: What to play.
        rate: Playback speed factor (2.0 = twice as fast) [-], finite and > 0.
        clock_rate: ``/clock`` frequency during gaps of the recording [Hz, wall], > 0.
    """

    def __init__(
        self,
        node: Node,
        recording: Recording,
        rate: float = DEFAULT_RATE,
        clock_rate: float = DEFAULT_CLOCK_RATE,
    ) -> None:
        check_rates(rate, clock_rate)
        self._node = node
        self._recording = recording
        self._rate = float(rate)
        # Playback-time step of the gap ticks: clock_rate ticks per wall second.
        self._clock_period_ns = max(1, int(self._rate / clock_rate * NS_PER_S))
        self._now = time.monotonic  # [s] wall clock of the schedule
        self._publishers: dict[str, Any] = {}
        for name, topic in recording.topics.items():
            cls = self._import(name, topic.channel.type_name)
            if cls is not None:
                self._publishers[name] = node.create_publisher(cls, name, topic.qos)
        self._clock_pub = None
        self._clock_cls: Any = None
        if recording.clock_qos is not None:
            self._clock_cls = message_class(CLOCK_TYPE)
            self._clock_pub = node.create_publisher(
                self._clock_cls, CLOCK_TOPIC, recording.clock_qos
            )
        self.stats = ReplayStats(published={name: 0 for name in self._publishers})

    def _import(self, topic: str, type_name: str) -> Any:
        try:
            return message_class(type_name)
        except InvalidInputError as exc:
            LOG.warning("%s: %s: skipped", topic, exc)
            return None

    @property
    def publishers(self) -> dict[str, Any]:
        """Topic -> rclpy publisher (``/clock`` included when generated)."""
        pubs = dict(self._publishers)
        if self._clock_pub is not None:
            pubs[CLOCK_TOPIC] = self._clock_pub
        return pubs

    def wait_for_subscribers(
        self, count: int, timeout: float, stop: threading.Event | None = None
    ) -> bool:
        """Wait until every publisher has ``count`` matched subscriptions (or timeout [s]).

        Returns:
            True when matched; False on timeout or stop (a warning names the topics).
        """
        stop = stop or threading.Event()
        deadline = self._now() + timeout
        while True:
            matched = {t: p.get_subscription_count() for t, p in self.publishers.items()}
            short = {t: n for t, n in matched.items() if n < count}
            if not short:
                return True
            if stop.is_set():
                return False
            if self._now() >= deadline:
                LOG.warning(
                    "after %.1f s, topics with fewer than %d subscribers: %s; playing anyway",
                    timeout,
                    count,
                    short,
                )
                return False
            stop.wait(0.01)

    def _sleep_until(self, due: float, stop: threading.Event) -> bool:
        """Sleep until wall time ``due`` [s]; False if stopped first."""
        while not stop.is_set():
            remaining = due - self._now()
            if remaining <= 0.0:
                return True
            stop.wait(min(remaining, _MAX_SLEEP))
        return False

    def _publish_clock(self, stamp_ns: int) -> None:
        if self._clock_pub is None:
            return
        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = divmod(int(stamp_ns), NS_PER_S)
        self._clock_pub.publish(msg)
        self.stats.clock_ticks += 1

    def play(
        self,
        loop: bool = False,
        stop: threading.Event | None = None,
        handshake_timeout: float = 0.0,
    ) -> ReplayStats:
        """Publish the recording (again and again with ``loop``) until done or ``stop`` is set.

        Args:
            loop: Restart at the end, until ``stop``.
            stop: Set to stop (from a signal handler or another thread).
            handshake_timeout: When > 0 [s]: after the first instant, wait (at
                most this long) until every reliable subscriber acknowledged it,
                then go on with the schedule shifted by that wait. A matched
                count only says that the player's writers found the readers;
                a reader that has not found the writer yet drops what it
                receives, and a keep_last writer may overwrite it before the
                reader asks again. The acknowledgement proves both sides matched.
        """
        stop = stop or threading.Event()
        rec = self._recording
        messages = [m for m in rec.messages if m[1] in self._publishers]
        if not messages:
            return self.stats
        start_ns = messages[0][0]
        pass_span_s = wall_offset_s(messages[-1][0], start_ns, self._rate)
        anchor = self._now()
        first_wall: float | None = None
        last_wall = anchor
        while not stop.is_set():
            i = 0
            played_ns = start_ns  # last instant published in this pass
            next_tick_ns = start_ns
            while i < len(messages) and not stop.is_set():
                instant_ns = messages[i][0]
                if self._clock_pub is not None and next_tick_ns < instant_ns:
                    # a gap of the recording: /clock keeps ticking at clock_rate
                    if self._sleep_until(
                        anchor + wall_offset_s(next_tick_ns, start_ns, self._rate), stop
                    ):
                        self._publish_clock(next_tick_ns)
                    next_tick_ns += self._clock_period_ns
                    continue
                due = anchor + wall_offset_s(instant_ns, start_ns, self._rate)
                if not self._sleep_until(due, stop):
                    break
                now = self._now()
                self.stats.late_max_s = max(self.stats.late_max_s, now - due)
                self._publish_clock(instant_ns)
                next_tick_ns = instant_ns + self._clock_period_ns
                while i < len(messages) and messages[i][0] == instant_ns:
                    _, topic, data = messages[i]
                    self._publishers[topic].publish(data)
                    self.stats.published[topic] += 1
                    i += 1
                played_ns = instant_ns
                if first_wall is None:
                    if handshake_timeout > 0.0:
                        self.stats.handshake_s = self._handshake(handshake_timeout, stop)
                        anchor += self.stats.handshake_s  # the schedule starts after it
                    first_wall = now + self.stats.handshake_s
                last_wall = now
            self.stats.recorded_duration_s += (played_ns - start_ns) / NS_PER_S
            if i < len(messages):
                break  # stopped mid-pass
            self.stats.passes += 1
            if not loop:
                break
            # the next pass starts where this one ended (a one-instant recording: 10 Hz)
            anchor += max(pass_span_s, MIN_LOOP_PERIOD)
        if first_wall is not None:
            self.stats.wall_duration_s = last_wall - first_wall
        return self.stats

    def _handshake(self, timeout: float, stop: threading.Event) -> float:
        """Wait until the subscribers acknowledged what was published; the wait [s]."""
        begin = self._now()
        if not self.wait_for_acks(timeout, stop) and not stop.is_set():
            LOG.warning("subscribers did not acknowledge the first messages in %.1f s", timeout)
        return self._now() - begin

    def wait_for_acks(
        self, timeout: float = ACK_TIMEOUT, stop: threading.Event | None = None
    ) -> bool:
        """Wait (at most ``timeout`` [s], or until ``stop``) for reliable subscribers' acks."""
        deadline = self._now() + timeout
        pending = list(self.publishers.values())
        while pending:
            slice_s = min(_MAX_SLEEP, max(0.0, deadline - self._now()))  # [s]
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=slice_s))]
            if not pending:
                return True
            if (stop is not None and stop.is_set()) or self._now() >= deadline:
                return False
        return True

    def destroy(self) -> None:
        """Destroy the publishers."""
        for pub in self.publishers.values():
            self._node.destroy_publisher(pub)
        self._publishers.clear()
        self._clock_pub = None

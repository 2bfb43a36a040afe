"""``reactive-stepping replay``: the player as its own process, a subscriber in this one.

Recordings are written here with :class:`Ros2McapWriter` from real serialized
messages (and one is recorded by ``reactive-stepping run --transport ros``);
the subscriber receives the raw CDR bytes over real DDS (loopback, a domain of
the test's own) and compares them, their order, their send times (the DDS
source timestamps: the player's publication times) and ``/clock`` with what
was recorded; the publishers' QoS is read from the ROS graph.
"""

from __future__ import annotations

import itertools
import math
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from ros_helpers import RosProbe
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.recording.mcap_io import (
    INFINITE_DURATION_NS,
    QosProfile,
    Ros2McapWriter,
    iter_messages,
    read_channels,
)
from reactive_stepping.ros.replay import (
    DEFAULT_CLOCK_RATE,
    DEFAULT_DEPTH,
    DEFAULT_RATE,
    NODE_NAME,
    check_rates,
    load_recording,
    message_class,
    replay_qos,
)

pytestmark = pytest.mark.ros

CLI = str(Path(sys.prefix) / "bin" / "reactive-stepping")
NS_PER_S = 1_000_000_000
T0_NS = 1_000 * NS_PER_S  # [ns] first log time of the synthetic recording
JOINT_PERIOD_NS = 5_000_000  # [ns] 200 Hz
POINT_PERIOD_NS = 10_000_000  # [ns] 100 Hz
STATUS_PERIOD_NS = 100_000_000  # [ns] 10 Hz
DURATION_NS = 2_500_000_000  # [ns] recorded span
GAP_NS = (1_200_000_000, 1_700_000_000)  # [ns] joints and points silent in [start, end)
RECORDED_CLOCK_OFFSET_NS = -2_500_000  # [ns] recorded /clock differs from the log time
CDR_ALIGNMENT = 4  # [bytes] DDS pads serialized payloads to this
RATE_TOLERANCE = 0.10  # requested rate within 10 %
DISCOVERY_TIMEOUT = 15.0  # [s]
PLAY_TIMEOUT = 30.0  # [s]
JOINT_NAMES = ["leg_left_1_joint", "leg_left_2_joint", "leg_right_1_joint"]

QOS_JOINTS = QosProfile(history="keep_last", depth=200, reliability="reliable")
QOS_POINT = QosProfile(
    history="keep_last",
    depth=50,
    reliability="reliable",
    durability="transient_local",
    lifespan_ns=5 * NS_PER_S,
)
QOS_STATUS = QosProfile(history="keep_last", depth=5, reliability="best_effort")
QOS_CLOCK = QosProfile(history="keep_last", depth=100, reliability="reliable")


def _stamp(ns: int) -> tuple[int, int]:
    return divmod(ns, NS_PER_S)


def _write_synthetic(path: Path) -> Path:
    """2.5 s: JointState 200 Hz, PointStamped 100 Hz (silent in GAP_NS), String 10 Hz, /clock."""
    with Ros2McapWriter(path) as writer:
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState", [QOS_JOINTS])
        writer.add_topic("/point", "geometry_msgs/msg/PointStamped", [QOS_POINT])
        writer.add_topic("/status", "std_msgs/msg/String", [QOS_STATUS])
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock", [QOS_CLOCK])
        for t in range(0, DURATION_NS + 1, JOINT_PERIOD_NS):
            log_ns = T0_NS + t
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = _stamp(log_ns + RECORDED_CLOCK_OFFSET_NS)
            writer.write("/clock", serialize_message(clock), log_ns)
            silent = GAP_NS[0] <= t < GAP_NS[1]
            if not silent:
                js = JointState(name=JOINT_NAMES)
                js.header.stamp.sec, js.header.stamp.nanosec = _stamp(log_ns)
                js.position = [0.1 * t / NS_PER_S + i for i in range(len(JOINT_NAMES))]
                js.velocity = [0.1] * len(JOINT_NAMES)
                writer.write("/joint_states", serialize_message(js), log_ns)
            if not silent and t % POINT_PERIOD_NS == 0:
                pt = PointStamped()
                pt.header.frame_id = "world"
                pt.header.stamp.sec, pt.header.stamp.nanosec = _stamp(log_ns)
                pt.point.x, pt.point.y, pt.point.z = t / NS_PER_S, -t / NS_PER_S, 1.0
                writer.write("/point", serialize_message(pt), log_ns)
            if t % STATUS_PERIOD_NS == 0:
                writer.write("/status", serialize_message(String(data=f"t={t}")), log_ns)
    return path


@pytest.fixture(scope="module")
def synthetic_mcap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _write_synthetic(tmp_path_factory.mktemp("replay") / "synthetic.mcap")


@dataclass
class Received:
    """Raw messages of one topic: CDR bytes and DDS source timestamps [ns]."""

    data: list[bytes] = field(default_factory=list)
    source_ns: list[int] = field(default_factory=list)


class Listener(RosProbe):
    """Raw subscriptions in an rclpy context of its own (the test process)."""

    def __init__(self, domain_id: int) -> None:
        super().__init__("replay_listener", domain_id=domain_id)
        self.received: dict[str, Received] = {}
        self.subscriptions: dict[str, Any] = {}

    def subscribe(self, topic: str, msg_type: Any, qos: QoSProfile) -> None:
        box = self.received.setdefault(topic, Received())

        def on_message(data: bytes, info: Any) -> None:
            box.data.append(bytes(data))
            box.source_ns.append(int(info["source_timestamp"]))

        # rclpy passes (data, message_info) to a two-argument callback; its stub knows one.
        callback = cast(Callable[[bytes], None], on_message)
        self.subscriptions[topic] = self.node.create_subscription(
            msg_type, topic, callback, qos, raw=True
        )

    def drain(self, quiet: float = 0.3) -> None:
        """Spin until nothing arrived for ``quiet`` [s]."""
        last = -1
        while True:
            total = sum(len(r.data) for r in self.received.values())
            if total == last:
                return
            last = total
            self.spin_for(quiet)


@pytest.fixture
def listener(ros_env: dict[str, str]) -> Iterator[Listener]:
    lis = Listener(int(ros_env["ROS_DOMAIN_ID"]))
    yield lis
    lis.close()


def _qos(reliable: bool, transient_local: bool = False, depth: int = 1000) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if transient_local
        else DurabilityPolicy.VOLATILE,
    )


def _clock_ns(data: bytes) -> int:
    msg = deserialize_message(data, Clock)
    return int(msg.clock.sec) * NS_PER_S + int(msg.clock.nanosec)


def _as_sent(cdr: bytes) -> bytes:
    """The recorded bytes as DDS delivers them: padded with zeros to a multiple of 4 bytes.

    Fast DDS aligns a serialized payload to 4 bytes (e.g. a 21-byte std_msgs/String
    arrives as 24 bytes); every byte of the message itself is compared.
    """
    return cdr + bytes(-len(cdr) % CDR_ALIGNMENT)


def _recorded(path: Path, topic: str) -> tuple[list[bytes], list[int]]:
    msgs = list(iter_messages(path, [topic], decode=False))
    return [m.data for m in msgs], [m.log_time_ns for m in msgs]


def _wait_matched(lis: Listener, timeout: float = DISCOVERY_TIMEOUT) -> None:
    """Until every subscription matched the player (and the graph names its node)."""

    def matched() -> bool:
        return all(
            sub.get_publisher_count() >= 1
            and any(i.node_name == NODE_NAME for i in lis.node.get_publishers_info_by_topic(t))
            for t, sub in lis.subscriptions.items()
        )

    assert lis.wait_for(matched, timeout), {
        t: lis.node.get_publishers_info_by_topic(t) for t in lis.subscriptions
    }


def _assert_graph_qos(node: Node, topic: str, expected: QosProfile) -> None:
    """The player has one publisher of ``topic`` and it offers the recorded QoS."""
    infos = [i for i in node.get_publishers_info_by_topic(topic) if i.node_name == NODE_NAME]
    assert len(infos) == 1, (topic, infos)
    qos = infos[0].qos_profile
    assert qos.reliability.name.lower() == expected.reliability, (topic, qos)
    assert qos.durability.name.lower() == expected.durability, (topic, qos)
    assert qos.liveliness.name.lower() == expected.liveliness, (topic, qos)
    assert qos.lifespan == Duration(nanoseconds=expected.lifespan_ns), (topic, qos)
    assert qos.deadline == Duration(nanoseconds=expected.deadline_ns), (topic, qos)
    if qos.history != HistoryPolicy.UNKNOWN:  # DDS discovery does not carry history/depth
        assert (qos.history.name.lower(), qos.depth) == (expected.history, expected.depth)


def _assert_rate(log_ns: list[int], source_ns: list[int], rate: float) -> tuple[float, float]:
    """Publication times follow log_time / rate: fitted slope and end-to-end ratio within 10 %.

    The first instant is left out: with ``--wait-for-subscribers`` the player
    waits after it until the subscribers acknowledged it, then starts the schedule.
    """
    later = [i for i, t in enumerate(log_ns) if t > log_ns[0]]
    log_ns = [log_ns[i] for i in later]
    source_ns = [source_ns[i] for i in later]
    log_s = (np.asarray(log_ns) - log_ns[0]) / NS_PER_S
    wall_s = (np.asarray(source_ns) - source_ns[0]) / NS_PER_S
    slope = float(np.polyfit(log_s, wall_s, 1)[0])  # [wall s / recorded s]
    achieved_fit = 1.0 / slope
    achieved_ends = float(log_s[-1] / wall_s[-1])
    assert achieved_fit == pytest.approx(rate, rel=RATE_TOLERANCE), (achieved_fit, rate)
    assert achieved_ends == pytest.approx(rate, rel=RATE_TOLERANCE), (achieved_ends, rate)
    return achieved_fit, achieved_ends


# --------------------------------------------------------------------------- pure parts


def test_replay_qos_maps_the_recorded_offers() -> None:
    qos = replay_qos([QOS_POINT])
    assert qos.history == HistoryPolicy.KEEP_LAST and qos.depth == QOS_POINT.depth
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.lifespan == Duration(nanoseconds=QOS_POINT.lifespan_ns)
    assert qos.deadline == Duration(nanoseconds=INFINITE_DURATION_NS)
    # Recorded from DDS discovery: history unknown, depth 0 -> keep_last DEFAULT_DEPTH.
    discovered = replay_qos([QosProfile(history="unknown", depth=0, reliability="best_effort")])
    assert (discovered.history, discovered.depth) == (HistoryPolicy.KEEP_LAST, DEFAULT_DEPTH)
    assert discovered.reliability == ReliabilityPolicy.BEST_EFFORT
    assert replay_qos([QosProfile(history="keep_all", depth=0)]).history == HistoryPolicy.KEEP_ALL
    # No metadata: reliable, volatile.
    default = replay_qos([])
    assert default.reliability == ReliabilityPolicy.RELIABLE
    assert default.durability == DurabilityPolicy.VOLATILE
    # Two publishers that differed: every subscriber of either still matches.
    mixed = replay_qos([QOS_STATUS, QOS_POINT])
    assert mixed.reliability == ReliabilityPolicy.RELIABLE
    assert mixed.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert mixed.depth == max(QOS_STATUS.depth, QOS_POINT.depth)


@pytest.mark.parametrize("rate", [0.0, -1.0, math.inf, math.nan])
def test_check_rates_refuses_non_positive_or_non_finite(rate: float) -> None:
    with pytest.raises(InvalidInputError, match="rate"):
        check_rates(rate, DEFAULT_CLOCK_RATE)
    with pytest.raises(InvalidInputError, match="clock_rate"):
        check_rates(DEFAULT_RATE, rate)


def test_load_recording_leaves_out_the_recorded_clock_only_when_generating(
    synthetic_mcap: Path,
) -> None:
    generating = load_recording(synthetic_mcap)
    assert "/clock" not in generating.topics and generating.clock_qos is not None
    assert generating.clock_qos.reliability == ReliabilityPolicy.RELIABLE  # recorded /clock QoS
    assert generating.clock_qos.depth == QOS_CLOCK.depth
    plain = load_recording(synthetic_mcap, clock=False)
    assert "/clock" in plain.topics and plain.clock_qos is None
    log_times = [m[0] for m in plain.messages]
    assert log_times == sorted(log_times)
    assert plain.duration_s == pytest.approx(DURATION_NS / NS_PER_S)
    with pytest.raises(InvalidInputError, match="/nope"):
        load_recording(synthetic_mcap, topics=["/point", "/nope"])


def test_cli_refuses_bad_input_with_a_clear_message(
    synthetic_mcap: Path, ros_env: dict[str, str]
) -> None:
    for extra, needle in (
        (["--topics", "/nope"], "/nope"),
        (["--rate", "nan"], "rate = nan"),
    ):
        proc = subprocess.run(
            [CLI, "replay", str(synthetic_mcap), *extra],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert proc.returncode == 2, (extra, proc.stdout, proc.stderr)
        assert needle in proc.stderr, (extra, proc.stderr)
    # A cut recording (its recorder killed): said so, with the command that repairs it.
    cut = synthetic_mcap.with_name("cut.mcap")
    raw = synthetic_mcap.read_bytes()
    cut.write_bytes(raw[: len(raw) // 2])
    proc = subprocess.run(
        [CLI, "replay", str(cut), "--topics", "/nope"],
        env=ros_env, capture_output=True, text=True, timeout=60,
    )
    assert "is cut" in proc.stderr and f"reactive-stepping recover {cut}" in proc.stderr, (
        proc.stderr
    )


# --------------------------------------------------------------------------- over DDS


@pytest.mark.slow
def test_replay_republishes_in_order_at_the_rate_with_clock_and_qos(
    synthetic_mcap: Path, start_node: Callable[..., Any], listener: Listener
) -> None:
    rate = 2.0
    clock_rate = 100.0  # [Hz] /clock ticks during the gap
    listener.subscribe("/joint_states", JointState, _qos(reliable=True))
    listener.subscribe("/point", PointStamped, _qos(reliable=True, transient_local=True))
    listener.subscribe("/status", String, _qos(reliable=False))
    listener.subscribe("/clock", Clock, _qos(reliable=True))
    player = start_node(
        "reactive-stepping",
        "replay",
        str(synthetic_mcap),
        "--rate",
        str(rate),
        "--clock-rate",
        str(clock_rate),
        "--wait-for-subscribers",
        "1",
    )
    _wait_matched(listener)
    for topic, qos in (
        ("/joint_states", QOS_JOINTS),
        ("/point", QOS_POINT),
        ("/status", QOS_STATUS),
        ("/clock", QOS_CLOCK),
    ):
        _assert_graph_qos(listener.node, topic, qos)
        assert len(listener.node.get_publishers_info_by_topic(topic)) == 1  # nobody else
    # (so one /clock: the recorded /clock is not republished beside the generated one)
    assert listener.wait_for(lambda: player.proc.poll() is not None, PLAY_TIMEOUT), player.log()
    listener.drain()
    assert player.proc.returncode == 0, player.log()

    rx = listener.received
    # Every message, byte for byte, in the recorded order.
    for topic in ("/joint_states", "/point"):
        data, _ = _recorded(synthetic_mcap, topic)
        assert rx[topic].data == [_as_sent(d) for d in data], (topic, len(rx[topic].data))
    stamps = [deserialize_message(d, JointState).header.stamp for d in rx["/joint_states"].data]
    stamp_ns = [s.sec * NS_PER_S + s.nanosec for s in stamps]
    assert all(b > a for a, b in itertools.pairwise(stamp_ns))
    status = [_as_sent(d) for d in _recorded(synthetic_mcap, "/status")[0]]
    got = iter(status)
    assert all(any(d == s for s in got) for d in rx["/status"].data)  # in-order subset
    assert len(rx["/status"].data) >= len(status) // 2  # best effort on loopback

    # Timing: sent at log_time / rate.
    _, joint_log = _recorded(synthetic_mcap, "/joint_states")
    fit, ends = _assert_rate(joint_log, rx["/joint_states"].source_ns, rate)
    print(f"rate {rate}: achieved {fit:.4f} (fit), {ends:.4f} (end to end)")
    print(player.log().strip().splitlines()[-1])

    # /clock: the playback time (= log time), never the recorded /clock values.
    clock = [_clock_ns(d) for d in rx["/clock"].data]
    assert clock == sorted(clock)
    assert clock[0] == T0_NS and clock[-1] == T0_NS + DURATION_NS
    recorded_clock = {_clock_ns(d) for d in _recorded(synthetic_mcap, "/clock")[0]}
    assert not recorded_clock & set(clock)
    tick_source = dict(zip(clock, rx["/clock"].source_ns, strict=True))
    for log_ns, sent_ns in zip(joint_log, rx["/joint_states"].source_ns, strict=True):
        assert tick_source[log_ns] <= sent_ns  # /clock reached the instant before its messages
    # In the gap (only /status every 0.1 s recorded = 50 ms wall) /clock keeps ticking.
    in_gap = [i for i, c in enumerate(clock) if T0_NS + GAP_NS[0] < c < T0_NS + GAP_NS[1]]
    gap_wall_s = (GAP_NS[1] - GAP_NS[0]) / NS_PER_S / rate
    assert len(in_gap) >= 0.7 * gap_wall_s * clock_rate, len(in_gap)
    tick_period_ns = round(rate / clock_rate * NS_PER_S)  # [ns] playback time between ticks
    gap_clock = np.asarray(clock[in_gap[0] - 1 : in_gap[-1] + 2])  # with the instants around it
    assert np.max(np.diff(gap_clock)) <= tick_period_ns, np.diff(gap_clock)
    # (Wall spacing of the gap ticks is not asserted: a player that fell behind under
    # load catches up in a burst, as ros2 bag play does; the overall rate is checked above.)


@pytest.mark.slow
def test_replay_loops_until_sigint_and_exits_cleanly(
    synthetic_mcap: Path, start_node: Callable[..., Any], listener: Listener
) -> None:
    rate = 4.0
    listener.subscribe("/point", PointStamped, _qos(reliable=True, transient_local=True))
    listener.subscribe("/clock", Clock, _qos(reliable=True))
    player = start_node(
        "reactive-stepping",
        "replay",
        str(synthetic_mcap),
        "--rate",
        str(rate),
        "--loop",
        "--topics",
        "/point",
        "--wait-for-subscribers",
        "1",
    )
    data, log_ns = _recorded(synthetic_mcap, "/point")
    _wait_matched(listener)
    rx = listener.received["/point"]
    assert listener.wait_for(lambda: len(rx.data) >= 2 * len(data) + 10, PLAY_TIMEOUT)
    assert player.proc.poll() is None  # still looping
    player.proc.send_signal(signal.SIGINT)
    assert listener.wait_for(lambda: player.proc.poll() is not None, 10.0), player.log()
    assert player.proc.returncode == 0, player.log()
    assert "stopped:" in player.log()
    got_x = [deserialize_message(d, PointStamped).point.x for d in rx.data[:12]]
    assert rx.data[: 2 * len(data)] == [_as_sent(d) for d in data + data], got_x
    # The second pass is played at the same rate, right after the first.
    second = rx.source_ns[len(data) : 2 * len(data)]
    _assert_rate(log_ns, second, rate)
    # /clock only the playback time of /point (the recorded /clock is not replayed), jumping
    # back once per restart.
    clock = [_clock_ns(d) for d in listener.received["/clock"].data]
    assert set(clock) <= set(range(T0_NS, T0_NS + DURATION_NS + 1, JOINT_PERIOD_NS))
    restarts = sum(1 for a, b in itertools.pairwise(clock) if b < a)
    assert restarts >= 2


@pytest.fixture(scope="module")
def recorded_run(
    tmp_path_factory: pytest.TempPathFactory, ros_module_env: dict[str, str]
) -> Path:
    """``run.mcap`` of ``reactive-stepping run --scenario stand --transport ros --duration 1``.

    Recorded in a domain of its own, before any listener of this test exists.
    """
    out = tmp_path_factory.mktemp("replay_run") / "stand"
    env = ros_module_env
    cmd = [CLI, "run", "--scenario", "stand", "--transport", "ros", "--duration", "1"]
    proc = subprocess.run(
        [*cmd, "--out", str(out)], env=env, capture_output=True, text=True, timeout=240
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out / "run.mcap"


@pytest.mark.slow
def test_replay_of_a_recorded_run(
    recorded_run: Path, start_node: Callable[..., Any], listener: Listener
) -> None:
    mcap = recorded_run
    channels = {c.topic: c for c in read_channels(mcap)}
    topics = ("/clock", "/joint_states", "/imu")
    for topic in topics:
        listener.subscribe(topic, message_class(channels[topic].type_name), _qos(reliable=True))
    # --no-clock: the recorded /clock is republished like any topic (and nothing else on /clock).
    player = start_node(
        "reactive-stepping",
        "replay",
        str(mcap),
        "--no-clock",
        "--topics",
        *topics,
        "--wait-for-subscribers",
        "1",
    )
    _wait_matched(listener)
    for topic in topics:
        _assert_graph_qos(listener.node, topic, channels[topic].offered_qos[0])
    assert listener.wait_for(lambda: player.proc.poll() is not None, PLAY_TIMEOUT), player.log()
    listener.drain()
    assert player.proc.returncode == 0, player.log()
    for topic in topics:
        data, _ = _recorded(mcap, topic)
        assert data and listener.received[topic].data == [_as_sent(d) for d in data], topic
    clock = [_clock_ns(d) for d in listener.received["/clock"].data]
    assert clock == sorted(clock) and len(set(clock)) == len(clock)
    # rate 1: the recorder's (simulated) log times are played in real time
    _, log_ns = _recorded(mcap, "/joint_states")
    fit, ends = _assert_rate(log_ns, listener.received["/joint_states"].source_ns, 1.0)
    print(f"recorded run, rate 1: achieved {fit:.4f} (fit), {ends:.4f} (end to end)")

"""MCAP written like rosbag2: read back with the ``mcap`` reader and the ``mcap_ros2`` decoder.

The recorder runs as its own process (``recorder_node``) against publishers of
this test process over real DDS (loopback, a domain of its own).
"""

from __future__ import annotations

import io
import signal
import struct
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from ros_helpers import RosProbe
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String

from reactive_stepping.recording.mcap_io import (
    DEFINITION_DELIMITER,
    QosProfile,
    Ros2McapWriter,
    is_cut,
    iter_messages,
    message_definition,
    parse_qos_profiles,
    qos_profiles_to_yaml,
    read_channels,
    recover,
)

DISCOVERY_TIMEOUT = 15.0  # [s]


def _wait(predicate: Callable[[], bool], timeout: float) -> bool:
    """Poll ``predicate`` (no ROS involved) for up to ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


@pytest.fixture
def probe(ros_env: dict[str, str]) -> Iterator[RosProbe]:
    p = RosProbe("mcap_test_publisher")
    yield p
    p.close()


def test_message_definition_has_every_dependency_once_in_rosbag2_layout() -> None:
    text = message_definition("sensor_msgs/msg/Imu")
    imu_msg = Path(Imu.__module__.split(".")[0])  # package name
    assert str(imu_msg) == "sensor_msgs"
    blocks = text.split("\n" + DEFINITION_DELIMITER)
    names = [b.split("\n", 1)[0] for b in blocks[1:]]
    assert all(n.startswith("MSG: ") for n in names)
    deps = [n[len("MSG: ") :] for n in names]
    assert sorted(deps) == sorted(
        {
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Quaternion",
            "geometry_msgs/Vector3",
        }
    )
    assert len(deps) == len(set(deps))
    # The top-level definition comes first, without a delimiter: the Imu fields.
    assert "geometry_msgs/Quaternion orientation" in blocks[0]
    assert "float64[9] orientation_covariance" in blocks[0]


def test_qos_yaml_roundtrip_and_legacy_integers() -> None:
    profiles = [
        QosProfile(
            depth=7,
            reliability="best_effort",
            durability="transient_local",
            deadline_ns=1_500_000_000,
        ),
        QosProfile(history="keep_all", depth=0),
    ]
    text = qos_profiles_to_yaml(profiles)
    doc = yaml.safe_load(text)
    assert doc[0]["deadline"] == {"sec": 1, "nsec": 500_000_000}
    assert doc[0]["reliability"] == "best_effort"
    assert parse_qos_profiles(text) == profiles
    legacy = text.replace("best_effort", "2").replace("transient_local", "1")
    assert parse_qos_profiles(legacy)[0] == profiles[0]


def test_rclpy_qos_roundtrip_through_the_recorded_form() -> None:
    from rclpy.duration import Duration

    from reactive_stepping.ros.recorder_node import qos_profile_from_rclpy, rclpy_qos_from_profile

    qos = QoSProfile(
        depth=7,
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        deadline=Duration(nanoseconds=2_500_000_000),
    )
    recorded = qos_profile_from_rclpy(qos)
    assert (recorded.reliability, recorded.durability) == ("best_effort", "transient_local")
    assert recorded.deadline_ns == 2_500_000_000
    back = rclpy_qos_from_profile(parse_qos_profiles(qos_profiles_to_yaml([recorded]))[0])
    assert back == qos


def test_writer_reads_back_with_mcap_reader_and_ros2_decoder(tmp_path: Path) -> None:
    path = tmp_path / "w.mcap"
    qos = QosProfile(depth=5, reliability="reliable", durability="transient_local")
    sent = [
        JointState(name=["a", "b"], position=[0.1 * i, -0.2 * i], velocity=[1.0, 2.0], effort=[])
        for i in range(50)
    ]
    with Ros2McapWriter(path, chunk_size=1024) as writer:
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState", [qos])
        writer.add_topic("/chatter", "std_msgs/msg/String", [QosProfile()])
        for i, msg in enumerate(sent):
            writer.write("/joint_states", serialize_message(msg), log_time_ns=1_000_000 * i)
            writer.write(
                "/chatter", serialize_message(String(data=f"m{i}")), log_time_ns=1_000_000 * i + 1
            )

    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert summary is not None
        assert header.profile == "ros2"
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"sensor_msgs/msg/JointState", "std_msgs/msg/String"}
        assert all(s.encoding == "ros2msg" for s in schemas.values())
        assert "MSG: std_msgs/Header" in schemas["sensor_msgs/msg/JointState"].data.decode()
        channels = {c.topic: c for c in summary.channels.values()}
        assert all(c.message_encoding == "cdr" for c in channels.values())
        assert parse_qos_profiles(channels["/joint_states"].metadata["offered_qos_profiles"]) == [
            qos
        ]
        assert summary.statistics is not None
        assert summary.statistics.message_count == 2 * len(sent)
        assert summary.statistics.chunk_count > 1  # small chunks
        got = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/joint_states"])]
        assert [list(m.position) for m in got] == [list(m.position) for m in sent]
        metas = list(reader.iter_metadata())
    rosbag2 = [m for m in metas if m.name == "rosbag2"]
    assert len(rosbag2) == 1
    bag = yaml.safe_load(rosbag2[0].metadata["serialized_metadata"])
    assert bag["version"] == 9 and bag["storage_identifier"] == "mcap"
    assert bag["message_count"] == 2 * len(sent)
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]
    }
    assert counts == {"/joint_states": len(sent), "/chatter": len(sent)}
    # Our own reading helpers agree with the mcap reader.
    ours = [m.decoded.data for m in iter_messages(path, topics=["/chatter"])]
    assert ours == [f"m{i}" for i in range(len(sent))]


def _recorded(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in iter_messages(path):
        out.setdefault(m.topic, []).append(m.decoded)
    return out


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM])
def test_recorder_node_records_all_topics_with_qos_and_finalizes_on_signal(
    probe: RosProbe,
    start_node,  # type: ignore[no-untyped-def]
    tmp_path: Path,
    stop_signal: signal.Signals,
) -> None:
    node = probe.node
    latched = QoSProfile(
        depth=3, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
    )
    pub_js = node.create_publisher(JointState, "/joint_states", 50)
    pub_str = node.create_publisher(String, "/status", latched)
    out = tmp_path / "rec.mcap"
    rec = start_node("recorder_node", "-o", str(out))
    probe.wait_matched(DISCOVERY_TIMEOUT, publishers=[pub_js, pub_str], process=rec)
    n = 200
    for i in range(n):
        pub_js.publish(JointState(name=["j"], position=[float(i)]))
        if i % 10 == 0:
            pub_str.publish(String(data=f"s{i}"))
        time.sleep(0.001)
    time.sleep(0.5)  # let the reliable samples drain before the stop signal
    rec.proc.send_signal(stop_signal)
    assert rec.proc.wait(10) == 0, rec.log()
    recorded = _recorded(out)
    assert [m.position[0] for m in recorded["/joint_states"]] == [float(i) for i in range(n)]
    assert [m.data for m in recorded["/status"]] == [f"s{i}" for i in range(0, n, 10)]
    channels = {c.topic: c for c in read_channels(out)}
    (offer,) = channels["/status"].offered_qos
    # History depth is not part of DDS discovery (rosbag2 records 0 as well); the policies are.
    assert (offer.reliability, offer.durability) == ("reliable", "transient_local")
    (offer_js,) = channels["/joint_states"].offered_qos
    assert (offer_js.reliability, offer_js.durability) == ("reliable", "volatile")
    assert channels["/joint_states"].metadata["topic_type_hash"].startswith("RIHS01_")


def test_recorder_killed_with_sigkill_leaves_readable_complete_chunks(
    probe: RosProbe,
    start_node,
    tmp_path: Path,  # type: ignore[no-untyped-def]
) -> None:
    node = probe.node
    pub = node.create_publisher(JointState, "/joint_states", 100)
    out = tmp_path / "killed.mcap"
    chunk = 4096  # [bytes]
    rec = start_node("recorder_node", "-o", str(out), "--ros-args", "-p", f"chunk_size:={chunk}")
    probe.wait_matched(DISCOVERY_TIMEOUT, publishers=[pub], process=rec)
    n = 600
    for i in range(n):
        pub.publish(JointState(name=["a", "b", "c"], position=[float(i), 0.0, 0.0]))
        time.sleep(0.001)
    # Wait until several chunks are on disk and the recorder is idle (every message received,
    # the last ones in its unfinished chunk), then kill it without any chance to finalize.
    assert _wait(lambda: out.stat().st_size > 8 * chunk, 10.0), rec.log()
    previous = -1
    while out.stat().st_size != previous:
        previous = out.stat().st_size
        time.sleep(0.5)
    rec.proc.send_signal(signal.SIGKILL)
    rec.proc.wait(10)
    raw = out.read_bytes()

    # mcap's own stream reader reads the complete chunks, then hits the truncated tail.
    positions: list[float] = []
    factory = DecoderFactory()
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    truncated = False
    try:
        for record in StreamReader(io.BytesIO(raw)).records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                ch = channels[record.channel_id]
                if ch.topic != "/joint_states":
                    continue  # /rosout, /parameter_events are recorded too
                decoder = factory.decoder_for(ch.message_encoding, schemas[ch.schema_id])
                assert decoder is not None
                positions.append(decoder(record.data).position[0])
    except (McapError, ValueError, EOFError, struct.error):
        truncated = True
    assert truncated
    assert 0 < len(positions) < n
    # Nothing inside the complete chunks is lost: the messages are 0, 1, ..., k-1.
    assert positions == [float(i) for i in range(len(positions))]
    # The last chunk only was lost: less than one chunk's worth of messages missing.
    # A Message record: opcode 1 + length 8 + channel 2 + sequence 4 + two times 8 + 8 + data.
    record_overhead = 1 + 8 + 2 + 4 + 8 + 8  # [bytes]
    sample = JointState(name=["a", "b", "c"], position=[0.0] * 3)
    per_message = len(serialize_message(sample)) + record_overhead
    assert n - len(positions) <= chunk // per_message + 1
    # Our reader stops cleanly at the truncation with the same messages.
    ours = [m.decoded.position[0] for m in iter_messages(out, topics=["/joint_states"])]
    assert ours == positions


def test_recover_rewrites_a_cut_file_that_rosbags_and_mcap_open(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Reader as RosbagsReader

    full = tmp_path / "full.mcap"
    qos = QosProfile(depth=7, reliability="reliable", durability="transient_local")
    n = 400
    with Ros2McapWriter(full, chunk_size=2048) as writer:
        writer.add_topic("/joint_states", "sensor_msgs/msg/JointState", [qos], type_hash="RIHS01_x")
        writer.add_topic("/never", "std_msgs/msg/String", [QosProfile()])  # no message
        for i in range(n):
            msg = JointState(name=["a"], position=[float(i)])
            writer.write("/joint_states", serialize_message(msg), 5_000_000 * i, sequence=i)
    raw = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: len(raw) // 2 + 123])  # a crash in the middle of a chunk
    assert is_cut(cut) and not is_cut(full)
    with pytest.raises(Exception, match="magic"), RosbagsReader(cut):  # a standard reader
        pass
    kept = [m.decoded.position[0] for m in iter_messages(cut)]
    assert 0 < len(kept) < n

    report = recover(cut)
    assert report.output == tmp_path / "cut.recovered.mcap" and not report.was_complete
    assert report.messages == len(kept) and report.dropped_bytes > 0
    assert report.duration == pytest.approx(0.005 * (len(kept) - 1))
    assert "kept" in report.describe() and str(report.messages) in report.describe()
    assert not is_cut(report.output)
    with RosbagsReader(report.output) as bag:  # the reader we did not write
        assert bag.message_count == len(kept)
        topics = {c.topic: c for c in bag.connections}
        assert set(topics) == {"/joint_states", "/never"}
        assert topics["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
        assert sum(1 for _ in bag.messages()) == len(kept)
    with report.output.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(kept)
        channels = {c.topic: c for c in summary.channels.values()}
        assert parse_qos_profiles(channels["/joint_states"].metadata["offered_qos_profiles"]) == [
            qos
        ]
        assert channels["/joint_states"].metadata["topic_type_hash"] == "RIHS01_x"
        got = [m.position[0] for _, _, _, m in reader.iter_decoded_messages()]
    assert got == kept == [float(i) for i in range(len(kept))]
    assert [m.sequence for m in iter_messages(report.output)] == list(range(len(kept)))
    with pytest.raises(Exception, match="differ"):
        recover(cut, cut)

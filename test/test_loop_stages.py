"""The loop's stages from a recording's publish times (recording/loop_stages.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, WrenchStamped
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from reactive_stepping.recording.loop_stages import (
    SENSOR_TOPICS,
    STAGES,
    TOPICS,
    cdr_stamp_ns,
    loop_stages,
)
from reactive_stepping.recording.mcap_io import Ros2McapWriter
from reactive_stepping.recording.report import LOOP_STAGES_FILE, write_report

PERIOD_NS = 5_000_000  # [ns] simulated control period
TYPES = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "/reference/com": "geometry_msgs/msg/PointStamped",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/imu": "sensor_msgs/msg/Imu",
    "/left_foot/wrench": "geometry_msgs/msg/WrenchStamped",
    "/right_foot/wrench": "geometry_msgs/msg/WrenchStamped",
    "/joint_commands": "sensor_msgs/msg/JointState",
    "/trunk_error": "nav_msgs/msg/Odometry",
}
# [ns] wall time of each message after the tick's /clock; the next /clock after 6 ms. The
# sensors go out one after the other; the last one (a wrench) is the milestone.
OFFSETS_NS = {
    "/clock": 0,
    "/reference/com": 1_000_000,
    "/joint_states": 1_100_000,
    "/imu": 1_200_000,
    "/left_foot/wrench": 1_400_000,
    "/right_foot/wrench": 1_500_000,
    "/joint_commands": 3_000_000,
    "/trunk_error": 3_200_000,
}
WALL_PERIOD_NS = 6_000_000
EXPECTED_US = {  # stage -> wall time [us] (OFFSETS_NS differences)
    "planner": 1000.0,
    "bridge_sensors": 500.0,
    "stabilizer": 1500.0,
    "feedback": 200.0,
    "bridge_step": 2800.0,
}
WALL0_NS = 1_798_000_000_000_000_000  # [ns] since the epoch: a DDS source timestamp


def _message(topic: str, ns: int) -> object:
    sec, nanosec = divmod(ns, 1_000_000_000)
    if topic == "/clock":
        c = Clock()
        c.clock.sec, c.clock.nanosec = sec, nanosec
        return c
    kinds = {"/reference/com": PointStamped, "/trunk_error": Odometry, "/imu": Imu}
    msg = kinds.get(topic, WrenchStamped if topic.endswith("wrench") else JointState)()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = "world"
    if isinstance(msg, JointState):
        msg.name = ["a", "b"]
        msg.position = [0.1, 0.2]
    return msg


def _record(path: Path, ticks: int, wall: bool = True, swap_at: int | None = None) -> None:
    """A lockstep recording: the milestones of every tick at OFFSETS_NS after its /clock;
    ``wall`` False: publish time = log time (simulated), as an in-process recording;
    ``swap_at``: in that tick the sensors go out before the reference."""
    with Ros2McapWriter(path) as w:
        for topic in TOPICS:
            w.add_topic(topic, TYPES[topic])
        for k in range(ticks):
            stamp = k * PERIOD_NS
            offsets = dict(OFFSETS_NS)
            if k == swap_at:
                for topic in SENSOR_TOPICS:  # all four 0.8 ms earlier: before the reference
                    offsets[topic] -= 800_000
            for topic in sorted(TOPICS, key=offsets.__getitem__):
                published = WALL0_NS + k * WALL_PERIOD_NS + offsets[topic]
                data = serialize_message(_message(topic, stamp))
                w.write(topic, data, stamp, published if wall else stamp)


def test_the_stages_are_the_time_between_the_milestones_and_add_up_to_the_period(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    ticks = 40
    _record(path, ticks)
    stages = loop_stages(path)
    assert stages is not None
    assert stages["ticks"] == ticks - 1  # the last tick has no next /clock
    assert stages["out_of_order_ticks"] == 0
    assert stages["period_us"]["p50"] == pytest.approx(WALL_PERIOD_NS * 1e-3)
    assert stages["real_time_factor"] == pytest.approx(PERIOD_NS / WALL_PERIOD_NS)
    assert [name for name, _, _ in STAGES] == list(EXPECTED_US)
    for name, value in EXPECTED_US.items():
        s = stages["stages"][name]
        assert s["p50"] == pytest.approx(value) and s["max"] == pytest.approx(value)
        assert s["share"] == pytest.approx(value / (WALL_PERIOD_NS * 1e-3))
    assert sum(s["share"] for s in stages["stages"].values()) == pytest.approx(1.0)


def test_a_tick_out_of_the_lockstep_order_is_counted(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, 20, swap_at=7)
    stages = loop_stages(path)
    assert stages is not None and stages["out_of_order_ticks"] == 1
    assert stages["stages"]["bridge_sensors"]["p50"] == pytest.approx(500.0)
    # the swapped tick's stage is negative; the period still telescopes
    assert stages["period_us"]["max"] == pytest.approx(WALL_PERIOD_NS * 1e-3)


@pytest.mark.filterwarnings("ignore:No artists with labels")  # nothing else recorded to plot
def test_an_in_process_recording_has_no_loop_stages(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, 20, wall=False)
    assert loop_stages(path) is None
    out = write_report(path, tmp_path / "report")
    assert "loop_stages" not in out and not (tmp_path / "report" / LOOP_STAGES_FILE).exists()


@pytest.mark.filterwarnings("ignore:No artists with labels")
def test_the_report_writes_the_stages(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, 30)
    out = write_report(path, tmp_path / "report")
    written = json.loads(Path(out["loop_stages"]).read_text())
    assert written == loop_stages(path)
    summary = Path(out["summary"]).read_text()
    assert "## Loop stages" in summary and "| stabilizer | the last sensor |" in summary


def test_the_stamp_read_from_the_cdr_bytes_is_the_decoded_one(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, 3)
    from mcap_ros2.decoder import DecoderFactory

    seen = 0
    with path.open("rb") as f:  # read back by the mcap library's reader and decoder
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            t = decoded.clock if channel.topic == "/clock" else decoded.header.stamp
            assert cdr_stamp_ns(message.data) == t.sec * 1_000_000_000 + t.nanosec
            seen += 1
    assert seen == 3 * len(TOPICS)
    with pytest.raises(ValueError, match="too short"):
        cdr_stamp_ns(b"\x00\x01\x00\x00\x01")
    assert cdr_stamp_ns(serialize_message(_message("/clock", 7_000_000_123))) == 7_000_000_123

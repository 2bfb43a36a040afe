"""``reactive-stepping run --transport ros``: bridge process + recorder; MCAP read back.

The runs go through the real command line, as a user would type it.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from reactive_stepping.recording.mcap_io import (
    bag_metadata,
    iter_messages,
    read_channels,
    read_contents,
)
from sim_bridge.ros.bridge_node import TICK_TOPICS

pytestmark = [pytest.mark.sim, pytest.mark.slow]

CLI = str(Path(sys.prefix) / "bin" / "reactive-stepping")
CONTROL_PERIOD = 5e-3  # [s] config/sim_bridge.yaml
RUN_TIMEOUT = 240.0  # [s] wall
OUTCOME_KEYS = ("scenario", "controller", "fell", "fall_time", "duration", "push", "max_tilt_deg")


def _run(
    env: dict[str, str],
    out: Path,
    scenario: str,
    transport: str,
    duration: float,
    controller: str = "posture",
) -> dict:
    cmd = [
        CLI,
        "run",
        "--scenario",
        scenario,
        "--transport",
        transport,
        "--out",
        str(out),
        "--duration",
        str(duration),
        "--controller",
        controller,
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["transport"] == transport
    return summary


def test_run_ros_records_every_message_of_the_run(ros_env: dict[str, str], tmp_path: Path) -> None:
    duration = 1.0  # [s]
    out = tmp_path / "stand"
    summary = _run(ros_env, out, "stand", "ros", duration)
    assert summary["fell"] is False and summary["controller"] == "posture"
    assert summary["duration"] == pytest.approx(duration, abs=1e-9)
    assert summary["real_time_factor"] > 0.0
    assert summary["recording"]["lost"] == 0
    n = round(duration / CONTROL_PERIOD)

    mcap = out / "run.mcap"
    with mcap.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        stats = reader.get_summary()
        assert stats is not None and stats.statistics is not None
        by_topic = {c.topic: c for c in stats.channels.values()}
        counts = {
            by_topic_id.topic: stats.statistics.channel_message_counts.get(cid, 0)
            for cid, by_topic_id in stats.channels.items()
        }
    # Nothing lost: every tick topic holds exactly duration x rate messages.
    for topic in TICK_TOPICS:
        assert counts[topic] == n, (topic, counts)
        assert "offered_qos_profiles" in by_topic[topic].metadata
    types = {c.topic: c.type_name for c in read_channels(mcap)}
    assert types["/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/sim/ground_truth"] == "nav_msgs/msg/Odometry"
    assert types["/sim/events"] == "diagnostic_msgs/msg/DiagnosticArray"
    # /clock runs t_0 .. t_{n-1} without a gap; log times are simulated time.
    clock = [
        m.decoded.clock.sec * 10**9 + m.decoded.clock.nanosec
        for m in iter_messages(mcap, ["/clock"])
    ]
    assert clock == [k * round(CONTROL_PERIOD * 1e9) for k in range(n)]
    events = [s.message for m in iter_messages(mcap, ["/sim/events"]) for s in m.decoded.status]
    assert events[0] == "start" and events[-1] == "done"
    # The robot stood: base height of the ground truth stays within 1 cm.
    z = np.array(
        [m.decoded.pose.pose.position.z for m in iter_messages(mcap, ["/sim/ground_truth"])]
    )
    assert np.ptp(z) < 0.01
    bag = bag_metadata(mcap)
    assert bag is not None and bag["custom_data"]["scenario"] == "stand"


def _joint_positions(mcap: Path) -> list[bytes]:
    return [
        np.asarray(m.decoded.position).tobytes() for m in iter_messages(mcap, ["/joint_states"])
    ]


def test_ros_runs_are_deterministic_and_match_inproc(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    duration = 3.5  # [s] the strike at 2.0 s, the fall about a second later
    # posture: the bridge holds half-sitting alone; posture_node: a controller process answers
    # every tick over /joint_commands (the lockstep protocol), with the same posture.
    ros_a = _run(ros_env, tmp_path / "a", "paper_push_front", "ros", duration, "posture")
    ros_b = _run(ros_env, tmp_path / "b", "paper_push_front", "ros", duration, "posture_node")
    inproc = _run(ros_env, tmp_path / "inproc", "paper_push_front", "inproc", duration, "posture")
    # Physical baseline of the paper's Fig. 7: with posture only, the push topples Talos.
    assert ros_a["fell"] is True and ros_a["push"]["speed"] == pytest.approx(4.3, rel=0.02)
    n = round(duration / CONTROL_PERIOD)
    assert ros_b["commands"]["applied"] == n and ros_b["commands"]["timeouts"] == 0
    # Lockstep: both ROS runs give the identical outcome and message sequence...
    outcome = ("fell", "fall_time", "duration", "push", "max_tilt_deg")
    assert {k: ros_a[k] for k in outcome} == {k: ros_b[k] for k in outcome}
    mcap_a, mcap_b = tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap"
    assert _joint_positions(mcap_a) == _joint_positions(mcap_b)
    assert len(_joint_positions(mcap_a)) == n
    # ...and the same as the in-process loop, to the last bit.
    assert {k: ros_a[k] for k in OUTCOME_KEYS} == {k: inproc[k] for k in OUTCOME_KEYS}


def test_ctrl_c_stops_the_run_and_finalizes_the_recording(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    out = tmp_path / "interrupted"
    cmd = [CLI, "run", "--scenario", "stand", "--transport", "ros", "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--duration", "120"], env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    mcap = out / "run.mcap"
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and not (mcap.exists() and mcap.stat().st_size > 500_000):
        time.sleep(0.1)  # wait until the run is well under way
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, stdout.decode(errors="replace")[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 0.0 < summary["duration"] < 120.0
    contents = read_contents(mcap)
    assert contents.complete  # footer written: the recording was finalized
    clock = [
        c.sec * 10**9 + c.nanosec
        for c in (m.decoded.clock for m in iter_messages(mcap, ["/clock"]))
    ]
    # The recorded part is gap-free from t = 0, and no longer than what the bridge simulated.
    assert 0 < len(clock) <= summary["ticks"]
    assert clock == [k * round(CONTROL_PERIOD * 1e9) for k in range(len(clock))]

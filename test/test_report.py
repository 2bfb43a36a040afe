"""``reactive-stepping report``: figures from a recording; plotted series equal the recorded
values."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from reactive_stepping.recording.mcap_io import Ros2McapWriter
from reactive_stepping.recording.report import FIGURES, extract_series, write_report

RATE = 200.0  # [Hz]
DURATION = 2.0  # [s]


def _stamp(msg: object, t: float) -> None:
    msg.header.stamp.sec = math.floor(t)  # type: ignore[attr-defined]
    msg.header.stamp.nanosec = round((t - math.floor(t)) * 1e9)  # type: ignore[attr-defined]
    msg.header.frame_id = "world"  # type: ignore[attr-defined]


def _record(path: Path, modified: bool) -> dict[str, np.ndarray]:
    """A synthetic run: a COG wave, a ZMP square wave, two footstep plans (one modified)."""
    rng = np.random.default_rng(3)
    truth: dict[str, list[list[float]]] = {"ref_com": [], "meas_com": [], "trunk_error": []}
    with Ros2McapWriter(path) as w:
        for topic, type_name in (
            ("/reference/com", "geometry_msgs/msg/PointStamped"),
            ("/stabilizer/com", "geometry_msgs/msg/PointStamped"),
            ("/reference/zmp", "geometry_msgs/msg/PointStamped"),
            ("/trunk_error", "nav_msgs/msg/Odometry"),
            ("/reference/swing_foot", "geometry_msgs/msg/PoseStamped"),
            ("/reference/footsteps", "nav_msgs/msg/Path"),
            ("/planner/cycle_time", "std_msgs/msg/Float64"),
            ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        ):
            w.add_topic(topic, type_name)
        n = int(DURATION * RATE)
        for k in range(n):
            t = k / RATE
            ns = round(t * 1e9)
            com = [0.02 * math.sin(2 * math.pi * t), 0.05 * math.sin(math.pi * t), 0.87]
            meas = [c + 1e-3 * rng.standard_normal() for c in com[:2]] + [0.87]
            for topic, value, key in (("/reference/com", com, "ref_com"),
                                      ("/stabilizer/com", meas, "meas_com")):
                m = PointStamped()
                _stamp(m, t)
                m.point.x, m.point.y, m.point.z = value
                w.write(topic, serialize_message(m), ns)
                truth[key].append([t, *value])
            z = PointStamped()
            _stamp(z, t)
            z.point.y = 0.085 if int(t / 0.8) % 2 == 0 else -0.085
            w.write("/reference/zmp", serialize_message(z), ns)
            e = Odometry()
            _stamp(e, t)
            err = [com[0] - meas[0], com[1] - meas[1], 0.0]
            e.pose.pose.position.x, e.pose.pose.position.y, e.pose.pose.position.z = err
            e.twist.twist.linear.x = 0.1 * math.cos(t)
            w.write("/trunk_error", serialize_message(e), ns)
            truth["trunk_error"].append([t, *err, 0.1 * math.cos(t), 0.0, 0.0])
            s = PoseStamped()
            _stamp(s, t)
            s.pose.position.x, s.pose.position.z = 0.2 * t, 0.05 * math.sin(math.pi * t)
            s.pose.orientation.w = 1.0
            w.write("/reference/swing_foot", serialize_message(s), ns)
            c = Float64()
            c.data = 20.0 + (k % 7)
            w.write("/planner/cycle_time", serialize_message(c), ns)
            if k % 40 == 0:
                p = PathMsg()
                _stamp(p, t)
                for j, (x, y) in enumerate(((0.2, 0.085), (0.4, -0.085))):
                    ps = PoseStamped()
                    _stamp(ps, 0.8 * (j + 1))
                    dx = 0.1 if (modified and j == 1 and t >= 1.0) else 0.0
                    ps.pose.position.x, ps.pose.position.y = x + dx, y
                    ps.pose.orientation.w = 1.0
                    p.poses.append(ps)
                w.write("/reference/footsteps", serialize_message(p), ns)
                d = DiagnosticArray()
                _stamp(d, t)
                st = DiagnosticStatus(name="planner_node: planner")
                st.values = [KeyValue(key="threshold.position", value="0.02")]
                d.status.append(st)
                w.write("/diagnostics", serialize_message(d), ns)
    return {k: np.asarray(v) for k, v in truth.items()}


def _decoded_points(path: Path, topic: str) -> np.ndarray:
    """Independent read-back with the mcap reader + ros2 decoder."""
    rows = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, msg in reader.iter_decoded_messages(topics=[topic]):
            t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            rows.append([t, msg.point.x, msg.point.y, msg.point.z])
    return np.asarray(rows)


def test_report_series_equal_recording(tmp_path: Path) -> None:
    on, off = tmp_path / "on.mcap", tmp_path / "off.mcap"
    truth = _record(on, modified=True)
    _record(off, modified=False)
    out = tmp_path / "report"
    written = write_report(on, out, compare=off)
    for name in FIGURES:
        png = out / name
        assert png.is_file() and png.stat().st_size > 5000, name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    series = np.load(out / "series.npz")
    for key, topic in (("ref_com", "/reference/com"), ("meas_com", "/stabilizer/com"),
                       ("ref_zmp", "/reference/zmp")):
        np.testing.assert_allclose(series[key], _decoded_points(on, topic), rtol=0, atol=1e-12)
    np.testing.assert_allclose(series["ref_com"][:, 1:], truth["ref_com"][:, 1:], atol=1e-12)
    np.testing.assert_allclose(series["trunk_error"][:, 1:], truth["trunk_error"][:, 1:],
                               atol=1e-12)
    assert len(series["cycle_time"]) == int(DURATION * RATE)
    summary = Path(written["summary"]).read_text()
    assert "modified: 1" in summary and "largest change 0.100 m" in summary
    assert "modified: 0" in summary  # the compared (off) run


@pytest.mark.slow
def test_report_cli(tmp_path: Path) -> None:
    rec = tmp_path / "run.mcap"
    _record(rec, modified=False)
    exe = Path(sys.prefix) / "bin" / "reactive-stepping"
    out = subprocess.run([str(exe), "report", str(rec), "--out", str(tmp_path / "r")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert all((tmp_path / "r" / f).is_file() for f in FIGURES)
    bad = subprocess.run([str(exe), "report", str(tmp_path / "missing.mcap")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "missing.mcap" in bad.stderr


def test_swing_velocity_ignores_repeated_stamps(tmp_path: Path) -> None:
    """A stamp published twice keeps its last sample: no zero time step in the derivative."""
    rec = tmp_path / "repeated.mcap"
    speed = 0.2  # [m/s] swing foot x velocity
    with Ros2McapWriter(rec) as w:
        w.add_topic("/reference/swing_foot", "geometry_msgs/msg/PoseStamped")
        for k in range(int(DURATION * RATE)):
            t = k / RATE  # [s]
            for x in (-1.0, speed * t):  # a superseded sample, then the current one
                s = PoseStamped()
                _stamp(s, t)
                s.pose.position.x = x
                s.pose.orientation.w = 1.0
                w.write("/reference/swing_foot", serialize_message(s), round(t * 1e9))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a division by zero in np.gradient fails the test
        series = extract_series(rec)
    vel = series.arrays["swing_velocity"]
    assert len(vel) == int(DURATION * RATE)
    np.testing.assert_allclose(np.diff(vel[:, 0]), 1.0 / RATE, atol=1e-9)
    np.testing.assert_allclose(vel[:, 1], speed, atol=1e-6)
    np.testing.assert_allclose(vel[:, 2:], 0.0, atol=1e-12)

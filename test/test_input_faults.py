"""Implausible inputs injected from outside the nodes, over real topics.

``planner_node`` gets a valid 200 Hz ``/trunk_error`` stream with 1e6 m and 1 m
errors mixed in: every implausible one is dropped and counted on
``/diagnostics``, and ``/reference`` keeps its rate and stays near the stance.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile
from ros_helpers import RosProbe
from trajectory_msgs.msg import MultiDOFJointTrajectory

from reactive_stepping.reference import TrunkError
from reactive_stepping.ros import messages as rmsg
from reactive_stepping.ros.planner_node import DIAGNOSTIC_NAME

pytestmark = pytest.mark.ros

DISCOVERY_TIMEOUT = 15.0  # [s]
STREAM_RATE = 200.0  # [Hz] the stabilizer's rate
STREAM_TICKS = 600  # 3 s of stream
MIN_REFERENCE_RATE = 190.0  # [Hz] acceptance
BASELINE_WINDOW = 1.0  # [s] rate without trunk errors, for a loaded machine
BASELINE_FRACTION = 0.95
QOS = QoSProfile(depth=500)
# Talos reach from the initial stance (planner.yaml footstep.reach_*): soles at y = ±0.085 m.
REACH_X = (-0.3, 0.4)  # [m] backward, forward
REACH_Y = 0.085 + 0.2  # [m] nominal half separation + outward reach


class Probe(RosProbe):
    def __init__(self) -> None:
        super().__init__("input_fault_probe", executor_class=EventsExecutor)
        self.references: list[MultiDOFJointTrajectory] = []
        self.diagnostics: list[DiagnosticArray] = []
        n = self.node
        self.subs = [
            n.create_subscription(
                MultiDOFJointTrajectory, "/reference", self.references.append, QOS
            ),
            n.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, QOS),
        ]
        self.trunk_error = n.create_publisher(Odometry, "/trunk_error", QoSProfile(depth=50))

    def now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def planner_values(self) -> dict[str, str] | None:
        return rmsg.latest_diagnostic_values(self.diagnostics, DIAGNOSTIC_NAME)


@pytest.fixture
def probe(ros_env: dict[str, str]) -> Iterator[Probe]:
    p = Probe()
    yield p
    p.close()


def _stamp_rate(refs: list[MultiDOFJointTrajectory]) -> float:
    """Ticks per second of node time, from the /reference stamps [Hz]."""
    stamps = np.array([rmsg.seconds_from_time(m.header.stamp) for m in refs])
    return float((len(stamps) - 1) / (stamps[-1] - stamps[0]))


def _kind(k: int) -> str:
    """Tick k of the stream: valid, or one of the two implausible errors."""
    if k % 10 == 3:
        return "huge"  # 1e6 m
    if k % 10 == 7:
        return "one_metre"  # at the 1 m limit
    return "valid"


@pytest.mark.slow
def test_implausible_trunk_errors_are_dropped_and_the_reference_keeps_its_rate(
    start_node: Callable[..., Any], probe: Probe
) -> None:
    node = start_node("planner_node", "--ros-args", "-p", "diagnostics_period:=0.2")
    probe.wait_matched(
        DISCOVERY_TIMEOUT, publishers=[probe.trunk_error], subscriptions=probe.subs,
        process=node, what="planner_node",
    )
    probe.spin_until(lambda: len(probe.references) >= 10, 10.0, "the first references")
    # Baseline: the rate this machine gives the node now, without any trunk error.
    before = len(probe.references)
    probe.spin_for(BASELINE_WINDOW)
    baseline = _stamp_rate(probe.references[before:])
    start = len(probe.references)
    sent = {"valid": 0, "huge": 0, "one_metre": 0}

    def publish() -> None:
        k = sum(sent.values())
        if k >= STREAM_TICKS:
            return
        kind = _kind(k)
        position = {"valid": 0.001, "huge": 1e6, "one_metre": 1.0}[kind]  # [m]
        error = TrunkError(
            position=np.array([position, -0.5 * position, 0.0]),
            velocity=np.zeros(3),
            stamp=probe.now(),
        )
        probe.trunk_error.publish(rmsg.trunk_error_to_odometry(error))
        sent[kind] += 1

    timer = probe.node.create_timer(1.0 / STREAM_RATE, publish)
    probe.spin_until(lambda: sum(sent.values()) >= STREAM_TICKS, 30.0, "the whole stream")
    probe.node.destroy_timer(timer)
    implausible = sent["huge"] + sent["one_metre"]

    def counted() -> bool:
        values = probe.planner_values()
        return values is not None and int(values["dropped_implausible"]) >= implausible

    probe.spin_until(counted, 5.0, "/diagnostics counting the implausible trunk errors")
    values = probe.planner_values()
    assert values is not None
    assert int(values["dropped_implausible"]) == implausible, values
    assert int(values["dropped_nonfinite"]) == 0 and int(values["planner_errors"]) == 0, values

    window = probe.references[start:]
    rate = _stamp_rate(window)
    print(
        f"/reference at {rate:.1f} Hz with {implausible} implausible trunk errors dropped "
        f"(baseline without errors {baseline:.1f} Hz)"
    )
    # >= 190 Hz (the acceptance); on a machine so loaded that even the baseline is below
    # it, within 5 % of the baseline (the fault being guarded against gave 5-8 Hz).
    assert rate >= min(MIN_REFERENCE_RATE, BASELINE_FRACTION * baseline), (rate, baseline)
    for msg in window:
        ref = rmsg.reference_from_msg(msg)
        assert rmsg.is_finite_reference(ref)
        x, y = float(ref.com_position[0]), float(ref.com_position[1])
        assert REACH_X[0] <= x <= REACH_X[1] and abs(y) <= REACH_Y, (x, y)
        for step in ref.footsteps:
            sx, sy = float(step.position[0]), float(step.position[1])
            assert REACH_X[0] <= sx <= REACH_X[1] and abs(sy) <= REACH_Y, step
    returncode = node.stop()
    log = node.log_path.read_text(errors="replace")
    assert returncode == 0 and "FATAL" not in log and "Traceback" not in log, log
    # Warned once per log_throttle (1 s), not once per message.
    assert 0 < log.count("implausible position error") <= 5, log

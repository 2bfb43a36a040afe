"""Topic-level tests of ``planner_node``: its own process, real rclpy, real DDS on loopback.

The test process publishes ``/trunk_error`` and reads every output topic; it
waits for matched publishers/subscribers instead of sleeping.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile
from ros_helpers import RosProbe
from std_msgs.msg import Bool, Float64
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from reactive_stepping.errors import ConfigError
from reactive_stepping.planning.gait import GaitConfig
from reactive_stepping.reference import TrunkError
from reactive_stepping.ros import messages as rmsg
from reactive_stepping.ros.node_main import EXIT_CONFIG_ERROR, ros_args_files_and_overrides
from reactive_stepping.ros.planner_node import DIAGNOSTIC_NAME, NODE_NAME, load_planner_node_config

pytestmark = pytest.mark.ros

CONTROL_RATE = 200.0  # [Hz] the default, checked at the topic level
RATE_TOLERANCE = 0.10  # ±10 %
RATE_WINDOW = 2.0  # [s]
POSITION_THRESHOLD = 0.02  # [m] dead zone passed to the node
VELOCITY_THRESHOLD = 0.05  # [m/s]
PUSH_VELOCITY_ERROR = -0.4  # [m/s] desired - measured: the trunk moves forward faster than planned
DISCOVERY_TIMEOUT = 15.0  # [s]
QOS = QoSProfile(depth=500)  # the probe must not lose 200 Hz messages while it is busy
CPU_CLOCK_SLACK_US = 20.0  # [us] thread_time and perf_counter are read a few instructions apart


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _pose_finite(pose: Any) -> bool:
    p, q = pose.position, pose.orientation
    return _finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w)


@dataclass
class Received:
    """Everything the probe got, per topic, with local receipt times."""

    reference: list[MultiDOFJointTrajectory] = field(default_factory=list)
    com: list[PointStamped] = field(default_factory=list)
    zmp: list[PointStamped] = field(default_factory=list)
    footsteps: list[tuple[float, PathMsg]] = field(default_factory=list)
    swing: list[PoseStamped] = field(default_factory=list)
    markers: list[MarkerArray] = field(default_factory=list)
    diagnostics: list[DiagnosticArray] = field(default_factory=list)
    cycle_time: list[float] = field(default_factory=list)  # [us] wall
    cycle_cpu_time: list[float] = field(default_factory=list)  # [us] thread CPU


class Probe(RosProbe):
    """The test's own rclpy node: publishes trunk errors, records outputs, calls services."""

    def __init__(self) -> None:
        # The events executor is light: 600 messages/s arrive.
        super().__init__("planner_node_probe", executor_class=EventsExecutor)
        self.rx = Received()
        n = self.node
        # Always on: what every phase needs. The other outputs are subscribed to in one
        # window only (subscribe_other_outputs), so that the probe and the node (which
        # builds those topics only while someone listens) stay light while rates are timed.
        self.subs = [
            n.create_subscription(MultiDOFJointTrajectory, "/reference", self.rx.reference.append,
                                  QOS),
            n.create_subscription(
                PathMsg, "/reference/footsteps",
                lambda m: self.rx.footsteps.append((time.monotonic(), m)), QOS,
            ),
            n.create_subscription(DiagnosticArray, "/diagnostics", self.rx.diagnostics.append,
                                  QOS),
        ]
        self.trunk_error = n.create_publisher(Odometry, "/trunk_error", QoSProfile(depth=50))
        self.set_params = n.create_client(SetParameters, "/planner_node/set_parameters")
        self.get_params = n.create_client(GetParameters, "/planner_node/get_parameters")
        self.set_atomically = n.create_client(
            SetParametersAtomically, "/planner_node/set_parameters_atomically"
        )

    def subscribe_other_outputs(self) -> list[Any]:
        n, rx = self.node, self.rx
        return [
            n.create_subscription(PointStamped, "/reference/com", rx.com.append, QOS),
            n.create_subscription(PointStamped, "/reference/zmp", rx.zmp.append, QOS),
            n.create_subscription(PoseStamped, "/reference/swing_foot", rx.swing.append, QOS),
            n.create_subscription(MarkerArray, "/planner/markers", rx.markers.append, QOS),
            n.create_subscription(
                Float64, "/planner/cycle_time", lambda m: rx.cycle_time.append(m.data), QOS
            ),
            n.create_subscription(
                Float64, "/planner/cycle_cpu_time", lambda m: rx.cycle_cpu_time.append(m.data), QOS
            ),
        ]

    def now(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def publish_error(self, position: tuple[float, float, float],
                      velocity: tuple[float, float, float], stamp: float | None = None) -> None:
        err = TrunkError(position=np.array(position), velocity=np.array(velocity),
                         stamp=self.now() if stamp is None else stamp)
        msg = rmsg.trunk_error_to_odometry(err)
        if stamp is None or math.isfinite(stamp):
            msg.header.stamp = rmsg.time_from_seconds(err.stamp)
        self.trunk_error.publish(msg)

    def call(self, client: Any, request: Any) -> Any:
        self.spin_until(client.service_is_ready, DISCOVERY_TIMEOUT, f"service {client.srv_name}")
        future = client.call_async(request)
        self.spin_until(future.done, 10.0, f"response of {client.srv_name}")
        return future.result()

    def set_double(self, name: str, value: float) -> Any:
        return self.call(
            self.set_params, SetParameters.Request(parameters=[_double(name, value)])
        ).results[0]

    def get_double(self, name: str) -> float:
        response = self.call(self.get_params, GetParameters.Request(names=[name]))
        return float(response.values[0].double_value)

    def latest_diagnostics(self) -> dict[str, str] | None:
        return rmsg.latest_diagnostic_values(self.rx.diagnostics, DIAGNOSTIC_NAME)


@pytest.fixture
def probe(ros_env: dict[str, str]) -> Iterator[Probe]:
    p = Probe()
    yield p
    p.close()


def _double(name: str, value: float) -> ParameterMsg:
    return ParameterMsg(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    )


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def _landings(path: PathMsg) -> list[tuple[float, float, float, float]]:
    """(t_land, x, y, yaw) of each planned landing."""
    return [
        (rmsg.seconds_from_time(s.header.stamp), s.pose.position.x, s.pose.position.y,
         rmsg.yaw_from_quaternion(s.pose.orientation))
        for s in path.poses
    ]


def _assert_outputs_finite(rx: Received) -> None:
    for msg in rx.reference:
        assert rmsg.is_finite_reference(rmsg.reference_from_msg(msg))
    for p in rx.com + rx.zmp:
        assert _finite(p.point.x, p.point.y, p.point.z)
    for _, path in rx.footsteps:
        assert all(_pose_finite(s.pose) for s in path.poses)
    assert all(_pose_finite(s.pose) for s in rx.swing)
    for arr in rx.markers:
        assert all(_pose_finite(m.pose) for m in arr.markers)
    for arr in rx.diagnostics:
        for status in arr.status:
            for kv in status.values:
                assert kv.value.lower() not in ("nan", "inf", "-inf"), (kv.key, kv.value)


@pytest.mark.slow
def test_planner_node_over_topics(
    start_node: Callable[..., Any], probe: Probe, tmp_path: Path
) -> None:
    params = tmp_path / "planner.yaml"
    # An integer where a double is declared is accepted (q2 = 20 -> 20.0).
    params.write_text("planner_node:\n  ros__parameters:\n    footstep: {q2: 20}\n")
    node = start_node(
        "planner_node", "--ros-args", "--params-file", str(params),
        "-p", f"compensation.position_threshold:={POSITION_THRESHOLD}",
        "-p", f"compensation.velocity_threshold:={VELOCITY_THRESHOLD}",
        "-p", "trunk_error_timeout:=0.5",
        "-p", "diagnostics_period:=0.2",
    )
    rx = probe.rx

    # Discovery: the node subscribes our trunk errors and publishes every output.
    probe.wait_matched(
        DISCOVERY_TIMEOUT, publishers=[probe.trunk_error], subscriptions=probe.subs, process=node,
        what="planner_node's publishers and subscriber",
    )
    probe.spin_until(lambda: len(rx.reference) >= 10, 10.0, "the first references")

    # The thresholds we passed are what the node runs with.
    assert probe.get_double("compensation.position_threshold") == POSITION_THRESHOLD
    assert probe.get_double("compensation.velocity_threshold") == VELOCITY_THRESHOLD
    assert probe.get_double("footstep.q2") == 20.0

    # 1. /reference at the configured rate (±10 %), from the node-clock stamps and on arrival,
    # in steady state (past the node's start-up: first plans, discovery traffic).
    probe.spin_for(1.0)
    start = len(rx.reference)
    t0 = time.monotonic()
    probe.spin_for(RATE_WINDOW)
    elapsed = time.monotonic() - t0
    window = rx.reference[start:]
    stamps = np.array([rmsg.seconds_from_time(m.header.stamp) for m in window])
    assert np.all(np.diff(stamps) > 0.0), "stamps must increase"
    stamp_rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    arrival_rate = len(window) / elapsed
    assert abs(stamp_rate - CONTROL_RATE) <= RATE_TOLERANCE * CONTROL_RATE, stamp_rate
    assert abs(arrival_rate - CONTROL_RATE) <= RATE_TOLERANCE * CONTROL_RATE, arrival_rate

    # 2. Below the dead zone nothing moves: the planned landings stay exactly as they were.
    before = _landings(rx.footsteps[-1][1])
    below = 0.5  # fraction of each threshold
    for _ in range(10):
        probe.publish_error((-below * POSITION_THRESHOLD, below * POSITION_THRESHOLD, 0.0),
                            (-below * VELOCITY_THRESHOLD, below * VELOCITY_THRESHOLD, 0.0))
        probe.spin_for(0.05)
    t_quiet = time.monotonic()
    probe.spin_for(0.3)
    quiet = [p for t, p in rx.footsteps if t >= t_quiet - 0.5]
    assert quiet
    assert all(_landings(p) == before for p in quiet), "footsteps moved below the dead zone"

    # 3. Beyond it, the landings move, forward for a forward push.
    t_push = time.monotonic()
    probe.publish_error((0.0, 0.0, 0.0), (PUSH_VELOCITY_ERROR, 0.0, 0.0))

    def moved() -> bool:
        return any(_landings(p) != before for t, p in rx.footsteps if t >= t_push)

    probe.spin_until(moved, 3.0, "footsteps moved by a push beyond the dead zone")
    initial_x = max((x for _, x, _, _ in before), default=0.0)  # [m] standing feet at x = 0
    forward = 0.01  # [m] a forward push must move a landing at least this far forward

    def moved_forward() -> bool:
        latest = _landings(rx.footsteps[-1][1])
        return any(x > initial_x + forward for _, x, _, _ in latest)

    probe.spin_until(moved_forward, 2.0, "a landing moved forward by the forward push")

    # While the robot steps: the other outputs (COG, ZMP, swing foot, markers) are published.
    others = probe.subscribe_other_outputs()
    probe.wait_matched(DISCOVERY_TIMEOUT, subscriptions=others, what="the other outputs")
    probe.spin_until(
        lambda: min(len(rx.com), len(rx.zmp), len(rx.swing), len(rx.cycle_time),
                    len(rx.cycle_cpu_time)) >= 50 and len(rx.markers) >= 3,
        5.0, "COG, ZMP, swing foot, marker and cycle-time messages",
    )
    for sub in others:
        probe.node.destroy_subscription(sub)
    assert all(m.header.frame_id == "world" for m in rx.com + rx.zmp + rx.swing)
    # The update's thread CPU time is part of its wall time (same interval, one thread).
    wall, cpu = np.array(rx.cycle_time), np.array(rx.cycle_cpu_time)
    assert np.all(np.isfinite(wall)) and np.all(wall > 0.0)
    assert np.all(np.isfinite(cpu)) and np.all(cpu > 0.0)
    assert np.median(cpu) <= 1.05 * np.median(wall) + CPU_CLOCK_SLACK_US, (np.median(cpu),
                                                                            np.median(wall))
    # They are the /reference bundle's values at the same stamp.
    bundle = {_stamp_ns(m.header.stamp): rmsg.reference_from_msg(m) for m in rx.reference}
    for com, zmp in zip(rx.com, rx.zmp, strict=False):
        ref = bundle[_stamp_ns(com.header.stamp)]
        assert np.array_equal(rmsg.array3(com.point), ref.com_position)
        assert np.array_equal(rmsg.array3(zmp.point), bundle[_stamp_ns(zmp.header.stamp)].zmp)

    # 4. Non-finite and stale trunk errors are dropped and counted; references keep coming.
    n_nan = 5
    for k in range(n_nan):
        bad = [0.0, 0.0, 0.0]
        bad[k % 3] = math.nan if k % 2 == 0 else math.inf
        probe.publish_error((bad[0], 0.0, 0.0), (0.0, bad[1], bad[2]))
    probe.publish_error((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp=probe.now() - 10.0)  # stale
    wrong_frame = rmsg.trunk_error_to_odometry(TrunkError(stamp=probe.now()))
    wrong_frame.header.frame_id = "odom"
    probe.trunk_error.publish(wrong_frame)
    refs_before = len(rx.reference)

    def counted() -> bool:
        values = probe.latest_diagnostics()
        return (values is not None and int(values["dropped_nonfinite"]) >= n_nan
                and int(values["dropped_stale"]) >= 1 and int(values["dropped_invalid"]) >= 1)

    probe.spin_until(counted, 5.0, "/diagnostics counting the dropped trunk errors")
    values = probe.latest_diagnostics()
    assert values is not None
    assert int(values["dropped_nonfinite"]) == n_nan
    assert int(values["dropped_invalid"]) == 1
    assert int(values["dropped_inputs"]) >= n_nan + 2
    # The 10 errors below the dead zone and the push were used (each by one tick), so the
    # unmoved footsteps of step 2 were the dead zone's doing.
    assert int(values["trunk_errors_used"]) == 11, values
    # Cycle times are measured and plausible: a typical tick fits in its period (the p99
    # budget of the planner itself is `reactive-stepping bench`'s, on an idle machine).
    cycle_p50, cycle_p99 = float(values["cycle_time_p50_us"]), float(values["cycle_time_p99_us"])
    update_p50 = float(values["update_time_p50_us"])
    assert 0.0 < update_p50 <= cycle_p50 <= cycle_p99, values
    assert cycle_p50 < 1e6 / CONTROL_RATE, values
    probe.spin_until(lambda: len(rx.reference) > refs_before + 20, 5.0, "references after NaN")

    # 5. Out-of-range and read-only parameters are refused with a reason; the value is kept.
    result = probe.set_double("compensation.position_threshold", -0.1)
    assert not result.successful
    # The reason names the parameter and its bound (0 m).
    assert "compensation.position_threshold" in result.reason and "0.0" in result.reason
    assert probe.get_double("compensation.position_threshold") == POSITION_THRESHOLD
    result = probe.set_double("control_rate", 100.0)
    assert not result.successful and "read-only" in result.reason
    # An atomic request is refused as a whole when one value breaks a cross-field rule
    # (a ZMP margin within its range, but not < half the sole size).
    request = SetParametersAtomically.Request(parameters=[
        _double("trunk_error_timeout", 0.3), _double("stepping.zmp_margin", 0.1)])
    result = probe.call(probe.set_atomically, request).result
    assert not result.successful and "stepping.zmp_margin" in result.reason, result.reason
    assert probe.get_double("trunk_error_timeout") == 0.5
    result = probe.set_double("footstep.q1", 2.0)  # a valid run-time change is accepted
    assert result.successful, result.reason
    assert probe.get_double("footstep.q1") == 2.0
    n_refs = len(rx.reference)
    probe.spin_until(lambda: len(rx.reference) > n_refs + 10, 5.0, "references after the change")

    # 6. No NaN anywhere, on every output topic.
    assert rx.com and rx.zmp and rx.markers and rx.diagnostics and rx.swing
    _assert_outputs_finite(rx)
    assert node.proc.poll() is None, node.log()
    # SIGINT: a clean exit, no traceback.
    returncode = node.stop()
    log = node.log_path.read_text(errors="replace")
    assert returncode == 0 and "Traceback" not in log and "FATAL" not in log, log


@pytest.mark.parametrize(
    ("yaml_text", "key"),
    [
        ("planner_node:\n  ros__parameters:\n    compensation: {position_threshold: -1.0}\n",
         "compensation.position_threshold"),
        ("planner_node:\n  ros__parameters:\n    footstep: {q1: [1, 2]}\n", "footstep.q1"),
        ("planner_node:\n  ros__parameters:\n    control_rat: 100.0\n", "control_rat"),
        ("planner_node:\n  ros__parameters:\n    footstep: {q1: 1.0\n", "line"),
    ],
)
def test_bad_parameter_file_stops_the_node_naming_the_key(
    tmp_path: Path, ros_env: dict[str, str], yaml_text: str, key: str
) -> None:
    params = tmp_path / "planner.yaml"
    params.write_text(yaml_text)
    proc = subprocess.run(
        [str(Path(sys.prefix) / "bin" / "planner_node"), "--ros-args", "--params-file",
         str(params)],
        env=ros_env, capture_output=True, text=True, timeout=60,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == EXIT_CONFIG_ERROR, out
    assert key in out, out


def test_command_line_parameters_are_validated_before_rclpy(tmp_path: Path) -> None:
    first = tmp_path / "a.yaml"
    first.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n"
                     "planner_node:\n  ros__parameters:\n    footstep: {q1: 3, q2: 4.5}\n")
    second = tmp_path / "b.yaml"
    second.write_text("planner_node:\n  ros__parameters:\n    footstep: {q2: 7.0}\n")
    argv = ["planner_node", "--ros-args", "--params-file", str(first), "--params-file",
            str(second), "-p", "footstep.q1:=5", "-p", "planner_node:trunk_error_timeout:=0.2"]
    files, overrides = ros_args_files_and_overrides(argv, NODE_NAME)
    assert files == [first, second]
    assert overrides == {"footstep.q1": 5, "trunk_error_timeout": 0.2}
    node_cfg, stepper_cfg, typed = load_planner_node_config(files, overrides)
    # Later files, then -p, win; integers become doubles; use_sim_time is left to rclpy.
    assert stepper_cfg.footstep.q1 == 5.0 and isinstance(typed["footstep.q1"], float)
    assert stepper_cfg.footstep.q2 == 7.0
    assert node_cfg.trunk_error_timeout == 0.2
    assert "use_sim_time" not in typed
    # Sections read by other tools (`reactive-stepping plan` reads planner.*) are let through.
    _, _, typed = load_planner_node_config(files, {"planner.p4_method": "closed_form"})
    assert "planner.p4_method" not in typed
    with pytest.raises(ConfigError, match=r"footstep\.q1"):
        load_planner_node_config(files, {"footstep.q1": -1.0})
    with pytest.raises(ConfigError, match=r"initial\.left_foot_position"):
        load_planner_node_config(files, {"initial.left_foot_position": [0.0, -0.2, 0.0]})


def test_planner_node_runs_in_lockstep_with_sim_time(
    start_node: Callable[..., Any], probe: Probe
) -> None:
    """With use_sim_time, /clock drives the control timer: one reference per control period.

    The node starts a 4-step walk (walk.*): its landings are on the nominal gait, in node
    (sim) time.
    """
    from rosgraph_msgs.msg import Clock

    node = start_node("planner_node", "--ros-args", "-p", "use_sim_time:=true",
                      "-p", "walk.n_steps:=4", "-p", "walk.step_length:=0.2")
    clock = probe.node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    rx = probe.rx
    period_ns = round(1e9 / CONTROL_RATE)  # [ns]
    t0_ns = 2 * 10**9  # [ns] sim time of the first /clock message

    probe.wait_matched(
        DISCOVERY_TIMEOUT, publishers=[clock], subscriptions=probe.subs[:1], process=node,
        what="planner_node's /clock subscription",
    )
    probe.spin_for(0.5)
    assert not rx.reference, "no reference may be published before the sim clock runs"

    def publish_clock(t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 10**9)
        clock.publish(msg)

    # Wait for the node to receive sim time (the first ticks may need a few messages).
    k = 0
    while not rx.reference:
        publish_clock(t0_ns + k * period_ns)
        probe.spin_for(0.02)
        k += 1
        assert k < 200, "planner_node does not follow /clock"
    # Now one step of the sim clock = exactly one reference stamped with that time.
    probe.spin_for(0.2)  # let the warm-up ticks arrive
    start = len(rx.reference)
    for _ in range(40):
        k += 1
        t_ns = t0_ns + k * period_ns
        publish_clock(t_ns)

        def arrived(t_ns: int = t_ns) -> bool:
            last = rx.reference[-1].header.stamp
            return last.sec * 10**9 + last.nanosec >= t_ns

        probe.spin_until(arrived, 5.0, f"the reference at sim time {t_ns} ns")
        last = rx.reference[-1].header.stamp
        assert last.sec * 10**9 + last.nanosec == t_ns
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rx.reference[start:]]
    assert len(stamps) == 40
    assert np.all(np.diff(stamps) == period_ns), np.diff(stamps)

    # Walk at start: landings 0.2 m apart, at the gait's times after the first tick.
    t_first = rmsg.seconds_from_time(rx.reference[0].header.stamp)  # [s] the planner's t = 0
    ref = rmsg.reference_from_msg(rx.reference[-1])
    gait = GaitConfig()
    first_landing = gait.initial_double_support_duration + gait.single_support_duration  # [s]
    step_period = gait.single_support_duration + gait.double_support_duration  # [s]
    assert [s.index for s in ref.footsteps] == [1, 2, 3]
    np.testing.assert_allclose([s.position[0] for s in ref.footsteps], [0.2, 0.4, 0.6], atol=1e-9)
    np.testing.assert_allclose(
        [s.t_land - t_first for s in ref.footsteps],
        [first_landing + k * step_period for k in range(3)], atol=1e-6,
    )
    # A new simulation run (the clock goes back) restarts the plan from the initial stance.
    t_back_ns = t0_ns
    n_before = len(rx.reference)
    for j in range(100):
        publish_clock(t_back_ns + j * period_ns)
        probe.spin_for(0.02)
        if len(rx.reference) > n_before and _stamp_ns(rx.reference[-1].header.stamp) < t_ns:
            break
    restarted = rx.reference[-1]
    assert _stamp_ns(restarted.header.stamp) < t_ns, "no reference after the clock went back"
    ref = rmsg.reference_from_msg(restarted)
    np.testing.assert_allclose(
        [s.t_land - ref.t for s in ref.footsteps],
        [first_landing + k * step_period for k in range(3)], atol=0.05,
    )  # landings of a walk that just started again (within a few ticks)
    assert "clock jumped back" in node.log()

    # A paused sim clock must not keep the node from stopping on SIGINT.
    returncode = node.stop()
    log = node.log_path.read_text(errors="replace")
    assert returncode == 0 and "Traceback" not in log and "FATAL" not in log, log


@pytest.mark.slow
def test_trigger_clock_ticks_on_every_clock_and_waits_for_the_previous_trunk_error(
    start_node: Callable[..., Any], probe: Probe
) -> None:
    """``trigger: clock``: one reference per /clock message at its exact time, tick 0 too.

    Once trunk errors flow, the tick of t_k waits for the one stamped t_{k-1} (as in the
    in-process loop), at most ``feedback_wait`` of wall time.
    """
    from rosgraph_msgs.msg import Clock

    feedback_wait = 1.5  # [s] wall
    node = start_node("planner_node", "--ros-args", "-p", "use_sim_time:=true",
                      "-p", "trigger:=clock", "-p", f"feedback_wait:={feedback_wait}",
                      "-p", "trunk_error_timeout:=1.0")
    clock = probe.node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    rx = probe.rx
    probe.wait_matched(
        DISCOVERY_TIMEOUT, publishers=[clock, probe.trunk_error], subscriptions=probe.subs[:1],
        process=node, what="planner_node's /clock and /trunk_error subscriptions",
    )
    # Both inputs it waits on have publishers: the latched ready flag says so.
    flags: list[bool] = []
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.node.create_subscription(
        Bool, "/planner_node/lockstep_ready", lambda m: flags.append(m.data), latched
    )
    probe.spin_until(lambda: bool(flags) and flags[-1], 10.0, "lockstep_ready = true")
    period_ns = round(1e9 / CONTROL_RATE)  # [ns]

    def tick(k: int) -> int:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(k * period_ns, 10**9)
        clock.publish(msg)
        return k * period_ns

    def has(t_ns: int) -> Callable[[], bool]:
        return lambda: any(_stamp_ns(m.header.stamp) == t_ns for m in rx.reference)

    # Ticks 0 and 1: no trunk error has ever arrived, nothing is awaited.
    for k in (0, 1):
        probe.spin_until(has(tick(k)), 5.0, f"the reference of tick {k}")
    # Tick 2 after the trunk error of tick 1.
    probe.publish_error((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp=period_ns * 1e-9)
    probe.spin_until(has(tick(2)), 5.0, "the reference of tick 2")
    # Tick 3 without the trunk error of tick 2: it waits ...
    t3 = tick(3)
    probe.spin_for(0.3 * feedback_wait)
    assert not has(t3)(), "tick 3 ran before the trunk error of tick 2"
    # ... and runs as soon as that error arrives.
    probe.publish_error((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp=2 * period_ns * 1e-9)
    waited = time.monotonic()
    probe.spin_until(has(t3), 5.0, "the reference of tick 3 after its trunk error")
    assert time.monotonic() - waited < 0.5 * feedback_wait
    # Tick 4 whose feedback never comes: planned without it after feedback_wait.
    t4 = tick(4)
    start = time.monotonic()
    probe.spin_until(has(t4), 5.0 + feedback_wait, "the reference of tick 4 (no feedback)")
    assert time.monotonic() - start >= 0.9 * feedback_wait
    stamps = [_stamp_ns(m.header.stamp) for m in rx.reference]
    assert stamps == [k * period_ns for k in range(5)], stamps  # exactly one per /clock
    # Tick 5 waits for tick 4's answer; an implausible one (a fallen robot's 2 m) is dropped,
    # but it is the answer: the tick runs at once instead of stalling the lockstep clock.
    t5 = tick(5)
    probe.spin_for(0.3 * feedback_wait)
    assert not has(t5)(), "tick 5 ran before the trunk error of tick 4"
    probe.publish_error((2.0, 0.0, 0.0), (0.0, 0.0, 0.0), stamp=4 * period_ns * 1e-9)
    answered = time.monotonic()
    probe.spin_until(has(t5), 5.0, "the reference of tick 5 after a dropped trunk error")
    assert time.monotonic() - answered < 0.5 * feedback_wait

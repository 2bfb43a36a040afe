"""``sim_bridge_node`` as its own process, over real topics (loopback DDS, a domain per test)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from ros_helpers import RosProbe
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from reactive_stepping.ros.node_main import EXIT_CONFIG_ERROR
from sim_bridge.ros.bridge_node import COUNTERS_STATUS_NAME, check_command

pytestmark = [pytest.mark.sim]

DISCOVERY_TIMEOUT = 20.0  # [s]
CONTROL_PERIOD = 5e-3  # [s] config/sim_bridge.yaml
NS = 1_000_000_000
ARM_JOINT = "arm_left_4_joint"  # elbow: moves without disturbing the balance much


class Probe(RosProbe):
    """The test's side of the graph: subscribers, a command publisher, service clients."""

    def __init__(self) -> None:
        super().__init__("bridge_probe")
        self.joint_states: list[JointState] = []
        self.clock: list[int] = []
        self.diagnostics: list[dict[str, str]] = []
        self.events: list[tuple[str, dict[str, str]]] = []
        self.raw: list[bytes] = []
        self.on_joint_state: Callable[[JointState], None] | None = None
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.sub_js = self.node.create_subscription(JointState, "/joint_states", self._on_js, qos)
        self.sub_clock = self.node.create_subscription(Clock, "/clock", self._on_clock, qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 100)
        latched = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.node.create_subscription(DiagnosticArray, "/sim/events", self._on_events, latched)
        self.pub_cmd: Publisher | None = None

    def _on_clock(self, msg: Clock) -> None:
        self.clock.append(msg.clock.sec * NS + msg.clock.nanosec)

    def _on_js(self, msg: JointState) -> None:
        self.joint_states.append(msg)
        self.raw.append(serialize_message(msg))
        if self.on_joint_state is not None:
            self.on_joint_state(msg)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == COUNTERS_STATUS_NAME:
                self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def _on_events(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.events.append((status.message, {kv.key: kv.value for kv in status.values}))

    def command_publisher(self) -> Publisher:
        self.pub_cmd = self.node.create_publisher(JointState, "/joint_commands", 100)
        return self.pub_cmd

    def call(self, service: str, timeout: float = DISCOVERY_TIMEOUT) -> Trigger.Response:
        client = self.node.create_client(Trigger, service)
        assert self.wait_for(client.service_is_ready, timeout), f"{service} not available"
        future = client.call_async(Trigger.Request())
        assert self.wait_for(future.done, timeout)
        result = future.result()
        assert result is not None
        return result

    def set_parameter(self, name: str, value: float) -> SetParametersResult:
        client = self.node.create_client(SetParameters, "/sim_bridge_node/set_parameters")
        assert self.wait_for(client.service_is_ready, DISCOVERY_TIMEOUT)
        request = SetParameters.Request(
            parameters=[Parameter(name, value=value).to_parameter_msg()]
        )
        future = client.call_async(request)
        assert self.wait_for(future.done, DISCOVERY_TIMEOUT)
        result = future.result()
        assert result is not None
        return result.results[0]


@pytest.fixture
def probe(ros_env: dict[str, str]) -> Iterator[Probe]:
    p = Probe()
    yield p
    p.close()


def _bridge(start_node, *params: str):  # type: ignore[no-untyped-def]
    args = ["--ros-args"]
    for p in params:
        args += ["-p", p]
    return start_node("sim_bridge_node", *args)


def _connected(probe: Probe, bridge) -> None:  # type: ignore[no-untyped-def]
    probe.wait_matched(
        DISCOVERY_TIMEOUT,
        subscriptions=[probe.sub_js, probe.sub_clock],
        publishers=[probe.pub_cmd] if probe.pub_cmd is not None else [],
        process=bridge,
        what="sim_bridge_node's topics",
    )


def test_check_command_refuses_and_clamps() -> None:
    index = {"a": 0, "b": 1}
    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    assert check_command(["a"], [float("nan")], index, lower, upper).reason == "non_finite"
    assert check_command(["a", "zz"], [0.0, 0.0], index, lower, upper).reason == "unknown_joint"
    assert check_command(["a", "b"], [0.0], index, lower, upper).reason == "size"
    assert check_command(["a", "a"], [0.0, 0.1], index, lower, upper).reason == "size"
    assert check_command([], [], index, lower, upper).reason == "empty"
    ok = check_command(["b", "a"], [3.0, 0.5], index, lower, upper)
    assert ok.reason == "" and ok.n_clamped == 1
    assert list(ok.indices) == [1, 0] and list(ok.positions) == [2.0, 0.5]
    # Beyond a limit by more than the tolerance: refused; by less: clamped.
    tolerance = 0.05  # [rad]
    assert check_command(["a"], [1.06], index, lower, upper, tolerance).reason == "beyond_limit"
    assert check_command(["a"], [-1e6], index, lower, upper, tolerance).reason == "beyond_limit"
    near = check_command(["a"], [1.04], index, lower, upper, tolerance)
    assert near.reason == "" and list(near.positions) == [1.0] and near.n_clamped == 1


def test_lockstep_rates_follow_the_configured_control_period(probe: Probe, start_node) -> None:  # type: ignore[no-untyped-def]
    period = 0.01  # [s] configured here instead of the default 5 ms
    duration = 0.5  # [s]
    bridge = _bridge(
        start_node, "autostart:=false", f"duration:={duration}", f"sim.control_period:={period}"
    )
    _connected(probe, bridge)
    assert probe.call("/sim/start").success
    n = round(duration / period)
    assert probe.wait_for(lambda: len(probe.joint_states) >= n and len(probe.clock) >= n, 30.0), (
        bridge.log()
    )
    probe.spin_for(0.3)  # nothing more may come
    stamps = [m.header.stamp.sec * NS + m.header.stamp.nanosec for m in probe.joint_states]
    assert len(stamps) == n  # exactly duration x rate
    assert np.all(np.diff(stamps) == round(period * NS))
    assert probe.clock == stamps  # /clock ticks with the sensors
    assert [e for e, _ in probe.events][:2] == ["start", "reset"] and probe.events[-1][0] == "done"
    assert probe.events[-1][1]["published./joint_states"] == str(n)


@pytest.mark.slow
def test_realtime_mode_publishes_at_the_configured_wall_rate(probe: Probe, start_node) -> None:  # type: ignore[no-untyped-def]
    rtf = 0.5  # 200 Hz simulated -> 100 Hz wall
    bridge = _bridge(
        start_node,
        "mode:=realtime",
        f"real_time_factor:={rtf}",
        "autostart:=false",
        "duration:=1.5",
    )
    _connected(probe, bridge)
    assert probe.call("/sim/start").success
    assert probe.wait_for(lambda: len(probe.joint_states) >= 20, 10.0), bridge.log()
    t0, n0 = time.monotonic(), len(probe.joint_states)
    probe.spin_for(1.0)
    rate = (len(probe.joint_states) - n0) / (time.monotonic() - t0)  # [Hz] wall
    assert rate == pytest.approx(rtf / CONTROL_PERIOD, rel=0.15)


def test_nan_and_unknown_joint_are_refused_and_counted_posture_held(
    probe: Probe, start_node
) -> None:  # type: ignore[no-untyped-def]
    pub = probe.command_publisher()
    bridge = _bridge(start_node, "command_timeout:=0.02", "diagnostics_period:=0.05")
    _connected(probe, bridge)
    assert probe.wait_for(lambda: len(probe.joint_states) > 5, 10.0), bridge.log()
    names = list(probe.joint_states[0].name)
    q0 = np.array(probe.joint_states[0].position)
    bad_nan = JointState(name=[ARM_JOINT], position=[float("nan")])
    bad_unknown = JointState(name=[ARM_JOINT, "no_such_joint"], position=[0.3, 0.0])
    bad_size = JointState(name=[ARM_JOINT], position=[0.1, 0.2])
    for msg in (bad_nan, bad_unknown, bad_size):
        pub.publish(msg)

    def counted() -> bool:
        d = probe.diagnostics[-1] if probe.diagnostics else {}
        return (
            int(d.get("refused_non_finite", 0)) >= 1
            and int(d.get("refused_unknown_joint", 0)) >= 1
            and int(d.get("refused_size", 0)) >= 1
            and int(d.get("timeouts", 0)) >= 3
        )

    assert probe.wait_for(counted, 15.0), (probe.diagnostics[-1:], bridge.log())
    d = probe.diagnostics[-1]
    assert int(d["applied"]) == 0 and int(d["refused"]) == 3
    assert "refused (non_finite)" in bridge.log() and "refused (unknown_joint)" in bridge.log()
    # Nothing of the refused messages was applied: silence -> half-sitting held, no NaN published.
    n = len(probe.joint_states)
    assert probe.wait_for(lambda: len(probe.joint_states) >= n + 20, 15.0)
    q = np.array(probe.joint_states[-1].position)
    assert np.all(np.isfinite(q))
    assert np.max(np.abs(q - q0)) < 0.02  # [rad] servo tracking error only
    assert probe.joint_states[-1].name == names


KNEE_JOINT = "leg_left_4_joint"
SPEED_LIMIT = 25.0  # [rad/s] joint_speed_limit, config/sim_bridge.yaml


@pytest.mark.slow
def test_driver_refuses_an_absurd_knee_command_and_limits_a_step(probe: Probe, start_node) -> None:  # type: ignore[no-untyped-def]
    pub = probe.command_publisher()
    bridge = _bridge(start_node, "command_timeout:=0.02", "diagnostics_period:=0.05")
    _connected(probe, bridge)
    assert probe.wait_for(lambda: len(probe.joint_states) > 5, 10.0), bridge.log()
    names = list(probe.joint_states[0].name)
    q0 = np.array(probe.joint_states[-1].position)
    knee, elbow = names.index(KNEE_JOINT), names.index(ARM_JOINT)
    # A finite but absurd knee command: refused whole, not clamped to the limit and applied.
    pub.publish(JointState(name=[KNEE_JOINT, ARM_JOINT], position=[1e6, float(q0[elbow])]))
    assert probe.wait_for(
        lambda: bool(probe.diagnostics) and int(probe.diagnostics[-1]["refused_beyond_limit"]) == 1,
        15.0,
    ), (probe.diagnostics[-1:], bridge.log())
    assert "refused (beyond_limit)" in bridge.log() and KNEE_JOINT in bridge.log()
    # A step of 0.45 rad on the elbow: 0.125 rad per 5 ms tick at most, so 3 ticks held back.
    step = 0.45  # [rad]
    pub.publish(JointState(name=[ARM_JOINT], position=[float(q0[elbow]) - step]))
    assert probe.wait_for(
        lambda: int(probe.diagnostics[-1]["applied"]) == 1
        and int(probe.diagnostics[-1]["speed_limited"]) >= 3,
        15.0,
    ), (probe.diagnostics[-1:], bridge.log())
    n = len(probe.joint_states)
    assert probe.wait_for(lambda: len(probe.joint_states) >= n + 200, 60.0)  # 1 s simulated
    d = probe.diagnostics[-1]
    per_tick = SPEED_LIMIT * CONTROL_PERIOD  # [rad]
    assert int(d["speed_limited"]) == int(d["speed_limited_values"]) == int(step // per_tick)
    assert int(d["clamped"]) == 0 and int(d["refused"]) == 1
    # The robot keeps standing: no fall, the knee where it was, the elbow at its target.
    q = np.array(probe.joint_states[-1].position)
    assert not any(kind == "fall" for kind, _ in probe.events)
    assert abs(q[knee] - q0[knee]) < 0.02  # [rad] servo tracking only
    assert q[elbow] == pytest.approx(q0[elbow] - step, abs=0.03)


@pytest.mark.slow
def test_silence_holds_the_last_valid_command(probe: Probe, start_node) -> None:  # type: ignore[no-untyped-def]
    pub = probe.command_publisher()
    bridge = _bridge(start_node, "command_timeout:=0.01", "diagnostics_period:=0.05")
    _connected(probe, bridge)
    assert probe.wait_for(lambda: len(probe.joint_states) > 2, 10.0), bridge.log()
    names = list(probe.joint_states[0].name)
    i = names.index(ARM_JOINT)
    target = float(probe.joint_states[0].position[i]) - 0.3  # [rad] elbow bends by 0.3 rad
    pub.publish(JointState(name=[ARM_JOINT], position=[target]))  # unstamped, partial: one joint
    # Then silence: every tick times out, the last valid command is held.
    n = len(probe.joint_states)
    sim_time = 1.0  # [s]
    assert probe.wait_for(
        lambda: len(probe.joint_states) >= n + round(sim_time / CONTROL_PERIOD), 60.0
    )
    last = probe.joint_states[-1]
    assert last.position[i] == pytest.approx(target, abs=0.02)
    others = [k for k in range(len(names)) if k != i]
    q0 = np.array(probe.joint_states[0].position)
    assert np.max(np.abs(np.array(last.position)[others] - q0[others])) < 0.03  # [rad]
    d = probe.diagnostics[-1]
    assert int(d["applied"]) == 1 and int(d["timeouts"]) > 100


def _lockstep_run(probe: Probe, start_node, duration: float) -> list[bytes]:  # type: ignore[no-untyped-def]
    """One run with a scripted controller that answers every tick (stamp echoed)."""
    pub = probe.command_publisher()

    def answer(msg: JointState) -> None:
        k = round((msg.header.stamp.sec * NS + msg.header.stamp.nanosec) / (CONTROL_PERIOD * NS))
        i = list(msg.name).index(ARM_JOINT)
        # Closed loop: the command depends on the measured state, so any reordering shows.
        cmd = JointState(name=[ARM_JOINT], position=[msg.position[i] - 0.002 * (k % 50)])
        cmd.header.stamp = msg.header.stamp
        pub.publish(cmd)

    probe.on_joint_state = answer
    bridge = _bridge(
        start_node,
        "autostart:=false",
        f"duration:={duration}",
        "hold_without_controller:=false",
        "command_timeout:=5.0",  # a loaded test machine must not turn into a timeout
    )
    _connected(probe, bridge)
    assert probe.call("/sim/start").success
    n = round(duration / CONTROL_PERIOD)
    assert probe.wait_for(lambda: bool(probe.events) and probe.events[-1][0] == "done", 60.0), (
        bridge.log()
    )
    assert probe.wait_for(lambda: len(probe.raw) >= n, 5.0)
    assert bridge.stop() == 0
    d = probe.diagnostics[-1]
    assert int(d["timeouts"]) == 0 and int(d["applied"]) == n  # every tick answered
    return list(probe.raw)


def _bits(msg: JointState) -> tuple:
    return (
        msg.header.stamp.sec,
        msg.header.stamp.nanosec,
        tuple(msg.name),
        np.asarray(msg.position).tobytes(),
        np.asarray(msg.velocity).tobytes(),
        np.asarray(msg.effort).tobytes(),
    )


@pytest.mark.slow
def test_lockstep_runs_are_deterministic(ros_env: dict[str, str], start_node) -> None:  # type: ignore[no-untyped-def]
    runs = []
    for _ in range(2):
        probe = Probe()
        try:
            runs.append(_lockstep_run(probe, start_node, duration=0.4))
        finally:
            probe.close()
    assert len(runs[0]) == round(0.4 / CONTROL_PERIOD)
    # Compare decoded values bit for bit (the CDR bytes carry uninitialized alignment padding).
    decoded = [[_bits(deserialize_message(raw, JointState)) for raw in run] for run in runs]
    assert decoded[0] == decoded[1]
    # and the controller did act on the state: the elbow moved away from half-sitting
    first = deserialize_message(runs[0][0], JointState)
    last = deserialize_message(runs[0][-1], JointState)
    i = list(first.name).index(ARM_JOINT)
    assert abs(last.position[i] - first.position[i]) > 0.01


def test_push_and_reset_services(probe: Probe, start_node) -> None:  # type: ignore[no-untyped-def]
    bridge = _bridge(start_node, "diagnostics_period:=0.05", "autostart:=false")
    _connected(probe, bridge)
    assert probe.call("/sim/start").success
    assert probe.wait_for(lambda: len(probe.joint_states) > 2, 10.0), bridge.log()
    assert probe.joint_states[0].header.stamp.sec == probe.joint_states[0].header.stamp.nanosec == 0
    q0 = np.array(probe.joint_states[0].position)  # half-sitting at t = 0
    reply = probe.call("/sim/push")
    assert reply.success and "released" in reply.message

    def kinds() -> list[str]:
        return [kind for kind, _ in probe.events]

    # The bob swings in and strikes the robot: release then impact, on the bridge's clock.
    assert probe.wait_for(lambda: "impact" in kinds(), 30.0), (kinds(), bridge.log())
    assert kinds().index("push") < kinds().index("release") < kinds().index("impact")
    impact = dict(probe.events[kinds().index("impact")][1])
    assert float(impact["speed"]) > 1.0  # [m/s] a real strike, not a touch
    t_impact = float(impact["t"])
    assert probe.call("/sim/reset").success
    assert probe.wait_for(lambda: kinds().count("reset") >= 2, 10.0), kinds()
    reset_t = float(probe.events[len(kinds()) - 1 - kinds()[::-1].index("reset")][1]["t"])
    assert reset_t > t_impact  # the clock keeps running across a reset
    period_ns = round(CONTROL_PERIOD * NS)
    reset_ns = round(reset_t * NS / period_ns) * period_ns  # the tick of the reset

    def stamps() -> list[int]:
        return [m.header.stamp.sec * NS + m.header.stamp.nanosec for m in probe.joint_states]

    assert probe.wait_for(lambda: stamps()[-1] > reset_ns, 10.0)
    assert np.all(np.diff(stamps()) == period_ns)  # no tick lost or repeated by the reset
    # The first state after the reset is half-sitting again.
    after = probe.joint_states[stamps().index(reset_ns)]
    assert np.max(np.abs(np.array(after.position) - q0)) < 1e-9


def test_runtime_parameter_changes_are_validated(probe: Probe, start_node) -> None:  # type: ignore[no-untyped-def]
    bridge = _bridge(start_node)
    _connected(probe, bridge)
    ok = probe.set_parameter("command_timeout", 0.3)
    assert ok.successful, ok.reason
    out_of_range = probe.set_parameter("command_timeout", -1.0)
    assert not out_of_range.successful and "command_timeout" in out_of_range.reason
    model = probe.set_parameter("sim.gains.legs.kp", 1000.0)
    assert not model.successful and "start-up only" in model.reason


@pytest.mark.parametrize(
    ("param", "named"),
    [
        ("sim.timestep:=-1.0", "sim.timestep"),
        ("mode:=fast", "mode"),
        ("scenario:=no_such", "no_such"),
    ],
)
def test_bad_parameters_stop_the_node_with_a_message_naming_them(
    start_node,  # type: ignore[no-untyped-def]
    param: str,
    named: str,
) -> None:
    bridge = _bridge(start_node, param)
    assert bridge.proc.wait(60) == EXIT_CONFIG_ERROR
    assert named in bridge.log() and "error" in bridge.log()

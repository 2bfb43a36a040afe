"""``stabilizer_node`` as its own process over real DDS, closing the loop on the MuJoCo Talos.

The test process plays the robot driver in lockstep: it publishes the sensors
of tick k (stamped t_k), waits for the ``/joint_commands`` stamped t_k, applies
it to the simulation and goes on. It also publishes a standing ``/reference``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import RosProbe
from sensor_msgs.msg import Imu, JointState
from sim_helpers import standing_reference
from trajectory_msgs.msg import MultiDOFJointTrajectory

from reactive_stepping.ros import messages
from reactive_stepping.ros.node_main import EXIT_CONFIG_ERROR
from reactive_stepping.ros.stabilizer_node import DIAGNOSTIC_NAME
from reactive_stepping.wholebody.robot_model import load_talos
from sim_bridge.robot.config import Scenario
from sim_bridge.robot.sim import TalosSim
from sim_bridge.ros.runner import run_ros
from sim_bridge.runner import simulate

pytestmark = pytest.mark.ros

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
DISCOVERY_TIMEOUT = 20.0  # [s]
TICK_TIMEOUT = 5.0  # [s] wall time for one command
CONTROL_PERIOD = 5e-3  # [s]
SPIN_SLICE = 0.005  # [s] the lockstep loop waits for one command per tick
SIGINT_TIMEOUT = 5.0  # [s] wall time for a node to exit after SIGINT


class RobotProbe(RosProbe):
    """Publishes the simulated robot's sensors and the reference; records the node's outputs."""

    def __init__(self) -> None:
        super().__init__("stabilizer_probe", spin_slice=SPIN_SLICE)
        n = self.node
        self.pub_joints = n.create_publisher(JointState, "/joint_states", QOS)
        self.pub_imu = n.create_publisher(Imu, "/imu", QOS)
        self.pub_left = n.create_publisher(WrenchStamped, "/left_foot/wrench", QOS)
        self.pub_right = n.create_publisher(WrenchStamped, "/right_foot/wrench", QOS)
        self.pub_ref = n.create_publisher(MultiDOFJointTrajectory, "/reference", QOS)
        self.commands: dict[int, JointState] = {}
        self.trunk: list[Odometry] = []
        self.com: list[PointStamped] = []
        self.zmp: list[PointStamped] = []
        self.diag: list[DiagnosticArray] = []
        self.sub_commands = n.create_subscription(
            JointState, "/joint_commands", self._on_command, QOS
        )
        n.create_subscription(Odometry, "/trunk_error", self.trunk.append, QOS)
        n.create_subscription(PointStamped, "/stabilizer/com", self.com.append, QOS)
        n.create_subscription(PointStamped, "/stabilizer/zmp", self.zmp.append, QOS)
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diag.append, QOS)

    def _on_command(self, msg: JointState) -> None:
        self.commands[messages.NS_PER_S * msg.header.stamp.sec + msg.header.stamp.nanosec] = msg

    def publish_tick(
        self, ns: int, sim: TalosSim, obs: Any, imu_quat: np.ndarray | None = None
    ) -> None:
        sec, nanosec = divmod(ns, messages.NS_PER_S)
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nanosec
        js.name = list(sim.joint_names)
        js.position = [float(v) for v in obs.q]
        js.velocity = [float(v) for v in obs.dq]
        imu = Imu()
        imu.header.stamp = js.header.stamp
        imu.header.frame_id = "base_link"
        w, x, y, z = obs.imu.quat if imu_quat is None else imu_quat
        imu.orientation.w, imu.orientation.x = float(w), float(x)
        imu.orientation.y, imu.orientation.z = float(y), float(z)
        wrenches = []
        for frame, wrench in (
            ("left_sole_link", obs.left_wrench),
            ("right_sole_link", obs.right_wrench),
        ):
            ws = WrenchStamped()
            ws.header.stamp = js.header.stamp
            ws.header.frame_id = frame
            ws.wrench.force.x, ws.wrench.force.y, ws.wrench.force.z = (
                float(v) for v in wrench.force
            )
            ws.wrench.torque.x, ws.wrench.torque.y, ws.wrench.torque.z = (
                float(v) for v in wrench.torque
            )
            wrenches.append(ws)
        self.pub_joints.publish(js)
        self.pub_imu.publish(imu)
        self.pub_left.publish(wrenches[0])
        self.pub_right.publish(wrenches[1])


@pytest.fixture
def probe(ros_env: dict[str, str]) -> Any:
    p = RobotProbe()
    yield p
    p.close()


def test_closes_the_loop_over_topics_and_holds_on_bad_sensors(
    start_node: Any, probe: RobotProbe
) -> None:
    node = start_node("stabilizer_node", "--ros-args", "-p", "diagnostics_period:=0.2")
    probe.wait_matched(
        DISCOVERY_TIMEOUT,
        publishers=[probe.pub_joints, probe.pub_ref],
        subscriptions=[probe.sub_commands],
        process=node,
        what="stabilizer_node discovery",
    )
    robot = load_talos()
    sim = TalosSim()
    obs = sim.reset()
    ref = standing_reference(robot)
    n_ticks = 200  # 1 s
    bad_tick = 150  # a non-finite IMU orientation
    implausible_tick = 170  # a finite IMU orientation of norm 1e6: not a rotation
    names = list(sim.joint_names)
    previous: np.ndarray | None = None
    for k in range(n_ticks):
        ns = round(k * CONTROL_PERIOD * messages.NS_PER_S)
        ref.t = ns / messages.NS_PER_S
        probe.pub_ref.publish(messages.reference_to_msg(ref))
        bad_imu = None
        if k == bad_tick:
            bad_imu = np.array([math.nan, 0.0, 0.0, 0.0])
        elif k == implausible_tick:
            bad_imu = 1e6 * np.asarray(obs.imu.quat, dtype=float)
        probe.publish_tick(ns, sim, obs, bad_imu)
        tick_ns = ns

        def answered(tick_ns: int = tick_ns) -> bool:
            return tick_ns in probe.commands

        probe.spin_until(answered, TICK_TIMEOUT, f"command of tick {k}")
        cmd = probe.commands[ns]
        by_name = dict(zip(cmd.name, cmd.position, strict=True))
        q_des = np.array([by_name[n] for n in names])
        assert np.isfinite(q_des).all()
        assert np.all(q_des >= sim.lower) and np.all(q_des <= sim.upper)
        if k in (bad_tick, implausible_tick):
            assert previous is not None
            np.testing.assert_array_equal(q_des, previous)  # last command held
        previous = q_des
        obs = sim.step(q_des)
        assert not obs.fallen
    # A message older than the last tick is dropped as stale.
    probe.publish_tick(0, sim, obs)
    probe.spin_until(
        lambda: any(
            (v := messages.diagnostic_values(d, DIAGNOSTIC_NAME)) is not None
            and int(v["dropped_stale"]) >= 4
            for d in probe.diag
        ),
        DISCOVERY_TIMEOUT,
        "diagnostics counting the stale messages",
    )
    values = [
        v for d in probe.diag if (v := messages.diagnostic_values(d, DIAGNOSTIC_NAME)) is not None
    ][-1]
    assert int(values["dropped_nonfinite"]) == 1
    assert int(values["dropped_implausible"]) == 1
    assert int(values["held_ticks"]) >= 2
    assert int(values["ticks"]) == n_ticks
    assert float(values["cycle_p50_us"]) > 0.0
    # Trunk error, COM and ZMP published every tick, finite, and physically sensible.
    assert len(probe.trunk) >= n_ticks - 2 and len(probe.com) >= n_ticks - 2  # 2 held ticks
    com = np.array([[m.point.x, m.point.y, m.point.z] for m in probe.com])
    zmp = np.array([[m.point.x, m.point.y, m.point.z] for m in probe.zmp])
    assert np.isfinite(com).all() and np.isfinite(zmp).all()
    np.testing.assert_allclose(com[-1], obs.ground_truth.com, atol=0.01)
    np.testing.assert_allclose(zmp[-1, :2], com[-1, :2], atol=0.01)  # at rest: ZMP under COM
    err = probe.trunk[-1]
    assert abs(err.pose.pose.position.x - (ref.com_position[0] - com[-1, 0])) < 1e-6


def test_sigint_stops_an_idle_node_with_a_paused_sim_clock(
    start_node: Any, probe: RobotProbe
) -> None:
    """No sensor message, no /clock: nothing wakes the executor but its bounded waits."""
    node = start_node("stabilizer_node", "--ros-args", "-p", "use_sim_time:=true")
    probe.wait_matched(
        DISCOVERY_TIMEOUT, publishers=[probe.pub_joints], process=node, what="stabilizer_node"
    )
    t0 = time.monotonic()
    returncode = node.stop(timeout=SIGINT_TIMEOUT)
    log = node.log_path.read_text(errors="replace")
    assert returncode == 0, log  # not killed after the timeout
    assert time.monotonic() - t0 < SIGINT_TIMEOUT
    assert "Traceback" not in log and "FATAL" not in log and "File \"" not in log, log


def test_out_of_range_parameter_stops_the_node_with_the_key(start_node: Any) -> None:
    node = start_node("stabilizer_node", "--ros-args", "-p", "dcm_gain:=-1.0")
    code = node.proc.wait(60)
    assert code == EXIT_CONFIG_ERROR
    assert "dcm_gain" in node.log()


def test_parameters_have_descriptors_and_bad_values_are_refused(
    start_node: Any, probe: RobotProbe
) -> None:
    start_node("stabilizer_node", "--ros-args", "-p", "dcm_gain:=4")  # an int for a double
    n = probe.node
    get = n.create_client(GetParameters, "/stabilizer_node/get_parameters")
    put = n.create_client(SetParameters, "/stabilizer_node/set_parameters")
    describe = n.create_client(DescribeParameters, "/stabilizer_node/describe_parameters")
    probe.spin_until(
        lambda: get.service_is_ready() and put.service_is_ready() and describe.service_is_ready(),
        DISCOVERY_TIMEOUT,
        "parameter services",
    )

    def call(client: Any, request: Any) -> Any:
        future = client.call_async(request)
        probe.spin_until(future.done, DISCOVERY_TIMEOUT, "service response")
        return future.result()

    values = call(get, GetParameters.Request(names=["dcm_gain", "ik.iterations"])).values
    assert values[0].double_value == 4.0 and values[1].integer_value == 1
    desc = call(describe, DescribeParameters.Request(names=["foot_damping_gain"])).descriptors[0]
    assert "rad/(N*m*s)" in desc.description
    assert desc.floating_point_range[0].to_value == pytest.approx(0.1)
    bad = ParameterMsg(
        name="zmp_margin",
        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5),
    )
    result = call(put, SetParameters.Request(parameters=[bad])).results[0]
    assert not result.successful and "zmp_margin" in result.reason
    good = ParameterMsg(
        name="torso_gain",
        value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5),
    )
    assert call(put, SetParameters.Request(parameters=[good])).results[0].successful


@pytest.mark.sim
@pytest.mark.slow
def test_full_controller_over_ros_agrees_with_inproc(
    ros_env: dict[str, str], tmp_path: Any
) -> None:
    """Three processes in lockstep (bridge, planner_node, stabilizer_node) vs one process."""
    scenario = Scenario(name="stand_short", duration=1.0, controller="full")
    summary = run_ros(scenario, "full", tmp_path / "ros", env=ros_env)
    assert summary["fell"] is False
    assert summary["ticks"] == 200
    assert summary["commands"]["timeouts"] == 0  # every tick answered by stabilizer_node
    assert summary["commands"]["applied"] == 200
    assert summary["commands"]["refused"] == 0 and summary["commands"]["clamped"] == 0
    inproc = simulate(scenario, "full").summary
    assert inproc["fell"] is False
    assert summary["max_tilt_deg"] == pytest.approx(inproc["max_tilt_deg"], abs=0.2)

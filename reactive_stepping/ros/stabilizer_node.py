"""``stabilizer_node``: the balance stabilizer behind ROS 2 topics (thin rclpy layer).

Subscribed (reliable):

* ``/joint_states`` (sensor_msgs/JointState): q [rad], dq [rad/s] by joint name;
* ``/imu`` (sensor_msgs/Imu): trunk attitude, frame ``estimator.imu_frame``;
* ``/left_foot/wrench``, ``/right_foot/wrench`` (geometry_msgs/WrenchStamped):
  ground reaction on each foot, at and in ``left_sole_link`` / ``right_sole_link``
  (``estimator.wrench_frame: sole``) or the ankle links (``ankle``);
* ``/reference`` (trajectory_msgs/MultiDOFJointTrajectory): the planner's
  bundle, decoded by :func:`reactive_stepping.ros.messages.reference_from_msg`.

Published, once per sensor tick (the four sensor messages with the same
``header.stamp``), all stamped with that tick's stamp:

* ``/joint_commands`` (sensor_msgs/JointState): desired positions [rad] of every
  model joint, by name — the lockstep bridge waits for this stamp;
* ``/trunk_error`` (nav_msgs/Odometry, :func:`messages.trunk_error_to_odometry`):
  reference minus measured COM position and velocity, world frame;
* ``/stabilizer/com``, ``/stabilizer/zmp`` (geometry_msgs/PointStamped): the
  estimated COM and the ZMP measured from the foot wrenches, world frame;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray, every
  ``diagnostics_period``): status, cycle time p50/p99, dropped-input counters.

Bad input, nothing lost: a sensor message that is non-finite, beyond a
plausibility limit (``joint_position_margin``, ``joint_max_velocity``,
``imu_max_angular_velocity``, ``imu_max_acceleration``,
``imu_quaternion_tolerance``, ``wrench_max_force``, ``wrench_max_torque``;
counted in ``dropped_implausible``, warned once per second and kind), of unknown
joints, in an unexpected frame or older than the last tick is dropped and
counted; a tick whose sensor set contains a dropped message is answered with
the last command (held). With ``reference_sync`` (lockstep simulation; the
runner's ``full`` controller sets it) a complete tick waits, at most
``reference_wait`` of wall time, for the ``/reference`` stamped with its own
stamp, so it never runs on the previous tick's reference because DDS delivered
the sensors first; it also publishes ``/stabilizer_node/lockstep_ready``
(std_msgs/Bool, latched): true once the sensors and ``/reference`` have
publishers (a runner starts the clock after that). A missing, stale or
non-finite reference holds the last command too
(:class:`~reactive_stepping.wholebody.stabilizer.Stabilizer`). No NaN is ever published.

Parameters: ``config/stabilizer.yaml`` (``stabilizer_node: ros__parameters:``),
the fields of :class:`~reactive_stepping.wholebody.stabilizer.StabilizerConfig` plus
:class:`StabilizerNodeConfig`; every one declared with a descriptor, changes
validated (a bad value is refused with a reason). A malformed file or an
out-of-range value stops the node with a message naming the key.

Executor: ``executor: events`` (default) spins the node with rclpy's C++ events
executor (five callbacks a tick: measured 0.66-0.76 real-time factor of the
three-process lockstep loop against 0.39-0.49 with ``single_threaded``, which
remains the fallback).
"""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from reactive_stepping.errors import InvalidInputError, ReactiveSteppingError
from reactive_stepping.params import config_from_mapping, flatten_config, param
from reactive_stepping.realtime import TickCollector
from reactive_stepping.reference import Reference
from reactive_stepping.resources import config_path
from reactive_stepping.ros import messages
from reactive_stepping.ros.node_main import (
    EXECUTOR_DESCRIPTION,
    EXECUTORS,
    DeferredTick,
    LockstepReady,
    gather_node_params,
    make_executor,
    parameter_overrides,
    run_node,
)
from reactive_stepping.ros.parameters import ConfigParameters, NamedParametersNode
from reactive_stepping.timing import NS_PER_S, STAMP_SLACK_NS, CycleStats, seconds_from_ns
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import ImuSample, WrenchSample
from reactive_stepping.wholebody.robot_model import ANKLE_FRAME, SOLE_FRAME, RobotModel, load_talos
from reactive_stepping.wholebody.stabilizer import STATUS_OK, Stabilizer, StabilizerConfig

NODE_NAME = "stabilizer_node"
DIAGNOSTIC_NAME = "stabilizer_node: stabilizer"
DEFAULT_CONFIG = "stabilizer.yaml"
QUEUE_DEPTH = 100  # sensor messages of several ticks may queue while a tick is processed
SENSOR_TOPICS = ("/joint_states", "/imu", "/left_foot/wrench", "/right_foot/wrench")
LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class StabilizerNodeConfig:
    """Parameters of the node itself (the stabilizer's are StabilizerConfig)."""

    diagnostics_period: float = param(
        1.0, unit="s", description="period of /diagnostics (node clock)", low=0.01, high=60.0
    )
    pending_ticks: int = param(
        20,
        description="incomplete sensor ticks kept while waiting for their messages",
        low=1,
        high=1000,
    )
    reference_sync: bool = param(
        False,
        dynamic=False,
        description="lockstep simulation: a sensor tick waits for the reference stamped with "
        "its own stamp (as in the in-process loop) instead of using the latest one",
    )
    reference_wait: float = param(
        0.5, unit="s", low=0.0, high=60.0,
        description="reference_sync: longest wall time a tick waits for its reference "
        "before running with the latest one",
    )
    executor: str = param(
        "events", choices=EXECUTORS, dynamic=False, description=EXECUTOR_DESCRIPTION
    )
    collect_between_ticks: bool = param(
        True, dynamic=False,
        description="run Python's garbage collector after each tick's output is published "
        "(start-up objects frozen, automatic collection off) instead of inside a tick",
    )
    # Plausibility limits: finite values no sensor of the robot reports. A message beyond
    # one is dropped (the tick is held) and counted in dropped_implausible.
    joint_position_margin: float = param(
        0.2, unit="rad", low=0.0, high=10.0,
        description="plausibility limit: a /joint_states position this far beyond the "
        "model's joint limits is not a measurement",
    )
    joint_max_velocity: float = param(
        50.0, unit="rad/s", low=0.1, high=1e4,
        description="plausibility limit: a /joint_states velocity beyond this is not a "
        "measurement",
    )
    imu_max_angular_velocity: float = param(
        30.0, unit="rad/s", low=0.1, high=1e4,
        description="plausibility limit: an /imu angular velocity beyond this (any axis) is "
        "not a measurement",
    )
    imu_max_acceleration: float = param(
        300.0, unit="m/s^2", low=1.0, high=1e5,
        description="plausibility limit: an /imu linear acceleration beyond this (any axis) "
        "is not a measurement",
    )
    imu_quaternion_tolerance: float = param(
        0.1, low=1e-6, high=1.0,
        description="plausibility limit: an /imu orientation whose norm differs from 1 by "
        "more than this is not a rotation",
    )
    wrench_max_force: float = param(
        10000.0, unit="N", low=1.0, high=1e6,
        description="plausibility limit: a foot force beyond this (any axis; Talos weighs "
        "886 N) is not a measurement",
    )
    wrench_max_torque: float = param(
        2000.0, unit="N*m", low=0.1, high=1e6,
        description="plausibility limit: a foot torque beyond this (any axis) is not a "
        "measurement",
    )


@dataclass
class InputCounters:
    """What happened to the inputs (published in /diagnostics)."""

    ticks: int = 0
    held_ticks: int = 0
    dropped_nonfinite: int = 0
    dropped_stale: int = 0
    dropped_invalid: int = 0
    dropped_implausible: int = 0  # finite, but beyond a plausibility limit
    references_received: int = 0
    references_dropped: int = 0
    ticks_without_reference: int = 0  # reference_sync: ran with an older reference

    def as_dict(self) -> dict[str, int]:
        """Name -> count."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def stamp_ns(msg: Any) -> int:
    """``header.stamp`` of a message in nanoseconds."""
    return int(msg.header.stamp.sec) * messages.NS_PER_S + int(msg.header.stamp.nanosec)


def imu_from_msg(msg: Imu) -> ImuSample:
    """Core IMU sample of a sensor_msgs/Imu (orientation x, y, z, w)."""
    o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    return ImuSample(
        np.array([o.x, o.y, o.z, o.w]), np.array([g.x, g.y, g.z]), np.array([a.x, a.y, a.z])
    )


def wrench_from_msg(msg: WrenchStamped) -> WrenchSample:
    """Core wrench sample of a geometry_msgs/WrenchStamped."""
    f, t = msg.wrench.force, msg.wrench.torque
    return WrenchSample(np.array([f.x, f.y, f.z]), np.array([t.x, t.y, t.z]))


class StabilizerNode(NamedParametersNode):
    """The stabilizer node (see the module docstring)."""

    def __init__(
        self,
        node_config: StabilizerNodeConfig,
        stabilizer_config: StabilizerConfig,
        typed_overrides: Mapping[str, Any] | None = None,
        robot: RobotModel | None = None,
    ) -> None:
        super().__init__(NODE_NAME, parameter_overrides=parameter_overrides(typed_overrides))
        self._node_params = ConfigParameters(self, node_config, on_change=self._on_node_config)
        self._stab_params = ConfigParameters(
            self, stabilizer_config, on_change=self._on_stabilizer_config
        )
        self.config = self._node_params.config
        self.robot = robot if robot is not None else load_talos()
        self.stabilizer = Stabilizer(self.robot, self._stab_params.config)
        frames = SOLE_FRAME if stabilizer_config.estimator.wrench_frame == "sole" else ANKLE_FRAME
        self._wrench_frames = (frames[Side.LEFT], frames[Side.RIGHT])
        self._imu_frame = stabilizer_config.estimator.imu_frame
        self.counters = InputCounters()
        self._pending: dict[int, dict[int, Any]] = {}  # stamp [ns] -> topic index -> msg | None
        self._last_tick_ns = -1
        self._reference: Reference | None = None
        # reference_sync: the complete sensor tick (stamp [ns], messages) waiting for its
        # reference.
        self._deferred: DeferredTick[tuple[int, dict[int, Any]]] | None = None
        self._cycle = CycleStats()
        self._last_status = "no tick yet"
        self._last_diag_t = -math.inf
        self._warned: dict[str, float] = {}

        qos = QoSProfile(depth=QUEUE_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self._pub_cmd = self.create_publisher(JointState, "/joint_commands", qos)
        self._pub_trunk = self.create_publisher(Odometry, "/trunk_error", messages.LATCHED_QOS)
        self._pub_com = self.create_publisher(PointStamped, "/stabilizer/com", qos)
        self._pub_zmp = self.create_publisher(PointStamped, "/stabilizer/zmp", qos)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos)
        sensor_subs = [
            self.create_subscription(JointState, SENSOR_TOPICS[0], self._on_joints, qos),
            self.create_subscription(Imu, SENSOR_TOPICS[1], self._on_imu, qos),
            self.create_subscription(WrenchStamped, SENSOR_TOPICS[2], self._on_left, qos),
            self.create_subscription(WrenchStamped, SENSOR_TOPICS[3], self._on_right, qos),
        ]
        sub_reference = self.create_subscription(
            MultiDOFJointTrajectory, "/reference", self._on_reference, qos
        )
        self.create_timer(self.config.diagnostics_period, self._publish_diagnostics)
        if self.config.reference_sync:
            self.lockstep_ready = LockstepReady(self, [*sensor_subs, sub_reference])
            self._deferred = DeferredTick(
                self, lambda held: self._run_tick(*held), self._on_reference_timeout
            )
        self.get_logger().info(
            f"{self.robot.n_joints} joints; IMU frame {self._imu_frame}, "
            f"wrench frames {self._wrench_frames}"
        )
        self._collector = TickCollector(self.config.collect_between_ticks)
        self._collector.start()

    def destroy_node(self) -> None:
        """Give the garbage collection back to CPython, then destroy the node."""
        self._collector.stop()
        super().destroy_node()

    # -------------------------------------------------------------- parameters
    def _on_node_config(self, cfg: StabilizerNodeConfig) -> None:
        self.config = cfg

    def _on_stabilizer_config(self, cfg: StabilizerConfig) -> None:
        self.stabilizer.set_config(cfg)

    def _warn(self, key: str, text: str) -> None:
        now = seconds_from_ns(self.get_clock().now().nanoseconds)
        if now - self._warned.get(key, -math.inf) > 1.0:
            self.get_logger().warning(text)
            self._warned[key] = now

    # -------------------------------------------------------------- inputs
    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        self.counters.references_received += 1
        try:
            ref = messages.reference_from_msg(msg)
        except (InvalidInputError, ValueError, KeyError) as exc:
            self.counters.references_dropped += 1
            self._warn("reference", f"reference dropped: {exc}")
            return
        if not messages.is_finite_reference(ref):
            self.counters.references_dropped += 1
            self._warn("reference", "non-finite reference dropped")
            return
        self._reference = ref
        if self._deferred is not None:
            self._deferred.release_if(lambda held: self._has_reference_for(held[0]))

    def _on_joints(self, msg: JointState) -> None:
        value: Any = None
        try:
            q = self.robot.joint_vector_from_names(list(msg.name), np.asarray(msg.position))
            dq = np.zeros(self.robot.n_joints)
            if len(msg.velocity) == len(msg.name):
                dq = self.robot.joint_vector_from_names(
                    list(msg.name), np.asarray(msg.velocity), default=dq
                )
            if not (np.isfinite(q).all() and np.isfinite(dq).all()):
                self.counters.dropped_nonfinite += 1
                self._warn("joints", "non-finite /joint_states dropped")
            elif why := self._implausible_joints(q, dq):
                self._drop_implausible("joints", f"/joint_states dropped: implausible {why}")
            else:
                value = (q, dq)
        except InvalidInputError as exc:
            self.counters.dropped_invalid += 1
            self._warn("joints", f"/joint_states dropped: {exc}")
        self._add(0, msg, value)

    def _on_imu(self, msg: Imu) -> None:
        value: Any = None
        sample = imu_from_msg(msg)
        if msg.header.frame_id and msg.header.frame_id != self._imu_frame:
            self.counters.dropped_invalid += 1
            self._warn(
                "imu", f"/imu in frame {msg.header.frame_id!r}, expected {self._imu_frame!r}"
            )
        elif not (
            np.isfinite(sample.orientation).all() and np.isfinite(sample.angular_velocity).all()
        ):
            self.counters.dropped_nonfinite += 1
            self._warn("imu", "non-finite /imu dropped")
        elif why := self._implausible_imu(sample):
            self._drop_implausible("imu", f"/imu dropped: implausible {why}")
        else:
            value = sample
        self._add(1, msg, value)

    def _on_left(self, msg: WrenchStamped) -> None:
        self._on_wrench(2, msg)

    def _on_right(self, msg: WrenchStamped) -> None:
        self._on_wrench(3, msg)

    def _on_wrench(self, index: int, msg: WrenchStamped) -> None:
        value: Any = None
        expected = self._wrench_frames[index - 2]
        sample = wrench_from_msg(msg)
        if msg.header.frame_id and msg.header.frame_id != expected:
            self.counters.dropped_invalid += 1
            self._warn("wrench", f"wrench in frame {msg.header.frame_id!r}, expected {expected!r}")
        elif not sample.is_finite():
            self.counters.dropped_nonfinite += 1
            self._warn("wrench", f"non-finite {SENSOR_TOPICS[index]} dropped")
        elif why := self._implausible_wrench(sample):
            self._drop_implausible(
                "wrench", f"{SENSOR_TOPICS[index]} dropped: implausible {why}"
            )
        else:
            value = sample
        self._add(index, msg, value)

    # -------------------------------------------------------------- plausibility
    def _drop_implausible(self, key: str, text: str) -> None:
        self.counters.dropped_implausible += 1
        self._warn(f"implausible {key}", f"{text}; {self.counters.dropped_implausible} so far")

    def _implausible_joints(self, q: np.ndarray, dq: np.ndarray) -> str:
        """Why finite joint states cannot be a measurement ("" when they can)."""
        cfg, robot = self.config, self.robot
        beyond = np.maximum(robot.joint_lower - q, q - robot.joint_upper)  # [rad]
        if beyond.max(initial=0.0) > cfg.joint_position_margin:
            i = int(np.argmax(beyond))
            return (
                f"position {q[i]:.3g} rad of joint {i}, {beyond[i]:.3g} rad beyond its limit "
                f"(joint_position_margin = {cfg.joint_position_margin:g} rad)"
            )
        fastest = float(np.max(np.abs(dq), initial=0.0))
        if fastest > cfg.joint_max_velocity:
            return (
                f"joint velocity {fastest:.3g} rad/s "
                f"(joint_max_velocity = {cfg.joint_max_velocity:g} rad/s)"
            )
        return ""

    def _implausible_imu(self, sample: ImuSample) -> str:
        """Why a finite IMU sample cannot be a measurement ("" when it can)."""
        cfg = self.config
        norm = float(np.linalg.norm(sample.orientation))
        if abs(norm - 1.0) > cfg.imu_quaternion_tolerance:
            return (
                f"orientation norm {norm:.3g} "
                f"(imu_quaternion_tolerance = {cfg.imu_quaternion_tolerance:g})"
            )
        gyro = float(np.max(np.abs(sample.angular_velocity)))
        if gyro > cfg.imu_max_angular_velocity:
            return (
                f"angular velocity {gyro:.3g} rad/s "
                f"(imu_max_angular_velocity = {cfg.imu_max_angular_velocity:g} rad/s)"
            )
        acc = np.asarray(sample.linear_acceleration, dtype=float)
        if np.isfinite(acc).all() and float(np.max(np.abs(acc))) > cfg.imu_max_acceleration:
            return (
                f"acceleration {float(np.max(np.abs(acc))):.3g} m/s^2 "
                f"(imu_max_acceleration = {cfg.imu_max_acceleration:g} m/s^2)"
            )
        return ""

    def _implausible_wrench(self, sample: WrenchSample) -> str:
        """Why a finite wrench cannot be a measurement ("" when it can)."""
        cfg = self.config
        force = float(np.max(np.abs(sample.force)))
        if force > cfg.wrench_max_force:
            return f"force {force:.3g} N (wrench_max_force = {cfg.wrench_max_force:g} N)"
        torque = float(np.max(np.abs(sample.torque)))
        if torque > cfg.wrench_max_torque:
            return (
                f"torque {torque:.3g} N*m (wrench_max_torque = {cfg.wrench_max_torque:g} N*m)"
            )
        return ""

    def _add(self, index: int, msg: Any, value: Any) -> None:
        """File a sensor message under its tick; run the tick once its four messages are in."""
        ns = stamp_ns(msg)
        if ns <= self._last_tick_ns:
            self.counters.dropped_stale += 1
            self._warn("stale", f"{SENSOR_TOPICS[index]} older than the last tick dropped")
            return
        tick = self._pending.setdefault(ns, {})
        tick[index] = value
        while len(self._pending) > self.config.pending_ticks:
            oldest = min(self._pending)
            del self._pending[oldest]
            self.counters.dropped_stale += 1
        if len(tick) == len(SENSOR_TOPICS):
            del self._pending[ns]
            for old in [s for s in self._pending if s < ns]:  # never completed: superseded
                del self._pending[old]
                self.counters.dropped_stale += 1
            self._last_tick_ns = ns
            deferred = self._deferred
            if deferred is None:
                self._run_tick(ns, tick)
                return
            if deferred.held is not None:  # a newer tick is complete: stop waiting
                self.counters.ticks_without_reference += 1
                deferred.release()
            if self._has_reference_for(ns):
                self._run_tick(ns, tick)
            else:
                deferred.hold((ns, tick), self.config.reference_wait)

    # -------------------------------------------------------------- reference sync
    def _has_reference_for(self, ns: int) -> bool:
        """reference_sync: is the reference stamped ``ns`` (or later) in hand?"""
        ref = self._reference
        return ref is not None and ref.t * NS_PER_S >= ns - STAMP_SLACK_NS

    def _on_reference_timeout(self, held: tuple[int, dict[int, Any]]) -> None:
        self.counters.ticks_without_reference += 1
        self._warn(
            "reference_wait",
            f"no /reference for t = {seconds_from_ns(held[0]):.3f} s within "
            f"reference_wait = {self.config.reference_wait:g} s: using the latest one",
        )

    # -------------------------------------------------------------- control
    def _run_tick(self, ns: int, tick: dict[int, Any]) -> None:
        """One stabilizer tick, then garbage collection (:mod:`reactive_stepping.realtime`)."""
        self._stabilize(ns, tick)
        self._collector.after_tick()

    def _stabilize(self, ns: int, tick: dict[int, Any]) -> None:
        self._cycle.start()
        self.counters.ticks += 1
        t = seconds_from_ns(ns)
        stab = self.stabilizer
        if any(tick[i] is None for i in range(len(SENSOR_TOPICS))):
            self.counters.held_ticks += 1
            self._publish_command(ns, stab.last_command)
            self._last_status = "held: a sensor message of the tick was dropped"
            self._cycle.stop()
            return
        (q, dq), imu, left, right = tick[0], tick[1], tick[2], tick[3]
        try:
            out = stab.update(t, q, dq, imu, left, right, self._reference)
        except ReactiveSteppingError as exc:  # defensive: the core holds on its own
            self.counters.held_ticks += 1
            self._warn("update", f"stabilizer error, command held: {exc}")
            self._publish_command(ns, stab.last_command)
            self._cycle.stop()
            return
        status = str(out.diagnostics.get("status", ""))
        if status != STATUS_OK:
            self.counters.held_ticks += 1
            self._warn("status", f"command held: {status}")
        self._last_status = status
        self._publish_command(ns, out.q_des)
        err = out.trunk_error
        if err.is_finite():
            self._pub_trunk.publish(messages.trunk_error_to_odometry(err))
        if np.isfinite(out.com_measured).all():
            self._pub_com.publish(messages.point_stamped(out.com_measured, t))
        if np.isfinite(out.zmp_measured).all():
            self._pub_zmp.publish(messages.point_stamped(out.zmp_measured, t))
        self._cycle.stop()

    def _publish_command(self, ns: int, q_des: np.ndarray) -> None:
        if not np.isfinite(q_des).all():  # never publish NaN (the core already guarantees it)
            return
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, messages.NS_PER_S)
        msg.name = list(self.robot.joint_names)
        msg.position = [float(v) for v in q_des]
        self._pub_cmd.publish(msg)

    def _publish_diagnostics(self) -> None:
        t = seconds_from_ns(self.get_clock().now().nanoseconds)
        cycle = self._cycle.summary_us()
        values: dict[str, Any] = {
            "cycle_p50_us": cycle["p50"],
            "cycle_p99_us": cycle["p99"],
            "status": self._last_status,
            **self.counters.as_dict(),
            **{f"core_{k}": v for k, v in self.stabilizer.counters.items()},
        }
        dropped = (
            self.counters.dropped_nonfinite
            + self.counters.dropped_stale
            + self.counters.dropped_invalid
            + self.counters.dropped_implausible
            + self.counters.references_dropped
        )
        level = "ok" if self._last_status == STATUS_OK and dropped == 0 else "warn"
        self._pub_diag.publish(
            messages.diagnostic_array(
                t, DIAGNOSTIC_NAME, values, level=level, message=self._last_status
            )
        )


# ------------------------------------------------------------------ configuration


def load_node_config(
    files: Sequence[Path], overrides: Mapping[str, Any] | None = None
) -> tuple[StabilizerNodeConfig, StabilizerConfig, dict[str, Any]]:
    """Package defaults (config/stabilizer.yaml), then files, then -p; validated.

    Returns both configs and the typed values to hand to rcl as overrides
    (:func:`reactive_stepping.ros.node_main.parameter_overrides`).
    """
    raw = gather_node_params([config_path(DEFAULT_CONFIG), *files], NODE_NAME, overrides)
    node_keys = {f.name for f in fields(StabilizerNodeConfig)}
    node_cfg = config_from_mapping(
        StabilizerNodeConfig, {k: v for k, v in raw.items() if k in node_keys}
    )
    stab_cfg = config_from_mapping(
        StabilizerConfig, {k: v for k, v in raw.items() if k not in node_keys}
    )
    typed: dict[str, Any] = {k: getattr(node_cfg, k) for k in node_keys}
    typed.update(flatten_config(stab_cfg))
    return node_cfg, stab_cfg, typed


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``stabilizer_node``.

    Spun in bounded waits (:func:`reactive_stepping.ros.node_main.spin_until_shutdown`):
    a SIGINT stops the node promptly even while no sensor message arrives.
    """
    return run_node(
        NODE_NAME,
        args,
        load=load_node_config,
        make_node=lambda c: StabilizerNode(*c),
        make_executor=lambda node: make_executor(node.config.executor),
    )


if __name__ == "__main__":
    sys.exit(main())

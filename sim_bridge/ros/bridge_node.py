"""``sim_bridge_node``: the simulated Talos behind ROS topics, as a robot driver would be.

Topics published (all stamped with the simulated time of tick k, ``t_k = k * sim.control_period``;
``/clock`` is the time source of every node with ``use_sim_time``):

======================  ===============================  =========================================
topic                   type                             content
======================  ===============================  =========================================
``/clock``              rosgraph_msgs/Clock              t_k, published first in each tick
``/joint_states``       sensor_msgs/JointState           q [rad], dq [rad/s], tau [N*m], by name
``/imu``                sensor_msgs/Imu                  frame ``base_link``: orientation (IMU ->
                                                         world), angular velocity, specific force
``/left_foot/wrench``   geometry_msgs/WrenchStamped      ground reaction at/in ``left_sole_link``
``/right_foot/wrench``  geometry_msgs/WrenchStamped      ground reaction at/in ``right_sole_link``
``/sim/ground_truth``   nav_msgs/Odometry                evaluation only: base pose in ``world``,
                                                         twist in ``base_link`` (ROS convention)
``/sim/ground_truth/``  geometry_msgs/PointStamped       evaluation only: the robot's centre of
``com``                                                  mass [m] in ``world``
``/sim/events``         diagnostic_msgs/DiagnosticArray  one DiagnosticStatus per event (below)
``/diagnostics``        diagnostic_msgs/DiagnosticArray  command counters, every diagnostics_period
======================  ===============================  =========================================

``/sim/events`` format: ``header.stamp`` = simulated time of the event; each
``status[i]`` has ``name = "sim_bridge_node/event"``, ``message`` = the kind
(``start``, ``reset``, ``release``, ``impact``, ``fall``, ``push``, ``done``),
``level`` OK (ERROR for ``fall``), ``hardware_id = "talos_sim"``, and
``values`` = KeyValue pairs: ``t`` [s] plus the event's details (``done``
carries ``published.<topic>`` = messages published on each topic). QoS:
reliable, transient_local (late subscribers get the history).

Subscribed: ``/joint_commands`` (sensor_msgs/JointState): desired positions
[rad] by joint name; a subset of the joints is allowed, the others keep their
last command. A message is **refused** (nothing of it applied) when it has no
names, ``len(position) != len(name)``, repeated names, an unknown joint name,
a non-finite position, or a position beyond a joint limit by more than
``joint_limit_tolerance``; values beyond a limit by less are **clamped**. Like a
robot driver, the bridge also limits how far the applied command moves a joint
in one tick (``joint_speed_limit``: a command step beyond it is approached at
that speed, counted in ``speed_limited``). Every case is counted
(``/diagnostics``) and warned about, rate-limited.

Lockstep protocol (``mode: lockstep``, the default):

1. the bridge publishes ``/clock`` = t_k, then the sensors of tick k stamped t_k;
2. it waits for a ``/joint_commands`` whose ``header.stamp`` equals t_k (a
   controller echoes the stamp of the ``/joint_states`` it answers), at most
   ``command_timeout`` of wall time; on timeout it holds the last valid
   command (counted in ``timeouts``). With ``hold_without_controller`` and no
   publisher on ``/joint_commands`` it does not wait at all (posture held);
3. it applies the command for one control period (``sim.control_period``) and
   goes to tick k+1.

With ``lockstep_reference_topic`` set (a geometry_msgs/PointStamped topic, e.g.
``/reference/com`` of ``planner_node``), step 1 waits between ``/clock`` and the
sensors, from tick 0 on, for a message on it stamped t_k (at most
``command_timeout``, then counted in ``timeouts``): the planner, driven by
``/clock``, has published the reference of t_k before the controller sees the
sensors of t_k, as in the in-process loop, and never falls behind (the runner of
the ``full`` controller sets it; a robot driver would not). Likewise
``lockstep_feedback_topic`` (a nav_msgs/Odometry topic, e.g. ``/trunk_error``):
step 2 waits for it stamped t_k too, so the controller's feedback for the
planner is out before ``/clock`` moves to t_{k+1}.

A command stamped earlier than t_k is stale and refused; a command with a zero
stamp is "unstamped" (after tick 0): applied from the next tick on, without
answering tick k.
In ``mode: realtime`` the simulation advances on a wall-clock timer
(``real_time_factor``) and applies the latest valid command whatever its stamp.

A run of ``duration`` seconds publishes exactly ``duration / control_period``
ticks (t_0 .. t_{K-1}), then writes ``summary_path`` (summary.json) and the
video (``video_path``), publishes a ``done`` event and, with
``exit_when_done``, exits.

Services (std_srvs/Trigger): ``/sim/reset`` (robot back to half-sitting at the
next tick; the clock keeps running), ``/sim/push`` (release the pendulum now),
``/sim/start`` (begin ticking when ``autostart`` is false: lets a runner attach
its recorder and controllers first).

Parameters: :class:`BridgeConfig` (and ``sim.*`` of
:class:`sim_bridge.robot.config.SimConfig`), defaults from ``config/sim_bridge.yaml``.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_srvs.srv import Trigger

from reactive_stepping.errors import ConfigError, ReactiveSteppingError
from reactive_stepping.params import load_config, param, replace_config
from reactive_stepping.resources import config_path
from reactive_stepping.ros.node_main import (
    EXECUTOR_DESCRIPTION,
    EXECUTORS,
    EXIT_CONFIG_ERROR,
    init_without_signal_handlers,
    make_executor,
    stop_on_signals,
)
from reactive_stepping.ros.parameters import ConfigParameters, NamedParametersNode
from reactive_stepping.timing import NS_PER_S
from sim_bridge.robot.config import BRIDGE_NODE_NAME, Scenario, SimConfig, load_scenario
from sim_bridge.robot.observation import Observation, SimEvent

EVENT_STATUS_NAME = "sim_bridge_node/event"
COUNTERS_STATUS_NAME = "sim_bridge_node: commands"
HARDWARE_ID = "talos_sim"
WORLD_FRAME = "world"
BASE_FRAME = "base_link"
SOLE_FRAMES = ("left_sole_link", "right_sole_link")
SPIN_SLICE = 0.02  # [s] longest single wait inside the tick loop (keeps signals responsive)
NO_STAMP_NS = -(1 << 62)  # [ns] "no message yet": below the stamp of every tick, tick 0 included
HOLD_SPIN_PERIOD = 0.01  # [s] wall: callbacks served this often while holding without controller

TOPIC_CLOCK = "/clock"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_IMU = "/imu"
TOPIC_WRENCHES = ("/left_foot/wrench", "/right_foot/wrench")
TOPIC_GROUND_TRUTH = "/sim/ground_truth"
TOPIC_TRUE_COM = "/sim/ground_truth/com"  # evaluation only (sim_bridge.evaluation)
TOPIC_EVENTS = "/sim/events"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_COMMANDS = "/joint_commands"
# Topics published once per tick (the ones "duration x rate" counts).
TICK_TOPICS = (
    TOPIC_CLOCK,
    TOPIC_JOINT_STATES,
    TOPIC_IMU,
    *TOPIC_WRENCHES,
    TOPIC_GROUND_TRUTH,
    TOPIC_TRUE_COM,
)


@dataclass(frozen=True)
class BridgeConfig:
    """Parameters of ``sim_bridge_node`` (the simulation's own under ``sim.``)."""

    mode: str = param(
        "lockstep",
        description="lockstep: wait for each tick's command; realtime: advance on a wall timer",
        choices=("lockstep", "realtime"),
        dynamic=False,
    )
    command_timeout: float = param(
        0.5,
        unit="s",
        description="lockstep: wall time waited for a tick's command; realtime: age of the last "
        "command after which a timeout is counted (the last valid command is held)",
        low=1e-3,
        high=60.0,
    )
    hold_without_controller: bool = param(
        True, description="lockstep: do not wait when no publisher of /joint_commands is matched"
    )
    lockstep_reference_topic: str = param(
        "",
        description="lockstep: between /clock and the sensors, wait for a PointStamped stamped "
        "t_k on this topic (e.g. /reference/com of planner_node with trigger: clock); empty: no",
        dynamic=False,
    )
    lockstep_feedback_topic: str = param(
        "",
        description="lockstep: with the command of t_k, also wait for a nav_msgs/Odometry "
        "stamped t_k on this topic (e.g. /trunk_error); empty: no",
        dynamic=False,
    )
    real_time_factor: float = param(
        1.0, description="realtime mode: simulated seconds per wall second", low=0.01, high=100.0
    )
    duration: float = param(
        0.0,
        unit="s",
        description="simulated time after which the run ends (0: the scenario's, or forever)",
        low=0.0,
        dynamic=False,
    )
    scenario: str = param(
        "", description="scenario name or YAML file (push, sim overrides, duration)", dynamic=False
    )
    controller: str = param(
        "posture", description="controller name written to the summary", dynamic=False
    )
    transport: str = param(
        "ros", description="transport name written to the summary", dynamic=False
    )
    summary_path: str = param(
        "", description="summary.json written at the end (empty: none)", dynamic=False
    )
    video_path: str = param(
        "",
        description="run.mp4 rendered from the recorded frames after the run (empty: none)",
        dynamic=False,
    )
    autostart: bool = param(
        True, description="tick at once (false: wait for /sim/start)", dynamic=False
    )
    exit_when_done: bool = param(
        True, description="exit once the duration is simulated", dynamic=False
    )
    diagnostics_period: float = param(
        1.0,
        unit="s",
        description="simulated time between /diagnostics messages",
        low=0.01,
        high=3600.0,
    )
    warn_throttle: float = param(
        1.0,
        unit="s",
        description="minimum wall time between repeated warnings",
        low=0.0,
        high=3600.0,
    )
    executor: str = param(
        "events", choices=EXECUTORS, dynamic=False, description=EXECUTOR_DESCRIPTION
    )
    qos_depth: int = param(
        1000,
        description="history depth of the sensor publishers (slack for a slow recorder)",
        low=1,
        high=100000,
        dynamic=False,
    )
    joint_speed_limit: float = param(
        25.0,
        unit="rad/s",
        description="driver limit: a command moves a joint at most this fast, i.e. by "
        "joint_speed_limit * sim.control_period per tick (counted in speed_limited; above "
        "the stabilizer's own bound, ik.joint_step_max per tick = 20 rad/s, and 3.5x Talos' "
        "fastest URDF velocity limit, 7 rad/s)",
        low=0.01,
        high=1e4,
    )
    joint_limit_tolerance: float = param(
        0.05,
        unit="rad",
        description="driver limit: a command beyond a joint limit by more than this is refused "
        "whole (refused_beyond_limit); within it, clamped to the limit",
        low=0.0,
        high=10.0,
    )
    sim: SimConfig = field(default_factory=SimConfig)


# --------------------------------------------------------------------------- commands


@dataclass
class CommandCounters:
    """What happened to the received ``/joint_commands`` messages."""

    received: int = 0
    applied: int = 0
    refused_empty: int = 0
    refused_size: int = 0
    refused_unknown_joint: int = 0
    refused_non_finite: int = 0
    refused_stale: int = 0
    refused_beyond_limit: int = 0  # a position beyond a joint limit by more than the tolerance
    clamped: int = 0  # messages with at least one value clamped to the joint limits
    clamped_values: int = 0
    timeouts: int = 0
    speed_limited: int = 0  # ticks at which joint_speed_limit held back at least one joint
    speed_limited_values: int = 0

    @property
    def refused(self) -> int:
        """All refused messages."""
        return (
            self.refused_empty
            + self.refused_size
            + self.refused_unknown_joint
            + self.refused_non_finite
            + self.refused_stale
            + self.refused_beyond_limit
        )

    def as_dict(self) -> dict[str, int]:
        """Counter name -> value (``refused`` included)."""
        out = {k: int(v) for k, v in vars(self).items()}
        out["refused"] = self.refused
        return out


class Refusal(str, Enum):
    """Why a /joint_commands message was refused (the suffix of its ``refused_*`` counter)."""

    NONE = ""  # accepted
    EMPTY = "empty"
    SIZE = "size"
    UNKNOWN_JOINT = "unknown_joint"
    NON_FINITE = "non_finite"
    BEYOND_LIMIT = "beyond_limit"


@dataclass(frozen=True)
class CheckedCommand:
    """Result of :func:`check_command`: indices and values to apply, or a refusal reason."""

    reason: Refusal  # Refusal.NONE (== "") when accepted
    detail: str = ""
    indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    positions: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [rad], clamped
    n_clamped: int = 0


def check_command(
    names: Sequence[str],
    positions: Sequence[float],
    joint_index: dict[str, int],
    lower: np.ndarray,
    upper: np.ndarray,
    tolerance: float = math.inf,
) -> CheckedCommand:
    """Validate one position command by joint name [rad].

    Refused whole: no names, sizes that differ, repeated or unknown names, a
    non-finite value, or a value beyond a joint limit by more than ``tolerance``
    [rad]; values beyond a limit by less are clamped to it.
    """
    if len(names) == 0:
        return CheckedCommand(Refusal.EMPTY, "no joint names")
    if len(positions) != len(names):
        return CheckedCommand(
            Refusal.SIZE, f"{len(names)} names but {len(positions)} positions"
        )
    if len(set(names)) != len(names):
        return CheckedCommand(Refusal.SIZE, "repeated joint names")
    unknown = [n for n in names if n not in joint_index]
    if unknown:
        return CheckedCommand(Refusal.UNKNOWN_JOINT, f"unknown joints {unknown[:3]}")
    values = np.asarray(positions, dtype=float)
    bad = ~np.isfinite(values)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        return CheckedCommand(Refusal.NON_FINITE, f"{names[first]} = {values[first]}")
    idx = np.array([joint_index[n] for n in names], dtype=int)
    beyond = np.maximum(lower[idx] - values, values - upper[idx])  # [rad], > 0 outside
    if beyond.max(initial=0.0) > tolerance:
        i = int(np.argmax(beyond))
        return CheckedCommand(
            Refusal.BEYOND_LIMIT,
            f"{names[i]} = {values[i]:.6g} rad is {beyond[i]:.3g} rad beyond its limits "
            f"[{lower[idx[i]]:.3f}, {upper[idx[i]]:.3f}] rad "
            f"(joint_limit_tolerance = {tolerance:g} rad)",
        )
    clamped = np.clip(values, lower[idx], upper[idx])
    n_clamped = int(np.count_nonzero(clamped != values))
    return CheckedCommand(Refusal.NONE, "", idx, clamped, n_clamped)


# --------------------------------------------------------------------------- messages


def stamp_of(ns: int) -> Time:
    """builtin_interfaces/Time of a time in nanoseconds."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_of(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _rotate_to_body(quat_wxyz: np.ndarray, v_world: np.ndarray) -> np.ndarray:
    """R(q)^T v: a world vector expressed in the body frame."""
    w, x, y, z = (float(c) for c in quat_wxyz)
    rot = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return rot.T @ np.asarray(v_world, dtype=float)


def event_status(event: SimEvent, extra: dict[str, Any] | None = None) -> DiagnosticStatus:
    """The DiagnosticStatus of one event (see the module docstring)."""
    values = [KeyValue(key="t", value=f"{event.t:.6f}")]
    for key, value in {**event.detail, **(extra or {})}.items():
        values.append(KeyValue(key=str(key), value=_format_value(value)))
    level = DiagnosticStatus.ERROR if event.kind == "fall" else DiagnosticStatus.OK
    return DiagnosticStatus(
        level=level,
        name=EVENT_STATUS_NAME,
        message=event.kind,
        hardware_id=HARDWARE_ID,
        values=values,
    )


def _format_value(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.9g}"
    if isinstance(value, np.ndarray):
        return json.dumps([float(v) for v in value.ravel()])
    if isinstance(value, (list, tuple)):
        return json.dumps(
            [float(v) if isinstance(v, (int, float, np.floating)) else str(v) for v in value]
        )
    return str(value)


# --------------------------------------------------------------------------- node


class SimBridgeNode(NamedParametersNode):
    """Wraps :class:`sim_bridge.robot.sim.TalosSim`; see the module docstring for the protocol."""

    def __init__(
        self, config: BridgeConfig | None = None, stop: threading.Event | None = None
    ) -> None:
        super().__init__(BRIDGE_NODE_NAME)
        base = config if config is not None else _default_config()
        self._params = ConfigParameters(self, base, on_change=self._on_config)
        self.cfg: BridgeConfig = self._params.config
        # Registered after ConfigParameters, so rclpy asks this callback first.
        self.add_on_set_parameters_callback(_refuse_sim_changes)
        self.scenario: Scenario | None = (
            load_scenario(self.cfg.scenario) if self.cfg.scenario else None
        )
        sim_cfg = (
            self.scenario.sim_config(self.cfg.sim) if self.scenario is not None else self.cfg.sim
        )
        from sim_bridge.robot.sim import (
            TalosSim,  # MuJoCo is imported only by the node that simulates
        )

        self.sim = TalosSim(sim_cfg, self.scenario.push if self.scenario is not None else None)
        info = self.sim.info
        self.joint_names: tuple[str, ...] = tuple(info.joint_names)
        self._joint_index = {n: i for i, n in enumerate(self.joint_names)}
        self._lower = np.asarray(info.lower, dtype=float)
        self._upper = np.asarray(info.upper, dtype=float)
        self._q_nominal = np.asarray(info.q_nominal, dtype=float)
        self.control_period = float(sim_cfg.control_period)
        self._period_ns = round(self.control_period * NS_PER_S)
        duration = self.cfg.duration
        if duration == 0.0 and self.scenario is not None:
            duration = self.scenario.duration
        self.duration = float(duration)
        self.n_ticks = round(self.duration / self.control_period) if self.duration > 0.0 else 0

        self.counters = CommandCounters()
        self._q_cmd = self._q_nominal.copy()
        self._q_applied = self._q_nominal.copy()  # [rad] command of the previous tick
        self._tick = 0
        self._answered = -1  # last tick whose command arrived
        # [ns] latest stamp on lockstep_reference_topic / lockstep_feedback_topic: none yet,
        # below every tick's (-1 passed tick 0's wait, whose slack makes it -period / 2)
        self._reference_ns = NO_STAMP_NS
        self._feedback_ns = NO_STAMP_NS
        self._last_cmd_wall = time.monotonic()
        self._pending_reset = False
        self._last_hold_spin = 0.0
        self._started = self.cfg.autostart
        # set by request_stop or by the signal handlers of main (stop_on_signals)
        self._stop_event = stop if stop is not None else threading.Event()
        self._published: dict[str, int] = {
            t: 0 for t in (*TICK_TOPICS, TOPIC_EVENTS, TOPIC_DIAGNOSTICS)
        }
        self._warned_at: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._wall_elapsed = 0.0

        sensor_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.cfg.qos_depth,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
        )
        latched = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self._pub_clock = self.create_publisher(Clock, TOPIC_CLOCK, sensor_qos)
        self._pub_joints = self.create_publisher(JointState, TOPIC_JOINT_STATES, sensor_qos)
        self._pub_imu = self.create_publisher(Imu, TOPIC_IMU, sensor_qos)
        self._pub_wrench = tuple(
            self.create_publisher(WrenchStamped, t, sensor_qos) for t in TOPIC_WRENCHES
        )
        self._pub_truth = self.create_publisher(Odometry, TOPIC_GROUND_TRUTH, sensor_qos)
        self._pub_true_com = self.create_publisher(PointStamped, TOPIC_TRUE_COM, sensor_qos)
        self._pub_events = self.create_publisher(DiagnosticArray, TOPIC_EVENTS, latched)
        self._pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10)
        command_qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE
        )
        self._sub_cmd = self.create_subscription(
            JointState, TOPIC_COMMANDS, self._on_command, command_qos
        )
        if self.cfg.lockstep_reference_topic:
            self.create_subscription(
                PointStamped, self.cfg.lockstep_reference_topic, self._on_reference, command_qos
            )
        if self.cfg.lockstep_feedback_topic:
            self.create_subscription(
                Odometry, self.cfg.lockstep_feedback_topic, self._on_feedback, command_qos
            )
        self.create_service(Trigger, "/sim/reset", self._on_reset)
        self.create_service(Trigger, "/sim/push", self._on_push)
        self.create_service(Trigger, "/sim/start", self._on_start)
        self._executor = make_executor(self.cfg.executor, context=self.context)
        self._executor.add_node(self)
        self.obs: Observation = self.sim.reset()
        self.get_logger().info(
            f"{len(self.joint_names)} joints, {self.cfg.mode}, "
            f"control period {self.control_period * 1e3:.1f} ms, "
            f"duration {self.duration:.3f} s ({self.n_ticks} ticks), "
            f"scenario {self.cfg.scenario or '-'}"
        )

    # ----------------------------------------------------------------- callbacks

    def _on_config(self, cfg: BridgeConfig) -> None:
        self.cfg = cfg

    def _warn(self, key: str, text: str) -> None:
        """Warn at most once per ``warn_throttle`` per kind of problem.

        (rclpy's ``throttle_duration_sec`` throttles per call site, which would
        let one kind of refusal hide another.)
        """
        now = time.monotonic()
        last = self._warned_at.get(key)
        if last is not None and now - last < self.cfg.warn_throttle:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return
        self._warned_at[key] = now
        more = self._suppressed.pop(key, 0)
        self.get_logger().warning(
            text + (f" (+{more} similar since the last warning)" if more else "")
        )

    def _tick_ns(self, tick: int | None = None) -> int:
        return (self._tick if tick is None else tick) * self._period_ns

    def _on_command(self, msg: JointState) -> None:
        self.counters.received += 1
        stamp = ns_of(msg.header.stamp)
        if self.cfg.mode == "lockstep" and stamp != 0 and stamp < self._tick_ns():
            self.counters.refused_stale += 1
            self._warn(
                "stale",
                f"/joint_commands refused: stale stamp {stamp / NS_PER_S:.3f} s"
                f" < {self._tick_ns() / NS_PER_S:.3f} s",
            )
            return
        checked = check_command(
            list(msg.name),
            list(msg.position),
            self._joint_index,
            self._lower,
            self._upper,
            self.cfg.joint_limit_tolerance,
        )
        if checked.reason is not Refusal.NONE:
            counter = f"refused_{checked.reason.value}"
            setattr(self.counters, counter, getattr(self.counters, counter) + 1)
            self._warn(
                checked.reason.value,
                f"/joint_commands refused ({checked.reason.value}): {checked.detail}",
            )
            return
        if checked.n_clamped:
            self.counters.clamped += 1
            self.counters.clamped_values += checked.n_clamped
            self._warn(
                "clamped",
                f"/joint_commands: {checked.n_clamped} positions clamped to the joint limits",
            )
        self._q_cmd[checked.indices] = checked.positions
        self.counters.applied += 1
        self._last_cmd_wall = time.monotonic()
        if stamp == self._tick_ns():  # t_0 = 0 too: a zero stamp answers tick 0 only
            self._answered = self._tick

    def _speed_limited(self, target: np.ndarray) -> np.ndarray:
        """The command of this tick: ``target`` [rad], each joint moved at most
        ``joint_speed_limit * control_period`` from the previous tick's (a driver's guard
        against a jump); counted in ``speed_limited``."""
        step = self.cfg.joint_speed_limit * self.control_period  # [rad]
        applied = np.clip(target, self._q_applied - step, self._q_applied + step)
        n_limited = int(np.count_nonzero(applied != target))
        if n_limited:
            self.counters.speed_limited += 1
            self.counters.speed_limited_values += n_limited
            self._warn(
                "speed_limited",
                f"/joint_commands: {n_limited} joints held to joint_speed_limit = "
                f"{self.cfg.joint_speed_limit:g} rad/s ({step:.4g} rad per tick)",
            )
        self._q_applied = applied
        return applied.copy()

    def _on_reference(self, msg: PointStamped) -> None:
        self._reference_ns = max(self._reference_ns, ns_of(msg.header.stamp))

    def _on_feedback(self, msg: Odometry) -> None:
        self._feedback_ns = max(self._feedback_ns, ns_of(msg.header.stamp))

    def _answered_tick(self) -> bool:
        """Lockstep: the command of t_k (and the feedback, if awaited) arrived."""
        if self._answered != self._tick:
            return False
        # Stamps from float seconds may be 1 ns off the tick: half a period of slack.
        slack = self._period_ns // 2
        return not self.cfg.lockstep_feedback_topic or self._feedback_ns >= self._tick_ns() - slack

    def _await_reference(self) -> None:
        """Lockstep with a planner: wait for its message stamped t_k (tick 0 included)."""
        if not self.cfg.lockstep_reference_topic:
            return
        # Stamps from float seconds may be 1 ns off the tick: half a period of slack.
        wanted = self._tick_ns() - self._period_ns // 2
        deadline = time.monotonic() + self.cfg.command_timeout
        while self._reference_ns < wanted and not self.stopping:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                self.counters.timeouts += 1
                self._warn(
                    "reference_timeout",
                    f"nothing on {self.cfg.lockstep_reference_topic} for "
                    f"t = {self._tick_ns() / NS_PER_S:.3f} s: publishing the sensors anyway",
                )
                return
            self._spin_for(remaining)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._pending_reset = True
        response.success = True
        t_next = self._tick_ns(self._tick + 1) / NS_PER_S
        response.message = f"reset before tick {self._tick + 1} (t = {t_next:.3f} s)"
        return response

    def _on_push(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            self.sim.fire_push()
        except ReactiveSteppingError as exc:
            response.success = False
            response.message = str(exc)
            return response
        self._publish_events([SimEvent(t=self._tick_ns() / NS_PER_S, kind="push")])
        response.success = True
        response.message = f"pendulum released at t = {self._tick_ns() / NS_PER_S:.3f} s"
        return response

    def _on_start(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = not self._started
        response.message = "started" if not self._started else "already running"
        self._started = True
        return response

    # ----------------------------------------------------------------- publishing

    def _publish_tick(self, obs: Observation) -> None:
        stamp = stamp_of(self._tick_ns())
        self._pub_clock.publish(Clock(clock=stamp))
        if self.cfg.mode == "lockstep":
            self._await_reference()
        js = JointState()
        js.header.stamp = stamp
        js.name = list(self.joint_names)
        js.position = obs.q.tolist()
        js.velocity = obs.dq.tolist()
        js.effort = obs.tau.tolist()
        self._pub_joints.publish(js)
        imu = Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = BASE_FRAME
        w, x, y, z = (float(c) for c in obs.imu.quat)
        imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z = w, x, y, z
        gx, gy, gz = (float(c) for c in obs.imu.gyro)
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = gx, gy, gz
        ax, ay, az = (float(c) for c in obs.imu.acc)
        imu.linear_acceleration.x, imu.linear_acceleration.y, imu.linear_acceleration.z = ax, ay, az
        self._pub_imu.publish(imu)
        for pub, frame, wrench in zip(
            self._pub_wrench, SOLE_FRAMES, (obs.left_wrench, obs.right_wrench), strict=True
        ):
            ws = WrenchStamped()
            ws.header.stamp = stamp
            ws.header.frame_id = frame
            fx, fy, fz = (float(c) for c in wrench.force)
            tx, ty, tz = (float(c) for c in wrench.torque)
            ws.wrench.force.x, ws.wrench.force.y, ws.wrench.force.z = fx, fy, fz
            ws.wrench.torque.x, ws.wrench.torque.y, ws.wrench.torque.z = tx, ty, tz
            pub.publish(ws)
        gt = obs.ground_truth
        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = WORLD_FRAME
        odom.child_frame_id = BASE_FRAME
        px, py, pz = (float(c) for c in gt.base_pos)
        odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = px, py, pz
        qw, qx, qy, qz = (float(c) for c in gt.base_quat)
        o = odom.pose.pose.orientation
        o.w, o.x, o.y, o.z = qw, qx, qy, qz
        vx, vy, vz = (float(c) for c in _rotate_to_body(gt.base_quat, gt.base_lin_vel))
        wx, wy, wz = (float(c) for c in _rotate_to_body(gt.base_quat, gt.base_ang_vel))
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.linear.z = vx, vy, vz
        t.angular.x, t.angular.y, t.angular.z = wx, wy, wz
        self._pub_truth.publish(odom)
        com = PointStamped()
        com.header.stamp = stamp
        com.header.frame_id = WORLD_FRAME
        com.point.x, com.point.y, com.point.z = (float(c) for c in gt.com)
        self._pub_true_com.publish(com)
        for topic in TICK_TOPICS:
            self._published[topic] += 1

    def _publish_events(
        self, events: Sequence[SimEvent], extra: dict[str, Any] | None = None
    ) -> None:
        if not events:
            return
        arr = DiagnosticArray()
        arr.header.stamp = stamp_of(self._tick_ns())
        arr.status = [event_status(e, extra) for e in events]
        self._pub_events.publish(arr)
        self._published[TOPIC_EVENTS] += 1
        for e in events:
            self.get_logger().info(f"event {e.kind} at t = {e.t:.3f} s {e.detail or ''}")

    def _publish_diagnostics(self) -> None:
        arr = DiagnosticArray()
        arr.header.stamp = stamp_of(self._tick_ns())
        counters = self.counters.as_dict()
        level = (
            DiagnosticStatus.OK
            if counters["refused"] == 0 and counters["timeouts"] == 0
            else DiagnosticStatus.WARN
        )
        values = [KeyValue(key=k, value=str(v)) for k, v in counters.items()]
        values.append(KeyValue(key="tick", value=str(self._tick)))
        values.append(KeyValue(key="real_time_factor", value=f"{self.real_time_factor():.4f}"))
        arr.status = [
            DiagnosticStatus(
                level=level,
                name=COUNTERS_STATUS_NAME,
                message="ok" if level == DiagnosticStatus.OK else "commands refused or late",
                hardware_id=HARDWARE_ID,
                values=values,
            )
        ]
        self._pub_diag.publish(arr)
        self._published[TOPIC_DIAGNOSTICS] += 1

    def real_time_factor(self) -> float:
        """Simulated time / wall time of the ticks run so far."""
        sim_time = self._tick * self.control_period
        return sim_time / self._wall_elapsed if self._wall_elapsed > 0.0 else 0.0

    # ----------------------------------------------------------------- loop

    def request_stop(self) -> None:
        """End the loop at the next opportunity."""
        self._stop_event.set()

    @property
    def stopping(self) -> bool:
        """A stop was requested (by :meth:`request_stop` or a signal)."""
        return self._stop_event.is_set()

    def _spin_for(self, seconds: float) -> None:
        self._executor.spin_once(timeout_sec=max(0.0, min(seconds, SPIN_SLICE)))

    def _await_command(self) -> None:
        """Lockstep: wait for the command of the current tick (or the timeout)."""
        deadline = time.monotonic() + self.cfg.command_timeout
        while not self._answered_tick() and not self.stopping:
            if self.cfg.hold_without_controller and self._sub_cmd.get_publisher_count() == 0:
                # No controller: hold. Serve services and stray commands, at most every
                # HOLD_SPIN_PERIOD of wall time (one executor pass costs more than a tick).
                now = time.monotonic()
                if now - self._last_hold_spin >= HOLD_SPIN_PERIOD:
                    self._last_hold_spin = now
                    self._executor.spin_once(timeout_sec=0.0)
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                self.counters.timeouts += 1
                self._warn(
                    "timeout",
                    f"no /joint_commands for t = {self._tick_ns() / NS_PER_S:.3f} s:"
                    " holding the last command",
                )
                return
            self._spin_for(remaining)

    def _await_wall(self, wall_deadline: float) -> None:
        """Realtime: serve callbacks until the wall deadline of the next tick."""
        while not self.stopping:
            remaining = wall_deadline - time.monotonic()
            if remaining <= 0.0:
                break
            self._spin_for(remaining)
        if time.monotonic() - self._last_cmd_wall > self.cfg.command_timeout:
            self.counters.timeouts += 1
            self._last_cmd_wall = time.monotonic()
            self._warn(
                "timeout", "no /joint_commands within command_timeout: holding the last command"
            )

    def run(self) -> dict[str, Any] | None:
        """Tick until the duration is simulated (or a stop request); returns the summary."""
        while not self._started and not self.stopping:
            self._spin_for(SPIN_SLICE)
        if self.stopping:
            return None
        self._publish_events([SimEvent(t=self._tick_ns() / NS_PER_S, kind="start")])
        diag_every = max(1, round(self.cfg.diagnostics_period / self.control_period))
        wall_start = time.monotonic()
        obs = self.obs
        while not self.stopping and (self.n_ticks == 0 or self._tick < self.n_ticks):
            self._publish_tick(obs)
            self._publish_events(
                [_shift(e, self._tick_ns() / NS_PER_S - obs.t) for e in obs.events]
            )
            if self._tick % diag_every == 0:
                self._publish_diagnostics()
            if self.cfg.mode == "lockstep":
                self._await_command()
            else:
                self._await_wall(
                    wall_start + (self._tick + 1) * self.control_period / self.cfg.real_time_factor
                )
            if self._pending_reset:
                self._pending_reset = False
                self._q_cmd = self._q_nominal.copy()
                self._q_applied = self._q_nominal.copy()
                obs = self.sim.reset()  # obs.events holds the reset event, published next tick
            else:
                obs = self.sim.step(self._speed_limited(self._q_cmd))
            self._tick += 1
            self._wall_elapsed = time.monotonic() - wall_start
        self.obs = obs
        summary = self._finish()
        return summary

    def _finish(self) -> dict[str, Any]:
        summary = self._summary() if self.cfg.summary_path else {}
        if self.cfg.summary_path:
            path = Path(self.cfg.summary_path)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
        self._publish_diagnostics()
        extra = {f"published.{t}": n for t, n in self._published.items() if t in TICK_TOPICS}
        self._publish_events([SimEvent(t=self._tick_ns() / NS_PER_S, kind="done")], extra=extra)
        self.get_logger().info(
            f"done: {self._tick} ticks, real-time factor {self.real_time_factor():.3f}, "
            f"counters {self.counters.as_dict()}"
        )
        if self.cfg.video_path:
            self._render_video(Path(self.cfg.video_path))
        return summary

    def _summary(self) -> dict[str, Any]:
        from sim_bridge.summary import build_summary

        name = self.scenario.name if self.scenario is not None else ""
        return build_summary(
            self.sim.log,
            scenario=name,
            transport=self.cfg.transport,
            controller=self.cfg.controller,
            real_time_factor=self.real_time_factor(),
            extra={"ticks": self._tick, "commands": self.counters.as_dict()},
        )

    def _render_video(self, path: Path) -> None:
        """Render the recorded frames (after the loop, never inside it)."""
        from sim_bridge.robot.video import render_video

        started = time.monotonic()
        render_video(self.sim.model, self.sim.log.frames, path, self.sim.cfg.video)
        self.get_logger().info(f"wrote {path} in {time.monotonic() - started:.1f} s")

    def close(self) -> None:
        """Release the simulation."""
        self.sim.close()
        self._executor.shutdown()


def _refuse_sim_changes(params: list[Parameter]) -> SetParametersResult:
    """``sim.*`` builds the MuJoCo model: it is read at start-up only."""
    for p in params:
        if p.name.startswith("sim."):
            return SetParametersResult(
                successful=False, reason=f"{p.name} is read at start-up only: restart the node"
            )
    return SetParametersResult(successful=True)


def _shift(event: SimEvent, offset: float) -> SimEvent:
    """The event on the bridge's clock (which keeps running across resets)."""
    return SimEvent(t=event.t + offset, kind=event.kind, detail=dict(event.detail))


def _default_config() -> BridgeConfig:
    return load_config(BridgeConfig, config_path("sim_bridge.yaml"), BRIDGE_NODE_NAME)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``sim_bridge_node``."""
    args = list(sys.argv if argv is None else argv)
    logger = rclpy.logging.get_logger(BRIDGE_NODE_NAME)
    # One stop event for the whole life of the process: a signal while the model is built
    # (seconds) or while running only sets it (no traceback); the node's loops poll it.
    stop = stop_on_signals()
    try:
        init_without_signal_handlers(args)
    except RCLError as exc:  # e.g. a malformed --params-file
        logger.fatal(f"configuration error, not starting: {exc}")
        return EXIT_CONFIG_ERROR
    try:
        node = SimBridgeNode(stop=stop)
    except (ConfigError, ReactiveSteppingError, FileNotFoundError, ParameterException) as exc:
        logger.fatal(f"configuration error, not starting: {exc}")
        rclpy.try_shutdown()
        return EXIT_CONFIG_ERROR
    if stop.is_set():
        logger.info("signal received while starting: exiting")
    try:
        node.run()
        while not node.cfg.exit_when_done and not node.stopping:
            node._spin_for(SPIN_SLICE)
        # Let reliable subscribers fetch the last samples before the writers go away.
        linger_end = time.monotonic() + 0.5
        while time.monotonic() < linger_end:
            node._spin_for(0.05)
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def config_with(base: BridgeConfig, updates: dict[str, Any]) -> BridgeConfig:
    """``base`` with dotted-key updates, validated (for runners building a params file)."""
    return replace_config(base, updates)


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "BridgeConfig",
    "CheckedCommand",
    "CommandCounters",
    "Refusal",
    "SimBridgeNode",
    "check_command",
    "event_status",
    "main",
]

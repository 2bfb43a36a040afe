"""``planner_node``: the reactive stepping planner as a ROS 2 node.

``ros2 run reactive_stepping planner_node [--ros-args --params-file planner.yaml]``

Every control period (``control_rate``, node clock, so ``use_sim_time`` and a
lockstep ``/clock`` drive it; or, with ``trigger: clock``, once per ``/clock``
message at its time, see below) the node re-plans with
:class:`reactive_stepping.stepping.stepper.ReactiveStepper` from the latest trunk error
(the paper's x̃^cmp, eqs. 37–38) and publishes:

* ``/reference`` (trajectory_msgs/MultiDOFJointTrajectory): the bundle the
  stabilizer consumes (layout: :mod:`reactive_stepping.ros.messages`);
* ``/reference/com``, ``/reference/zmp`` (geometry_msgs/PointStamped): COG
  and ZMP references [m] (this and the following topics are built only while
  someone subscribes to them);
* ``/reference/footsteps`` (nav_msgs/Path): planned landing poses, each
  stamped with its landing time;
* ``/reference/swing_foot`` (geometry_msgs/PoseStamped): the swing foot's
  reference (in double support the foot that swings next; not published
  while standing with no step planned);
* ``/planner/markers`` (visualization_msgs/MarkerArray): footsteps, feet,
  ZMP and COG, every ``markers_period``;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): every
  ``diagnostics_period``; cycle and update times p50/p99, QP statistics,
  input counters, the dead-zone thresholds (``threshold.position`` [m],
  ``threshold.velocity`` [m/s]);
* ``/planner/cycle_time`` (std_msgs/Float64): duration of each planner update
  [us], while someone subscribes (for histograms);
* ``/planner/cycle_cpu_time`` (std_msgs/Float64): the thread CPU time of the same
  update [us], while someone subscribes (cycle_time minus it: the time the update
  was preempted);

and subscribes ``/trunk_error`` (nav_msgs/Odometry, world frame,
``pose.pose.position`` = position error, ``twist.twist.linear`` = velocity
error, desired − measured). A trunk error is used once, by the first tick
after it arrives. Messages that are not in the world frame, non-finite, or
older than ``trunk_error_timeout`` (by their stamp, on the node clock) are
dropped and counted; without a fresh error the plan continues unchanged (the
stepper is updated with ``None``). A planned reference that is not finite is
never published: it is counted and skipped, and the stabilizer keeps the
last one.

Parameters (``planner_node: ros__parameters:``): the node's own
:class:`PlannerNodeConfig` (top-level keys and ``initial.*``) plus the
sections of :class:`~reactive_stepping.stepping.stepper.StepperConfig`, declared with
descriptors (description with unit, range) by
:class:`~reactive_stepping.ros.parameters.ConfigParameters`. They come, by
increasing priority, from the dataclass defaults, the package's
``config/planner.yaml`` (only when no ``--params-file`` is given), the
``--params-file`` files in order, then ``-p name:=value``. All of it is
validated before the node starts: a malformed file, an unknown key or a bad
value stops the node with a message naming the key (exit status 2). At run
time, dynamic parameters (weights, thresholds, limits, the staleness timeout)
are validated again and a bad value is refused with the reason.

Initial stance (``initial.*``): Talos half-sitting, as computed with
pinocchio from ``talos_reduced_box.urdf`` and the SRDF posture — soles at
(0, ±0.085, 0) m, yaw 0 (``gait.step_width`` = 0.17 m), COG over the middle of
the feet at ``gait.com_height`` (0.87 m; pinocchio gives (5.7, 1.4, 876.7) mm
for the half-sitting COG: the stabilizer absorbs the difference through the
trunk error).

Walk at start (``walk.*``): ``walk.n_steps`` > 0 starts a walk of that many
landings, ``walk.step_length`` apart, at the first tick (what the
``walk_forward`` / ``step_in_place`` scenarios launch the node with; see
:meth:`reactive_stepping.stepping.stepper.WalkCommand.to_distance` for a distance).

Executor: ``executor: events`` (default) spins the node with rclpy's C++
events executor, about half the CPU of the classic single-threaded executor
per tick (measured: 13 % vs 26 % of a core at 200 Hz);
``executor: single_threaded`` is the fallback. Both follow ``/clock``.

Trigger (``trigger``): ``timer`` (default) is what a robot runs. ``clock`` is for
a lockstep simulator (``sim_bridge_node``; the ``full`` controller of
``reactive-stepping run --transport ros`` sets it): each ``/clock`` message t_k
is one tick at exactly t_k, tick 0 included, and it waits (at most
``feedback_wait`` of wall time, counted in ``ticks_without_feedback``) for the
trunk error stamped t_{k-1} — so the planner sees the same ticks and the same
feedback as the in-process loop, whatever order DDS delivers the two topics in.
It also publishes ``/planner_node/lockstep_ready`` (std_msgs/Bool, latched):
true once ``/clock`` and ``/trunk_error`` have publishers (a runner starts the
clock after that).

Times: the planner runs on ``t - t_start`` (t_start = node time of the first
tick) so its polynomials never see epoch-sized times; the published stamps,
``Reference.t`` and landing times are node-clock times again.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from reactive_stepping.errors import ConfigError, InvalidInputError, ReactiveSteppingError
from reactive_stepping.params import (
    config_from_mapping,
    flatten_config,
    param,
    validate_config,
)
from reactive_stepping.realtime import TickCollector
from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.resources import config_path
from reactive_stepping.ros import messages
from reactive_stepping.ros.node_main import (
    EXECUTOR_DESCRIPTION,
    EXECUTORS,
    DeferredTick,
    LockstepReady,
    RosLogHandler,
    gather_node_params,
    make_executor,
    parameter_overrides,
    run_node,
)
from reactive_stepping.ros.parameters import ConfigParameters, NamedParametersNode
from reactive_stepping.stepping.stepper import ReactiveStepper, StepperConfig, WalkCommand
from reactive_stepping.timing import NS_PER_S, STAMP_SLACK_NS, CycleStats, seconds_from_ns
from reactive_stepping.types import Side

NODE_NAME = "planner_node"
DEFAULT_CONFIG = "planner.yaml"
QUEUE_DEPTH = 10  # messages kept per topic
DIAGNOSTIC_NAME = f"{NODE_NAME}: planner"
STAMP_SLACK = STAMP_SLACK_NS / NS_PER_S  # [s]

# Talos half-sitting (see the module docstring).
HALF_SITTING_FOOT_Y = 0.085  # [m] lateral sole offset


@dataclass(frozen=True)
class InitialStanceConfig:
    """Where the robot stands when the node starts (world frame)."""

    com_xy: tuple[float, float] = param(
        (0.0, 0.0), unit="m", description="initial COG x, y (its height is gait.com_height "
        "above the mean sole height)", low=-100.0, high=100.0, dynamic=False,
    )
    left_foot_position: tuple[float, float, float] = param(
        (0.0, HALF_SITTING_FOOT_Y, 0.0), unit="m", description="initial left sole position",
        low=-100.0, high=100.0, dynamic=False,
    )
    left_foot_yaw: float = param(
        0.0, unit="rad", description="initial left sole yaw", low=-math.pi, high=math.pi,
        dynamic=False,
    )
    right_foot_position: tuple[float, float, float] = param(
        (0.0, -HALF_SITTING_FOOT_Y, 0.0), unit="m", description="initial right sole position",
        low=-100.0, high=100.0, dynamic=False,
    )
    right_foot_yaw: float = param(
        0.0, unit="rad", description="initial right sole yaw", low=-math.pi, high=math.pi,
        dynamic=False,
    )

    def check(self) -> None:
        """The left sole is on the left of the right sole."""
        lateral = self.left_foot_position[1] - self.right_foot_position[1]
        if lateral <= 0.0:
            raise ConfigError(
                "initial.left_foot_position", self.left_foot_position,
                "the left sole must be to the left (+y) of the right sole",
                self.right_foot_position,
            )


@dataclass(frozen=True)
class WalkAtStartConfig:
    """A walk the node starts with (scenarios ``walk_forward``, ``step_in_place``)."""

    n_steps: int = param(
        0, low=0, high=1000, dynamic=False,
        description="landings of a walk started at the first tick (0: stand; on-demand "
        "stepping still reacts to pushes); the last landing closes the feet",
    )
    step_length: float = param(
        0.2, unit="m", low=-0.5, high=0.6, dynamic=False,
        description="forward distance between successive feet of that walk (0: in place)",
    )
    first_side: str = param(
        "default", choices=("default", "left", "right"), dynamic=False,
        description="first swing foot of that walk (default: gait.first_swing)",
    )

    def command(self) -> WalkCommand | None:
        """The stepper's walk command, None to stand."""
        if self.n_steps == 0:
            return None
        side = None if self.first_side == "default" else Side(self.first_side)
        return WalkCommand(self.n_steps, self.step_length, side)


@dataclass(frozen=True)
class PlannerNodeConfig:
    """Node-level parameters of ``planner_node`` (the planner's own are in StepperConfig)."""

    control_rate: float = param(
        200.0, unit="Hz", description="re-planning and /reference publishing rate",
        low=1.0, high=2000.0, dynamic=False,
    )
    trunk_error_timeout: float = param(
        0.05, unit="s", description="trunk errors older than this (by stamp) are dropped",
        low=1e-3, high=10.0,
    )
    diagnostics_period: float = param(
        1.0, unit="s", description="period of /diagnostics", low=0.05, high=60.0, dynamic=False,
    )
    markers_period: float = param(
        0.05, unit="s", description="period of /planner/markers (0: every control tick)",
        low=0.0, high=60.0, dynamic=False,
    )
    trigger: str = param(
        "timer", choices=("timer", "clock"), dynamic=False,
        description="timer: re-plan every control period on the node clock; clock: re-plan "
        "once per /clock message, at its time, after the trunk error of the previous one "
        "(lockstep simulation: the same ticks as the in-process loop, from t = 0)",
    )
    feedback_wait: float = param(
        0.5, unit="s", low=0.0, high=60.0,
        description="trigger clock: longest wall time a tick waits for the trunk error of "
        "the previous tick before planning without it (0: never wait)",
    )
    executor: str = param(
        "events", choices=EXECUTORS, dynamic=False, description=EXECUTOR_DESCRIPTION
    )
    log_throttle: float = param(
        1.0, unit="s", description="minimum interval between two repeated warnings",
        low=0.0, high=60.0,
    )
    trunk_error_max_position: float = param(
        1.0, unit="m", low=1e-3, high=100.0,
        description="plausibility limit: a trunk position error at or beyond this (any axis) is "
        "not a measurement; the message is dropped and counted (dropped_implausible)",
    )
    trunk_error_max_velocity: float = param(
        5.0, unit="m/s", low=1e-3, high=1000.0,
        description="plausibility limit: a trunk velocity error at or beyond this (any axis) is "
        "not a measurement; the message is dropped and counted (dropped_implausible)",
    )
    collect_between_ticks: bool = param(
        True, dynamic=False,
        description="run Python's garbage collector after each tick's output is published "
        "(start-up objects frozen, automatic collection off) instead of inside a tick",
    )
    initial: InitialStanceConfig = field(default_factory=InitialStanceConfig)
    walk: WalkAtStartConfig = field(default_factory=WalkAtStartConfig)


def _combined_parameters_class() -> type:
    """One frozen dataclass with the node's fields and the stepper's sections side by side.

    A single :class:`ConfigParameters` then validates every run-time change as one
    atomic update (a request that mixes node and planner parameters is accepted or
    refused as a whole), and parameter names stay ``control_rate``, ``footstep.q1``...
    """
    items: list[tuple[str, Any, Any]] = []
    for cls in (PlannerNodeConfig, StepperConfig):
        hints = get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name in {name for name, _, _ in items}:
                raise TypeError(f"{f.name} is declared by both PlannerNodeConfig and StepperConfig")
            items.append((f.name, hints[f.name], field(
                default=f.default, default_factory=f.default_factory, metadata=f.metadata,
            )))

    def check(self: Any) -> None:  # the node's and the stepper's own cross-field rules
        node_cfg, stepper_cfg = split_parameters(self)
        validate_config(node_cfg)
        validate_config(stepper_cfg)

    combined = dataclasses.make_dataclass(
        "PlannerNodeParameters", items, frozen=True, namespace={"check": check}
    )
    combined.__module__ = __name__
    return combined


PlannerNodeParameters: Any = _combined_parameters_class()  # every planner_node parameter


def split_parameters(params: Any) -> tuple[PlannerNodeConfig, StepperConfig]:
    """The node config and the stepper config of a :data:`PlannerNodeParameters`."""
    def part(cls: Any) -> Any:
        return cls(**{f.name: getattr(params, f.name) for f in dataclasses.fields(cls)})

    return part(PlannerNodeConfig), part(StepperConfig)


# --------------------------------------------------------------------------- configuration


# Sections of config/planner.yaml read by other tools (`reactive-stepping plan` reads
# `planner:`); the node does not use them and says so instead of refusing to start.
FOREIGN_SECTIONS = ("planner.",)


def load_planner_node_config(
    files: Sequence[Path], overrides: Mapping[str, Any] | None = None
) -> tuple[PlannerNodeConfig, StepperConfig, dict[str, Any]]:
    """Validated node and stepper configs from parameter files and overrides.

    Args:
        files: ROS 2 parameter YAML files, applied in order; the package's
            ``config/planner.yaml`` when empty.
        overrides: ``-p`` values, applied last.

    Returns:
        The two configs and every given key with its validated (typed) value.

    Raises:
        ConfigError: malformed file, unknown key or bad value (the message names the key).
    """
    raw = gather_node_params(list(files) or [config_path(DEFAULT_CONFIG)], NODE_NAME, overrides)
    foreign = sorted(k for k in raw if k.startswith(FOREIGN_SECTIONS))
    if foreign:
        rclpy.logging.get_logger(NODE_NAME).warning(
            f"parameters not used by {NODE_NAME} (read by other tools): {', '.join(foreign)}"
        )
        for key in foreign:
            del raw[key]
    params = config_from_mapping(PlannerNodeParameters, raw)  # unknown keys named too
    node_cfg, stepper_cfg = split_parameters(params)
    typed = flatten_config(params)
    return node_cfg, stepper_cfg, {k: typed[k] for k in raw}


# --------------------------------------------------------------------------- node


@dataclass
class InputCounters:
    """What happened to the ``/trunk_error`` messages and to the planned references."""

    trunk_errors_received: int = 0
    trunk_errors_used: int = 0
    dropped_nonfinite: int = 0
    dropped_stale: int = 0
    dropped_invalid: int = 0
    dropped_implausible: int = 0  # finite, but beyond trunk_error_max_position / _velocity
    trunk_errors_superseded: int = 0  # replaced by a newer one before a tick used it
    ticks: int = 0
    references_published: int = 0
    nonfinite_references_skipped: int = 0
    planner_errors: int = 0
    clock_resets: int = 0  # the node clock went back (new simulation run): planner reset
    ticks_without_feedback: int = 0  # trigger clock: planned before the trunk error came

    @property
    def dropped_inputs(self) -> int:
        """All dropped trunk errors."""
        return (
            self.dropped_nonfinite + self.dropped_stale + self.dropped_invalid
            + self.dropped_implausible
        )


class PlannerNode(NamedParametersNode):
    """The planner node (see the module docstring).

    Args:
        node_config: Validated node-level config.
        stepper_config: Validated planner config.
        typed_overrides: Values given in parameter files / ``-p``, already
            validated and typed; they replace rcl's raw copies so that e.g.
            ``q1: 1`` in YAML is accepted for a double parameter.
    """

    def __init__(
        self,
        node_config: PlannerNodeConfig,
        stepper_config: StepperConfig,
        typed_overrides: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(NODE_NAME, parameter_overrides=parameter_overrides(typed_overrides))
        combined = PlannerNodeParameters(
            **{f.name: getattr(node_config, f.name) for f in dataclasses.fields(node_config)},
            **{f.name: getattr(stepper_config, f.name) for f in dataclasses.fields(stepper_config)},
        )
        self._params = ConfigParameters(self, combined, on_change=self._on_parameters)
        self.config, stepper_config = split_parameters(self._params.config)
        self._log_handler = RosLogHandler(self)
        core_logger = logging.getLogger("reactive_stepping")
        core_logger.addHandler(self._log_handler)
        core_logger.setLevel(logging.INFO)
        self._stepper = ReactiveStepper(stepper_config)
        self._started = False
        self._t_start = 0.0  # [s] node time of the first tick, the planner's t = 0
        self._t_last = -math.inf  # [s] node time of the previous tick
        self._pending_error: TrunkError | None = None
        # stamp [s] of the newest /trunk_error received, used or dropped: in lockstep it answers
        # the previous tick whatever its content (a dropped one must not stall the clock)
        self._feedback_stamp = -math.inf
        self._last_reference: Reference | None = None
        self.counters = InputCounters()
        self._reported = InputCounters()  # counters at the previous diagnostics message
        self._reported_fallbacks = 0
        self._cycle = CycleStats()
        self._update = CycleStats()
        self._last_markers_t = -math.inf
        self._encoder = messages.ReferenceEncoder()  # one reused /reference message

        qos = QoSProfile(depth=QUEUE_DEPTH)
        # Latched (transient local): a transient-local subscriber that matches late still
        # gets the last references; plain (volatile) subscribers match as usual.
        self._pub_reference = self.create_publisher(
            MultiDOFJointTrajectory, "/reference", messages.LATCHED_QOS
        )
        self._pub_com = self.create_publisher(PointStamped, "/reference/com", qos)
        self._pub_zmp = self.create_publisher(PointStamped, "/reference/zmp", qos)
        self._pub_footsteps = self.create_publisher(PathMsg, "/reference/footsteps", qos)
        self._pub_swing = self.create_publisher(PoseStamped, "/reference/swing_foot", qos)
        self._pub_markers = self.create_publisher(MarkerArray, "/planner/markers", qos)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", qos)
        # Duration of each planner update [us], for cycle-time histograms (report).
        self._pub_cycle_time = self.create_publisher(Float64, "/planner/cycle_time", qos)
        self._pub_cycle_cpu_time = self.create_publisher(Float64, "/planner/cycle_cpu_time", qos)
        clock_trigger = self.config.trigger == "clock"
        self._sub_trunk_error = self.create_subscription(
            Odometry, "/trunk_error", self._on_trunk_error, qos
        )

        # trigger clock: the tick [s] waiting for the previous tick's trunk error.
        self._deferred: DeferredTick[float] | None = None
        if clock_trigger:
            sub_clock = self.create_subscription(
                Clock, "/clock", self._on_clock, QoSProfile(depth=QUEUE_DEPTH)
            )
            self.lockstep_ready = LockstepReady(self, [sub_clock, self._sub_trunk_error])
            self._deferred = DeferredTick(self, self._tick_at, self._on_feedback_timeout)
        else:
            period = 1.0 / self.config.control_rate  # [s]
            self.create_timer(period, self._on_tick)  # node clock
        self._diag_timer = self.create_timer(self.config.diagnostics_period, self._on_diagnostics)
        self._collector = TickCollector(self.config.collect_between_ticks)
        self._collector.start()
        self.get_logger().info(
            ("planning once per /clock (trigger clock); " if clock_trigger
             else f"planning at {self.config.control_rate:g} Hz; ")
            + f"trunk errors older than {self.config.trunk_error_timeout:g} s are dropped"
        )

    def destroy_node(self) -> None:
        """Detach the logging bridge, give the garbage collection back, destroy the node."""
        self._collector.stop()
        logging.getLogger("reactive_stepping").removeHandler(self._log_handler)
        super().destroy_node()

    # -- parameters ----------------------------------------------------------------

    def _on_parameters(self, params: Any) -> None:
        node_cfg, stepper_cfg = split_parameters(params)
        self.config = node_cfg
        if stepper_cfg != self._stepper.config:
            self._stepper.set_config(stepper_cfg)
            self.get_logger().info("planner parameters updated")

    # -- helpers ---------------------------------------------------------------------

    def _now(self) -> float:
        return seconds_from_ns(self.get_clock().now().nanoseconds)

    # -- input -----------------------------------------------------------------------

    def _on_trunk_error(self, msg: Odometry) -> None:
        self.counters.trunk_errors_received += 1
        self._feedback_stamp = messages.seconds_from_time(msg.header.stamp)
        self._accept_trunk_error(msg)
        if self._deferred is not None:
            self._deferred.release_if(self._has_feedback_for)

    def _accept_trunk_error(self, msg: Odometry) -> None:
        """Keep a valid trunk error for the next tick; drop and count any other."""
        try:
            error = messages.trunk_error_from_odometry(msg)
        except InvalidInputError as exc:
            self.counters.dropped_invalid += 1
            self.get_logger().warning(
                f"/trunk_error dropped: {exc}", throttle_duration_sec=self.config.log_throttle
            )
            return
        if not error.is_finite():
            self.counters.dropped_nonfinite += 1
            self.get_logger().warning(
                f"/trunk_error dropped: non-finite value (position {error.position.tolist()}, "
                f"velocity {error.velocity.tolist()}); {self.counters.dropped_nonfinite} so far",
                throttle_duration_sec=self.config.log_throttle,
            )
            return
        implausible = self._implausible(error)
        if implausible:
            self.counters.dropped_implausible += 1
            self.get_logger().warning(
                f"/trunk_error dropped: implausible {implausible}; "
                f"{self.counters.dropped_implausible} so far",
                throttle_duration_sec=self.config.log_throttle,
            )
            return
        age = self._now() - error.stamp  # [s]
        if abs(age) > self.config.trunk_error_timeout:
            self.counters.dropped_stale += 1
            self.get_logger().warning(
                f"/trunk_error dropped: stamp {error.stamp:.3f} s is {age:+.3f} s from now "
                f"(trunk_error_timeout = {self.config.trunk_error_timeout:g} s)",
                throttle_duration_sec=self.config.log_throttle,
            )
            return
        if self._pending_error is not None:
            self.counters.trunk_errors_superseded += 1
        self._pending_error = error

    def _implausible(self, error: TrunkError) -> str:
        """Why a finite trunk error cannot be a measurement ("" when it can)."""
        cfg = self.config
        for what, values, limit, unit in (
            ("position", error.position, cfg.trunk_error_max_position, "m"),
            ("velocity", error.velocity, cfg.trunk_error_max_velocity, "m/s"),
        ):
            largest = float(np.max(np.abs(values)))
            if largest >= limit:  # at the limit is already beyond a measurement
                return (
                    f"{what} error {largest:.3g} {unit} "
                    f"(trunk_error_max_{what} = {limit:g} {unit})"
                )
        return ""

    # -- trigger clock (lockstep) ------------------------------------------------------

    def _has_feedback_for(self, t: float) -> bool:
        """Trigger clock: may the tick of ``t`` [s] run (the previous tick's error is in)?

        The stabilizer answers the sensors of t_{k-1} with a trunk error stamped
        t_{k-1}; the tick of t_k uses it, as the in-process loop does. Before the
        first trunk error arrives and while no /trunk_error publisher is matched (no
        stabilizer), or with ``feedback_wait`` 0, nothing is awaited.
        """
        if self.config.feedback_wait <= 0.0 or not math.isfinite(self._t_last):
            return True
        if (
            self.counters.trunk_errors_received == 0
            and self._sub_trunk_error.get_publisher_count() == 0
        ):
            return True  # no stabilizer: nothing to wait for
        if t < self._t_last:  # clock went back: a new run, nothing to wait for
            return True
        # the stabilizer answered the previous tick (a dropped answer too: the tick then
        # plans without it, as with no answer, but without waiting feedback_wait)
        return self._feedback_stamp >= self._t_last - STAMP_SLACK

    def _on_clock(self, msg: Clock) -> None:
        deferred = self._deferred
        assert deferred is not None  # subscribed with trigger clock only
        if deferred.held is not None:  # the previous tick never got its feedback
            self.counters.ticks_without_feedback += 1
            deferred.release()
        t = messages.seconds_from_time(msg.clock)
        if self._has_feedback_for(t):
            self._tick_at(t)
        else:
            deferred.hold(t, self.config.feedback_wait)

    def _on_feedback_timeout(self, t: float) -> None:
        self.counters.ticks_without_feedback += 1
        self.get_logger().warning(
            f"no /trunk_error for t = {self._t_last:.3f} s within "
            f"feedback_wait = {self.config.feedback_wait:g} s: planning t = {t:.3f} s without it",
            throttle_duration_sec=self.config.log_throttle,
        )

    def _take_trunk_error(self, t: float) -> TrunkError | None:
        """The fresh trunk error received since the previous tick, if any (used once)."""
        error, self._pending_error = self._pending_error, None
        if error is None:
            return None
        if t - error.stamp > self.config.trunk_error_timeout:
            self.counters.dropped_stale += 1
            return None
        self.counters.trunk_errors_used += 1
        return error

    # -- control tick ----------------------------------------------------------------

    def _reset(self, t: float) -> None:
        init = self.config.initial
        gait = self._stepper.config.gait
        sole_z = 0.5 * (init.left_foot_position[2] + init.right_foot_position[2])  # [m]
        com_in_world = np.array([init.com_xy[0], init.com_xy[1], sole_z + gait.com_height])
        self._t_start = t
        self._stepper.reset(
            0.0,
            com_in_world,
            left_foot=(np.array(init.left_foot_position), init.left_foot_yaw),
            right_foot=(np.array(init.right_foot_position), init.right_foot_yaw),
            walk=self.config.walk.command(),
        )
        self._started = True

    def _to_node_time(self, reference: Reference) -> Reference:
        """The stepper's reference with its times shifted from plan time to node time."""
        t0 = self._t_start
        return dataclasses.replace(
            reference,
            t=reference.t + t0,
            footsteps=[dataclasses.replace(s, t_land=s.t_land + t0) for s in reference.footsteps],
        )

    def _on_tick(self) -> None:
        self._tick_at(self._now())

    def _tick_at(self, t: float) -> None:
        """Re-plan at node time ``t`` [s], publish the reference, then collect garbage
        (:mod:`reactive_stepping.realtime`)."""
        self._plan_at(t)
        self._collector.after_tick()

    def _plan_at(self, t: float) -> None:
        self._cycle.start()
        self.counters.ticks += 1
        if self._started and t < self._t_last:
            # The (sim) clock went back: a new run. Start again from the initial stance.
            self.get_logger().warning(
                f"clock jumped back from {self._t_last:.3f} s to {t:.3f} s: planner reset"
            )
            self.counters.clock_resets += 1
            self._pending_error = None
            self._started = False
        if not self._started:
            self._reset(t)
        self._t_last = t
        error = self._take_trunk_error(t)
        if error is not None:
            error = dataclasses.replace(error, stamp=error.stamp - self._t_start)
        self._update.start()
        try:
            planned = self._stepper.update(t - self._t_start, error)
        except ReactiveSteppingError as exc:
            self._update.stop()
            self.counters.planner_errors += 1
            self.get_logger().warning(
                f"planner update failed at t = {t:.3f} s, keeping the last plan: {exc}",
                throttle_duration_sec=self.config.log_throttle,
            )
            self._cycle.stop()
            return
        update_s = self._update.stop()
        reference = self._to_node_time(planned)
        if not messages.is_finite_reference(reference):
            self.counters.nonfinite_references_skipped += 1
            self.get_logger().warning(
                f"non-finite reference at t = {t:.3f} s not published",
                throttle_duration_sec=self.config.log_throttle,
            )
            self._publish_update_time(update_s)
            self._cycle.stop()
            return
        self._publish(reference)
        self._last_reference = reference
        # After the reference: the stabilizer (and a lockstep bridge) wait for it, not these.
        self._publish_update_time(update_s)
        self._cycle.stop()

    def _publish_update_time(self, update_s: float) -> None:
        """/planner/cycle_time and /planner/cycle_cpu_time of this tick's update [us]."""
        if self._pub_cycle_time.get_subscription_count():
            self._pub_cycle_time.publish(Float64(data=update_s * 1e6))  # [s] -> [us]
        if self._pub_cycle_cpu_time.get_subscription_count():
            self._pub_cycle_cpu_time.publish(Float64(data=self._update.last_cpu * 1e6))

    def _publish(self, reference: Reference) -> None:
        t = reference.t
        self._pub_reference.publish(self._encoder.encode(reference))
        # The other topics are for people and tools: built only when someone listens.
        # /reference/com first of them: a lockstep bridge publishes the sensors once it is out.
        if self._pub_com.get_subscription_count():
            self._pub_com.publish(messages.point_stamped(reference.com_position, t))
        if self._pub_zmp.get_subscription_count():
            self._pub_zmp.publish(messages.point_stamped(reference.zmp, t))
        if self._pub_footsteps.get_subscription_count():
            self._pub_footsteps.publish(messages.path_from_footsteps(reference.footsteps, t))
        swing = messages.swing_foot_side(reference)
        if swing is not None and self._pub_swing.get_subscription_count():
            foot = reference.foot(swing)
            self._pub_swing.publish(messages.pose_stamped(foot.position, foot.yaw, t))
        if (
            t - self._last_markers_t >= self.config.markers_period
            and self._pub_markers.get_subscription_count()
        ):
            stepping = self._stepper.config.stepping
            self._pub_markers.publish(
                messages.markers_from_reference(
                    reference, stepping.foot_length, stepping.foot_width
                )
            )
            self._last_markers_t = t
        self.counters.references_published += 1

    # -- diagnostics -----------------------------------------------------------------

    def stats_values(self) -> dict[str, Any]:
        """Key -> value of the stepper's statistics (``stats`` dataclass or mapping)."""
        stats = self._stepper.stats
        if dataclasses.is_dataclass(stats) and not isinstance(stats, type):
            return dataclasses.asdict(stats)
        if isinstance(stats, Mapping):
            return dict(stats)
        return {}

    def _on_diagnostics(self) -> None:
        cycle = self._cycle.summary_us()
        update = self._update.summary_us()
        update_cpu = self._update.cpu_summary_us()
        c = self.counters
        values: dict[str, Any] = {}
        if cycle["n"] > 0:
            values.update(
                cycle_time_p50_us=cycle["p50"],
                cycle_time_p99_us=cycle["p99"],
                cycle_time_max_us=cycle["max"],
                update_time_p50_us=update["p50"],
                update_time_p99_us=update["p99"],
                update_cpu_time_p50_us=update_cpu["p50"],
                update_cpu_time_p99_us=update_cpu["p99"],
                update_cpu_time_max_us=update_cpu["max"],
            )
        values |= {
            "control_rate_hz": self.config.control_rate,
            **{f.name: getattr(c, f.name) for f in dataclasses.fields(c)},
            "dropped_inputs": c.dropped_inputs,
        }
        stats = self.stats_values()
        values.update(stats)
        compensation = self._stepper.config.compensation
        values["threshold.position"] = compensation.position_threshold  # [m], eq. (38)
        values["threshold.velocity"] = compensation.velocity_threshold  # [m/s]
        # Never publish a NaN, not even in diagnostics: undefined statistics are left out.
        values = {
            k: v for k, v in values.items()
            if not (isinstance(v, (float, np.floating)) and not math.isfinite(v))
        }
        if self._last_reference is not None:
            values["support"] = self._last_reference.support.value
            values["planned_footsteps"] = len(self._last_reference.footsteps)
        fallbacks = int(stats.get("qp_fallbacks", 0)) + int(stats.get("planner_failures", 0))
        r = self._reported
        problems = []
        level = "ok"
        if c.dropped_inputs > r.dropped_inputs:
            problems.append(f"{c.dropped_inputs - r.dropped_inputs} trunk errors dropped")
            level = "warn"
        if fallbacks > self._reported_fallbacks:
            problems.append(
                f"{fallbacks - self._reported_fallbacks} QP fallbacks or planner failures"
            )
            level = "warn"
        errors = c.planner_errors + c.nonfinite_references_skipped
        if errors > r.planner_errors + r.nonfinite_references_skipped:
            problems.append("planner errors or non-finite references")
            level = "error"
        if c.references_published == 0:
            problems.append("no reference published yet")
            level = "error" if level == "error" else "warn"
        self._reported = dataclasses.replace(c)
        self._reported_fallbacks = fallbacks
        self._pub_diagnostics.publish(
            messages.diagnostic_array(
                self._now(), DIAGNOSTIC_NAME, values, level=level,
                message="; ".join(problems) if problems else "planning",
            )
        )


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``planner_node``."""
    return run_node(
        NODE_NAME,
        args,
        load=load_planner_node_config,
        make_node=lambda configs: PlannerNode(*configs),
        make_executor=lambda node: make_executor(node.config.executor),
    )


if __name__ == "__main__":
    sys.exit(main())

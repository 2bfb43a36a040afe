"""Evaluation figures of a closed-loop run, the same for both transports.

One :class:`EvaluationLog` row per control tick t_k holds what the figures need:
the reference of t_k (COG, ZMP, feet and their contact flags, support phase),
the simulator's ground truth at t_k (COM, base position; evaluation only, never
fed back), the trunk error the stabilizer measured at t_k (desired − measured)
and the stepper's footstep counters. The in-process runner fills it from the
:class:`~sim_bridge.full_controller.FullController`; the ROS runner fills it
from the recorded ``run.mcap`` (:func:`evaluation_log_from_mcap`: ``/reference``,
``/sim/ground_truth/com``, ``/sim/ground_truth``, ``/trunk_error`` matched by
stamp, and the planner's ``/diagnostics``). :func:`evaluate` turns it into the
``summary.json`` keys:

``com_tracking_rms`` [m]
    RMS over the ticks up to the fall (all ticks without a fall) of the
    horizontal distance between the reference COG and the true COM.
``distance_travelled`` [m]
    True base x at the last tick minus at the first tick (world frame).
``steps_taken``
    Landings up to the fall (all without a fall): ticks whose reference support
    turns from single to double support.
``reactive``
    Footstep modification enabled (``stepping.fixed_footsteps`` false).
``footsteps_modified``
    ``{"count", "largest_change" [m]}``: landings whose executed position differs
    from where the step was first planned, and the largest such horizontal
    distance — the stepper's own counters, at the fall (at the end without a
    fall: what the planner does while the robot lies on the floor is not
    counted). In-process they are sampled every tick; over ROS they are the
    planner's ``/diagnostics``, at most its ``diagnostics_period`` apart.
``time_to_recover`` [s]
    Time from the first bob contact to the first tick t_r from which, for
    :data:`RECOVERY_HOLD` (1 s) without interruption, (a) the trunk error lies
    inside the dead zone of eq. (38) on both horizontal axes (position and
    velocity: the compensation is zero, the plan is the nominal one again) and
    (b) the reference ZMP lies inside the support polygon (convex hull of the
    soles the reference has in contact, :data:`ZMP_TOLERANCE`). null when there
    was no contact, when the robot fell, or when that never happened (the 1 s
    window has to end within the run).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.timing import NS_PER_S
from reactive_stepping.types import Support
from reactive_stepping.wholebody.stabilizer import convex_hull

RECOVERY_HOLD = 1.0  # [s] steady this long to count as recovered
ZMP_TOLERANCE = 1e-3  # [m] reference ZMP this far outside the support polygon still counts in
STEADY_TOLERANCE = 1e-9  # [m], [m/s] rounding slack on the dead-zone comparison
PLANNER_DIAGNOSTIC = "planner_node: planner"
TOPIC_REFERENCE = "/reference"
TOPIC_TRUE_COM = "/sim/ground_truth/com"
TOPIC_GROUND_TRUTH = "/sim/ground_truth"
TOPIC_TRUNK_ERROR = "/trunk_error"
TOPIC_DIAGNOSTICS = "/diagnostics"


@dataclass(frozen=True)
class EvaluationSettings:
    """Thresholds and geometry the figures use (from the run's StepperConfig)."""

    position_threshold: float  # [m] dead zone of eq. (38), position
    velocity_threshold: float  # [m/s] dead zone of eq. (38), velocity
    foot_length: float  # [m] sole length (support polygon)
    foot_width: float  # [m] sole width
    reactive: bool


# A controller without a stepper (posture): no reference, no footstep modification.
NO_STEPPER = EvaluationSettings(
    position_threshold=0.0, velocity_threshold=0.0, foot_length=0.0, foot_width=0.0,
    reactive=False,
)


@dataclass
class EvaluationLog:
    """Per-tick rows (see the module docstring); append in time order."""

    t: list[float] = field(default_factory=list)  # [s]
    com_reference: list[np.ndarray] = field(default_factory=list)  # (3,) [m]
    com_true: list[np.ndarray] = field(default_factory=list)  # (3,) [m]
    base_position: list[np.ndarray] = field(default_factory=list)  # (3,) [m]
    trunk_error_position: list[np.ndarray] = field(default_factory=list)  # (3,) [m], NaN: none
    trunk_error_velocity: list[np.ndarray] = field(default_factory=list)  # (3,) [m/s]
    zmp_reference: list[np.ndarray] = field(default_factory=list)  # (3,) [m]
    support: list[Support] = field(default_factory=list)
    # (x, y, yaw) of each sole in contact in the reference: [m], [m], [rad]
    contact_soles: list[tuple[tuple[float, float, float], ...]] = field(default_factory=list)
    # (t [s], footsteps modified, largest change [m]) samples of the stepper's counters
    stepper_counters: list[tuple[float, int, float]] = field(default_factory=list)

    def append(
        self,
        t: float,
        reference: Reference,
        com_true: np.ndarray,
        base_position: np.ndarray,
        trunk_error: TrunkError | None,
    ) -> None:
        """One tick: the reference of t [s], the true COM and base, the measured trunk error."""
        self.t.append(float(t))
        self.com_reference.append(np.array(reference.com_position, dtype=float))
        self.com_true.append(np.array(com_true, dtype=float))
        self.base_position.append(np.array(base_position, dtype=float))
        nan3 = np.full(3, math.nan)
        self.trunk_error_position.append(
            nan3 if trunk_error is None else np.array(trunk_error.position, dtype=float)
        )
        self.trunk_error_velocity.append(
            nan3 if trunk_error is None else np.array(trunk_error.velocity, dtype=float)
        )
        self.zmp_reference.append(np.array(reference.zmp, dtype=float))
        self.support.append(reference.support)
        soles = tuple(
            (float(f.position[0]), float(f.position[1]), float(f.yaw))
            for f in (reference.left_foot, reference.right_foot)
            if f.in_contact
        )
        self.contact_soles.append(soles)

    def add_stepper_counters(self, t: float, footsteps_modified: int, largest: float) -> None:
        """A sample of the stepper's counters at ``t`` [s] (``largest`` change [m])."""
        self.stepper_counters.append((float(t), int(footsteps_modified), float(largest)))

    def counters_at(self, t: float | None) -> tuple[int, float]:
        """(footsteps modified, largest change [m]) of the last sample at or before ``t``."""
        chosen = (0, 0.0)
        for t_sample, count, largest in self.stepper_counters:
            if t is not None and t_sample > t + 1e-9:
                break
            chosen = (count, largest)
        return chosen

    def __len__(self) -> int:
        return len(self.t)


# --------------------------------------------------------------------------- geometry


def sole_corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """(4, 2) horizontal corners [m] of a sole rectangle centred at (x, y) with ``yaw`` [rad].

    Not :func:`reactive_stepping.wholebody.stabilizer.sole_corners`: that one is the Talos
    box sole shrunk by a margin; here the size is the planner's
    (``stepping.foot_length`` x ``stepping.foot_width``), which may differ.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=float) * (length / 2, width / 2)
    rot = np.array([[c, -s], [s, c]])
    return half @ rot.T + np.array([x, y])


def distance_outside(point: np.ndarray, polygon: np.ndarray) -> float:
    """Largest signed distance [m] of ``point`` beyond the edges of a CCW convex polygon.

    <= 0 inside (minus the distance to the nearest edge), > 0 outside.
    """
    if len(polygon) < 3:
        return math.inf
    worst = -math.inf
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        edge = b - a
        outward = np.array([edge[1], -edge[0]]) / float(np.hypot(edge[0], edge[1]))
        worst = max(worst, float(outward @ (point[:2] - a)))
    return worst


def zmp_inside_support(
    zmp: np.ndarray,
    soles: Iterable[tuple[float, float, float]],
    settings: EvaluationSettings,
) -> bool:
    """The reference ZMP inside the hull of the contact soles (within ZMP_TOLERANCE)."""
    corners = [
        sole_corners(x, y, yaw, settings.foot_length, settings.foot_width) for x, y, yaw in soles
    ]
    if not corners:
        return False
    return distance_outside(zmp, convex_hull(np.vstack(corners))) <= ZMP_TOLERANCE


# --------------------------------------------------------------------------- figures


def steady_mask(log: EvaluationLog, settings: EvaluationSettings) -> np.ndarray:
    """Per tick: trunk error inside the dead zone (eq. 38) and reference ZMP in the support."""
    pos = np.array(log.trunk_error_position)[:, :2]
    vel = np.array(log.trunk_error_velocity)[:, :2]
    with np.errstate(invalid="ignore"):
        dead_zone = np.all(np.abs(pos) <= settings.position_threshold + STEADY_TOLERANCE, axis=1)
        dead_zone &= np.all(np.abs(vel) <= settings.velocity_threshold + STEADY_TOLERANCE, axis=1)
    inside = np.array(
        [
            zmp_inside_support(z, soles, settings)
            for z, soles in zip(log.zmp_reference, log.contact_soles, strict=True)
        ],
        dtype=bool,
    )
    return np.asarray(dead_zone & inside, dtype=bool)


def recovery_time(
    t: np.ndarray, steady: np.ndarray, impact_time: float, hold: float = RECOVERY_HOLD
) -> float | None:
    """First t_r >= impact with ``steady`` true on every tick of [t_r, t_r + hold]; minus impact."""
    n = len(t)
    if n == 0:
        return None
    period = float(np.median(np.diff(t))) if n > 1 else 0.0
    start: int | None = None
    for k in range(n):
        if t[k] < impact_time - 1e-9:
            continue
        if not steady[k]:
            start = None
            continue
        if start is None:
            start = k
        if t[k] - t[start] >= hold - 0.5 * period:
            return float(t[start] - impact_time)
    return None


def evaluate(
    log: EvaluationLog,
    settings: EvaluationSettings,
    *,
    impact_time: float | None,
    fall_time: float | None,
) -> dict[str, Any]:
    """The evaluation keys of ``summary.json`` (definitions in the module docstring)."""
    count, largest = log.counters_at(fall_time)
    out: dict[str, Any] = {
        "reactive": bool(settings.reactive),
        "footsteps_modified": {"count": count, "largest_change": largest},
        "com_tracking_rms": None,
        "distance_travelled": None,
        "steps_taken": 0,
        "time_to_recover": None,
    }
    if len(log) == 0:
        return out
    t = np.array(log.t)
    upto = t <= fall_time if fall_time is not None else np.ones(len(t), dtype=bool)
    err = np.array(log.com_reference)[:, :2] - np.array(log.com_true)[:, :2]
    if upto.any():
        out["com_tracking_rms"] = float(np.sqrt(np.mean(np.sum(err[upto] ** 2, axis=1))))
    base = np.array(log.base_position)
    out["distance_travelled"] = float(base[-1, 0] - base[0, 0])
    single = np.array([s is not Support.DOUBLE for s in log.support])
    landed = single[:-1] & ~single[1:] & upto[1:]
    out["steps_taken"] = int(np.count_nonzero(landed))
    if impact_time is not None and fall_time is None:
        out["time_to_recover"] = recovery_time(t, steady_mask(log, settings), impact_time)
    return out


# --------------------------------------------------------------------------- from a recording


def _stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)


def _xyz(v: Any) -> np.ndarray:
    return np.array([float(v.x), float(v.y), float(v.z)])


def _number(text: str | None) -> float | None:
    try:
        return None if text is None else float(text)
    except ValueError:
        return None


def evaluation_log_from_mcap(path: str | Path, control_period: float) -> EvaluationLog:
    """The rows of a ROS run, matched by tick (stamp / control period) from ``run.mcap``.

    Ticks lacking a reference or the true COM are left out; a tick without a
    ``/trunk_error`` counts as not steady (NaN).
    """
    from reactive_stepping.recording.mcap_io import iter_messages
    from reactive_stepping.topic_layout import reference_from_msg, trunk_error_from_odometry

    references: dict[int, Reference] = {}
    com_true: dict[int, np.ndarray] = {}
    base: dict[int, np.ndarray] = {}
    errors: dict[int, TrunkError] = {}
    samples: list[tuple[float, dict[str, str]]] = []
    period_ns = control_period * NS_PER_S
    topics = (
        TOPIC_REFERENCE, TOPIC_TRUE_COM, TOPIC_GROUND_TRUTH, TOPIC_TRUNK_ERROR, TOPIC_DIAGNOSTICS
    )
    for rec in iter_messages(path, topics):
        msg = rec.decoded
        if msg is None:
            continue
        if rec.topic == TOPIC_DIAGNOSTICS:
            for status in msg.status:
                if status.name == PLANNER_DIAGNOSTIC:
                    values = {kv.key: kv.value for kv in status.values}
                    samples.append((_stamp_ns(msg) / NS_PER_S, values))
            continue
        tick = round(_stamp_ns(msg) / period_ns)
        if rec.topic == TOPIC_REFERENCE:
            references[tick] = reference_from_msg(msg)
        elif rec.topic == TOPIC_TRUE_COM:
            com_true[tick] = _xyz(msg.point)
        elif rec.topic == TOPIC_GROUND_TRUTH:
            base[tick] = _xyz(msg.pose.pose.position)
        else:
            errors[tick] = trunk_error_from_odometry(msg)
    log = EvaluationLog()
    for tick in sorted(set(references) & set(com_true) & set(base)):
        log.append(
            tick * control_period, references[tick], com_true[tick], base[tick], errors.get(tick)
        )
    for t, values in sorted(samples, key=lambda sample: sample[0]):
        count = _number(values.get("footsteps_modified"))
        largest = _number(values.get("largest_footstep_change"))
        log.add_stepper_counters(t, int(count or 0), float(largest or 0.0))
    return log


def settings_from_stepper(config: Any, reactive: bool) -> EvaluationSettings:
    """Settings from a :class:`~reactive_stepping.stepping.config.StepperConfig`."""
    return EvaluationSettings(
        position_threshold=float(config.compensation.position_threshold),
        velocity_threshold=float(config.compensation.velocity_threshold),
        foot_length=float(config.stepping.foot_length),
        foot_width=float(config.stepping.foot_width),
        reactive=reactive,
    )


def impact_time_of(summary: Mapping[str, Any]) -> float | None:
    """First bob contact time [s] of a summary's ``push`` block (None: no contact)."""
    push = summary.get("push")
    if not isinstance(push, Mapping):
        return None
    contact = push.get("contact_time")
    return None if contact is None else float(contact)

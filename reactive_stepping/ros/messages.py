"""Conversions between the package's data types and ROS 2 messages (rclpy layer).

This module is the only place where :mod:`reactive_stepping.reference` types
meet ROS messages; ``planner_node``, ``stabilizer_node`` and the runners all go
through it, so both ends of a topic agree on one layout. Every position is in
the ``world`` frame (z up, x forward, y left); yaw is about world z and is
carried as the quaternion ``(x, y, z, w) = (0, 0, sin(yaw/2), cos(yaw/2))``.

``/reference`` — trajectory_msgs/MultiDOFJointTrajectory
---------------------------------------------------------

One message is one :class:`~reactive_stepping.reference.Reference`:
``header.stamp`` = ``Reference.t`` (node clock, ns resolution),
``header.frame_id`` = ``"world"``, exactly **one** point with
``time_from_start = 0`` (the point applies at ``header.stamp``). Entries are
looked up by name, never by position; ``transforms[i]``, ``velocities[i]``
and ``accelerations[i]`` belong to ``joint_names[i]``:

``com``
    transform.translation = COG [m], rotation = identity;
    velocity.linear = COG velocity [m/s]; acceleration.linear = COG acceleration [m/s²].
``zmp``
    transform.translation = reference ZMP [m], rotation = identity;
    velocity.linear = ZMP velocity [m/s]; acceleration = 0.
``left_foot``, ``right_foot``
    transform.translation = sole origin [m], rotation = yaw quaternion;
    velocity.linear = sole velocity [m/s], velocity.angular.z = yaw rate [rad/s];
    acceleration.linear = sole acceleration [m/s²].
``contact``
    transform.translation = (left in contact 0/1, right in contact 0/1, phase progress 0..1),
    rotation = identity;
    velocity.linear = (phase_elapsed [s], phase_duration [s], support code: +1 left single
    support, -1 right single support, 0 double support);
    acceleration.linear.x = ``Reference.t`` [s] as float64 (exact; ``header.stamp`` is the
    same time rounded to 1 ns), acceleration.linear.y/z = 0.
``footstep_k``
    transform.translation = landing sole origin [m], rotation = landing yaw quaternion;
    velocity.linear = (t_land [s], side: +1 left / -1 right, step index); acceleration = 0.

``k`` runs 0..N-1 over the planned landings. Phase progress is
``phase_elapsed / phase_duration`` clipped to [0, 1] (0 when the duration is
0); it is informational — the decoder reads the elapsed time and the
duration. ``footstep_k`` are the planned landings ahead in the
order they happen (``Reference.footsteps``); the same landings are on
``/reference/footsteps``. :func:`reference_to_msg` then
:func:`reference_from_msg` returns the same Reference: every float64 is
carried unchanged; yaws pass through a quaternion and come back to within a
few ulp (<= 1e-15 rad). Non-finite values are carried as they are (decode,
then check :func:`is_finite_reference`; the planner never publishes one).
:class:`ReferenceEncoder` fills one reusable message in place (the planner
node's hot path); :func:`reference_to_msg` builds a new one.

Other conversions
-----------------

* ``/trunk_error`` — nav_msgs/Odometry (:func:`trunk_error_to_odometry`):
  ``header.frame_id = "world"``, ``child_frame_id = "trunk"``,
  ``header.stamp`` = measurement time, ``pose.pose.position`` = trunk
  position error e = x_des − x_meas [m], ``twist.twist.linear`` = velocity
  error ė [m/s] (sign convention of :mod:`reactive_stepping.reference`),
  orientation identity, angular twist zero, covariances zero.
* Footstep list ↔ nav_msgs/Path (:func:`path_from_footsteps`): one
  PoseStamped per landing, ``header.stamp`` = landing time, pose = landing
  sole pose. A Path has no side field: :func:`footsteps_from_path` takes the
  side of the first landing and alternates (the planner always alternates).
* :func:`markers_from_reference` — visualization_msgs/MarkerArray:
  namespace ``footsteps`` (one foot-sized box per planned landing, left
  green, right red), ``feet`` (the current foot references, translucent),
  ``zmp`` (sphere), ``com`` (sphere) and ``com_ground`` (the COG projected
  on the ground); the first marker is a DELETEALL so removed landings vanish.
* :func:`diagnostic_array` — diagnostic_msgs/DiagnosticArray with one status
  from a dict of key → value (numbers formatted, ints as integers);
  :func:`diagnostic_values` reads one back.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    Point,
    PointStamped,
    Pose,
    PoseStamped,
    Quaternion,
    Transform,
    Twist,
    Vector3,
)
from nav_msgs.msg import Odometry, Path
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import ColorRGBA, Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.reference import Footstep, Reference, TrunkError
from reactive_stepping.timing import NS_PER_S, ns_from_seconds
from reactive_stepping.topic_layout import (  # noqa: F401 - re-exported, one layout
    COM,
    CONTACT,
    FOOTSTEP_PREFIX,
    LEFT_FOOT,
    REQUIRED_ENTRIES,
    RIGHT_FOOT,
    SUPPORT_CODE,
    TRUNK_FRAME,
    WORLD_FRAME,
    ZMP,
    array3,
    diagnostic_values,
    footsteps_from_path,
    latest_diagnostic_values,
    reference_from_msg,
    seconds_from_time,
    trunk_error_from_odometry,
    yaw_from_quaternion,
)
from reactive_stepping.types import Side

FOOTSTEP_MARKER_THICKNESS = 0.01  # [m] box height of a footstep marker
POINT_MARKER_DIAMETER = 0.04  # [m] ZMP and COG spheres
_LEFT_RGBA = (0.1, 0.8, 0.2, 0.8)
_RIGHT_RGBA = (0.9, 0.2, 0.2, 0.8)
_FEET_ALPHA = 0.3
_ZMP_RGBA = (1.0, 0.8, 0.0, 1.0)
_COM_RGBA = (0.1, 0.4, 1.0, 1.0)


# --------------------------------------------------------------------------- QoS

# Publishers of /reference and /trunk_error: reliable, the last messages kept for
# late joiners (transient local). Volatile subscriptions (the nodes' own) match
# them as usual; a transient-local one (a tool started mid-run) also gets the
# history.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


# --------------------------------------------------------------------------- time


def time_from_seconds(t: float) -> Time:
    """builtin_interfaces/Time of ``t`` [s], rounded to the nearest ns."""
    if not math.isfinite(t):
        raise InvalidInputError("time", t, "must be finite")
    total_ns = ns_from_seconds(t)
    sec, nanosec = divmod(total_ns, NS_PER_S)
    return Time(sec=int(sec), nanosec=int(nanosec))


def header(t: float, frame_id: str = WORLD_FRAME) -> Header:
    """A std_msgs/Header at ``t`` [s] in ``frame_id``."""
    return Header(stamp=time_from_seconds(t), frame_id=frame_id)


# --------------------------------------------------------------------------- geometry


def vector3(values: Sequence[float] | np.ndarray) -> Vector3:
    """geometry_msgs/Vector3 from a 3-vector."""
    return Vector3(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def point(values: Sequence[float] | np.ndarray) -> Point:
    """geometry_msgs/Point from a 3-vector [m]."""
    return Point(x=float(values[0]), y=float(values[1]), z=float(values[2]))


def _set3(v: Vector3 | Point, values: Sequence[float] | np.ndarray) -> None:
    """Fill a Vector3/Point in place (cheaper than building one: rosidl checks every field)."""
    v.x = float(values[0])
    v.y = float(values[1])
    v.z = float(values[2])


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """Rotation about world z by ``yaw`` [rad]."""
    half = 0.5 * float(yaw)
    return Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))


def pose(position: Sequence[float] | np.ndarray, yaw: float) -> Pose:
    """geometry_msgs/Pose of a sole: position [m] and yaw [rad]."""
    out = Pose()
    _set3(out.position, position)
    half = 0.5 * float(yaw)
    out.orientation.z = math.sin(half)
    out.orientation.w = math.cos(half)
    return out


def point_stamped(position: Sequence[float] | np.ndarray, t: float) -> PointStamped:
    """geometry_msgs/PointStamped in the world frame at ``t`` [s]."""
    return PointStamped(header=header(t), point=point(position))


def pose_stamped(position: Sequence[float] | np.ndarray, yaw: float, t: float) -> PoseStamped:
    """geometry_msgs/PoseStamped of a sole in the world frame at ``t`` [s]."""
    return PoseStamped(header=header(t), pose=pose(position, yaw))




# --------------------------------------------------------------------------- /reference


def _set_yaw(q: Quaternion, yaw: float) -> None:
    half = 0.5 * float(yaw)
    q.z = math.sin(half)
    q.w = math.cos(half)


class ReferenceEncoder:
    """Writes References into one reusable ``/reference`` message (the planner's hot path).

    Filling a message in place costs a fraction of building ~50 nested message
    objects per tick. ``rclpy`` serializes in ``publish()``, so the message can
    be reused at once; the returned object is overwritten by the next
    :meth:`encode` (use :func:`reference_to_msg` for a message of your own).
    """

    def __init__(self) -> None:
        self._n_steps = -1
        self._msg = MultiDOFJointTrajectory()
        self._tf: list[Transform] = []
        self._vel: list[Twist] = []
        self._acc: list[Twist] = []

    def _allocate(self, n_steps: int) -> None:
        names = [*REQUIRED_ENTRIES, *(f"{FOOTSTEP_PREFIX}{k}" for k in range(n_steps))]
        self._tf = [Transform() for _ in names]  # rotations default to the identity
        self._vel = [Twist() for _ in names]
        self._acc = [Twist() for _ in names]
        point_msg = MultiDOFJointTrajectoryPoint(
            transforms=self._tf, velocities=self._vel, accelerations=self._acc,
            time_from_start=Duration(sec=0, nanosec=0),
        )
        self._msg = MultiDOFJointTrajectory(
            header=Header(frame_id=WORLD_FRAME), joint_names=names, points=[point_msg]
        )
        self._n_steps = n_steps

    def encode(self, reference: Reference) -> MultiDOFJointTrajectory:
        """The ``/reference`` message of ``reference`` (layout: module doc)."""
        r = reference
        if len(r.footsteps) != self._n_steps:
            self._allocate(len(r.footsteps))
        tf, vel, acc = self._tf, self._vel, self._acc
        i_com, i_zmp, i_left, i_right, i_contact = range(len(REQUIRED_ENTRIES))
        _set3(tf[i_com].translation, r.com_position)
        _set3(vel[i_com].linear, r.com_velocity)
        _set3(acc[i_com].linear, r.com_acceleration)
        _set3(tf[i_zmp].translation, r.zmp)
        _set3(vel[i_zmp].linear, r.zmp_velocity)
        for i, foot in ((i_left, r.left_foot), (i_right, r.right_foot)):
            _set3(tf[i].translation, foot.position)
            _set_yaw(tf[i].rotation, foot.yaw)
            _set3(vel[i].linear, foot.velocity)
            vel[i].angular.z = float(foot.yaw_rate)
            _set3(acc[i].linear, foot.acceleration)
        progress = (
            min(max(r.phase_elapsed / r.phase_duration, 0.0), 1.0)
            if r.phase_duration > 0.0
            else 0.0
        )
        _set3(
            tf[i_contact].translation,
            (float(r.left_foot.in_contact), float(r.right_foot.in_contact), progress),
        )
        _set3(vel[i_contact].linear, (r.phase_elapsed, r.phase_duration, SUPPORT_CODE[r.support]))
        acc[i_contact].linear.x = float(r.t)
        for k, step in enumerate(r.footsteps):
            i = len(REQUIRED_ENTRIES) + k
            _set3(tf[i].translation, step.position)
            _set_yaw(tf[i].rotation, step.yaw)
            _set3(vel[i].linear, (step.t_land, step.side.lateral_sign, float(step.index)))
        self._msg.header.stamp = time_from_seconds(r.t) if math.isfinite(r.t) else Time()
        return self._msg


def reference_to_msg(reference: Reference) -> MultiDOFJointTrajectory:
    """Encode a Reference as a new ``/reference`` MultiDOFJointTrajectory (layout: module doc)."""
    return ReferenceEncoder().encode(reference)


def is_finite_reference(reference: Reference) -> bool:
    """:meth:`Reference.is_finite` extended to the planned footsteps (positions, yaws, times)."""
    if not reference.is_finite():
        return False
    return all(
        math.isfinite(step.t_land)
        and math.isfinite(step.yaw)
        and all(map(math.isfinite, step.position))
        for step in reference.footsteps
    )


def swing_foot_side(reference: Reference) -> Side | None:
    """The foot in swing, or in double support the next one to swing; None if no step is planned."""
    stance = reference.support.stance
    if stance is not None:
        return stance.other
    if reference.footsteps:
        return reference.footsteps[0].side
    return None


# --------------------------------------------------------------------------- /trunk_error


def trunk_error_to_odometry(error: TrunkError) -> Odometry:
    """``/trunk_error`` message of a TrunkError (layout: module doc)."""
    msg = Odometry()
    msg.header = header(error.stamp) if math.isfinite(error.stamp) else Header(frame_id=WORLD_FRAME)
    msg.child_frame_id = TRUNK_FRAME
    msg.pose.pose.position = point(error.position)
    msg.pose.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    msg.twist.twist.linear = vector3(error.velocity)
    return msg


# --------------------------------------------------------------------------- footsteps


def path_from_footsteps(footsteps: Iterable[Footstep], t: float) -> Path:
    """nav_msgs/Path of landing poses; each pose is stamped with its landing time."""
    poses = [
        PoseStamped(header=header(step.t_land), pose=pose(step.position, step.yaw))
        for step in footsteps
    ]
    return Path(header=header(t), poses=poses)


# --------------------------------------------------------------------------- markers


def _set_color(color: ColorRGBA, rgba: Sequence[float]) -> None:
    color.r, color.g, color.b, color.a = (float(c) for c in rgba)


def _box(
    ns: str,
    marker_id: int,
    hdr: Header,
    position: Sequence[float] | np.ndarray,
    yaw: float,
    foot_length: float,
    foot_width: float,
    rgba: tuple[float, float, float, float],
) -> Marker:
    m = Marker(header=hdr, ns=ns, id=marker_id, type=Marker.CUBE, action=Marker.ADD)
    centre = np.asarray(position, dtype=float) + np.array([0.0, 0.0, FOOTSTEP_MARKER_THICKNESS / 2])
    m.pose = pose(centre, yaw)
    _set3(m.scale, (foot_length, foot_width, FOOTSTEP_MARKER_THICKNESS))
    _set_color(m.color, rgba)
    return m


def _sphere(
    ns: str, hdr: Header, position: Sequence[float] | np.ndarray, rgba: tuple[float, ...]
) -> Marker:
    m = Marker(header=hdr, ns=ns, id=0, type=Marker.SPHERE, action=Marker.ADD)
    m.pose = pose(position, 0.0)
    d = POINT_MARKER_DIAMETER
    _set3(m.scale, (d, d, d))
    _set_color(m.color, rgba)
    return m


def markers_from_reference(
    reference: Reference, foot_length: float, foot_width: float
) -> MarkerArray:
    """MarkerArray of the planned landings, current feet, ZMP and COG (namespaces: module doc).

    Args:
        reference: What to draw; stamped with ``reference.t``.
        foot_length: Sole length along x [m].
        foot_width: Sole width along y [m].
    """
    hdr = header(reference.t)
    markers = [Marker(header=hdr, action=Marker.DELETEALL)]
    side_rgba = {Side.LEFT: _LEFT_RGBA, Side.RIGHT: _RIGHT_RGBA}
    for k, step in enumerate(reference.footsteps):
        markers.append(
            _box("footsteps", k, hdr, step.position, step.yaw, foot_length, foot_width,
                 side_rgba[step.side])
        )
    for k, side in enumerate(Side):
        foot = reference.foot(side)
        r, g, b, _ = side_rgba[side]
        markers.append(
            _box("feet", k, hdr, foot.position, foot.yaw, foot_length, foot_width,
                 (r, g, b, _FEET_ALPHA))
        )
    markers.append(_sphere("zmp", hdr, reference.zmp, _ZMP_RGBA))
    markers.append(_sphere("com", hdr, reference.com_position, _COM_RGBA))
    ground = np.array([reference.com_position[0], reference.com_position[1], reference.zmp[2]])
    markers.append(_sphere("com_ground", hdr, ground, _COM_RGBA))
    return MarkerArray(markers=markers)


# --------------------------------------------------------------------------- diagnostics

LEVELS: dict[str, bytes] = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
    "stale": DiagnosticStatus.STALE,
}


def _format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f"{float(value):.6g}"
    return str(value)


def diagnostic_array(
    t: float,
    name: str,
    values: Mapping[str, Any],
    *,
    level: str = "ok",
    message: str = "",
    hardware_id: str = "",
) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray with one status built from ``values``.

    Args:
        t: Stamp [s].
        name: Status name, e.g. ``"planner_node: planner"``.
        values: Key -> value; floats are written with 6 significant digits.
        level: ``"ok"``, ``"warn"``, ``"error"`` or ``"stale"``.
        message: One-line summary.
        hardware_id: Optional hardware id.
    """
    if level not in LEVELS:
        raise InvalidInputError("level", level, f"expected one of {list(LEVELS)}")
    status = DiagnosticStatus(
        level=LEVELS[level],
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=_format_value(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=Header(stamp=time_from_seconds(t)), status=[status])



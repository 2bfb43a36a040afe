"""The topic layouts shared by both ends of every topic, and their readers.

The readers take any object with the message's fields (an rclpy message, or one
decoded from an MCAP file by ``mcap-ros2-support``), so recording and evaluation
read recordings without rclpy; :mod:`reactive_stepping.ros.messages` builds the
messages and documents each layout.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.reference import FootReference, Footstep, Reference, TrunkError
from reactive_stepping.timing import NS_PER_S, seconds_from_ns
from reactive_stepping.types import Side, Support

WORLD_FRAME = "world"
TRUNK_FRAME = "trunk"

COM = "com"
ZMP = "zmp"
LEFT_FOOT = "left_foot"
RIGHT_FOOT = "right_foot"
CONTACT = "contact"
FOOTSTEP_PREFIX = "footstep_"
REQUIRED_ENTRIES = (COM, ZMP, LEFT_FOOT, RIGHT_FOOT, CONTACT)

# Support codes carried in contact.velocities.linear.z.
SUPPORT_CODE: dict[Support, float] = {Support.DOUBLE: 0.0, Support.LEFT: 1.0, Support.RIGHT: -1.0}
_SUPPORT_FROM_CODE = {code: support for support, code in SUPPORT_CODE.items()}
_SIDE_FROM_SIGN = {Side.LEFT.lateral_sign: Side.LEFT, Side.RIGHT.lateral_sign: Side.RIGHT}


def seconds_from_time(stamp: Any) -> float:
    """Seconds of a builtin_interfaces/Time (or Duration)."""
    return seconds_from_ns(int(stamp.sec) * NS_PER_S + int(stamp.nanosec))


def array3(v: Any) -> np.ndarray:
    """(3,) float array of a Vector3 or Point."""
    return np.array([v.x, v.y, v.z], dtype=float)


def yaw_from_quaternion(q: Any) -> float:
    """Yaw [rad] of a quaternion (the z angle of its ZYX decomposition)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _exact_int(value: float, what: str) -> int:
    if not math.isfinite(value) or not float(value).is_integer():
        raise InvalidInputError(what, value, "expected an integer value")
    return int(value)


def reference_from_msg(msg: Any) -> Reference:
    """Decode a ``/reference`` message.

    Non-finite numbers are decoded as they are (check
    :meth:`Reference.is_finite`); a message that does not follow the layout
    raises :class:`InvalidInputError` naming the problem.
    """
    if msg.header.frame_id != WORLD_FRAME:
        raise InvalidInputError(
            "reference.header.frame_id", msg.header.frame_id, f"expected {WORLD_FRAME!r}"
        )
    if len(msg.points) != 1:
        raise InvalidInputError("reference.points", len(msg.points), "expected exactly one point")
    pt = msg.points[0]
    n = len(msg.joint_names)
    if not (len(pt.transforms) == len(pt.velocities) == len(pt.accelerations) == n):
        raise InvalidInputError(
            "reference.points[0]",
            (n, len(pt.transforms), len(pt.velocities), len(pt.accelerations)),
            "joint_names, transforms, velocities and accelerations must have the same length",
        )
    index = {name: i for i, name in enumerate(msg.joint_names)}
    missing = [name for name in REQUIRED_ENTRIES if name not in index]
    if missing:
        raise InvalidInputError(
            "reference.joint_names", list(msg.joint_names), f"missing {missing}"
        )

    def tf(name: str) -> Any:
        return pt.transforms[index[name]]

    def vel(name: str) -> Any:
        return pt.velocities[index[name]]

    def acc(name: str) -> Any:
        return pt.accelerations[index[name]]

    contact_tf = array3(tf(CONTACT).translation)
    contact_vel = array3(vel(CONTACT).linear)
    code = float(contact_vel[2])
    if code not in _SUPPORT_FROM_CODE:
        raise InvalidInputError("reference.contact.support_code", code, "expected -1, 0 or +1")

    def foot(name: str, in_contact: float) -> FootReference:
        return FootReference(
            position=array3(tf(name).translation),
            yaw=yaw_from_quaternion(tf(name).rotation),
            velocity=array3(vel(name).linear),
            yaw_rate=float(vel(name).angular.z),
            acceleration=array3(acc(name).linear),
            in_contact=bool(in_contact >= 0.5),
        )

    footsteps: list[Footstep] = []
    k = 0
    while f"{FOOTSTEP_PREFIX}{k}" in index:
        name = f"{FOOTSTEP_PREFIX}{k}"
        t_land, sign, step_index = array3(vel(name).linear)
        side = _SIDE_FROM_SIGN.get(float(sign))
        if side is None:
            raise InvalidInputError(f"reference.{name}.side", float(sign), "expected +1 or -1")
        position = array3(tf(name).translation)
        footsteps.append(
            Footstep(
                index=_exact_int(float(step_index), f"reference.{name}.index"),
                side=side,
                t_land=float(t_land),
                position=(float(position[0]), float(position[1]), float(position[2])),
                yaw=yaw_from_quaternion(tf(name).rotation),
            )
        )
        k += 1
    return Reference(
        t=float(acc(CONTACT).linear.x),
        com_position=array3(tf(COM).translation),
        com_velocity=array3(vel(COM).linear),
        com_acceleration=array3(acc(COM).linear),
        zmp=array3(tf(ZMP).translation),
        zmp_velocity=array3(vel(ZMP).linear),
        left_foot=foot(LEFT_FOOT, float(contact_tf[0])),
        right_foot=foot(RIGHT_FOOT, float(contact_tf[1])),
        support=_SUPPORT_FROM_CODE[code],
        phase_elapsed=float(contact_vel[0]),
        phase_duration=float(contact_vel[1]),
        footsteps=footsteps,
    )


def trunk_error_from_odometry(msg: Any) -> TrunkError:
    """TrunkError of a ``/trunk_error`` message; check :meth:`TrunkError.is_finite` after.

    Raises:
        InvalidInputError: the message is not in the world frame.
    """
    if msg.header.frame_id != WORLD_FRAME:
        raise InvalidInputError(
            "trunk_error.header.frame_id", msg.header.frame_id, f"expected {WORLD_FRAME!r}"
        )
    return TrunkError(
        position=array3(msg.pose.pose.position),
        velocity=array3(msg.twist.twist.linear),
        stamp=seconds_from_time(msg.header.stamp),
    )


def footsteps_from_path(path: Any, first_side: Side, first_index: int = 1) -> list[Footstep]:
    """Footsteps of a Path written by :func:`path_from_footsteps`.

    Args:
        path: The message.
        first_side: Side of the first landing; the following ones alternate.
        first_index: Step index of the first landing.
    """
    out: list[Footstep] = []
    side = first_side
    for k, stamped in enumerate(path.poses):
        p = stamped.pose.position
        out.append(
            Footstep(
                index=first_index + k,
                side=side,
                t_land=seconds_from_time(stamped.header.stamp),
                position=(float(p.x), float(p.y), float(p.z)),
                yaw=yaw_from_quaternion(stamped.pose.orientation),
            )
        )
        side = side.other
    return out


def diagnostic_values(msg: Any, name: str) -> dict[str, str] | None:
    """Key -> value of the status called ``name`` in ``msg``, or None if absent."""
    for status in msg.status:
        if status.name == name:
            return {kv.key: kv.value for kv in status.values}
    return None


def latest_diagnostic_values(msgs: Sequence[Any], name: str) -> dict[str, str] | None:
    """Key -> value of the status called ``name`` in the newest of ``msgs`` that has it."""
    for msg in reversed(msgs):
        values = diagnostic_values(msg, name)
        if values is not None:
            return values
    return None

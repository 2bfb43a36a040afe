"""Data exchanged between planner, stabilizer and runners (pure, no rclpy).

Frames: ``world`` is z-up, x forward, y left; yaw is about world z.

Trunk-error sign convention (the one place it is defined, used by both nodes
and the in-process runner): ``TrunkError`` holds **desired minus measured**
trunk/COG position and velocity in the world frame,

    e = x_des - x_meas,   e_dot = xdot_des - xdot_meas.

A push forward makes ``e.x`` negative. The planner's initial COG state
(eqs. 37–38) is then ``x(T1) = x_cmd + x_cmp`` with the compensation
``x_cmp = -deadzone(e)``: the plan restarts from where the robot really is,
less the dead-zone (see :func:`compensation_from_trunk_error`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reactive_stepping.types import Side, Support


def _vec3(values: np.ndarray | list[float] | tuple[float, ...] | None = None) -> np.ndarray:
    return np.zeros(3) if values is None else np.asarray(values, dtype=float).reshape(3)


@dataclass
class TrunkError:
    """Desired minus measured trunk/COG state in the world frame.

    Attributes:
        position: e = x_des - x_meas [m], shape (3,).
        velocity: e_dot = xdot_des - xdot_meas [m/s], shape (3,).
        stamp: Time of the measurement [s] (node clock / sim time).
    """

    position: np.ndarray = field(default_factory=_vec3)
    velocity: np.ndarray = field(default_factory=_vec3)
    stamp: float = 0.0

    def is_finite(self) -> bool:
        """True when every component is finite."""
        return bool(np.all(np.isfinite(self.position)) and np.all(np.isfinite(self.velocity)))


def compensation_from_trunk_error(
    error: np.ndarray, threshold: float
) -> np.ndarray:
    """Dead-zone compensation x_cmp of eq. (38) for one quantity (position or velocity).

    Args:
        error: Trunk error e = desired - measured, any shape [m] or [m/s].
        threshold: Dead-zone half-width, same unit, >= 0.

    Returns:
        x_cmp = -(e - thr) if e > thr, -(e + thr) if e < -thr, 0 otherwise
        (componentwise), so that ``x(T1) = x_cmd + x_cmp`` (eq. 37).
    """
    x_tilde = -np.asarray(error, dtype=float)  # measured - desired
    return np.sign(x_tilde) * np.maximum(np.abs(x_tilde) - threshold, 0.0)  # eq. (38)


@dataclass
class FootReference:
    """Reference of one foot (sole frame origin) in the world frame.

    Attributes:
        position: [m], (3,).
        yaw: [rad].
        velocity: [m/s], (3,).
        yaw_rate: [rad/s].
        acceleration: [m/s^2], (3,).
        in_contact: True while the foot is a support foot.
    """

    position: np.ndarray = field(default_factory=_vec3)
    yaw: float = 0.0
    velocity: np.ndarray = field(default_factory=_vec3)
    yaw_rate: float = 0.0
    acceleration: np.ndarray = field(default_factory=_vec3)
    in_contact: bool = True


@dataclass(frozen=True)
class Footstep:
    """A planned or executed foothold.

    Attributes:
        index: Step number, 0 for the initial stance feet.
        side: Which foot.
        t_land: Landing time [s] (start of the following double support).
        position: Sole origin in the world frame [m], (3,).
        yaw: Sole yaw [rad].
    """

    index: int
    side: Side
    t_land: float
    position: tuple[float, float, float]
    yaw: float = 0.0


@dataclass
class Reference:
    """One synchronized reference bundle for the stabilizer (the ``/reference`` topic).

    Attributes:
        t: Time of the reference [s].
        com_position: COG [m], (3,), world.
        com_velocity: [m/s], (3,).
        com_acceleration: [m/s^2], (3,).
        zmp: Reference ZMP [m], (3,), on the ground.
        zmp_velocity: [m/s], (3,).
        left_foot: Left sole reference.
        right_foot: Right sole reference.
        support: Contact phase.
        phase_elapsed: Time since the current phase began [s].
        phase_duration: Duration of the current phase [s].
        footsteps: Planned landing poses ahead (the next N steps).
    """

    t: float = 0.0
    com_position: np.ndarray = field(default_factory=_vec3)
    com_velocity: np.ndarray = field(default_factory=_vec3)
    com_acceleration: np.ndarray = field(default_factory=_vec3)
    zmp: np.ndarray = field(default_factory=_vec3)
    zmp_velocity: np.ndarray = field(default_factory=_vec3)
    left_foot: FootReference = field(default_factory=FootReference)
    right_foot: FootReference = field(default_factory=FootReference)
    support: Support = Support.DOUBLE
    phase_elapsed: float = 0.0
    phase_duration: float = 0.0
    footsteps: list[Footstep] = field(default_factory=list)

    def foot(self, side: Side) -> FootReference:
        """The reference of ``side``."""
        return self.left_foot if side is Side.LEFT else self.right_foot

    def is_finite(self) -> bool:
        """True when no array or scalar of the bundle is NaN or infinite."""
        arrays = [
            self.com_position,
            self.com_velocity,
            self.com_acceleration,
            self.zmp,
            self.zmp_velocity,
        ]
        for f in (self.left_foot, self.right_foot):
            arrays += [f.position, f.velocity, f.acceleration, np.array([f.yaw, f.yaw_rate])]
        scalars = np.array([self.t, self.phase_elapsed, self.phase_duration])
        return bool(all(np.all(np.isfinite(a)) for a in arrays) and np.all(np.isfinite(scalars)))

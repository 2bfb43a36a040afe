"""What the simulated robot reports each control period (no MuJoCo import here).

Frames and signs (all SI units):

* joint vectors ``q, dq, tau`` follow :attr:`sim_bridge.robot.sim.TalosSim.joint_names`;
  ``tau`` is the torque the servo applies to the joint [N*m];
* :class:`ImuReading`: the IMU site sits at the ``base_link`` origin with the
  ``base_link`` axes. ``quat`` (w, x, y, z) rotates IMU-frame vectors into the
  world (z up); ``gyro`` is the angular velocity in the IMU frame [rad/s];
  ``acc`` is the specific force in the IMU frame [m/s^2] (gravity included: a
  robot at rest reads about +9.81 along the world's up direction);
* :class:`Wrench` of each foot: measured at the sole frame
  (``left_sole_link`` / ``right_sole_link``: centre of the sole's bottom face,
  x forward, z up out of the sole), expressed in that frame: the wrench the
  ground exerts on the robot through the sole. Standing, ``force[2] > 0``; the
  centre of pressure in the sole frame is ``(-torque[1], torque[0]) / force[2]``;
* :class:`GroundTruth` (evaluation only, never fed to controllers): world frame,
  ``base_lin_vel`` of the base_link origin and ``base_ang_vel`` in the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# Event kinds published on /sim/events.
EVENT_RESET = "reset"
EVENT_RELEASE = "release"  # pendulum let go (scheduled or fire_push())
EVENT_IMPACT = "impact"  # first bob/robot contact of a swing
EVENT_FALL = "fall"


@dataclass(frozen=True)
class ImuReading:
    """Trunk IMU (see module docstring for frames)."""

    quat: np.ndarray  # (4,) w, x, y, z: IMU -> world
    gyro: np.ndarray  # (3,) [rad/s] in the IMU frame
    acc: np.ndarray  # (3,) [m/s^2] specific force in the IMU frame


@dataclass(frozen=True)
class Wrench:
    """Ground reaction on one foot, at and in its sole frame."""

    force: np.ndarray  # (3,) [N]
    torque: np.ndarray  # (3,) [N*m]


@dataclass(frozen=True)
class GroundTruth:
    """Simulator truth for evaluation (world frame)."""

    base_pos: np.ndarray  # (3,) [m]
    base_quat: np.ndarray  # (4,) w, x, y, z
    base_lin_vel: np.ndarray  # (3,) [m/s]
    base_ang_vel: np.ndarray  # (3,) [rad/s]
    com: np.ndarray  # (3,) [m] robot centre of mass
    com_vel: np.ndarray  # (3,) [m/s]
    left_sole_force: np.ndarray  # (3,) [N] total floor contact force on the left sole
    right_sole_force: np.ndarray  # (3,) [N]
    left_contact: bool
    right_contact: bool
    bob_pos: np.ndarray  # (3,) [m] pendulum bob centre


@dataclass(frozen=True)
class SimEvent:
    """Something that happened during a step: kind in EVENT_* and numeric details."""

    t: float  # [s]
    kind: str
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Observation:
    """Everything the simulated hardware reports at the end of a control period."""

    t: float  # [s] simulated time
    q: np.ndarray  # (n,) [rad]
    dq: np.ndarray  # (n,) [rad/s]
    tau: np.ndarray  # (n,) [N*m]
    imu: ImuReading
    left_wrench: Wrench
    right_wrench: Wrench
    ground_truth: GroundTruth
    fallen: bool
    fall_time: float | None  # [s]
    events: tuple[SimEvent, ...] = ()  # since the previous observation


@dataclass(frozen=True)
class SimInfo:
    """Static facts of the simulated robot, given to controllers at reset."""

    joint_names: tuple[str, ...]
    lower: np.ndarray  # (n,) [rad] joint limits
    upper: np.ndarray  # (n,) [rad]
    q_nominal: np.ndarray  # (n,) [rad] half-sitting, the initial posture
    control_period: float  # [s]
    timestep: float  # [s]
    robot_mass: float  # [kg]
    nominal_base_height: float  # [m]
    urdf: str  # the URDF the model was built from
    imu_frame: str = "base_link"
    sole_frames: tuple[str, str] = ("left_sole_link", "right_sole_link")


def tilt_from_quat(quat_wxyz: np.ndarray) -> float:
    """Angle [rad] between the body z axis and the world z axis."""
    _, x, y, _ = (float(v) for v in quat_wxyz)
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(max(-1.0, min(1.0, cos_tilt)))

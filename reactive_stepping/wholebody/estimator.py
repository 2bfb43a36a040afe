"""State estimation from what a real robot measures: joint encoders, trunk IMU, ankle F/T.

Never simulator ground truth. Per control tick:

1. **Base orientation from the IMU.** The IMU gives the world attitude of its
   frame (``imu_frame``: ``base_link`` in the MuJoCo bridge, ``imu_link`` on
   the real Talos, fixed to ``torso_2_link``); the joint angles give the
   IMU's attitude in the base frame, so R_world_base = R_world_imu R_base_imu^T.
2. **Base position by leg kinematics from the stance foot(s).** Every foot in
   contact (vertical force above a threshold, with hysteresis) holds a world
   anchor for its sole origin, latched at touchdown from the current estimate
   (or given at reset: the feet's known initial poses). The base position is
   the force-weighted mean over the contact feet of
   p_base = p_anchor - R_world_base p_sole_in_base(q) (leg odometry).
3. **COM and its velocity.** COM from pinocchio at the estimated configuration;
   its velocity is the finite difference, low-pass filtered (first order,
   cutoff from config).
   **Flight** (no foot in contact: a hop, a bounce at touchdown): leg odometry has
   no foot on the ground to start from (the anchored foot moves with the leg), and
   its finite difference measured up to 1.8 m/s of COM velocity that the robot did
   not have. The COM then follows the ballistic flight instead: horizontal velocity
   held, vertical under gravity; the base follows the COM and the anchors follow the
   soles, so the odometry resumes continuously from the first foot that touches down.
4. **Measured ZMP from the ankle wrenches.** Each wrench is rotated to the
   world with the estimated sensor attitude and moved to the world origin; the
   ZMP is the point of the ground plane where the horizontal moment of the
   total wrench vanishes (Kajita et al., *Introduction to Humanoid Robotics*,
   2014, sec. 3.3):  p_x = (z0 F_x - M_y) / F_z,  p_y = (z0 F_y + M_x) / F_z.

Sensor conventions (the controller adapters convert their source to these):

* :class:`ImuSample`: ``orientation`` is the quaternion (x, y, z, w) of the IMU
  frame in the world (ROS sensor_msgs/Imu order); angular velocity and linear
  acceleration in the IMU frame.
* :class:`WrenchSample`: force [N] and torque [N m] **exerted by the ground
  on the robot** through that foot (f_z > 0 when standing), expressed in and
  taken about the origin of the sensor frame ``wrench_frame``: ``sole``
  (``left_sole_link``/``right_sole_link``, as ``sim_bridge.robot.observation.Wrench``)
  or ``ankle`` (``leg_*_6_link``, the real Talos F/T sensor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.params import param
from reactive_stepping.types import Side
from reactive_stepping.wholebody.robot_model import BASE_NQ, RobotModel

GRAVITY = 9.81  # [m/s^2]


@dataclass(frozen=True)
class ImuSample:
    """Trunk IMU reading (see module docstring for frames)."""

    orientation: np.ndarray  # (4,) quaternion x, y, z, w of imu_link in world
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [rad/s], IMU frame
    linear_acceleration: np.ndarray = field(
        default_factory=lambda: np.zeros(3)
    )  # [m/s^2], IMU frame


@dataclass(frozen=True)
class WrenchSample:
    """Ground-on-robot wrench of one foot, in the sensor frame, about its origin."""

    force: np.ndarray  # (3,) [N]
    torque: np.ndarray  # (3,) [N m]

    def is_finite(self) -> bool:
        """True when all six components are finite."""
        return bool(np.isfinite(self.force).all() and np.isfinite(self.torque).all())


@dataclass(frozen=True)
class EstimatorConfig:
    """Thresholds and filters of the state estimator."""

    contact_force_on: float = param(
        80.0, unit="N", description="vertical force above which a foot becomes a contact", low=0.0
    )
    contact_force_off: float = param(
        40.0, unit="N", description="vertical force below which a contact is released", low=0.0
    )
    com_velocity_cutoff: float = param(
        20.0,
        unit="Hz",
        description="cutoff of the COM velocity low-pass filter",
        low=0.1,
        high=500.0,
    )
    imu_frame: str = param(
        "base_link",
        description="frame whose attitude the IMU reports",
        choices=("base_link", "imu_link", "torso_2_link"),
        dynamic=False,
    )
    wrench_frame: str = param(
        "sole",
        description="frame of the foot F/T wrenches (sole or ankle link)",
        choices=("sole", "ankle"),
        dynamic=False,
    )
    zmp_min_force: float = param(
        20.0, unit="N", description="total vertical force below which the ZMP is undefined", low=0.0
    )

    def check(self) -> None:
        """Hysteresis must be ordered."""
        from reactive_stepping.errors import ConfigError

        if self.contact_force_off > self.contact_force_on:
            raise ConfigError(
                "contact_force_off",
                self.contact_force_off,
                f"must be <= contact_force_on = {self.contact_force_on} [N]",
                self.contact_force_on,
            )


SIDES = (Side.LEFT, Side.RIGHT)  # row order of the per-foot arrays


def foot_index(side: Side) -> int:
    """Row of ``side`` in the per-foot arrays of :class:`EstimatedState` (0 left, 1 right)."""
    return 0 if side is Side.LEFT else 1


@dataclass
class EstimatedState:
    """Output of :meth:`StateEstimator.update` (all world frame).

    Per-foot arrays have one row per foot in :data:`SIDES` order (use :func:`foot_index`).

    Attributes:
        q: Estimated full configuration (nq,).
        base_position: [m], (3,).
        base_rotation: (3, 3).
        torso_rotation: World attitude of ``torso_2_link`` (3, 3).
        com: COM [m], (3,).
        com_velocity: Filtered COM velocity [m/s], (3,).
        zmp: Measured ZMP on the ground [m], (3,); the COM's ground projection if undefined.
        zmp_valid: False when the total vertical force is below ``zmp_min_force``.
        normal_force: Vertical ground force on each foot [N], (2,).
        contact: Foot counted as a contact, (2,) bool.
        sole_position: Estimated sole origins [m], (2, 3).
        sole_rotation: Estimated sole attitudes, (2, 3, 3).
        foot_force: Ground force on each foot, world axes [N], (2, 3).
        foot_torque: Ground torque on each foot about ``foot_wrench_point``, world axes
            [N m], (2, 3).
        foot_wrench_point: F/T sensor frame origins, world [m], (2, 3).
    """

    q: np.ndarray
    base_position: np.ndarray
    base_rotation: np.ndarray
    torso_rotation: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    zmp: np.ndarray
    zmp_valid: bool
    normal_force: np.ndarray
    contact: np.ndarray
    sole_position: np.ndarray
    sole_rotation: np.ndarray
    foot_force: np.ndarray
    foot_torque: np.ndarray
    foot_wrench_point: np.ndarray


def zmp_from_wrenches(
    points: np.ndarray, forces: np.ndarray, torques: np.ndarray, ground_z: float
) -> tuple[np.ndarray, float]:
    """ZMP of k world-frame wrenches (force f_i, torque tau_i about point p_i, arrays (k, 3)).

    Returns:
        (zmp (3,) on the plane z = ground_z [m], total vertical force [N]); the
        ZMP is NaN when the vertical force is zero (the caller checks the force).
    """
    return zmp_from_wrench_lists(
        np.atleast_2d(points).tolist(),
        np.atleast_2d(forces).tolist(),
        np.atleast_2d(torques).tolist(),
        ground_z,
    )


def zmp_from_wrench_lists(
    points: list[list[float]],
    forces: list[list[float]],
    torques: list[list[float]],
    ground_z: float,
) -> tuple[np.ndarray, float]:
    """:func:`zmp_from_wrenches` on nested lists of floats (k rows of 3).

    Plain floats: k is 2 (the feet), where numpy's per-call cost dominates.
    """
    fx = fy = fz = mx = my = 0.0
    for (px, py, pz), (f0, f1, f2), (t0, t1, _) in zip(points, forces, torques, strict=True):
        fx += f0
        fy += f1
        fz += f2
        # Moment about the world origin: tau_i + p_i x f_i (x and y components).
        mx += t0 + (py * f2 - pz * f1)
        my += t1 + (pz * f0 - px * f2)
    if fz == 0.0:
        return np.array([math.nan, math.nan, ground_z]), 0.0
    return np.array([(ground_z * fx - my) / fz, (ground_z * fy + mx) / fz, ground_z]), fz


class StateEstimator:
    """Base, COM and ZMP from joint encoders, IMU and ankle F/T (no ground truth)."""

    def __init__(self, robot: RobotModel, config: EstimatorConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else EstimatorConfig()
        self._data = robot.model.createData()
        self._imu_frame_id = robot.frame_id(self.config.imu_frame)
        table = robot.sole_frame_id if self.config.wrench_frame == "sole" else robot.ankle_frame_id
        self._sole_ids = [robot.sole_frame_id[s] for s in SIDES]
        self._sensor_ids = [table[s] for s in SIDES]
        self._frames = sorted(
            {self._imu_frame_id, robot.torso_frame_id, *self._sole_ids, *self._sensor_ids}
        )
        self._q = np.zeros(robot.nq)
        self._anchor: list[np.ndarray | None] = [None, None]  # world sole origin per foot
        self._contact = [False, False]
        self._com_prev: np.ndarray | None = None
        self._com_velocity = np.zeros(3)
        self._t_prev: float | None = None
        self._last: EstimatedState | None = None

    def _time_since_previous(self, t: float) -> float | None:
        """[s] from the previous estimate to ``t``; None without one (or not after it)."""
        if self._com_prev is None or self._t_prev is None or t <= self._t_prev:
            return None
        return t - self._t_prev

    @property
    def last(self) -> EstimatedState | None:
        """The latest estimate."""
        return self._last

    def reset(
        self, foot_to_world: dict[Side, pin.SE3], in_contact: dict[Side, bool] | None = None
    ) -> None:
        """Start from known sole poses (world), e.g. the initial stance of the reference."""
        self._anchor = [np.array(foot_to_world[s].translation, dtype=float) for s in SIDES]
        self._contact = [True, True] if in_contact is None else [in_contact[s] for s in SIDES]
        self._com_prev = None
        self._com_velocity = np.zeros(3)
        self._t_prev = None
        self._last = None

    def update(
        self,
        t: float,
        joint_q: np.ndarray,
        imu: ImuSample,
        left_wrench: WrenchSample,
        right_wrench: WrenchSample,
    ) -> EstimatedState:
        """One estimation step at time t [s] from the joint vector [rad], IMU and foot wrenches.

        Raises:
            InvalidInputError: non-finite joints, IMU or wrench, or no reset() yet
                (nothing is changed then).
        """
        robot, model, data, cfg = self.robot, self.robot.model, self._data, self.config
        joint_q = np.asarray(joint_q, dtype=float)
        if joint_q.shape != (robot.n_joints,) or not np.isfinite(joint_q).all():
            raise InvalidInputError(
                "joint_q", joint_q.shape, f"expected {robot.n_joints} finite angles"
            )
        quat = np.asarray(imu.orientation, dtype=float)
        norm = math.sqrt(float(quat.ravel() @ quat.ravel())) if np.isfinite(quat).all() else 0.0
        if norm < 0.5:
            raise InvalidInputError("imu.orientation", quat, "not a unit quaternion")
        wrenches = (left_wrench, right_wrench)
        local = np.array(
            [[w.force, w.torque] for w in wrenches], dtype=float
        )  # (2, 2, 3): foot, (force, torque), axis
        if not np.isfinite(local).all():
            for i, w in enumerate(wrenches):
                if not w.is_finite():
                    raise InvalidInputError(
                        f"{SIDES[i].value} wrench", (w.force, w.torque), "not finite"
                    )
        if self._anchor[0] is None and self._anchor[1] is None:
            raise InvalidInputError("estimator", None, "reset() with the initial foot poses first")

        # 1. Kinematics with the base at the origin, identity attitude: one forward
        #    kinematics pass, the placements of the frames used here only.
        q = self._q
        q[:6] = 0.0
        q[6] = 1.0  # identity quaternion (x, y, z, w)
        q[BASE_NQ:] = joint_q
        pin.forwardKinematics(model, data, q)
        pose = {fid: pin.updateFramePlacement(model, data, fid) for fid in self._frames}
        com_in_base = pin.centerOfMass(model, data, pin.KinematicLevel.POSITION, False).copy()
        rot_world_imu = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).normalized().matrix()
        rot_world_base = rot_world_imu @ pose[self._imu_frame_id].rotation.T
        torso_rotation = rot_world_base @ pose[robot.torso_frame_id].rotation
        left, right = pose[self._sole_ids[0]], pose[self._sole_ids[1]]
        sole_in_base = np.array([left.translation, right.translation])  # (2, 3)
        sole_rotation = rot_world_base @ np.array([left.rotation, right.rotation])  # (2, 3, 3)
        sole_offset = sole_in_base @ rot_world_base.T  # base-to-sole vectors, world axes

        # Wrenches -> world axes with the estimated sensor attitudes (force and torque
        # of both feet in one batched product: columns (f, tau) per foot).
        if self._sensor_ids == self._sole_ids:  # sensor frame = sole frame
            sensor_rotation, points = sole_rotation, sole_offset.copy()  # base-relative for now
        else:
            sl, sr = pose[self._sensor_ids[0]], pose[self._sensor_ids[1]]
            sensor_rotation = rot_world_base @ np.array([sl.rotation, sr.rotation])
            points = np.array([sl.translation, sr.translation]) @ rot_world_base.T
        world = local @ sensor_rotation.transpose(0, 2, 1)  # rows R f, R tau
        forces = world[:, 0]
        torques = world[:, 1]
        normal = forces[:, 2].copy()
        fz_feet = normal.tolist()  # [N] as floats for the scalar logic below

        # 2. Contacts with hysteresis; base position from the anchored feet (leg odometry).
        for i in range(2):
            if self._contact[i] and fz_feet[i] < cfg.contact_force_off:
                self._contact[i] = False
            elif not self._contact[i] and fz_feet[i] > cfg.contact_force_on:
                self._contact[i] = True
        stance = [i for i in range(2) if self._contact[i] and self._anchor[i] is not None]
        if not stance:  # flight or unloaded: keep the feet that were anchored last
            stance = [i for i in range(2) if self._anchor[i] is not None]
        weight_sum = 0.0
        bx = by = bz = 0.0  # [m] weighted sum of the per-foot base positions (floats)
        offsets = sole_offset.tolist()
        for i in stance:
            anchor = self._anchor[i]
            assert anchor is not None
            weight = max(fz_feet[i], 1.0)  # [N]
            (ax, ay, az), (ox, oy, oz) = anchor.tolist(), offsets[i]
            bx += weight * (ax - ox)
            by += weight * (ay - oy)
            bz += weight * (az - oz)
            weight_sum += weight
        base_position = np.array([bx / weight_sum, by / weight_sum, bz / weight_sum])
        com_offset = rot_world_base @ com_in_base  # [m] base -> COM, world axes
        dt = self._time_since_previous(t)
        flight = dt is not None and not any(self._contact)
        if flight:  # ballistic: horizontal COM velocity held, vertical under gravity
            assert dt is not None and self._com_prev is not None
            self._com_velocity = self._com_velocity + np.array([0.0, 0.0, -GRAVITY * dt])
            base_position = self._com_prev + self._com_velocity * dt - com_offset
        soles_world = sole_offset + base_position
        # Latch anchors of feet that touched down; free those that lifted off
        # (the last anchored foot is kept through a flight phase).
        for i in range(2):
            if flight and self._anchor[i] is not None:
                self._anchor[i] = soles_world[i].copy()  # the sole moves with the body
            elif self._contact[i] and self._anchor[i] is None:
                self._anchor[i] = soles_world[i].copy()
            elif (
                not self._contact[i]
                and self._anchor[i] is not None
                and self._anchor[1 - i] is not None
            ):
                self._anchor[i] = None

        # 3. COM (same kinematics pass, base frame) and its filtered velocity.
        com = base_position + com_offset
        if dt is not None and not flight:  # (in flight: propagated above)
            assert self._com_prev is not None
            raw = (com - self._com_prev) / dt
            alpha = 1.0 - math.exp(-2.0 * math.pi * cfg.com_velocity_cutoff * dt)
            self._com_velocity = self._com_velocity + alpha * (raw - self._com_velocity)
        self._com_prev = com
        self._t_prev = t

        # 4. ZMP on the ground plane of the stance soles.
        points += base_position
        sole_z = soles_world[:, 2].tolist()
        ground_z = sum(sole_z[i] for i in stance) / len(stance)
        zmp, fz = zmp_from_wrench_lists(
            points.tolist(), forces.tolist(), torques.tolist(), ground_z
        )
        zmp_valid = fz > cfg.zmp_min_force
        if not zmp_valid:
            zmp = np.array([com[0], com[1], ground_z])

        q_world = q.copy()
        q_world[:3] = base_position
        q_world[3:BASE_NQ] = pin.Quaternion(rot_world_base).coeffs()
        state = EstimatedState(
            q=q_world,
            base_position=base_position,
            base_rotation=rot_world_base,
            torso_rotation=torso_rotation,
            com=com,
            com_velocity=self._com_velocity.copy(),
            zmp=zmp,
            zmp_valid=zmp_valid,
            normal_force=normal,
            contact=np.array(self._contact),
            sole_position=soles_world,
            sole_rotation=sole_rotation,
            foot_force=forces,
            foot_torque=torques,
            foot_wrench_point=points,
        )
        self._last = state
        return state

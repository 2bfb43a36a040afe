"""State estimation from what a real robot measures: joint encoders, trunk IMU, ankle F/T.

Never simulator ground truth. Per control tick:

1. **Base orientation from the IMU.** The IMU gives the world attitude of its
   frame (``imu_frame``: ``base_link`` in the MuJoCo bridge, ``imu_link`` on
   the real Talos, fixed to ``torso_2_link``); the joint angles give the
   IMU's attitude in the base frame, so R_world_base = R_world_imu R_base_imu^T.
2. **Base position by leg kinematics from the trusted feet.** Every foot in
   contact (vertical force above a threshold, with hysteresis) holds a world
   anchor for its sole origin (or is given one at reset: the feet's known initial
   poses). A contact is *trusted* once its touchdown is ``odometry_settle_time``
   old and while it carries ``odometry_min_load_fraction`` of the normal force;
   the anchor of a contact not yet trusted follows its sole and is latched where
   the sole is when it becomes trusted. A trusted sole that tilts rolls about its
   centre of pressure (``rolling_contact``). The base position is the
   force-weighted mean over the trusted feet of
   p_base = p_anchor - R_world_base p_sole_in_base(q) (leg odometry).
3. **COM and its velocity.** COM from pinocchio at the estimated configuration.
   Its velocity is a complementary filter: Newton with the measured ground forces
   predicts it (the push itself is not measured), the trusted feet's odometry
   corrects it at ``com_velocity_cutoff``; an odometry step farther than
   ``odometry_gate`` from the prediction is not used (for at most
   ``odometry_gate_time``). With no trusted foot (flight, only feet that have just
   touched down) the COM moves with the predicted velocity (in flight: ballistic;
   leg odometry measured up to 1.8 m/s of COM velocity there that the robot did
   not have), the base follows it and the anchors follow the soles, so the
   odometry resumes continuously. docs/equations.md "State estimate at contact
   changes".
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
MAX_COP_OFFSET = 0.15  # [m] bound on a foot's centre of pressure from its sole origin (per axis)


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
    rolling_contact: bool = param(
        True, description="a tilting contact foot rolls about its centre of pressure (odometry)"
    )
    odometry_min_load_fraction: float = param(
        0.2,
        description="a contact carrying less than this part of the total normal force is "
        "not an odometry anchor (it may slip)",
        low=0.0,
        high=0.5,
    )
    odometry_gate: float = param(
        0.5,
        unit="m/s",
        description="an odometry COM velocity this far from the force-based prediction is "
        "not used (0: off)",
        low=0.0,
    )
    odometry_gate_time: float = param(
        0.02,
        unit="s",
        description="after this long of gated odometry it is used again",
        low=0.0,
    )
    odometry_settle_time: float = param(
        0.03,
        unit="s",
        description="after a touchdown the foot is not an odometry anchor for this long; "
        "the COM follows the measured ground forces meanwhile",
        low=0.0,
        high=0.2,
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
        self._anchor_rotation = [np.eye(3).tolist(), np.eye(3).tolist()]  # world sole attitudes
        self._contact = [False, False]
        self._touchdown_t: list[float | None] = [None, None]  # [s] of each foot's contact
        self._odometry_com_prev: list[list[float] | None] = [None, None]  # [m] per foot
        self._gated_time = 0.0  # [s] odometry not used in a row
        self.last_innovation = 0.0  # [m/s] odometry minus predicted COM velocity (xy)
        self._com_prev: np.ndarray | None = None
        self._com_velocity = np.zeros(3)
        self._t_prev: float | None = None
        self._last: EstimatedState | None = None

    def _odometry_com(
        self, i: int, offsets: list[list[float]], com_offset: list[float]
    ) -> list[float] | None:
        """[m] The COM by foot i's odometry (its anchor, the base-to-sole ``offsets`` and
        the base-to-COM ``com_offset``, world axes), or None if it has no anchor."""
        anchor = self._anchor[i]
        if anchor is None:
            return None
        return [a - o + c for a, o, c in zip(anchor.tolist(), offsets[i], com_offset, strict=True)]

    def _roll_anchor(
        self,
        i: int,
        force: list[float],
        torque: list[float],
        sensor_from_sole: list[float],
        sole_rotation: list[list[float]],
    ) -> None:
        """Move foot i's anchor as the sole rotates about its centre of pressure.

        ``force`` [N] and ``torque`` [N m] in world axes about the sensor point,
        ``sensor_from_sole`` [m] the sensor point from the sole origin (world axes),
        ``sole_rotation`` the sole's world attitude now (rows). The centre of pressure c
        (sole frame, on the sole plane) is the point that stays on the ground while the
        sole turns from the anchored attitude R_a to R: p_a <- p_a + (R_a - R) c.
        """
        anchor = self._anchor[i]
        assert anchor is not None  # a trusted foot is anchored
        rotation_at_anchor = self._anchor_rotation[i]
        self._anchor_rotation[i] = sole_rotation
        (fx, fy, fz), (rx, ry, rz) = force, sensor_from_sole
        # Torque about the sole origin, world axes: tau + r x f.
        tx = torque[0] + ry * fz - rz * fy
        ty = torque[1] + rz * fx - rx * fz
        tz = torque[2] + rx * fy - ry * fx
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = sole_rotation
        normal = r02 * fx + r12 * fy + r22 * fz  # [N] R^T f, z
        if normal < self.config.contact_force_off:
            return
        cop_x = -(r01 * tx + r11 * ty + r21 * tz) / normal  # -(R^T tau)_y / f_z
        cop_y = (r00 * tx + r10 * ty + r20 * tz) / normal  # (R^T tau)_x / f_z
        cop_x = min(max(cop_x, -MAX_COP_OFFSET), MAX_COP_OFFSET)
        cop_y = min(max(cop_y, -MAX_COP_OFFSET), MAX_COP_OFFSET)
        anchor += [
            (rotation_at_anchor[j][0] - sole_rotation[j][0]) * cop_x
            + (rotation_at_anchor[j][1] - sole_rotation[j][1]) * cop_y
            for j in range(3)
        ]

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
        self._anchor_rotation = [np.asarray(foot_to_world[s].rotation).tolist() for s in SIDES]
        self._contact = [True, True] if in_contact is None else [in_contact[s] for s in SIDES]
        self._touchdown_t = [None, None]  # settled (known poses)
        self._odometry_com_prev = [None, None]
        self._gated_time = 0.0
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

        # 2. Contacts with hysteresis, and the feet the odometry trusts: in contact,
        #    settled after their touchdown and loaded (a lightly loaded foot slips).
        for i in range(2):
            if self._contact[i] and fz_feet[i] < cfg.contact_force_off:
                self._contact[i] = False
            elif not self._contact[i] and fz_feet[i] > cfg.contact_force_on:
                self._contact[i] = True
                self._touchdown_t[i] = t
        total_force = max(fz_feet[0], 0.0) + max(fz_feet[1], 0.0)  # [N]
        trusted = [
            i
            for i in range(2)
            if self._contact[i]
            and self._anchor[i] is not None
            and fz_feet[i] >= cfg.odometry_min_load_fraction * total_force
            and (
                (touchdown := self._touchdown_t[i]) is None
                or t - touchdown >= cfg.odometry_settle_time
            )
        ]
        offsets = sole_offset.tolist()
        forces_list = forces.tolist()
        if cfg.rolling_contact:
            sensors = points.tolist()
            torques_list = torques.tolist()
            for i in trusted:  # a foot that tilts rolls about its centre of pressure
                self._roll_anchor(
                    i,
                    forces_list[i],
                    torques_list[i],
                    [p - o for p, o in zip(sensors[i], offsets[i], strict=True)],
                    sole_rotation[i].tolist(),
                )
        com_offset = rot_world_base @ com_in_base  # [m] base -> COM, world axes
        com_off = com_offset.tolist()

        # 3. COM velocity: Newton with the measured ground forces (the push is not
        #    measured), corrected by the trusted feet's odometry (a complementary filter).
        dt = self._time_since_previous(t)
        if dt is not None:
            (fl, fr), m = forces_list, robot.mass
            accel = ((fl[0] + fr[0]) / m, (fl[1] + fr[1]) / m, (fl[2] + fr[2]) / m - GRAVITY)
            v = self._com_velocity.tolist()
            predicted = [v[j] + accel[j] * dt for j in range(3)]  # [m/s]
            rate, weight_sum = [0.0, 0.0, 0.0], 0.0
            for i in trusted:  # (anchored: the COM by its odometry is defined)
                now, before = self._odometry_com(i, offsets, com_off), self._odometry_com_prev[i]
                if now is not None and before is not None:
                    for j in range(3):
                        rate[j] += fz_feet[i] * (now[j] - before[j]) / dt
                    weight_sum += fz_feet[i]
            velocity = predicted
            self.last_innovation = 0.0
            if weight_sum > 0.0:
                innovation = [rate[j] / weight_sum - predicted[j] for j in range(3)]
                self.last_innovation = math.hypot(innovation[0], innovation[1])
                if (
                    self.last_innovation > cfg.odometry_gate > 0.0
                    and self._gated_time < cfg.odometry_gate_time
                ):
                    self._gated_time += dt  # an implausible odometry step: not used
                else:
                    self._gated_time = 0.0
                    alpha = 1.0 - math.exp(-2.0 * math.pi * cfg.com_velocity_cutoff * dt)
                    velocity = [predicted[j] + alpha * innovation[j] for j in range(3)]
            self._com_velocity = np.array(velocity)

        # Base position: force-weighted leg odometry over the trusted feet; without one
        # (flight, or only feet still settling) the COM moves with its velocity.
        stance = trusted or [i for i in range(2) if self._anchor[i] is not None]
        if trusted or dt is None:
            weight_sum = 0.0
            bx = by = bz = 0.0  # [m] weighted sum of the per-foot base positions (floats)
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
        else:
            assert self._com_prev is not None and dt is not None
            base_position = self._com_prev + self._com_velocity * dt - com_offset
        soles_world = sole_offset + base_position
        # Anchors: a trusted foot keeps its anchor; a contact not trusted (settling,
        # unloaded), and every foot while none is trusted, follows its sole; a lifted
        # foot is freed (the last anchored foot is kept through a flight phase).
        for i in range(2):
            anchored = self._anchor[i] is not None
            if i not in trusted and (self._contact[i] or (not trusted and anchored)):
                self._anchor[i] = soles_world[i].copy()
                self._anchor_rotation[i] = sole_rotation[i].tolist()
            elif not self._contact[i] and anchored and self._anchor[1 - i] is not None:
                self._anchor[i] = None
            self._odometry_com_prev[i] = self._odometry_com(i, offsets, com_off)
        com = base_position + com_offset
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

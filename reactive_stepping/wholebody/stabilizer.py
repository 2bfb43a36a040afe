"""Balance stabilizer of a position-controlled humanoid: DCM, COM admittance, foot damping.

Method (per control tick, all quantities in the world frame):

1. **State estimation** (:mod:`reactive_stepping.wholebody.estimator`): base from IMU and
   leg kinematics, COM and its velocity, measured ZMP p_m from the ankle F/T.
2. **DCM feedback** (Englsberger, Ott, Albu-Schäffer, "Three-dimensional
   bipedal walking control based on divergent component of motion", IEEE T-RO
   2015, eq. 39 in its horizontal LIPM form): with omega = sqrt(g / h),
   xi = c + c_dot / omega,

       p_d = p_ref + (1 + k_xi / omega) (xi_m - xi_ref),

   then p_d is clamped to the support polygon of the contact soles (shrunk by
   a margin) — the ZMP a real contact can produce.
3. **COM admittance** (Caron, Kheddar, Tempier, "Stair climbing stabilization
   of the HRP-4 humanoid robot using whole-body admittance control", ICRA
   2019, sec. IV): the COM target of the IK is shifted by an offset dc with

       dc_ddot = A_c (p_m - p_d) - 2 dc_dot / T_c - dc / T_c^2,

   a ZMP error moves the COM so the pendulum produces the wanted ZMP, and the
   offset returns to zero with the critically damped time constant T_c.
4. **Foot damping** (Kajita et al., "Biped walking stabilization based on
   linear inverted pendulum tracking", IROS 2010, sec. III-C): p_d is
   distributed over the contact feet (force ratio by the distance of p_d to
   each sole, desired CoP = nearest point of that sole); each sole's roll and
   pitch yield to the ankle-torque error,

       dtheta_dot = A_f (tau_m - tau_d) - dtheta / T_f,

   a spring-like ground makes tau_m follow tau_d (rotating a sole by +dtheta
   about a horizontal axis adds -K dtheta of ground torque about that axis).
   With ``landed_feet: measured`` a landed foot counts where the estimator saw it
   land (latched at the reference's touchdown), not where it was planned: a swing
   foot that touched down short of a modified target is neither dragged by the
   IK nor given a support polygon it does not have.
5. **Foot force difference control** (Kajita 2010, sec. III-C;
   :mod:`reactive_stepping.wholebody.force_difference`): while both soles touch the
   ground, the difference of their heights Δz follows the error in the difference of
   their vertical forces from the split p_d asks for,

       dz_dot = A_z ((f_L - f_R) - (f_L - f_R)_d) - dz / T_z,

   so the weight leaves a foot the reference lifts before the single support starts.
6. **Torso attitude**: the trunk's target attitude is the reference (yaw of
   the feet, upright) rotated by k_t times the measured roll/pitch error.
7. **Whole-body IK** (:mod:`reactive_stepping.wholebody.ik`) on the corrected COM, sole
   and torso targets gives the joint commands.

Trunk error for the planner (eqs. 37–38): ``TrunkError`` = reference COM minus
measured COM (position and velocity), the convention of
:mod:`reactive_stepping.reference`.

A missing, non-finite or stale reference (older than ``reference_timeout``),
or unusable sensor data, holds the last joint command and says so in
``diagnostics["status"]``; nothing non-finite is ever returned.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.geometry import convex_hull_2d
from reactive_stepping.params import param
from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import (
    GRAVITY,
    SIDES,
    EstimatedState,
    EstimatorConfig,
    ImuSample,
    StateEstimator,
    WrenchSample,
)
from reactive_stepping.wholebody.force_difference import (
    ForceDifferenceControl,
    double_support_share,
)
from reactive_stepping.wholebody.ik import IkConfig, IkTargets, WholeBodyIk
from reactive_stepping.wholebody.liftoff import LiftoffGate
from reactive_stepping.wholebody.robot_model import BASE_NQ, SOLE_LENGTH, SOLE_WIDTH, RobotModel

LOG = logging.getLogger(__name__)

MIN_PENDULUM_HEIGHT = 0.3  # [m] below this the reference COM height is refused for omega
LOG_PERIOD = 1.0  # [s] rate limit of repeated warnings

STATUS_OK = "ok"
STATUS_NO_REFERENCE = "no_reference"
STATUS_STALE_REFERENCE = "stale_reference"
STATUS_BAD_REFERENCE = "nonfinite_reference"
STATUS_BAD_SENSORS = "bad_sensors"


@dataclass(frozen=True)
class StabilizerConfig:
    """Gains and limits of the stabilizer (ROS node ``stabilizer_node``)."""

    control_period: float = param(
        5e-3, unit="s", description="period of update() calls", low=1e-4, high=0.1
    )
    reference_timeout: float = param(
        0.1,
        unit="s",
        description="reference older than this is stale: hold the last command",
        low=0.0,
    )
    dcm_gain: float = param(
        3.0,
        unit="1/s",
        description="k_xi of the DCM feedback p_d = p_ref + (1 + k_xi/omega) dxi",
        low=0.0,
        high=50.0,
    )
    zmp_margin: float = param(
        0.02,
        unit="m",
        description="support polygon shrink for the commanded ZMP",
        low=0.0,
        high=0.05,
    )
    com_admittance: float = param(
        0.0,
        unit="1/s^2",
        description="A_c: COM acceleration per metre of ZMP error (0: off; in the MuJoCo "
        "runs any A_c > 0 raised the COM tracking error)",
        low=0.0,
        high=500.0,
    )
    com_offset_time_constant: float = param(
        0.5, unit="s", description="T_c: return time of the COM offset", low=0.01, high=10.0
    )
    com_offset_max: float = param(
        0.04, unit="m", description="largest horizontal COM offset", low=0.0, high=0.2
    )
    foot_damping_gain: float = param(
        0.001,
        unit="rad/(N*m*s)",
        description="A_f: sole rotation rate per N m of ankle torque error",
        low=0.0,
        high=0.1,
    )
    foot_damping_time_constant: float = param(
        0.3, unit="s", description="T_f: return time of the sole rotation", low=0.01, high=10.0
    )
    foot_rotation_max: float = param(
        0.1, unit="rad", description="largest sole roll/pitch correction", low=0.0, high=0.5
    )
    force_difference_gain: float = param(
        1.0e-4,
        unit="m/(N*s)",
        description="A_z: rate of the feet's height difference per N of error in the "
        "difference of their vertical forces (Kajita 2010 foot force difference control: the "
        "weight moves to the foot the commanded ZMP loads; 0: off, and the walk's lateral "
        "sway grew step by step to the 3 cm dead zone)",
        low=0.0,
        high=0.01,
    )
    force_difference_time_constant: float = param(
        0.1,
        unit="s",
        description="T_z: return time of the feet's height difference",
        low=0.01,
        high=10.0,
    )
    force_difference_max: float = param(
        0.02, unit="m", description="largest height difference of the feet", low=0.0, high=0.1
    )
    torso_gain: float = param(
        0.3,
        description="k_t: trunk attitude correction per rad of measured tilt",
        low=0.0,
        high=2.0,
    )
    torso_correction_max: float = param(
        0.15, unit="rad", description="largest trunk attitude correction", low=0.0, high=0.5
    )
    trunk_error_cutoff: float = param(
        0.0,
        unit="Hz",
        description="low-pass cutoff of the trunk error sent to the planner (0: unfiltered)",
        low=0.0,
        high=100.0,
    )
    landed_feet: str = param(
        "reference",
        choices=("reference", "measured"),
        description="where a landed foot is: its reference pose, or (measured) its estimated "
        "sole position latched when the reference puts it in contact (support polygon, ZMP "
        "clamp, foot damping and IK target then use where the foot actually landed; the "
        "stepper still plans from its own landings, so keep 'reference' for long walks)",
    )
    liftoff_hold_max: float = param(
        0.03,
        unit="s",
        description="a foot the reference lifts stays on the ground, for at most this long, "
        "while the other foot carries less than liftoff_load_fraction of the weight (a late "
        "landing; 0: off)",
        low=0.0,
        high=0.5,
    )
    liftoff_load_fraction: float = param(
        0.25,
        description="part of the robot's weight the other foot must carry before a lift-off",
        low=0.0,
        high=1.0,
    )
    liftoff_release_time: float = param(
        0.02,
        unit="s",
        description="a held foot joins its swing reference over this time (no IK target jump)",
        low=0.0,
        high=0.5,
    )
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    ik: IkConfig = field(default_factory=IkConfig)


@dataclass
class StabilizerOutput:
    """Result of one :meth:`Stabilizer.update`.

    Attributes:
        q_des: Joint command (n_joints,) [rad], model joint order, within limits.
        trunk_error: Reference minus measured COM, world frame.
        com_measured: Estimated COM [m], (3,).
        zmp_measured: Measured ZMP [m], (3,).
        diagnostics: Status string and figures (see :meth:`Stabilizer.update`).
    """

    q_des: np.ndarray
    trunk_error: TrunkError
    com_measured: np.ndarray
    zmp_measured: np.ndarray
    diagnostics: dict[str, float | str]


def _force_difference_limits(config: StabilizerConfig) -> tuple[float, float, float]:
    """(A_z [m/(N s)], T_z [s], largest height difference [m]) of ForceDifferenceControl."""
    return (
        config.force_difference_gain,
        config.force_difference_time_constant,
        config.force_difference_max,
    )


def _liftoff_limits(config: StabilizerConfig) -> tuple[float, float, float]:
    """(hold_max [s], load_fraction [-], release_time [s]) of :class:`LiftoffGate`."""
    return config.liftoff_hold_max, config.liftoff_load_fraction, config.liftoff_release_time


def sole_corners(foot_to_world: pin.SE3, margin: float) -> np.ndarray:
    """Horizontal corners (4, 2) of a sole rectangle shrunk by ``margin`` [m]."""
    hx = max(SOLE_LENGTH / 2 - margin, 1e-3)
    hy = max(SOLE_WIDTH / 2 - margin, 1e-3)
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    world = local @ foot_to_world.rotation.T + foot_to_world.translation
    return world[:, :2]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of 2D points (k, 2)."""
    return np.array(convex_hull_2d((float(x), float(y)) for x, y in points))


def clamp_to_polygon(point: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Nearest point of a convex CCW polygon (k, 2) to a 2D point (itself if inside)."""
    vertices = [(float(x), float(y)) for x, y in np.asarray(polygon, dtype=float).tolist()]
    return np.array(clamp_xy_to_polygon(float(point[0]), float(point[1]), vertices))


def clamp_xy_to_polygon(
    x: float, y: float, vertices: list[tuple[float, float]]
) -> tuple[float, float]:
    """:func:`clamp_to_polygon` on floats: CCW vertices (x_i, y_i), point (x, y) [m].

    Inside when the point is left of (or on) every edge v_i -> v_i+1 (2D cross
    product >= 0); otherwise the nearest of the edges' closest points (the
    first one on a tie).
    """
    k = len(vertices)
    edges = []
    inside = True
    for i in range(k):
        vx, vy = vertices[i]
        wx, wy = vertices[(i + 1) % k]
        ex, ey = wx - vx, wy - vy
        rx, ry = x - vx, y - vy
        edges.append((vx, vy, ex, ey, rx, ry))
        if ex * ry - ey * rx < 0.0:
            inside = False
    if inside:
        return x, y
    best = math.inf
    bx, by = x, y
    for vx, vy, ex, ey, rx, ry in edges:
        along = min(max((rx * ex + ry * ey) / max(ex * ex + ey * ey, 1e-12), 0.0), 1.0)
        nx, ny = vx + along * ex, vy + along * ey
        dist2 = (nx - x) * (nx - x) + (ny - y) * (ny - y)  # [m^2]
        if dist2 < best:
            best, bx, by = dist2, nx, ny
    return bx, by


def clamp_to_sole_xy(
    x: float, y: float, foot_to_world: pin.SE3, margin: float
) -> tuple[float, float]:
    """Nearest point of a sole rectangle shrunk by ``margin`` [m] to (x, y), as floats."""
    rot = foot_to_world.rotation
    centre = foot_to_world.translation
    c, s = float(rot[0, 0]), float(rot[1, 0])  # the sole assumed flat: yaw only
    cx, cy = float(centre[0]), float(centre[1])
    dx, dy = x - cx, y - cy
    lx, ly = c * dx + s * dy, -s * dx + c * dy  # sole-frame coordinates
    hx = max(SOLE_LENGTH / 2 - margin, 1e-3)
    hy = max(SOLE_WIDTH / 2 - margin, 1e-3)
    lx = min(max(lx, -hx), hx)
    ly = min(max(ly, -hy), hy)
    return cx + c * lx - s * ly, cy + s * lx + c * ly


def sole_centre_line_point(x: float, y: float, foot_to_world: pin.SE3) -> tuple[float, float]:
    """Point of a sole's longitudinal centre line (within its length) nearest to (x, y)."""
    rot = foot_to_world.rotation
    centre = foot_to_world.translation
    c, s = float(rot[0, 0]), float(rot[1, 0])
    cx, cy = float(centre[0]), float(centre[1])
    lx = c * (x - cx) + s * (y - cy)
    hx = SOLE_LENGTH / 2
    lx = min(max(lx, -hx), hx)
    return cx + c * lx, cy + s * lx


def clamp_to_sole(point: np.ndarray, foot_to_world: pin.SE3, margin: float) -> np.ndarray:
    """Nearest point (2,) of a sole rectangle shrunk by ``margin`` [m] to a horizontal point."""
    return np.array(clamp_to_sole_xy(float(point[0]), float(point[1]), foot_to_world, margin))


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation (3, 3) about world z by ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def sole_target(foot_to_world: pin.SE3, roll: float, pitch: float, raise_z: float = 0.0) -> pin.SE3:
    """Sole pose target: the reference pose rotated by the damping's roll and pitch [rad]
    about the world x and y axes (exp3 of the world-frame rotation vector), raised by
    ``raise_z`` [m] (force difference control)."""
    rot = pin.exp3(np.array([roll, pitch, 0.0]))
    position = foot_to_world.translation
    if raise_z != 0.0:
        position = position + np.array([0.0, 0.0, raise_z])
    return pin.SE3(rot @ foot_to_world.rotation, position)


def mean_yaw(a: float, b: float) -> float:
    """Mean of two angles [rad] on the circle."""
    return math.atan2(math.sin(a) + math.sin(b), math.cos(a) + math.cos(b))


class Stabilizer:
    """Estimation + DCM/COM-admittance/foot-damping feedback + whole-body IK, once per tick.

    Per-foot internals are indexed 0 (left), 1 (right), as :data:`SIDES`.
    """

    def __init__(self, robot: RobotModel, config: StabilizerConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else StabilizerConfig()
        self.estimator = StateEstimator(robot, self.config.estimator)
        self.ik = WholeBodyIk(robot, self.config.ik)
        self._last_q_des = robot.half_sitting_joints()
        self._last_reference: Reference | None = None
        self._com_offset = np.zeros(2)  # [m] dc (horizontal)
        self._com_offset_rate = np.zeros(2)  # [m/s]
        self._foot_rotation = np.zeros((2, 2))  # [rad] per foot: roll, pitch (world x, y)
        self._force_difference = ForceDifferenceControl(*_force_difference_limits(self.config))
        self._last_log = -math.inf
        self.counters: dict[str, int] = {
            "ticks": 0,
            "held": 0,
            "stale_reference": 0,
            "bad_sensors": 0,
            "ik_failures": 0,
        }
        self._initialized = False
        self._polygon_key: tuple[float, ...] = ()
        self._polygon = np.zeros((0, 2))
        self._polygon_vertices: list[tuple[float, float]] = []
        self._trunk_p: np.ndarray | None = None  # filtered trunk error [m]
        self._trunk_v: np.ndarray | None = None  # [m/s]
        self._landed: list[np.ndarray | None] = [None, None]  # latched sole xy [m] per foot
        self._liftoff = LiftoffGate(*_liftoff_limits(self.config))
        self._weight = robot.mass * GRAVITY  # [N]

    @property
    def last_command(self) -> np.ndarray:
        """The last joint command (n_joints,) [rad] (half-sitting before the first)."""
        return self._last_q_des.copy()

    def set_config(self, config: StabilizerConfig) -> None:
        """New gains and weights (validated by the caller), kept state (IK configuration)."""
        self.config = config
        self.estimator.config = config.estimator
        q = self.ik.q.copy()
        self.ik = WholeBodyIk(self.robot, config.ik)
        self.ik.q = q
        self._liftoff.configure(*_liftoff_limits(config))
        self._force_difference.configure(*_force_difference_limits(config))

    @property
    def initialized(self) -> bool:
        """True once a reference and valid sensors have started the stabilizer."""
        return self._initialized

    def reset(
        self,
        joint_q: np.ndarray,
        imu: ImuSample,
        left_wrench: WrenchSample,
        right_wrench: WrenchSample,
        reference: Reference,
    ) -> None:
        """Start from the robot's measured state, the feet at the reference's poses.

        Raises:
            InvalidInputError: the sensor data cannot start the estimator.
        """
        feet = feet_from_reference(reference)
        self.estimator.reset({side: feet[i] for i, side in enumerate(SIDES)})
        est = self.estimator.update(reference.t, joint_q, imu, left_wrench, right_wrench)
        q0 = est.q.copy()
        # Arms, head and grippers are held at the half-sitting posture (not at their
        # measured, gravity-sagged angles); legs and torso start where they are.
        held = np.setdiff1d(np.arange(self.robot.n_joints), self.ik.problem.free_joints)
        q0[BASE_NQ + held] = self.robot.half_sitting_joints()[held]
        self.ik.reset(q0)
        self._last_q_des = self.robot.clamp_joints(np.asarray(joint_q, dtype=float))
        self._last_reference = reference
        self._com_offset[:] = 0.0
        self._com_offset_rate[:] = 0.0
        self._foot_rotation[:] = 0.0
        self._force_difference.reset()
        self._trunk_p = self._trunk_v = None
        self._landed = [None, None]
        self._liftoff.reset()
        self._initialized = True

    def _hold(
        self, status: str, t: float, est: EstimatedState | None, cycle_start: float
    ) -> StabilizerOutput:
        self.counters["held"] += 1
        if t - self._last_log > LOG_PERIOD:
            LOG.warning("stabilizer holds the last command: %s (t = %.3f s)", status, t)
            self._last_log = t
        com = est.com if est is not None else np.zeros(3)
        zmp = est.zmp if est is not None else np.zeros(3)
        ref = self._last_reference
        err = TrunkError(stamp=t)
        if est is not None and ref is not None:
            err = TrunkError(ref.com_position - est.com, ref.com_velocity - est.com_velocity, t)
        return StabilizerOutput(
            self._last_q_des.copy(),
            err,
            com.copy(),
            zmp.copy(),
            {"status": status, "cycle_s": time.perf_counter() - cycle_start, **self.counters},
        )

    def update(
        self,
        t: float,
        joint_q: np.ndarray,
        joint_dq: np.ndarray,
        imu: ImuSample,
        left_wrench: WrenchSample,
        right_wrench: WrenchSample,
        reference: Reference | None,
    ) -> StabilizerOutput:
        """One control tick at time t [s].

        Args:
            t: Current time [s] (same clock as ``reference.t``).
            joint_q: Measured joint vector (n_joints,) [rad], model order.
            joint_dq: Measured joint velocities (n_joints,) [rad/s] (checked, not used yet).
            imu: Trunk IMU sample.
            left_wrench: Left foot F/T (ground on robot, sensor frame).
            right_wrench: Right foot F/T.
            reference: The latest planner reference, or None if none arrived.

        Returns:
            The joint command and measured quantities. ``diagnostics`` holds
            ``status`` (``ok`` or why the last command is held), the DCM error,
            the commanded ZMP, the COM offset, timings and counters.
        """
        start = time.perf_counter()
        cfg = self.config
        self.counters["ticks"] += 1

        if reference is not None and not reference_is_finite(reference):
            self.counters["stale_reference"] += 1
            return self._hold(STATUS_BAD_REFERENCE, t, self.estimator.last, start)
        if reference is None and self._last_reference is None:
            return self._hold(STATUS_NO_REFERENCE, t, None, start)
        if not self._initialized and reference is not None:
            try:
                self.reset(joint_q, imu, left_wrench, right_wrench, reference)
            except InvalidInputError as exc:
                self.counters["bad_sensors"] += 1
                LOG.warning("stabilizer cannot start: %s", exc)
                return self._hold(STATUS_BAD_SENSORS, t, None, start)

        try:
            if not np.isfinite(np.asarray(joint_dq, dtype=float)).all():
                raise InvalidInputError("joint_dq", joint_dq, "not finite")
            t_est = time.perf_counter()
            est = self.estimator.update(t, joint_q, imu, left_wrench, right_wrench)
            t_est = time.perf_counter() - t_est
        except InvalidInputError as exc:
            self.counters["bad_sensors"] += 1
            if t - self._last_log > LOG_PERIOD:
                LOG.warning("sensor data refused: %s", exc)
            return self._hold(STATUS_BAD_SENSORS, t, self.estimator.last, start)

        if reference is None or t - reference.t > cfg.reference_timeout:
            self.counters["stale_reference"] += 1
            status = STATUS_NO_REFERENCE if reference is None else STATUS_STALE_REFERENCE
            return self._hold(status, t, est, start)
        self._last_reference = reference
        ref = reference
        dt = cfg.control_period

        # DCM feedback (Englsberger 2015), clamped to the support polygon. Horizontal
        # quantities as plain floats (same IEEE operations as the numpy form, fewer calls).
        ref_com = ref.com_position
        ref_zmp = ref.zmp
        height = max(float(ref_com[2] - ref_zmp[2]), MIN_PENDULUM_HEIGHT)  # [m]
        omega = math.sqrt(GRAVITY / height)  # [1/s]
        rcx, rcy, rcz = np.asarray(ref_com, dtype=float).tolist()
        rvx, rvy = np.asarray(ref.com_velocity, dtype=float)[:2].tolist()
        ecx, ecy = est.com[:2].tolist()
        evx, evy = est.com_velocity[:2].tolist()
        dcm_x = (ecx + evx / omega) - (rcx + rvx / omega)  # xi_meas - xi_ref [m]
        dcm_y = (ecy + evy / omega) - (rcy + rvy / omega)
        feet_ref = feet_from_reference(ref)
        if cfg.landed_feet == "measured":
            self._use_landed_feet(ref, est, feet_ref)
        in_contact = self._liftoff.apply(
            t,
            (ref.left_foot.in_contact, ref.right_foot.in_contact),
            feet_ref,
            est.normal_force,
            self._weight,
        )
        contacts = [i for i in (0, 1) if in_contact[i]]
        if not contacts:
            contacts = [0, 1]
        dcm_factor = 1.0 + cfg.dcm_gain / omega
        raw_x = float(ref_zmp[0]) + dcm_factor * dcm_x  # p_d before the clamp [m]
        raw_y = float(ref_zmp[1]) + dcm_factor * dcm_y
        if len(contacts) == 1:
            zx, zy = clamp_to_sole_xy(raw_x, raw_y, feet_ref[contacts[0]], cfg.zmp_margin)
        else:
            zx, zy = clamp_xy_to_polygon(raw_x, raw_y, self._support_vertices(feet_ref))

        # COM admittance (Caron 2019), critically damped return to zero.
        tc = cfg.com_offset_time_constant  # [s]
        if est.zmp_valid:
            mx, my = est.zmp[:2].tolist()
            ex, ey = mx - zx, my - zy
        else:
            ex = ey = 0.0
        (ox, oy), (vx, vy) = self._com_offset.tolist(), self._com_offset_rate.tolist()
        adm = cfg.com_admittance
        vx += dt * (adm * ex - 2.0 * vx / tc - ox / tc**2)
        vy += dt * (adm * ey - 2.0 * vy / tc - oy / tc**2)
        ox += dt * vx
        oy += dt * vy
        norm = math.sqrt(ox * ox + oy * oy)  # [m]
        if norm > cfg.com_offset_max:
            scale = cfg.com_offset_max / norm
            ox *= scale
            oy *= scale
            vx = vy = 0.0
        self._com_offset[0], self._com_offset[1] = ox, oy
        self._com_offset_rate[0], self._com_offset_rate[1] = vx, vy

        # The part of the weight the commanded ZMP puts on the left sole (Kajita 2010).
        if len(contacts) == 2:
            left_share = double_support_share(zx, zy, feet_ref[0], feet_ref[1])
        else:
            left_share = 1.0 if contacts[0] == 0 else 0.0
        # Foot damping (Kajita 2010): distribute the commanded ZMP, yield to the torque error.
        self._foot_damping(est, feet_ref, contacts, zx, zy, left_share, dt)
        # Force difference control (Kajita 2010): the vertical split the commanded ZMP asks.
        normal = est.normal_force.tolist()
        contact = est.contact.tolist()
        dz = self._force_difference.update(
            dt, left_share, (normal[0], normal[1]), bool(contact[0] and contact[1])
        )

        # Torso attitude: upright at the feet's mean yaw, corrected by the measured tilt.
        torso_ref = yaw_rotation(mean_yaw(ref.left_foot.yaw, ref.right_foot.yaw))
        tilt_x, tilt_y, _ = pin.log3(torso_ref @ est.torso_rotation.T).tolist()  # [rad]
        kt, cmax = cfg.torso_gain, cfg.torso_correction_max
        correction = np.array(
            [min(max(kt * tilt_x, -cmax), cmax), min(max(kt * tilt_y, -cmax), cmax), 0.0]
        )
        torso_target = pin.exp3(correction) @ torso_ref

        # Whole-body IK on the corrected targets.
        com_target = np.array([rcx + ox, rcy + oy, rcz])
        (lr, lp), (rr, rp) = self._foot_rotation.tolist()
        foot_targets = {
            Side.LEFT: sole_target(feet_ref[0], lr, lp, 0.5 * dz),
            Side.RIGHT: sole_target(feet_ref[1], rr, rp, -0.5 * dz),
        }
        targets = IkTargets(com_target, foot_targets, torso_target)
        failures_before = self.ik.solver.failures
        t_ik = time.perf_counter()
        result = self.ik.solve(targets, report_errors=False)
        t_ik = time.perf_counter() - t_ik
        self.counters["ik_failures"] += self.ik.solver.failures - failures_before
        q_des = self.robot.clamp_joints(result.q[BASE_NQ:])
        if not np.isfinite(q_des).all():  # defensive: never command NaN
            self.counters["ik_failures"] += 1
            self.ik.reset(est.q)
            return self._hold(STATUS_BAD_SENSORS, t, est, start)
        self._last_q_des = q_des

        trunk_error = self._filtered_trunk_error(ref, est, t, dt)
        (lr, lp), (rr, rp) = self._foot_rotation.tolist()
        diagnostics: dict[str, float | str] = {
            "status": STATUS_OK,
            "dcm_error_x": dcm_x,
            "dcm_error_y": dcm_y,
            "zmp_cmd_x": zx,
            "zmp_cmd_y": zy,
            "zmp_cmd_clamped": float(max(abs(zx - raw_x), abs(zy - raw_y)) > 1e-9),
            "com_offset_x": ox,
            "com_offset_y": oy,
            "left_foot_roll": lr,
            "left_foot_pitch": lp,
            "right_foot_roll": rr,
            "right_foot_pitch": rp,
            "ik_iterations": float(result.iterations),
            "liftoff_holds": float(self._liftoff.holds),
            "cycle_s": time.perf_counter() - start,
            "estimation_s": t_est,
            "ik_s": t_ik,
            **self.counters,
        }
        return StabilizerOutput(q_des, trunk_error, est.com.copy(), est.zmp.copy(), diagnostics)

    def _filtered_trunk_error(
        self, ref: Reference, est: EstimatedState, t: float, dt: float
    ) -> TrunkError:
        """Desired minus measured COM, low-passed at ``trunk_error_cutoff`` (0: raw)."""
        raw_p = ref.com_position - est.com
        raw_v = ref.com_velocity - est.com_velocity
        cutoff = self.config.trunk_error_cutoff
        if cutoff <= 0.0 or self._trunk_p is None or self._trunk_v is None:
            self._trunk_p, self._trunk_v = raw_p, raw_v
        else:
            alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
            self._trunk_p = self._trunk_p + alpha * (raw_p - self._trunk_p)
            self._trunk_v = self._trunk_v + alpha * (raw_v - self._trunk_v)
        return TrunkError(self._trunk_p.copy(), self._trunk_v.copy(), t)

    def _use_landed_feet(
        self, ref: Reference, est: EstimatedState, feet_ref: list[pin.SE3]
    ) -> None:
        """Replace the horizontal position of each landed foot by where it landed.

        The estimated sole position is latched on the first tick where the reference
        puts the foot in contact and the estimator sees it loaded (a swing foot that
        touched down short of its target stays where it is), kept while the reference
        keeps it in contact, released at the reference's lift-off.
        """
        for i, f in enumerate((ref.left_foot, ref.right_foot)):
            if not f.in_contact:
                self._landed[i] = None
                continue
            if self._landed[i] is None and bool(est.contact[i]):
                self._landed[i] = np.array(est.sole_position[i, :2], dtype=float)
            landed = self._landed[i]
            if landed is not None:
                feet_ref[i].translation = np.array(
                    [landed[0], landed[1], float(feet_ref[i].translation[2])]
                )

    def _support_polygon(self, feet: list[pin.SE3]) -> np.ndarray:
        """Convex hull of both shrunk soles, cached while the feet do not move."""
        self._support_vertices(feet)
        return self._polygon

    def _support_vertices(self, feet: list[pin.SE3]) -> list[tuple[float, float]]:
        """The cached support polygon as (x, y) float pairs (recomputed when a foot moved)."""
        key: tuple[float, ...] = ()
        for f in feet:
            tr, rot = f.translation, f.rotation
            key += (float(tr[0]), float(tr[1]), float(rot[0, 1]))
        if key != self._polygon_key:
            corners = np.vstack([sole_corners(f, self.config.zmp_margin) for f in feet])
            self._polygon = convex_hull(corners)
            self._polygon_vertices = [(float(x), float(y)) for x, y in self._polygon.tolist()]
            self._polygon_key = key
        return self._polygon_vertices

    def _foot_damping(
        self,
        est: EstimatedState,
        feet_ref: list[pin.SE3],
        contacts: list[int],
        zx: float,
        zy: float,
        left_share: float,
        dt: float,
    ) -> None:
        """Sole roll/pitch admittance on the ankle-torque error (Kajita 2010).

        (zx, zy): the commanded ZMP [m]; ``left_share``: the part of the vertical force it
        puts on the left sole in a double support (:func:`double_support_share`). Scalar
        float arithmetic (two feet, two axes).
        """
        cfg = self.config
        contact = est.contact.tolist()
        loaded = [i for i in contacts if contact[i]]
        normal = est.normal_force.tolist()
        total_fz = sum(max(normal[i], 0.0) for i in loaded)  # [N]
        rot = self._foot_rotation.tolist()  # [rad] per foot: roll, pitch
        leak = dt / cfg.foot_damping_time_constant
        if total_fz <= 0.0 or not loaded:
            for r in rot:
                r[0] -= leak * r[0]
                r[1] -= leak * r[1]
            self._foot_rotation[:] = rot
            return
        # Desired CoP and force share of each loaded sole. Single support: the stance sole's
        # point nearest the commanded ZMP, all the force. Double support: the share from the
        # commanded ZMP's position along the segment between the sole centres (Kajita 2010,
        # sec. III-B), each CoP on its sole's centre line at the ZMP's longitudinal position
        # (no edge loading when the ZMP lies between the feet).
        share = {i: 1.0 for i in loaded}
        if len(loaded) == 2:
            share = {0: left_share, 1: 1.0 - left_share}
            cops = {i: sole_centre_line_point(zx, zy, feet_ref[i]) for i in loaded}
        else:
            cops = {i: clamp_to_sole_xy(zx, zy, feet_ref[i], 0.0) for i in loaded}
        gain = dt * cfg.foot_damping_gain
        points = est.foot_wrench_point.tolist()
        forces = est.foot_force.tolist()
        torques = est.foot_torque.tolist()
        sole_z = est.sole_position[:, 2].tolist()
        rmax = cfg.foot_rotation_max
        for i in range(2):
            r = rot[i]
            if i not in loaded:
                r[0] -= leak * r[0]
                r[1] -= leak * r[1]
            else:
                px, py, pz = points[i]
                lx, ly = cops[i][0] - px, cops[i][1] - py
                lz = sole_z[i] - pz
                fx, fy = forces[i][0], forces[i][1]
                fz = share[i] * total_fz
                # Desired torque about the sensor point: lever x (f_x, f_y, f_z,des).
                tau_x, tau_y = ly * fz - lz * fy, lz * fx - lx * fz
                r[0] += gain * (torques[i][0] - tau_x) - leak * r[0]
                r[1] += gain * (torques[i][1] - tau_y) - leak * r[1]
            r[0] = min(max(r[0], -rmax), rmax)
            r[1] = min(max(r[1], -rmax), rmax)
        self._foot_rotation[:] = rot


def reference_is_finite(ref: Reference) -> bool:
    """Whether every number of ``ref`` that the stabilizer reads is finite (one numpy pass)."""
    left, right = ref.left_foot, ref.right_foot
    values = np.concatenate(
        (
            ref.com_position,
            ref.com_velocity,
            ref.com_acceleration,
            ref.zmp,
            left.position,
            right.position,
            (ref.t, left.yaw, right.yaw),
        )
    )
    return bool(np.isfinite(values).all())


def feet_from_reference(reference: Reference) -> list[pin.SE3]:
    """Sole poses [left, right] of a reference (yaw-only attitudes)."""
    return [
        pin.SE3(yaw_rotation(f.yaw), np.asarray(f.position, dtype=float))
        for f in (reference.left_foot, reference.right_foot)
    ]

"""State estimator against MuJoCo ground truth (the estimator only sees joints, IMU, F/T)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from sim_helpers import run_closed_loop, sensors, standing_reference
from walking_fixture import WalkingReference

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import (
    EstimatorConfig,
    ImuSample,
    StateEstimator,
    WrenchSample,
    foot_index,
    zmp_from_wrenches,
)
from reactive_stepping.wholebody.robot_model import RobotModel, load_talos
from reactive_stepping.wholebody.stabilizer import Stabilizer
from sim_bridge.robot.sim import TalosSim

pytestmark = [pytest.mark.sim]

GRAVITY = 9.81  # [m/s^2]


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_talos()


def initial_feet(robot: RobotModel) -> dict[Side, pin.SE3]:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_half_sitting)
    return {s: data.oMf[robot.sole_frame_id[s]].copy() for s in Side}


def test_zmp_of_point_forces_is_their_pressure_centre() -> None:
    # Two vertical point forces on the ground, expressed at sensor points 0.1 m above them.
    p1, p2 = np.array([0.1, 0.2, 0.0]), np.array([-0.3, -0.1, 0.0])
    f1, f2 = np.array([0.0, 0.0, 300.0]), np.array([0.0, 0.0, 100.0])
    sensor = np.array([0.0, 0.0, 0.1])
    points = np.array([p1 + sensor, p2 + sensor])
    forces = np.array([f1, f2])
    # Torque about the sensor point of a force applied at p: (p - sensor) x f.
    torques = np.array([np.cross(-sensor, f1), np.cross(-sensor, f2)])
    zmp, fz = zmp_from_wrenches(points, forces, torques, ground_z=0.0)
    np.testing.assert_allclose(zmp[:2], (300 * p1[:2] + 100 * p2[:2]) / 400, atol=1e-12)
    assert fz == pytest.approx(400.0)
    # A horizontal force applied at ground level does not move the ZMP ...
    shear = np.array([[50.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    at_ground = np.array([np.cross(-sensor, shear[0]), np.zeros(3)])
    zmp2, _ = zmp_from_wrenches(points, forces + shear, torques + at_ground, 0.0)
    np.testing.assert_allclose(zmp2[:2], zmp[:2], atol=1e-12)
    # ... applied at the sensor, 0.1 m up, its line of action meets the ground h f_x / f_z
    # behind: the ZMP moves back by that much.
    zmp3, _ = zmp_from_wrenches(points, forces + shear, torques, 0.0)
    assert zmp3[0] - zmp[0] == pytest.approx(-0.1 * 50.0 / 400.0)


def test_standing_estimate_matches_ground_truth(robot: RobotModel) -> None:
    sim = TalosSim()
    obs = sim.reset()
    est = StateEstimator(robot)
    est.reset(initial_feet(robot))
    worst_base = worst_com = worst_tilt = 0.0
    for _ in range(400):  # 2 s, servos holding half-sitting
        q, _, imu, left, right = sensors(robot, sim, obs)
        state = est.update(obs.t, q, imu, left, right)
        gt = obs.ground_truth
        worst_base = max(worst_base, float(np.linalg.norm(state.base_position - gt.base_pos)))
        worst_com = max(worst_com, float(np.linalg.norm(state.com - gt.com)))
        w, x, y, z = gt.base_quat
        rot_true = pin.Quaternion(w, x, y, z).matrix()
        tilt_error = pin.log3(state.base_rotation @ rot_true.T)
        worst_tilt = max(worst_tilt, float(np.linalg.norm(tilt_error)))
        obs = sim.step(sim.q_nominal)
    assert worst_base < 0.01  # [m] < 1 cm standing
    assert worst_com < 0.01  # [m]
    assert worst_tilt < math.radians(0.1)
    # Both feet loaded, the vertical forces carry the robot's weight.
    assert state.contact.all()
    assert state.normal_force.sum() == pytest.approx(robot.mass * GRAVITY, rel=0.02)
    # At rest the measured ZMP is under the COM.
    np.testing.assert_allclose(state.zmp[:2], state.com[:2], atol=0.005)


def test_walking_base_error_and_zmp_vs_contact_force_centre(robot: RobotModel) -> None:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_half_sitting)
    left = data.oMf[robot.sole_frame_id[Side.LEFT]].translation
    com_z = pin.centerOfMass(robot.model, data, robot.q_half_sitting)[2]
    walk = WalkingReference(4, 0.2, (float(left[0]), 0.0), float(com_z))
    log, sim = run_closed_loop(robot, Stabilizer(robot), walk, walk.t_end)
    assert not log.fell
    base_err = np.linalg.norm(np.array(log.base_error), axis=1)
    assert base_err.max() < 0.03  # [m] < 3 cm walking
    assert sim.data.qpos[0] > 0.55  # it did walk (3 x 0.2 m forward, the last step closes)
    zmp_err = np.linalg.norm(np.array(log.zmp_error), axis=1)
    assert len(zmp_err) > 0.9 * len(log.t)
    assert np.percentile(zmp_err, 99) < 0.005  # [m] F/T ZMP = contact pressure centre
    assert zmp_err.max() < 0.01


def test_standing_stabilizer_zmp_matches_contact_centre(robot: RobotModel) -> None:
    log, _ = run_closed_loop(robot, Stabilizer(robot), lambda t: standing_reference(robot, t), 1.0)
    zmp_err = np.linalg.norm(np.array(log.zmp_error), axis=1)
    assert zmp_err.max() < 0.003


def test_invalid_inputs_are_refused_and_change_nothing(robot: RobotModel) -> None:
    est = StateEstimator(robot)
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))
    weight = np.array([0.0, 0.0, robot.mass * GRAVITY / 2])
    w = WrenchSample(weight, np.zeros(3))
    with pytest.raises(InvalidInputError):
        est.update(0.0, q, imu, w, w)  # no reset yet
    est.reset(initial_feet(robot))
    first = est.update(0.0, q, imu, w, w)
    bad_q = q.copy()
    bad_q[3] = math.nan
    for args in (
        (bad_q, imu, w, w),
        (q, ImuSample(np.array([math.nan, 0.0, 0.0, 1.0])), w, w),
        (q, imu, WrenchSample(np.array([0.0, math.inf, 1.0]), np.zeros(3)), w),
        (q[:-1], imu, w, w),
    ):
        with pytest.raises(InvalidInputError):
            est.update(0.005, *args)
    assert est.last is first
    assert first.contact[foot_index(Side.LEFT)] and first.contact[foot_index(Side.RIGHT)]


def test_flight_follows_the_ballistic_com_and_resumes_continuously(robot: RobotModel) -> None:
    """No foot in contact (a hop, a bounce at touchdown): leg odometry has nothing on the
    ground, so the COM follows the flight (horizontal velocity held, vertical under
    gravity) whatever the legs do; when the feet touch down again the estimate goes on
    from there without a jump."""
    dt = 0.005  # [s]
    est = StateEstimator(robot)
    est.reset(initial_feet(robot))
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))
    half = WrenchSample(np.array([0.0, 0.0, robot.mass * GRAVITY / 2]), np.zeros(3))
    none = WrenchSample(np.zeros(3), np.zeros(3))
    t = 0.0
    for _ in range(20):  # standing still: the velocity filter settles at zero
        before = est.update(t, q, imu, half, half)
        t += dt
    hips = [robot.joint_index(f"leg_{s}_2_joint") for s in ("left", "right")]  # hip roll
    n_flight = 10
    for k in range(1, n_flight + 1):  # in the air, both legs swing sideways by 0.1 rad
        q_k = q.copy()
        q_k[hips] += 0.1 * k / n_flight  # [rad]
        flight = est.update(t, q_k, imu, none, none)
        t += dt
        assert not flight.contact.any()
    elapsed = n_flight * dt  # [s]
    np.testing.assert_allclose(flight.com_velocity[:2], before.com_velocity[:2], atol=1e-9)
    assert flight.com_velocity[2] == pytest.approx(before.com_velocity[2] - GRAVITY * elapsed)
    np.testing.assert_allclose(flight.com[:2], before.com[:2], atol=1e-3)  # [m] (v ~ 0)
    # Leg odometry from the last anchored feet would have moved the COM with the legs.
    odometry = StateEstimator(robot)
    odometry.reset(initial_feet(robot))
    odometry.update(0.0, q, imu, half, half)
    q_end = q.copy()
    q_end[hips] += 0.1
    moved = odometry.update(dt, q_end, imu, half, half)
    assert abs(moved.com[1] - before.com[1]) > 0.02  # [m] what the flight must not see
    landed = est.update(t, q_k, imu, half, half)  # touchdown in the swung posture
    assert landed.contact.all()
    step = float(np.linalg.norm(flight.com_velocity)) * dt  # [m] one tick of the flight
    # (+ 0.1 mm: the tilted soles' wrenches accelerate the COM sideways in that tick)
    assert float(np.linalg.norm(landed.com - flight.com)) <= step + 1e-4


DT = 0.005  # [s] control period of the synthetic sequences below


def _weight(robot: RobotModel, fraction: float) -> WrenchSample:
    """A vertical wrench carrying ``fraction`` of the robot's weight (sole frame, flat)."""
    return WrenchSample(np.array([0.0, 0.0, fraction * robot.mass * GRAVITY]), np.zeros(3))


def test_a_sole_rolling_on_its_heel_keeps_the_heel_on_the_ground(robot: RobotModel) -> None:
    """Single support on a sole that pitches toe-up about its heel edge, the centre of
    pressure on that edge (a heel strike, a foot tipping at the end of a push): the whole
    robot turns rigidly about the heel line. The estimate follows the true COM; an anchor
    held at the sole origin (``rolling_contact`` off) carries the origin's motion."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, robot.q_half_sitting)
    sole0 = data.oMf[robot.sole_frame_id[Side.LEFT]].copy()
    base0 = data.oMi[1].copy()  # the free flyer
    com0 = pin.centerOfMass(model, data, robot.q_half_sitting)
    heel_in_sole = np.array([-0.1, 0.0, 0.0])  # [m] the centre of pressure
    heel = sole0.act(heel_in_sole)
    q = robot.half_sitting_joints()
    errors = {}
    for rolling in (True, False):
        est = StateEstimator(robot, replace(EstimatorConfig(), rolling_contact=rolling))
        est.reset(initial_feet(robot))
        worst = 0.0
        for k in range(21):
            pitch = -0.1 * min(k, 10) / 10  # [rad] toe up, then held
            turn = pin.utils.rotate("y", pitch)
            rot_world_base = turn @ base0.rotation
            rot_sole = turn @ sole0.rotation
            force_in_sole = rot_sole.T @ np.array([0.0, 0.0, robot.mass * GRAVITY])
            loaded = WrenchSample(force_in_sole, np.cross(heel_in_sole, force_in_sole))
            quat = pin.Quaternion(rot_world_base).coeffs()  # x, y, z, w
            state = est.update(k * DT, q, ImuSample(quat), loaded, _weight(robot, 0.0))
            true_com = heel + turn @ (com0 - heel)
            worst = max(worst, float(np.linalg.norm(state.com - true_com)))
        errors[rolling] = worst
    assert errors[True] < 1e-6  # [m]
    assert errors[False] > 0.008  # [m] 0.1 rad x 0.1 m of heel: what the roll fixes


def test_settling_and_unloaded_feet_are_not_odometry_anchors(robot: RobotModel) -> None:
    """The robot stands still on its left foot. The right foot touches down carrying half
    the weight while its leg still moves (a sole that bounces or slides for a few ms):
    until it has settled (``odometry_settle_time``) it does not move the base. Later a
    lightly loaded foot (below ``odometry_min_load_fraction``) that slips is ignored the
    same way. The default and an estimator without these rules see the same inputs."""
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))
    hips = {s: robot.joint_index(f"leg_{s}_2_joint") for s in ("left", "right")}  # hip roll
    naive = replace(EstimatorConfig(), odometry_settle_time=0.0, odometry_min_load_fraction=0.0)
    drift = {}
    for name, cfg in (("default", EstimatorConfig()), ("naive", naive)):
        est = StateEstimator(robot, cfg)
        est.reset(initial_feet(robot))
        t = 0.0
        start = est.update(t, q, imu, _weight(robot, 1.0), _weight(robot, 0.0)).base_position
        worst = 0.0
        for k in range(1, 6):  # 25 ms < settle time: right down, its leg still moving
            q_k = q.copy()
            q_k[hips["right"]] += 0.004 * k  # [rad]
            t += DT
            state = est.update(t, q_k, imu, _weight(robot, 0.5), _weight(robot, 0.5))
            worst = max(worst, float(np.linalg.norm(state.base_position - start)))
        assert state.contact.all()
        for _ in range(10):  # settled: both feet still
            t += DT
            settled = est.update(t, q_k, imu, _weight(robot, 0.5), _weight(robot, 0.5))
        for k in range(1, 6):  # the left foot unloads to 5 % and slips
            q_s = q_k.copy()
            q_s[hips["left"]] += 0.004 * k  # [rad]
            t += DT
            state = est.update(t, q_s, imu, _weight(robot, 0.05), _weight(robot, 0.95))
            worst = max(worst, float(np.linalg.norm(state.base_position - settled.base_position)))
        drift[name] = worst
    assert drift["default"] < 1e-4  # [m]
    assert drift["naive"] > 2e-3  # [m] what the rules keep out


def test_an_implausible_odometry_step_is_gated(robot: RobotModel) -> None:
    """One tick of the stance leg's encoders off by 0.05 rad (a glitch) implies a COM
    jump of several m/s. Beyond ``odometry_gate`` from the force-based prediction it is
    not used (for at most ``odometry_gate_time``); with the gate off it enters the
    filter."""
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))
    knee = robot.joint_index("leg_left_4_joint")
    peak = {}
    for gate in (EstimatorConfig().odometry_gate, 0.0):
        est = StateEstimator(robot, replace(EstimatorConfig(), odometry_gate=gate))
        est.reset(initial_feet(robot))
        worst = 0.0
        for k in range(12):
            q_k = q.copy()
            if k == 6:
                q_k[knee] += 0.05  # [rad]
            state = est.update(k * DT, q_k, imu, _weight(robot, 1.0), _weight(robot, 0.0))
            worst = max(worst, float(np.linalg.norm(state.com_velocity[:2])))
        peak[gate] = worst
        assert est.last_innovation < EstimatorConfig().odometry_gate  # back to normal
    assert peak[EstimatorConfig().odometry_gate] < 0.01  # [m/s] (the tilted sole's force)
    assert peak[0.0] > 0.5  # [m/s]


def test_without_a_trusted_foot_the_com_follows_the_measured_ground_force(
    robot: RobotModel,
) -> None:
    """Both feet touch down from a flight and settle: no foot is an odometry anchor yet,
    so the COM velocity integrates Newton's law with the measured ground forces,
    dv = (f_left + f_right) / m dt + g dt."""
    est = StateEstimator(robot)
    est.reset(initial_feet(robot), {Side.LEFT: False, Side.RIGHT: False})
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))
    est.update(0.0, q, imu, _weight(robot, 0.0), _weight(robot, 0.0))  # in the air
    push = np.array([60.0, -30.0, 0.6 * robot.mass * GRAVITY])  # [N] per foot
    wrench = WrenchSample(push, np.zeros(3))
    n = 4  # ticks (20 ms < odometry_settle_time)
    for k in range(1, n + 1):
        state = est.update(k * DT, q, imu, wrench, wrench)
        assert state.contact.all()
    force_in_world = state.foot_force.sum(axis=0)  # [N] (the half-sitting soles' attitude)
    assert force_in_world == pytest.approx(2 * push, abs=0.05 * np.linalg.norm(push))
    expected = (force_in_world / robot.mass - np.array([0.0, 0.0, GRAVITY])) * n * DT
    np.testing.assert_allclose(state.com_velocity, expected, atol=1e-9)

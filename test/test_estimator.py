"""State estimator against MuJoCo ground truth (the estimator only sees joints, IMU, F/T)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from sim_helpers import run_closed_loop, sensors, standing_reference
from walking_fixture import WalkingReference

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import (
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
    assert float(np.linalg.norm(landed.com - flight.com)) <= step + 1e-9

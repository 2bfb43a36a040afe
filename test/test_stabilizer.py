"""Stabilizer in closed loop with the MuJoCo Talos: stand, step in place, walk; bad inputs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from sim_helpers import run_closed_loop, sensors, standing_reference, to_sim_order
from walking_fixture import WalkingReference, steps_landed

from reactive_stepping.params import load_config, replace_config
from reactive_stepping.resources import config_path
from reactive_stepping.stepping.config import StepperConfig
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import ImuSample, WrenchSample
from reactive_stepping.wholebody.robot_model import SOLE_LENGTH, RobotModel, load_talos
from reactive_stepping.wholebody.stabilizer import (
    STATUS_BAD_REFERENCE,
    STATUS_BAD_SENSORS,
    STATUS_NO_REFERENCE,
    STATUS_OK,
    STATUS_STALE_REFERENCE,
    Stabilizer,
    StabilizerConfig,
    clamp_to_polygon,
    convex_hull,
)
from sim_bridge.robot.config import Scenario, load_scenario
from sim_bridge.robot.sim import TalosSim
from sim_bridge.runner import simulate

pytestmark = [pytest.mark.sim]

COM_RMS_LIMIT = 0.02  # [m] COG tracking bound


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_talos()


def walk_reference(robot: RobotModel, n_steps: int, step_length: float) -> WalkingReference:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_half_sitting)
    left = data.oMf[robot.sole_frame_id[Side.LEFT]].translation
    com_z = pin.centerOfMass(robot.model, data, robot.q_half_sitting)[2]
    return WalkingReference(n_steps, step_length, (float(left[0]), 0.0), float(com_z))


def assert_commands_valid(robot: RobotModel, q_des: list[np.ndarray]) -> None:
    q = np.array(q_des)
    assert np.isfinite(q).all()
    assert np.all(q >= robot.joint_lower - 1e-12) and np.all(q <= robot.joint_upper + 1e-12)


@pytest.mark.slow
def test_full_controller_stands_10_s(robot: RobotModel) -> None:
    result = simulate(Scenario(name="stand", duration=10.0, controller="full"), "full")
    summary, sim = result.summary, result.sim
    assert not summary["fell"]
    assert summary["com_tracking_rms"] < COM_RMS_LIMIT
    assert summary["steps_taken"] == 0
    assert abs(summary["distance_travelled"]) < 0.02
    assert sim.clamped_commands == 0  # every command within the joint limits
    assert summary["max_tilt_deg"] < 2.0
    assert summary["stabilizer"]["held"] == 0


def test_steps_in_place(robot: RobotModel) -> None:
    walk = walk_reference(robot, 6, 0.0)
    log, sim = run_closed_loop(robot, Stabilizer(robot), walk, walk.t_end)
    assert not log.fell
    assert steps_landed(walk, log.t[-1]) == 6
    assert log.rms_com_error() < COM_RMS_LIMIT
    assert_commands_valid(robot, log.q_des)
    assert sim.log.max_tilt_deg < 6.0
    assert np.linalg.norm(sim.data.qpos[:2]) < 0.05  # stayed in place


def test_walks_forward_and_ends_near_target(robot: RobotModel) -> None:
    walk = walk_reference(robot, 5, 0.2)  # 4 x 0.2 m, the 5th step closes the feet
    log, sim = run_closed_loop(robot, Stabilizer(robot), walk, walk.t_end)
    assert not log.fell
    assert log.rms_com_error() < COM_RMS_LIMIT
    assert_commands_valid(robot, log.q_des)
    target_x = walk.walk.footsteps[-1].position[0]
    assert abs(sim.data.qpos[0] - target_x) < 0.10  # [m] within 10 cm of the target


@pytest.mark.slow
def test_feedback_keeps_up_a_walk_that_open_loop_ik_falls_from(robot: RobotModel) -> None:
    """11 steps of 0.2 m: kinematic IK alone falls; with the balance feedback it walks 2 m."""
    walk = walk_reference(robot, 11, 0.2)
    open_loop = replace_config(
        StabilizerConfig(),
        {"dcm_gain": 0.0, "com_admittance": 0.0, "foot_damping_gain": 0.0, "torso_gain": 0.0},
    )
    log_ol, _ = run_closed_loop(robot, Stabilizer(robot, open_loop), walk, walk.t_end)
    assert log_ol.fell
    walk = walk_reference(robot, 11, 0.2)
    log, sim = run_closed_loop(robot, Stabilizer(robot), walk, walk.t_end)
    assert not log.fell
    assert log.rms_com_error() < COM_RMS_LIMIT
    assert sim.data.qpos[0] > 1.9  # [m]


def _nominal_walk_error(force_difference_gain: float) -> tuple[float, float, bool]:
    """The grid's walk (0.2 m steps, 0.7 s / 0.1 s supports), no push: the largest
    horizontal trunk error after the first second [m, m/s], and whether it fell."""
    walk = load_scenario("robustness_walk")
    gait = dict(walk.gait or {})
    gait["stabilizer"] = {
        **gait.get("stabilizer", {}),
        "force_difference_gain": force_difference_gain,
    }
    scenario = dataclasses.replace(walk, push=None, gait=gait).with_duration(6.0)
    result = simulate(scenario, "full")
    evaluation = result.controller.evaluation  # type: ignore[union-attr]
    result.sim.close()
    t = np.array(evaluation.t)
    later = t > 1.0  # [s]
    position = np.array(evaluation.trunk_error_position)[later, :2]
    velocity = np.array(evaluation.trunk_error_velocity)[later, :2]
    return float(np.abs(position).max()), float(np.abs(velocity).max()), result.summary["fell"]


def test_force_difference_control_keeps_the_walk_inside_the_dead_zone() -> None:
    """Without the control the trailing foot still carries weight into each single
    support, the robot tips on the stance sole's outer edge and the lateral sway grows
    step by step until the trunk error reaches the dead zone of eq. (38) with no push
    (the planner then compensates a nominal walk); with it the error stays well inside."""
    dead_zone = StepperConfig().compensation
    position, velocity, fell = _nominal_walk_error(StabilizerConfig().force_difference_gain)
    assert not fell
    assert position < 0.8 * dead_zone.position_threshold, position
    assert velocity < 0.8 * dead_zone.velocity_threshold, velocity
    position, velocity, fell = _nominal_walk_error(0.0)
    assert not fell
    beyond_position = position > dead_zone.position_threshold - 1e-3
    assert beyond_position or velocity > dead_zone.velocity_threshold, (position, velocity)


def test_trunk_error_is_desired_minus_measured(robot: RobotModel) -> None:
    sim = TalosSim()
    obs = sim.reset()
    stab = Stabilizer(robot)
    ref = standing_reference(robot)
    out = stab.update(obs.t, *sensors(robot, sim, obs), ref)
    shifted = dataclasses.replace(ref, com_position=ref.com_position + np.array([0.01, -0.02, 0.0]))
    out2 = stab.update(obs.t, *sensors(robot, sim, obs), shifted)
    np.testing.assert_allclose(
        out2.trunk_error.position - out.trunk_error.position, [0.01, -0.02, 0.0], atol=1e-9
    )
    np.testing.assert_allclose(
        out.trunk_error.position, ref.com_position - out.com_measured, atol=1e-12
    )


def test_bad_inputs_hold_the_last_command_and_are_counted(robot: RobotModel) -> None:
    sim = TalosSim()
    obs = sim.reset()
    stab = Stabilizer(robot)
    args = sensors(robot, sim, obs)
    out = stab.update(obs.t, *args, None)
    assert out.diagnostics["status"] == STATUS_NO_REFERENCE
    assert np.isfinite(out.q_des).all()
    ref = standing_reference(robot)
    for _ in range(20):
        ref.t = obs.t
        out = stab.update(obs.t, *sensors(robot, sim, obs), ref)
        assert out.diagnostics["status"] == STATUS_OK
        obs = sim.step(to_sim_order(robot, sim, out.q_des))
    last = out.q_des.copy()
    q, dq, imu, left, right = sensors(robot, sim, obs)
    t = obs.t
    ref.t = t

    nan_imu = dataclasses.replace(imu, orientation=np.array([math.nan, 0.0, 0.0, 1.0]))
    held = stab.update(t, q, dq, nan_imu, left, right, ref)
    assert held.diagnostics["status"] == STATUS_BAD_SENSORS
    np.testing.assert_array_equal(held.q_des, last)

    nan_q = q.copy()
    nan_q[0] = math.nan
    held = stab.update(t, nan_q, dq, imu, left, right, ref)
    assert held.diagnostics["status"] == STATUS_BAD_SENSORS
    np.testing.assert_array_equal(held.q_des, last)

    nan_wrench = dataclasses.replace(left, force=np.array([0.0, 0.0, math.inf]))
    held = stab.update(t, q, dq, imu, nan_wrench, right, ref)
    assert held.diagnostics["status"] == STATUS_BAD_SENSORS
    assert stab.counters["bad_sensors"] == 3

    stale = dataclasses.replace(ref, t=t - 1.0)
    held = stab.update(t, q, dq, imu, left, right, stale)
    assert held.diagnostics["status"] == STATUS_STALE_REFERENCE
    np.testing.assert_array_equal(held.q_des, last)

    bad_ref = dataclasses.replace(ref, com_position=np.array([math.nan, 0.0, 0.9]))
    held = stab.update(t, q, dq, imu, left, right, bad_ref)
    assert held.diagnostics["status"] == STATUS_BAD_REFERENCE
    np.testing.assert_array_equal(held.q_des, last)
    assert stab.counters["stale_reference"] == 2
    assert stab.counters["held"] == 6  # the first no-reference tick + five refusals

    recovered = stab.update(t, q, dq, imu, left, right, ref)
    assert recovered.diagnostics["status"] == STATUS_OK
    assert np.isfinite(recovered.q_des).all()


def test_command_zmp_is_clamped_to_the_support_polygon() -> None:
    square = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float))
    assert len(square) == 4
    np.testing.assert_allclose(clamp_to_polygon(np.array([0.3, 0.4]), square), [0.3, 0.4])
    np.testing.assert_allclose(clamp_to_polygon(np.array([2.0, 0.5]), square), [1.0, 0.5])
    np.testing.assert_allclose(clamp_to_polygon(np.array([-1.0, -2.0]), square), [0.0, 0.0])


@pytest.mark.slow
def test_full_controller_steps_in_place_with_the_reactive_stepper(robot: RobotModel) -> None:
    """The product path: ReactiveStepper (trunk-error feedback on) -> Stabilizer -> MuJoCo."""
    scenario = Scenario(
        name="steps", duration=6.0, controller="full", gait={"n_steps": 6, "step_length": 0.0}
    )
    result = simulate(scenario, "full")
    summary = result.summary
    assert not summary["fell"], f"fell at {summary['fall_time']} s"
    assert summary["steps_taken"] == 6
    assert summary["com_tracking_rms"] < COM_RMS_LIMIT
    assert abs(summary["distance_travelled"]) < 0.05
    assert result.sim.clamped_commands == 0


def test_config_file_matches_the_defaults() -> None:
    cfg = load_config(StabilizerConfig, config_path("stabilizer.yaml"), "stabilizer_node")
    assert cfg == StabilizerConfig()


def test_feedback_signs_move_the_zmp_toward_the_command(robot: RobotModel) -> None:
    """Measured CoP 3 cm behind the command: the COM offset goes back (Caron 2019: the COM
    accelerates less), and the soles pitch toe-down (Kajita 2010) to press the CoP forward."""
    cfg = replace_config(StabilizerConfig(), {"com_admittance": 20.0})
    stab = Stabilizer(robot, cfg)
    ref = standing_reference(robot)
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))  # base_link upright (x, y, z, w)
    fz = robot.mass * 9.81 / 2  # [N] per foot
    cop_x = -0.03  # [m] in the sole frame: behind the sole centre
    # Sole-frame wrench whose centre of pressure is (cop_x, 0): torque_y = -cop_x * fz.
    wrench = WrenchSample(np.array([0.0, 0.0, fz]), np.array([0.0, -cop_x * fz, 0.0]))
    out = None
    for k in range(20):
        ref.t = k * cfg.control_period
        out = stab.update(ref.t, q, np.zeros(robot.n_joints), imu, wrench, wrench, ref)
        assert out.diagnostics["status"] == STATUS_OK
    assert out is not None
    assert out.zmp_measured[0] == pytest.approx(ref.zmp[0] + cop_x, abs=1e-6)
    assert float(out.diagnostics["zmp_cmd_x"]) > out.zmp_measured[0]
    assert float(out.diagnostics["com_offset_x"]) < 0.0
    assert float(out.diagnostics["left_foot_pitch"]) > 0.0  # +pitch about y: toe down
    assert float(out.diagnostics["right_foot_pitch"]) > 0.0
    assert abs(float(out.diagnostics["left_foot_roll"])) < 1e-3


@pytest.mark.parametrize("landed_feet", ["reference", "measured"])
def test_landed_feet_sets_the_support_polygon(robot: RobotModel, landed_feet: str) -> None:
    """A right foot planned 0.1 m behind where it is (a modified step that landed short):
    ``reference`` clamps the commanded ZMP to the planned sole, ``measured`` to the sole
    where the estimator sees it (legs at half-sitting, both feet loaded)."""
    cfg = replace_config(StabilizerConfig(), {"landed_feet": landed_feet})
    stab = Stabilizer(robot, cfg)
    ref = standing_reference(robot)
    q = robot.half_sitting_joints()
    imu = ImuSample(np.array([0.0, 0.0, 0.0, 1.0]))  # upright (x, y, z, w)
    fz = robot.mass * 9.81 / 2  # [N] per foot
    wrench = WrenchSample(np.array([0.0, 0.0, fz]), np.zeros(3))
    dq = np.zeros(robot.n_joints)
    actual_x = float(ref.right_foot.position[0])  # [m]
    stab.update(0.0, q, dq, imu, wrench, wrench, ref)  # estimator anchored at the real feet
    swing = dataclasses.replace(ref, t=0.005)
    swing.right_foot = dataclasses.replace(ref.right_foot, in_contact=False)
    stab.update(swing.t, q, dq, imu, wrench, wrench, swing)  # lift-off releases the latch
    planned_x = actual_x - 0.1  # [m]
    landed = dataclasses.replace(ref, t=0.01, zmp=ref.zmp - np.array([1.0, 0.0, 0.0]))
    landed.right_foot = dataclasses.replace(
        ref.right_foot, position=ref.right_foot.position - np.array([0.1, 0.0, 0.0])
    )
    out = stab.update(landed.t, q, dq, imu, wrench, wrench, landed)  # ZMP asked 1 m behind
    assert out.diagnostics["status"] == STATUS_OK
    back_edge = 0.5 * SOLE_LENGTH - cfg.zmp_margin  # [m] sole centre to shrunk back edge
    sole_x = actual_x if landed_feet == "measured" else planned_x
    assert float(out.diagnostics["zmp_cmd_x"]) == pytest.approx(sole_x - back_edge, abs=2e-3)

"""Whole-body IK: task Jacobians vs finite differences, convergence, limits, QP optimality."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest

from reactive_stepping.params import replace_config
from reactive_stepping.types import Side
from reactive_stepping.wholebody.ik import (
    IkConfig,
    IkProblem,
    IkTargets,
    WholeBodyIk,
    build_ik_qp,
    solve_ik_qp,
    task_terms,
)
from reactive_stepping.wholebody.robot_model import BASE_NQ, RobotModel, load_talos

EPS = 1e-7  # [rad] or [m] finite-difference step


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return load_talos()


def perturbed_configuration(
    robot: RobotModel, rng: np.random.Generator, scale: float
) -> np.ndarray:
    """Half-sitting with the base moved and the leg/torso joints perturbed (inside limits)."""
    q = robot.q_half_sitting.copy()
    dv = np.zeros(robot.nv)
    dv[:6] = rng.uniform(-scale, scale, 6)
    q = pin.integrate(robot.model, q, dv)
    joints = robot.joint_indices(("leg_", "torso_"))
    q[BASE_NQ + joints] += rng.uniform(-scale, scale, joints.size)
    q[BASE_NQ:] = np.clip(q[BASE_NQ:], robot.joint_lower + 0.01, robot.joint_upper - 0.01)
    return q


def task_values(robot: RobotModel, q: np.ndarray) -> dict[str, np.ndarray]:
    """COM, sole positions and the rotations of soles and torso at q."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    out = {"com": pin.centerOfMass(robot.model, data, q)}
    for side in Side:
        pose = data.oMf[robot.sole_frame_id[side]]
        out[f"{side.value}_foot_position"] = pose.translation.copy()
        out[f"{side.value}_foot_orientation"] = pose.rotation.copy()
    out["torso_orientation"] = data.oMf[robot.torso_frame_id].rotation.copy()
    out["posture"] = q[BASE_NQ:].copy()
    return out


def targets_at(robot: RobotModel, q: np.ndarray) -> IkTargets:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return IkTargets(
        com_in_world=pin.centerOfMass(robot.model, data, q),
        foot_to_world={s: data.oMf[robot.sole_frame_id[s]].copy() for s in Side},
        torso_rotation=data.oMf[robot.torso_frame_id].rotation.copy(),
        posture=q[BASE_NQ:].copy(),
    )


def test_task_jacobians_match_finite_differences(robot: RobotModel) -> None:
    rng = np.random.default_rng(0)
    problem = IkProblem(robot)
    q = perturbed_configuration(robot, rng, 0.2)
    terms = {t.name: t for t in task_terms(problem, q, targets_at(robot, q))}
    base = task_values(robot, q)
    for col, v_index in enumerate(problem.free_v):
        dv = np.zeros(robot.nv)
        dv[v_index] = EPS
        moved = task_values(robot, pin.integrate(robot.model, q, dv))
        for name, term in terms.items():
            if name.endswith("orientation"):
                # World-frame angular displacement: log3(R(q + dv) R(q)^T) / eps.
                fd = pin.log3(moved[name] @ base[name].T) / EPS
            elif name == "posture":
                fd = (moved[name] - base[name])[problem.free_joints] / EPS
            else:
                fd = (moved[name] - base[name]) / EPS
            np.testing.assert_allclose(
                term.jacobian[:, col], fd, atol=2e-5, err_msg=f"{name}, column {col}"
            )


def weighted_cost(problem: IkProblem, q: np.ndarray, targets: IkTargets) -> float:
    return sum(t.weight * float(t.error @ t.error) for t in task_terms(problem, q, targets))


def test_error_decreases_every_iteration_and_converges(robot: RobotModel) -> None:
    rng = np.random.default_rng(1)
    for trial in range(3):
        q_goal = perturbed_configuration(robot, rng, 0.15)
        targets = targets_at(robot, q_goal)  # reachable: all tasks agree at q_goal
        ik = WholeBodyIk(robot, IkConfig(iterations=1))
        costs = [weighted_cost(ik.problem, ik.q, targets)]
        for _ in range(15):
            ik.iterate(targets)
            costs.append(weighted_cost(ik.problem, ik.q, targets))
        floor = 1e-10  # solver tolerance (eps_abs 1e-9 on dv) bounds the attainable cost
        for before, after in itertools.pairwise(costs):
            assert after < before or max(before, after) < floor, f"trial {trial}: {costs}"
        assert costs[3] < 1e-4 * costs[0], f"trial {trial}: not Gauss-Newton fast: {costs}"
        assert costs[-1] < floor
        errors = ik.task_errors(targets)
        assert errors["com"] < 1e-6, errors
        for side in Side:
            assert errors[f"{side.value}_foot_position"] < 1e-6, errors
            assert errors[f"{side.value}_foot_orientation"] < 1e-6, errors
        assert errors["torso_orientation"] < 1e-6, errors


def test_joint_limits_respected_on_unreachable_target(robot: RobotModel) -> None:
    """Posture targets beyond the limits: joints stop on the margin-shrunk bounds."""
    cfg = replace_config(
        IkConfig(),
        {
            "com_weight": 0.0,
            "foot_position_weight": 0.0,
            "foot_orientation_weight": 0.0,
            "torso_weight": 0.0,
            "posture_weight": 1.0,
        },
    )
    ik = WholeBodyIk(robot, cfg)
    q0 = robot.q_half_sitting
    targets = targets_at(robot, q0)
    posture = robot.half_sitting_joints()
    knee = robot.joint_index("leg_left_4_joint")  # limits [0, 2.618] rad
    hip = robot.joint_index("leg_right_3_joint")  # limits [-2.095, 0.7] rad
    posture[knee] = -0.5  # below the lower limit
    posture[hip] = 1.5  # above the upper limit
    targets.posture = posture
    for _ in range(40):
        ik.iterate(targets)
        joints = ik.q[BASE_NQ:]
        assert np.all(joints >= robot.joint_lower - 1e-9)
        assert np.all(joints <= robot.joint_upper + 1e-9)
    margin = cfg.limit_margin
    assert ik.q[BASE_NQ + knee] == pytest.approx(robot.joint_lower[knee] + margin, abs=1e-6)
    assert ik.q[BASE_NQ + hip] == pytest.approx(robot.joint_upper[hip] - margin, abs=1e-6)


def test_com_too_high_keeps_every_joint_inside_its_limits(robot: RobotModel) -> None:
    """A COM 15 cm above half-sitting is out of reach: the legs straighten within limits."""
    targets = targets_at(robot, robot.q_half_sitting)
    targets.com_in_world = targets.com_in_world + np.array([0.0, 0.0, 0.15])
    targets.posture = None
    ik = WholeBodyIk(robot)
    start = ik.task_errors(targets)["com"]
    for _ in range(40):
        ik.iterate(targets)
        joints = ik.q[BASE_NQ:]
        assert np.all(joints >= robot.joint_lower - 1e-9)
        assert np.all(joints <= robot.joint_upper + 1e-9)
    end = ik.task_errors(targets)["com"]
    assert 0.02 < end < start  # rose as far as the straightening legs allow


def test_qp_solution_is_the_unconstrained_optimum_when_no_bound_is_active(
    robot: RobotModel,
) -> None:
    rng = np.random.default_rng(2)
    problem = IkProblem(robot)
    q = perturbed_configuration(robot, rng, 0.05)
    targets = targets_at(robot, perturbed_configuration(robot, rng, 0.02))
    qp, _ = build_ik_qp(problem, q, targets)
    ik = WholeBodyIk(robot)
    x = solve_ik_qp(ik.solver, qp)
    closed_form = np.linalg.solve(qp.hessian, -qp.gradient)
    assert np.all(closed_form > qp.lower) and np.all(closed_form < qp.upper)
    np.testing.assert_allclose(x, closed_form, atol=1e-7)
    # Warm-started second solve of a changed problem: KKT stationarity H x + g = 0.
    dv = np.zeros(robot.nv)
    dv[problem.free_v] = x
    qp2, _ = build_ik_qp(problem, pin.integrate(robot.model, q, dv), targets)
    x2 = solve_ik_qp(ik.solver, qp2)
    np.testing.assert_allclose(qp2.hessian @ x2 + qp2.gradient, 0.0, atol=1e-6)


def test_active_bounds_satisfy_kkt(robot: RobotModel) -> None:
    """With a tight step bound the QP solution is the box-constrained optimum (KKT signs)."""
    rng = np.random.default_rng(3)
    problem = IkProblem(robot, replace_config(IkConfig(), {"joint_step_max": 1e-3}))
    q = robot.q_half_sitting.copy()
    targets = targets_at(robot, perturbed_configuration(robot, rng, 0.2))
    qp, _ = build_ik_qp(problem, q, targets)
    x = solve_ik_qp(WholeBodyIk(robot, problem.config).solver, qp)
    grad = qp.hessian @ x + qp.gradient
    tol = 1e-6
    at_lower = x <= qp.lower + tol
    at_upper = x >= qp.upper - tol
    free = ~(at_lower | at_upper)
    assert at_lower.any() or at_upper.any()
    np.testing.assert_allclose(grad[free], 0.0, atol=1e-5)
    assert np.all(grad[at_lower] >= -1e-5)  # pushing further down would lower the cost
    assert np.all(grad[at_upper] <= 1e-5)
    assert np.all(x >= qp.lower - tol) and np.all(x <= qp.upper + tol)

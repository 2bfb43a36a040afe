"""Whole-body inverse kinematics: COM, both soles (6D), torso attitude, posture; a small QP.

Differential IK in the style of stephane-caron/pink: at configuration q, every
task i has an error e_i (target minus current, world frame) and a Jacobian J_i
(d e_i = -J_i dv, J_i in LOCAL_WORLD_ALIGNED coordinates); one iteration solves

    min_dv  sum_i w_i |J_i dv - e_i|^2 + lambda |dv|^2
    s.t.    q_lower - q <= dv_joints <= q_upper - q,  |dv_joints| <= step_max

and integrates q <- q (+) dv on the configuration manifold (pinocchio.integrate).
The decision vector holds the free-flyer (6) and the leg and torso joints; the
arms, grippers and head are held at their posture (not decision variables), so
the QP stays at 20 variables.

The IK runs open loop on its own configuration: the base is where the soles
put it, not where the robot is; balance feedback enters through the targets
(:mod:`reactive_stepping.wholebody.stabilizer`). :func:`build_ik_qp` builds the problem
(:func:`build_ik_qp_in_place`, the per-tick path, into arrays allocated once),
:func:`solve_ik_qp` solves it with proxsuite's dense solver, one object updated
in place and warm-started from the previous solution after the first solve.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import proxsuite

from reactive_stepping.errors import InvalidInputError, SolverError
from reactive_stepping.params import param
from reactive_stepping.types import Side
from reactive_stepping.wholebody.robot_model import (
    BASE_NQ,
    BASE_NV,
    LEG_JOINT_PREFIXES,
    TORSO_JOINT_PREFIX,
    RobotModel,
)

LOG = logging.getLogger(__name__)

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
BASE_STEP_MAX = 0.2  # [m] and [rad]: bound on one iteration's base displacement
QP_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass(frozen=True)
class IkConfig:
    """Weights and limits of the whole-body IK."""

    com_weight: float = param(
        100.0, unit="1/m^2", description="weight of the COM task", low=0.0, high=1e6
    )
    foot_position_weight: float = param(
        1000.0, unit="1/m^2", description="weight of each sole's position task", low=0.0, high=1e6
    )
    foot_orientation_weight: float = param(
        100.0,
        unit="1/rad^2",
        description="weight of each sole's orientation task",
        low=0.0,
        high=1e6,
    )
    torso_weight: float = param(
        10.0, unit="1/rad^2", description="weight of the torso attitude task", low=0.0, high=1e6
    )
    posture_weight: float = param(
        1e-2,
        unit="1/rad^2",
        description="weight of the half-sitting regularizer",
        low=0.0,
        high=1e6,
    )
    damping: float = param(
        1e-6, unit="", description="Levenberg-Marquardt damping lambda on dv", low=0.0, high=1.0
    )
    iterations: int = param(
        1,
        description="IK iterations per control tick (warm start: the previous tick's solution)",
        low=1,
        high=50,
    )
    joint_step_max: float = param(
        0.1, unit="rad", description="largest joint change of one iteration", low=1e-4, high=1.0
    )
    limit_margin: float = param(
        1e-3, unit="rad", description="distance kept from the joint limits", low=0.0, high=0.1
    )


@dataclass
class IkTargets:
    """Targets of the IK tasks, all in the world frame.

    Attributes:
        com_in_world: COM position [m], (3,).
        foot_to_world: Side -> sole pose (pin.SE3).
        torso_rotation: Torso attitude, rotation matrix (3, 3).
        posture: Joint vector (n_joints,) of the regularizer [rad]; None = half-sitting.
    """

    com_in_world: np.ndarray
    foot_to_world: dict[Side, pin.SE3]
    torso_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    posture: np.ndarray | None = None


@dataclass
class TaskTerm:
    """One linearized task: error e [m or rad], Jacobian J restricted to the decision vector."""

    name: str
    error: np.ndarray
    jacobian: np.ndarray
    weight: float


@dataclass
class IkQp:
    """min 1/2 x'Hx + g'x  s.t.  lower <= x <= upper (x = dv restricted to the free indices)."""

    hessian: np.ndarray
    gradient: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class IkProblem:
    """Model, scratch data and index sets shared by building and solving."""

    def __init__(self, robot: RobotModel, config: IkConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else IkConfig()
        self.data = robot.model.createData()
        joints = robot.joint_indices((*LEG_JOINT_PREFIXES, TORSO_JOINT_PREFIX))
        self.free_joints = joints  # indices in joint vectors
        self.free_v = np.concatenate([np.arange(BASE_NV), BASE_NV + joints])  # indices in v
        self.n = int(self.free_v.size)
        self.free_q = BASE_NQ + joints  # indices in q
        # Columns of the free velocities in full Jacobians: a slice (a view, no copy) when
        # they are contiguous, as for Talos (base, legs, torso come first).
        contiguous = bool(np.array_equal(self.free_v, np.arange(self.n)))
        self.free_columns: slice | np.ndarray = slice(0, self.n) if contiguous else self.free_v
        cfg = self.config
        self.q_lower = robot.joint_lower[joints] + cfg.limit_margin
        self.q_upper = robot.joint_upper[joints] - cfg.limit_margin
        self.posture_selection = np.zeros((joints.size, self.n))
        self.posture_selection[np.arange(joints.size), BASE_NV + np.arange(joints.size)] = 1.0
        self.half_sitting = robot.half_sitting_joints()
        # Row weights of the stacked tasks, in the order task_terms() returns them.
        row_weights = [(3, cfg.com_weight)]
        row_weights += [(3, cfg.foot_position_weight), (3, cfg.foot_orientation_weight)] * 2
        row_weights += [(3, cfg.torso_weight), (joints.size, cfg.posture_weight)]
        self.row_weight = np.concatenate([np.full(k, w) for k, w in row_weights])
        self.diag = np.diag_indices(self.n)
        # Joint slices of q and of joint vectors when the free joints are contiguous (Talos).
        j0, j1 = int(joints[0]), int(joints[-1]) + 1
        contiguous_joints = bool(np.array_equal(joints, np.arange(j0, j1)))
        self.joint_slice: slice | np.ndarray = slice(j0, j1) if contiguous_joints else joints
        self.q_slice: slice | np.ndarray = (
            slice(BASE_NQ + j0, BASE_NQ + j1) if contiguous_joints else self.free_q
        )
        # Scratch of the in-place build (build_ik_qp_in_place): stacked task rows in the
        # order of task_terms(), the QP data proxsuite reads. Nothing allocated per tick.
        self.n_rows = int(self.row_weight.size)
        self.n_task_rows = self.n_rows - int(joints.size)  # COM, soles, torso (18)
        self.jac = np.zeros((self.n_rows, self.n))
        self.jac[self.n_task_rows :] = self.posture_selection
        self.err = np.zeros(self.n_rows)
        self.wjac_t = np.zeros((self.n, self.n_task_rows))
        self.task_row_weight = self.row_weight[: self.n_task_rows].copy()
        # The posture rows are a constant selection S: their part of the Hessian,
        # w_p S^T S, and the damping lambda I are constant (added once per build).
        self.hessian_const = cfg.posture_weight * (
            self.posture_selection.T @ self.posture_selection
        )
        self.hessian_const[self.diag] += cfg.damping
        self.qp = IkQp(
            np.zeros((self.n, self.n)), np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)
        )
        self.qp.lower[:BASE_NV] = -BASE_STEP_MAX
        self.qp.upper[:BASE_NV] = BASE_STEP_MAX
        self.lim = np.zeros(int(joints.size))  # scratch of the bounds [rad]
        self.dv = np.zeros(robot.nv)  # full-size step of one iteration


TASK_ROWS = (  # task name, first row, last row + 1 in the stacked problem (posture: the rest)
    ("com", 0, 3),
    ("left_foot_position", 3, 6),
    ("left_foot_orientation", 6, 9),
    ("right_foot_position", 9, 12),
    ("right_foot_orientation", 12, 15),
    ("torso_orientation", 15, 18),
)


def fill_tasks(problem: IkProblem, q: np.ndarray, targets: IkTargets) -> None:
    """Errors and Jacobians of every task at q, written into ``problem.err`` / ``problem.jac``.

    One kinematics pass: computeJointJacobians (joint placements and Jacobians),
    the placements of the three task frames only, one jacobianCenterOfMass
    (which also sets data.com[0]) and the frame Jacobians read from the joint
    Jacobians (getFrameJacobian, no recomputation). Row layout: :data:`TASK_ROWS`,
    then the posture rows (whose Jacobian, a constant selection, is set once).
    """
    robot, data = problem.robot, problem.data
    model = robot.model
    jac, err = problem.jac, problem.err
    cols = problem.free_columns
    pin.computeJointJacobians(model, data, q)
    jac[0:3] = pin.jacobianCenterOfMass(model, data, False)[:, cols]
    np.subtract(targets.com_in_world, data.com[0], out=err[0:3])
    row = 3
    for side in (Side.LEFT, Side.RIGHT):  # the order of TASK_ROWS
        fid = robot.sole_frame_id[side]
        pose = pin.updateFramePlacement(model, data, fid)
        target = targets.foot_to_world[side]
        jac[row : row + 6] = pin.getFrameJacobian(model, data, fid, LWA)[:, cols]
        np.subtract(target.translation, pose.translation, out=err[row : row + 3])
        err[row + 3 : row + 6] = pin.log3(target.rotation @ pose.rotation.T)
        row += 6
    fid = robot.torso_frame_id
    pose = pin.updateFramePlacement(model, data, fid)
    jac[15:18] = pin.getFrameJacobian(model, data, fid, LWA)[3:, cols]
    err[15:18] = pin.log3(np.asarray(targets.torso_rotation) @ pose.rotation.T)
    posture = targets.posture if targets.posture is not None else problem.half_sitting
    np.subtract(posture[problem.joint_slice], q[problem.q_slice], out=err[problem.n_task_rows :])


def task_terms(problem: IkProblem, q: np.ndarray, targets: IkTargets) -> list[TaskTerm]:
    """Errors and Jacobians (restricted to the free velocity indices) of every task at q.

    Errors are target minus current: COM and sole positions in world
    coordinates [m]; orientations as log3(R_target R^T), a world-frame rotation
    vector [rad]; the posture as joint differences [rad]. Each Jacobian maps dv
    to the first-order change of the current value (so e(q (+) dv) ~ e - J dv).
    The terms hold copies (the problem's scratch is overwritten by the next call).
    """
    cfg = problem.config
    fill_tasks(problem, q, targets)
    jac, err = problem.jac, problem.err
    weights = {
        "com": cfg.com_weight,
        "torso_orientation": cfg.torso_weight,
    }
    terms = []
    for name, a, b in TASK_ROWS:
        if name.endswith("foot_position"):
            weight = cfg.foot_position_weight
        elif name.endswith("foot_orientation"):
            weight = cfg.foot_orientation_weight
        else:
            weight = weights[name]
        terms.append(TaskTerm(name, err[a:b].copy(), jac[a:b].copy(), weight))
    rows = problem.n_task_rows
    terms.append(TaskTerm("posture", err[rows:].copy(), jac[rows:].copy(), cfg.posture_weight))
    return terms


def build_ik_qp_in_place(problem: IkProblem, q: np.ndarray, targets: IkTargets) -> IkQp:
    """The QP of one IK iteration at q, written into ``problem.qp`` (no allocation of matrices).

    H = J^T W J + lambda I and g = -J^T W e over the stacked tasks (the
    Gauss-Newton normal equations of the weighted least squares, as in pink);
    the posture rows (a selection S) give the constant w_p S^T S of
    ``hessian_const`` and -w_p S^T e_p of the gradient.
    """
    cfg = problem.config
    fill_tasks(problem, q, targets)
    qp = problem.qp
    rows = problem.n_task_rows
    jac_task = problem.jac[:rows]
    wjac_t = problem.wjac_t
    np.multiply(jac_task.T, problem.task_row_weight, out=wjac_t)  # J^T W (task rows)
    np.matmul(wjac_t, jac_task, out=qp.hessian)
    qp.hessian += problem.hessian_const
    np.matmul(wjac_t, problem.err[:rows], out=qp.gradient)
    qp.gradient[BASE_NV:] += cfg.posture_weight * problem.err[rows:]  # S^T W_p e_p
    np.negative(qp.gradient, out=qp.gradient)
    # Joint limits and step bound; a joint already beyond a limit may only move back.
    qj = q[problem.q_slice]
    lim = problem.lim
    np.subtract(problem.q_lower, qj, out=lim)
    np.maximum(lim, -cfg.joint_step_max, out=lim)
    np.minimum(lim, 0.0, out=qp.lower[BASE_NV:])
    np.subtract(problem.q_upper, qj, out=lim)
    np.minimum(lim, cfg.joint_step_max, out=lim)
    np.maximum(lim, 0.0, out=qp.upper[BASE_NV:])
    return qp


def build_ik_qp(
    problem: IkProblem, q: np.ndarray, targets: IkTargets
) -> tuple[IkQp, list[TaskTerm]]:
    """The QP of one IK iteration at configuration q, and the task terms it was built from.

    Returns copies, independent of later builds (the controller's per-tick path
    is :func:`build_ik_qp_in_place`).
    """
    qp = build_ik_qp_in_place(problem, q, targets)
    terms = task_terms(problem, q, targets)
    return (
        IkQp(qp.hessian.copy(), qp.gradient.copy(), qp.lower.copy(), qp.upper.copy()),
        terms,
    )


class IkSolver:
    """proxsuite dense QP of fixed size n with box constraints, warm-started after one solve."""

    def __init__(self, n: int, eps_abs: float = 1e-9) -> None:
        self._n = n
        self._qp = proxsuite.proxqp.dense.QP(n, 0, 0, True)
        self._qp.settings.eps_abs = eps_abs
        self._qp.settings.verbose = False
        self._initialized = False
        self.solves = 0
        self.failures = 0

    def reset(self) -> None:
        """Forget the previous solution (next solve is cold)."""
        self._qp = proxsuite.proxqp.dense.QP(self._n, 0, 0, True)
        self._qp.settings.eps_abs = 1e-9
        self._qp.settings.verbose = False
        self._initialized = False


def solve_ik_qp(solver: IkSolver, qp: IkQp) -> np.ndarray:
    """Solve one IK QP; raises :class:`SolverError` if proxsuite does not converge."""
    p = solver._qp
    if not solver._initialized:
        p.init(qp.hessian, qp.gradient, None, None, None, None, None, qp.lower, qp.upper)
        # Warm start must be set after the first solve (setting it before segfaults).
        p.solve()
        p.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        solver._initialized = True
    else:
        p.update(H=qp.hessian, g=qp.gradient, l_box=qp.lower, u_box=qp.upper)
        p.solve()
    solver.solves += 1
    status = p.results.info.status
    x = np.array(p.results.x)
    if status != QP_SOLVED or not np.isfinite(x).all():
        solver.failures += 1
        solver.reset()
        raise SolverError(f"IK QP not solved: {status}", status=str(status))
    return x


@dataclass
class IkResult:
    """Outcome of one tick of IK iterations."""

    q: np.ndarray
    errors: dict[str, float]  # task name -> |e| after the last iteration [m or rad]
    iterations: int


class WholeBodyIk:
    """Open-loop whole-body IK holding its own configuration between ticks."""

    def __init__(self, robot: RobotModel, config: IkConfig | None = None) -> None:
        self.problem = IkProblem(robot, config)
        self.solver = IkSolver(self.problem.n)
        self.q = robot.q_half_sitting.copy()

    @property
    def robot(self) -> RobotModel:
        """The robot model."""
        return self.problem.robot

    def reset(self, q: np.ndarray) -> None:
        """Restart from configuration q (nq,)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not np.isfinite(q).all():
            raise InvalidInputError("q", q.shape, f"expected {self.robot.nq} finite values")
        self.q = q.copy()
        self.q[3:BASE_NQ] /= np.linalg.norm(self.q[3:BASE_NQ])
        self.solver.reset()

    def iterate(self, targets: IkTargets) -> tuple[np.ndarray, list[TaskTerm]]:
        """One QP iteration from the current configuration; returns dv (free indices) and terms."""
        terms = task_terms(self.problem, self.q, targets)
        return self.step(targets), terms

    def step(self, targets: IkTargets) -> np.ndarray:
        """One QP iteration (the per-tick path: no task terms); returns dv (free indices)."""
        problem = self.problem
        qp = build_ik_qp_in_place(problem, self.q, targets)
        dv_free = solve_ik_qp(self.solver, qp)
        dv = problem.dv
        dv[problem.free_columns] = dv_free
        self.q = pin.integrate(self.robot.model, self.q, dv)
        return dv_free

    def solve(
        self, targets: IkTargets, iterations: int | None = None, *, report_errors: bool = True
    ) -> IkResult:
        """Run the configured number of iterations; returns the new configuration.

        On a QP failure the configuration of the last successful iteration is
        kept (and the failure counted in ``solver.failures``). ``report_errors``
        False skips the final task evaluation (saves one kinematics pass).
        """
        n_iter = self.problem.config.iterations if iterations is None else iterations
        done = 0
        for _ in range(n_iter):
            try:
                self.step(targets)
            except SolverError as exc:
                LOG.warning("IK iteration failed, keeping the last configuration: %s", exc)
                break
            done += 1
        errors = self.task_errors(targets) if report_errors else {}
        return IkResult(self.q.copy(), errors, done)

    def task_errors(self, targets: IkTargets) -> dict[str, float]:
        """Norm of every task error at the current configuration."""
        return {
            t.name: float(np.linalg.norm(t.error))
            for t in task_terms(self.problem, self.q, targets)
        }

    def joint_command(self) -> np.ndarray:
        """Joint vector (n_joints,) of the current configuration, clipped to the limits."""
        return self.robot.clamp_joints(self.q[BASE_NQ:])

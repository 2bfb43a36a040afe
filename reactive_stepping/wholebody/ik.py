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
(:mod:`reactive_stepping.wholebody.stabilizer`). :func:`build_ik_qp` builds the problem,
:func:`solve_ik_qp` solves it with proxsuite's dense solver, called directly
and warm-started from the previous solution after the first solve.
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


def task_terms(problem: IkProblem, q: np.ndarray, targets: IkTargets) -> list[TaskTerm]:
    """Errors and Jacobians (restricted to the free velocity indices) of every task at q.

    Errors are target minus current: COM and sole positions in world
    coordinates [m]; orientations as log3(R_target R^T), a world-frame rotation
    vector [rad]; the posture as joint differences [rad]. Each Jacobian maps dv
    to the first-order change of the current value (so e(q (+) dv) ~ e - J dv).
    """
    robot, data, cfg = problem.robot, problem.data, problem.config
    model = robot.model
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    cols = problem.free_columns
    terms: list[TaskTerm] = []

    com_jac = pin.jacobianCenterOfMass(model, data, False)
    terms.append(
        TaskTerm(
            "com", np.asarray(targets.com_in_world) - data.com[0], com_jac[:, cols], cfg.com_weight
        )
    )
    for side in Side:
        fid = robot.sole_frame_id[side]
        pose = data.oMf[fid]
        target = targets.foot_to_world[side]
        jac = pin.getFrameJacobian(model, data, fid, LWA)[:, cols]
        terms.append(
            TaskTerm(
                f"{side.value}_foot_position",
                target.translation - pose.translation,
                jac[:3],
                cfg.foot_position_weight,
            )
        )
        terms.append(
            TaskTerm(
                f"{side.value}_foot_orientation",
                pin.log3(target.rotation @ pose.rotation.T),
                jac[3:],
                cfg.foot_orientation_weight,
            )
        )
    fid = robot.torso_frame_id
    jac = pin.getFrameJacobian(model, data, fid, LWA)[3:, cols]
    terms.append(
        TaskTerm(
            "torso_orientation",
            pin.log3(np.asarray(targets.torso_rotation) @ data.oMf[fid].rotation.T),
            jac,
            cfg.torso_weight,
        )
    )
    posture = targets.posture if targets.posture is not None else problem.half_sitting
    joints = problem.free_joints
    terms.append(
        TaskTerm(
            "posture",
            posture[joints] - q[problem.free_q],
            problem.posture_selection,
            cfg.posture_weight,
        )
    )
    return terms


def build_ik_qp(
    problem: IkProblem, q: np.ndarray, targets: IkTargets
) -> tuple[IkQp, list[TaskTerm]]:
    """The QP of one IK iteration at configuration q, and the task terms it was built from."""
    cfg = problem.config
    terms = task_terms(problem, q, targets)
    jac = np.vstack([t.jacobian for t in terms])
    err = np.concatenate([t.error for t in terms])
    wjac_t = jac.T * problem.row_weight  # J^T W
    hessian = wjac_t @ jac
    hessian[problem.diag] += cfg.damping
    gradient = -(wjac_t @ err)
    qj = q[problem.free_q]
    lower = np.empty(problem.n)
    upper = np.empty(problem.n)
    lower[:BASE_NV] = -BASE_STEP_MAX
    upper[:BASE_NV] = BASE_STEP_MAX
    # Joint limits and step bound; a joint already beyond a limit may only move back.
    lower[BASE_NV:] = np.minimum(np.maximum(problem.q_lower - qj, -cfg.joint_step_max), 0.0)
    upper[BASE_NV:] = np.maximum(np.minimum(problem.q_upper - qj, cfg.joint_step_max), 0.0)
    return IkQp(hessian, gradient, lower, upper), terms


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
    if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED or not np.isfinite(x).all():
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
        qp, terms = build_ik_qp(self.problem, self.q, targets)
        dv_free = solve_ik_qp(self.solver, qp)
        dv = np.zeros(self.robot.nv)
        dv[self.problem.free_v] = dv_free
        self.q = pin.integrate(self.robot.model, self.q, dv)
        return dv_free, terms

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
                self.iterate(targets)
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

"""The analysis solver of the footstep QP: closed form (32), proxsuite, soft retry, fallback.

Not the planner's per-tick path (that is :class:`reactive_stepping.footstep.elastic.
FootstepSolver`, one elastic solve): :func:`solve_footstep_qp` solves eq. (31) as
posed (closed form when no bound is active, proxsuite otherwise), retries an
infeasible problem with soft ZMP bounds (:func:`soften_footstep_qp`) and falls back
to clamped footsteps. The tests use it as the reference the production solve is
compared with.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from proxsuite import proxqp

from reactive_stepping.errors import InvalidInputError, SolverError
from reactive_stepping.footstep.config import FootstepQPConfig
from reactive_stepping.footstep.qp import (
    BOUND_TOL,
    N_PLANES,
    FootstepQP,
    FootstepSolution,
    FootstepStatus,
    QPMatrices,
    clamp_footsteps,
    solution_of,
    solve_closed_form,
    solve_fixed_footsteps,
)

log = logging.getLogger(__name__)

INF = math.inf
WARNING_PERIOD = 1.0  # [s] at most one QP-failure warning per period
MAX_INNER_ITER = 30  # [-] proxsuite inner iterations per outer one (default 1500)
INFEASIBILITY_EPS = 1e-9  # [-] proxsuite primal/dual infeasibility thresholds


class _ProxsuiteSlot:
    """One proxsuite dense QP object and its warm-start memory.

    Re-created when the problem dimensions change. WARM_START_WITH_PREVIOUS_RESULT
    is set only after the first successful solve (setting it before the first
    solve segfaults).
    """

    def __init__(self, config: FootstepQPConfig) -> None:
        self.config = config
        self.qp: proxqp.dense.QP | None = None
        self.dims: tuple[int, int, int] = (0, 0, 0)
        self.warm = False

    def reset(self) -> None:
        """Forget the solver (next solve starts cold)."""
        self.qp = None
        self.dims = (0, 0, 0)
        self.warm = False

    def _prepare(self, qp: QPMatrices) -> proxqp.dense.QP:
        dims = (qp.H.shape[0], qp.A_eq.shape[0], qp.C_in.shape[0])
        if self.qp is not None and dims == self.dims:
            self.qp.update(
                H=qp.H,
                g=qp.g,
                A=qp.A_eq,
                b=qp.b_eq,
                C=qp.C_in,
                l=qp.l_in,
                u=qp.u_in,
                l_box=qp.lb,
                u_box=qp.ub,
                update_preconditioner=True,
            )
            return self.qp
        solver = proxqp.dense.QP(dims[0], dims[1], dims[2], True, proxqp.dense.HessianType.Dense)
        solver.settings.eps_abs = self.config.eps_abs
        solver.settings.eps_rel = 0.0
        # The equality rows carry e^(omega T) factors: the default infeasibility threshold
        # (1e-4) declares feasible problems infeasible after a few iterations.
        solver.settings.eps_primal_inf = INFEASIBILITY_EPS
        solver.settings.eps_dual_inf = INFEASIBILITY_EPS
        solver.settings.max_iter = self.config.max_iter
        solver.settings.max_iter_in = MAX_INNER_ITER  # bounded time per tick, even when failing
        solver.settings.verbose = False
        solver.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        solver.init(qp.H, qp.g, qp.A_eq, qp.b_eq, qp.C_in, qp.l_in, qp.u_in, qp.lb, qp.ub)
        self.qp = solver
        self.dims = dims
        self.warm = False
        return solver

    def solve(self, qp: QPMatrices) -> tuple[np.ndarray | None, int, str]:
        """Run proxsuite on ``qp``; returns (x or None, iterations, status text).

        A warm-started solve that fails is retried once from a cold start (a warm
        start far from the new optimum can end in a false infeasibility verdict).
        """
        warm = self.warm
        x, iters, status = self._solve_once(qp)
        if x is None and warm:
            self.reset()
            x, more, status = self._solve_once(qp)
            iters += more
        return x, iters, status

    def _solve_once(self, qp: QPMatrices) -> tuple[np.ndarray | None, int, str]:
        solver = self._prepare(qp)
        solver.solve()
        info = solver.results.info
        ok = info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        x = np.array(solver.results.x)
        if ok and np.all(np.isfinite(x)):
            if not self.warm:
                solver.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                self.warm = True
            return x, int(info.iter), "solved"
        # A failed solve leaves garbage to warm start from: start the next one cold.
        self.reset()
        return None, int(info.iter), str(info.status)


class FootstepSolverState:
    """Warm-start memory of :func:`solve_footstep_qp` across control ticks, and its counters.

    Two proxsuite problems: eq. (31) as posed, and its softened form
    (:func:`soften_footstep_qp`, other sizes), each with its own warm start.
    """

    def __init__(self, config: FootstepQPConfig | None = None) -> None:
        self._config = config if config is not None else FootstepQPConfig()
        self._strict = _ProxsuiteSlot(self._config)
        self._soft = _ProxsuiteSlot(self._config)
        self.soft_solves = 0
        self.qp_solves = 0
        self.fallbacks = 0
        self.closed_form_solves = 0
        self.relaxed_solves = 0
        self.held_solutions = 0
        self.last_status = FootstepStatus.NONE
        self.last_warning = -math.inf  # [s] monotonic time of the last logged failure

    @property
    def config(self) -> FootstepQPConfig:
        """Weights, limits and solver settings."""
        return self._config

    @config.setter
    def config(self, config: FootstepQPConfig) -> None:
        self._config = self._strict.config = self._soft.config = config

    def reset(self) -> None:
        """Forget the solvers (next solves start cold)."""
        self._strict.reset()
        self._soft.reset()

    def solve(self, qp: FootstepQP) -> tuple[np.ndarray | None, int, str]:
        """Run proxsuite on ``qp`` as posed (see :meth:`_ProxsuiteSlot.solve`)."""
        return self._strict.solve(qp)

    def solve_soft(self, qp: FootstepQP, weight: float) -> tuple[np.ndarray | None, int, str]:
        """Solve :func:`soften_footstep_qp` of ``qp``; x is cut to ``qp``'s variables."""
        soft = soften_footstep_qp(qp, weight)
        x, iters, status = self._soft.solve(soft)
        return (None if x is None else x[: soft.n_hard]), iters, status

    def multipliers(self) -> tuple[np.ndarray, np.ndarray]:
        """(y, z) of the last proxsuite solve of eq. (31) as posed
        (equality and [inequality; box] multipliers)."""
        solver = self._strict.qp
        if solver is None:
            raise SolverError("no QP solved yet")
        return np.array(solver.results.y), np.array(solver.results.z)


@dataclass
class SoftenedQP(QPMatrices):
    """eq. (31) with its ZMP bounds soft: variables (s, sigma), one free slack per bound.

    min 1/2 s^T H s + g^T s + 1/2 w |sigma|^2  s.t.  A_eq s = b_eq, the reach rows
    of ``C_in`` and the footstep boxes as before, and ``l <= a^T s + sigma <= u`` for
    every fluctuation-amplitude box and every sole / support-hull row. Always
    feasible when the hard part is; sigma is the violation the plan accepts.
    """

    n_hard: int = 0  # variables of the original problem (the first of the solution)


def soften_footstep_qp(qp: FootstepQP, weight: float) -> SoftenedQP:
    """The :class:`SoftenedQP` of ``qp`` with slack weight ``weight`` [1/m^2] (> 0)."""
    if not weight > 0.0:
        raise InvalidInputError("footstep.soft_bound_weight", weight, "must be > 0")
    n, k = qp.n, qp.k
    fluct = np.zeros(n, dtype=bool)
    for plane in range(N_PLANES):
        fluct[plane * k + qp.n_u : plane * k + qp.n_u + qp.m] = True
    soft_box = np.flatnonzero(fluct & (np.isfinite(qp.lb) | np.isfinite(qp.ub)))
    n_reach = 2 * qp.n_u  # the reach / no-crossing rows stay hard
    soft_rows = np.arange(n_reach, qp.C_in.shape[0])
    n_s = soft_box.size + soft_rows.size
    H = np.zeros((n + n_s, n + n_s))
    H[:n, :n] = qp.H
    H[n:, n:] = weight * np.eye(n_s)
    g = np.concatenate([qp.g, np.zeros(n_s)])
    A_eq = np.hstack([qp.A_eq, np.zeros((qp.A_eq.shape[0], n_s))])
    C_hard = np.hstack([qp.C_in[:n_reach], np.zeros((n_reach, n_s))])
    C_rows = np.hstack([qp.C_in[soft_rows], np.zeros((soft_rows.size, n_s))])
    C_rows[np.arange(soft_rows.size), n + np.arange(soft_rows.size)] = 1.0
    C_box = np.zeros((soft_box.size, n + n_s))
    C_box[np.arange(soft_box.size), soft_box] = 1.0
    C_box[np.arange(soft_box.size), n + soft_rows.size + np.arange(soft_box.size)] = 1.0
    lb = np.concatenate([qp.lb, np.full(n_s, -INF)])
    ub = np.concatenate([qp.ub, np.full(n_s, INF)])
    lb[soft_box], ub[soft_box] = -INF, INF
    return SoftenedQP(
        H=H,
        g=g,
        A_eq=A_eq,
        b_eq=qp.b_eq.copy(),
        C_in=np.vstack([C_hard, C_rows, C_box]),
        l_in=np.concatenate([qp.l_in[:n_reach], qp.l_in[soft_rows], qp.lb[soft_box]]),
        u_in=np.concatenate([qp.u_in[:n_reach], qp.u_in[soft_rows], qp.ub[soft_box]]),
        lb=lb,
        ub=ub,
        n_hard=n,
    )


def solve_footstep_qp(
    qp: FootstepQP,
    solver_state: FootstepSolverState,
    *,
    skip_qp_when_inactive: bool = True,
) -> FootstepSolution:
    """Solve eq. (31): closed form (32) when it respects every bound, else proxsuite.

    Args:
        qp: The problem from :func:`build_footstep_qp`.
        solver_state: Warm-start memory and counters, kept across ticks.
        skip_qp_when_inactive: When True (default, the hot path) and the closed form
            violates no bound, it is the QP optimum and proxsuite is not called.

    Returns:
        The solution; status CLOSED_FORM, SOLVED, SOLVED_WITH_SLACK or FAILED. Never NaN: if the
        QP fails, the closed form is clamped into the bounds and the fluctuation
        re-solved so the terminal condition still holds (counted in
        ``solver_state.fallbacks``).
    """
    closed: FootstepSolution | None
    try:
        closed = solve_closed_form(qp)
    except SolverError:
        closed = None
    if skip_qp_when_inactive and closed is not None and qp.violation(closed.s) <= BOUND_TOL:
        solver_state.closed_form_solves += 1
        solver_state.last_status = FootstepStatus.CLOSED_FORM
        return closed
    x, iters, status = solver_state.solve(qp)
    solver_state.qp_solves += 1
    if x is not None:
        solver_state.last_status = FootstepStatus.SOLVED
        return solution_of(qp, x, FootstepStatus.SOLVED, iters)
    weight = solver_state.config.soft_bound_weight
    if weight > 0.0:
        # Infeasible as posed: the least violation of the ZMP bounds, reach kept.
        x, more, _ = solver_state.solve_soft(qp, weight)
        iters += more
        if x is not None:
            solver_state.soft_solves += 1
            solver_state.last_status = FootstepStatus.SOLVED_WITH_SLACK
            return solution_of(qp, x, FootstepStatus.SOLVED_WITH_SLACK, iters)
    solver_state.fallbacks += 1
    solver_state.last_status = FootstepStatus.FAILED
    now = time.monotonic()
    if now - solver_state.last_warning >= WARNING_PERIOD:
        solver_state.last_warning = now
        log.warning(
            "footstep QP failed (%s); clamped closed form used (%d fallbacks so far)",
            status,
            solver_state.fallbacks,
        )
    base = closed.footsteps if closed is not None else qp.footsteps_of(qp.s_ref)
    try:
        return solve_fixed_footsteps(qp, clamp_footsteps(qp, base))
    except SolverError:
        # Last resort: the reference itself (zero fluctuation); finite by construction.
        return solution_of(qp, qp.s_ref.copy(), FootstepStatus.FAILED)

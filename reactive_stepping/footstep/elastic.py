"""The production footstep QP: one fixed-structure, elastic problem, solved once per tick.

:func:`reactive_stepping.footstep.qp.build_footstep_qp` poses eq. (31) with the
dimensions of the current horizon (n_u footsteps, m sections, n_o pass-point
shifts, as many sole / hull rows as there are samples and hull edges). Here that
problem is *embedded* into a layout of fixed capacity, so one proxsuite problem
is created once (:class:`ElasticLayout`, grown only if a horizon ever exceeds
it) and updated in place every tick, always warm-started from the previous
tick's result (issue #14):

* Fixed structure. Every variable and row has a constant position; unused
  variables are pinned to 0 by their cost (H = 1, g = 0) and unused rows are
  zero with infinite bounds.
* Conditioning. Every variable is in metres (footholds, fluctuation amplitudes
  f = P4 dT^4 / 16 instead of P4, shifts, slacks) and every row in metres (or m/s);
  the e^(omega T) factors of the equality rows (eq. 30 as (34)-(35)) are left to
  proxsuite's equilibration, computed once at creation (measured: refreshing it
  every tick does not reduce the iterations). Because the elastic problem is
  always feasible, infeasibility is never a verdict to wait for, and the warm start
  is the previous tick's solution of the same skeleton (a new skeleton: cold
  start, 25-50 iterations measured, where a warm start from the previous phase's
  solution took up to 390).
* Elastic. The ZMP bounds (fluctuation amplitudes, sole and support-hull rows) of
  section j are widened by a slack sigma_j >= 0 [m] paid with ``w_lin sigma_j + 1/2
  sigma_j^2 [1/m^2]`` (``footstep.slack_weight`` = w_lin); the reach / no-crossing
  rows and the swing-speed box (eq. 42) stay hard. The problem is therefore feasible
  whenever the hard part is (it always is: the fluctuation is free once its bound is
  elastic), and with ``w_lin`` above the bounds' multipliers the solution is the
  hard QP's whenever that one is feasible (exact penalty). There is no retry.

Variable layout (k = U + M + O with U, M, O the capacities of footsteps,
sections and shifts)::

    x = [u_x (U), f_x (M), o_x (O),  u_y (U), f_y (M), o_y (O),  sigma (M),  pad (2)]

Equality rows (4): rows 0, 1 plane x, rows 2, 3 plane y (eq. 34 rows of M); with
a capture-point terminal condition (one row per plane) rows 1 and 3 pin the two
pad variables to 0 instead.

Inequality rows (``ElasticLayout.n_in``), in this order:

* ``[0, 2U)``: reach (row 2i: forward, row 2i+1: lateral / no crossing) of
  footstep i in the previous foothold's frame. Hard.
* ``[2U, 2U + 4M)``: fluctuation amplitude of section j, plane p: row
  ``2U + 4j + 2p`` is ``f - sigma_j <= limit``, the next ``f + sigma_j >= -limit``.
* ``[2U + 4M, n_in)``: the sole / hull rows of :mod:`reactive_stepping.footstep.rows`
  in their order, each bounded side as its own row ``G s - sigma_j <= hi`` or
  ``G s + sigma_j >= lo`` (j: the section the row bounds). Unused rows are zero.

Box: the swing-speed box on u_0 (eq. 42), sigma >= 0, everything else free.

A later decision variable (e.g. an online step-timing variable) goes after the
pad variables, with its rows after the sole / hull rows: the positions above do
not move.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from proxsuite import proxqp

from reactive_stepping.footstep.qp import (
    N_PLANES,
    FootstepQP,
    FootstepQPConfig,
    FootstepSolution,
    clamp_footsteps,
    solution_of,
    solve_fixed_footsteps,
)

log = logging.getLogger(__name__)

INF = math.inf
WARNING_PERIOD = 1.0  # [s] at most one failure warning per period
SLACK_TOL = 1e-7  # [m] a slack above this is reported (status SOLVED_WITH_SLACK)
N_EQ = 4  # [-] equality rows: two per plane
N_PAD = 2  # [-] pad variables for the unused equality rows
INFEASIBILITY_EPS = 1e-6  # [-] proxsuite's primal/dual infeasibility thresholds (default
# 1e-4 declared two warm-started, feasible ticks of the 0.3 m error case infeasible)
MAX_INNER_ITER = 30  # [-] proxsuite inner iterations per outer one (default 1500)
SLACK_REGULARIZATION = 1.0  # [1/m^2] quadratic weight on each slack (keeps H definite)
ZMP_ROW_MARGIN = 32  # [-] spare sole / hull rows beyond the largest horizon seen at creation


class FootstepStatus(StrEnum):
    """Outcome of the footstep step of one tick."""

    NONE = "none"  # no tick yet
    CLOSED_FORM = "closed_form"  # the analytic plan is inside every bound: eq. (32), no solve
    HELD = "held"  # the previous QP plan continued (still inside every bound)
    SOLVED = "solved"  # one proxsuite solve, every bound met
    SOLVED_WITH_SLACK = "solved_with_slack"  # ZMP bounds widened by the reported slack
    FAILED = "failed"  # proxsuite did not converge: clamped footsteps, eq. (24) fluctuation


@dataclass(frozen=True)
class ElasticLayout:
    """Capacities of the fixed-structure problem (see the module docstring)."""

    n_u: int  # U: footstep slots per plane
    m: int  # M: section slots (fluctuations and slacks)
    n_o: int  # O: pass-point shift slots per plane
    n_zmp: int  # sole / hull row slots

    @property
    def k(self) -> int:
        """Variables per plane."""
        return self.n_u + self.m + self.n_o

    @property
    def sigma0(self) -> int:
        """Index of sigma_0."""
        return N_PLANES * self.k

    @property
    def n(self) -> int:
        """Variables."""
        return N_PLANES * self.k + self.m + N_PAD

    @property
    def fluct0(self) -> int:
        """First fluctuation row."""
        return 2 * self.n_u

    @property
    def zmp0(self) -> int:
        """First sole / hull row."""
        return 2 * self.n_u + 4 * self.m

    @property
    def n_in(self) -> int:
        """Inequality rows."""
        return self.zmp0 + self.n_zmp

    def fits(self, qp: FootstepQP, n_zmp_rows: int) -> bool:
        """Whether ``qp`` (with ``n_zmp_rows`` one-sided sole / hull rows) fits."""
        return (
            qp.n_u <= self.n_u
            and qp.m <= self.m
            and qp.n_o <= self.n_o
            and n_zmp_rows <= self.n_zmp
        )

    def variable_index(self, qp: FootstepQP) -> np.ndarray:
        """(qp.n,) position in x of each variable of ``qp``'s s."""
        per_plane = np.concatenate(
            [
                np.arange(qp.n_u),
                self.n_u + np.arange(qp.m),
                self.n_u + self.m + np.arange(qp.n_o),
            ]
        )
        return np.concatenate([per_plane, self.k + per_plane])


@dataclass
class ElasticProblem:
    """The embedded problem of one tick (dense, proxsuite form), built by :func:`build_elastic`.

    min 1/2 x^T H x + g^T x  s.t.  A x = b,  l <= C x <= u,  lb <= x <= ub.
    """

    layout: ElasticLayout
    qp: FootstepQP  # the problem as posed, in its own dimensions
    index: np.ndarray  # (qp.n,) positions of qp's variables in x
    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 - proxsuite's name
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def s_of(self, x: np.ndarray) -> np.ndarray:
        """qp's decision vector s (see :mod:`reactive_stepping.footstep.qp`) from x."""
        return x[self.index]

    def slack_of(self, x: np.ndarray) -> np.ndarray:
        """(qp.m,) slack sigma_j [m] of each section's ZMP bounds."""
        s0 = self.layout.sigma0
        return x[s0 : s0 + self.qp.m]


def layout_for(qp: FootstepQP, n_zmp_rows: int, n_steps_ahead: int) -> ElasticLayout:
    """Capacities for the horizons of a walk with ``n_steps_ahead`` steps (and ``qp``).

    A horizon has at most n_steps_ahead free footsteps and 2 (n_steps_ahead + 1)
    sections (single and double support per step, plus the current phase's
    remainder); every section's two end pass points may shift.
    """
    n_u = max(qp.n_u, n_steps_ahead)
    m = max(qp.m, 2 * n_steps_ahead + 2)
    return ElasticLayout(n_u=n_u, m=m, n_o=max(qp.n_o, m + 1), n_zmp=n_zmp_rows + ZMP_ROW_MARGIN)


def zmp_row_count(qp: FootstepQP) -> int:
    """One-sided sole / hull rows of ``qp`` (rows after its 2 n_u reach rows)."""
    lo = qp.l_in[2 * qp.n_u :]
    hi = qp.u_in[2 * qp.n_u :]
    return int(np.count_nonzero(np.isfinite(lo)) + np.count_nonzero(np.isfinite(hi)))


def build_elastic(
    layout: ElasticLayout,
    qp: FootstepQP,
    row_sections: np.ndarray,
    config: FootstepQPConfig,
) -> ElasticProblem:
    """Embed ``qp`` into ``layout`` with elastic ZMP bounds (module docstring).

    Args:
        layout: Capacities; ``layout.fits(qp, zmp_row_count(qp))`` must hold.
        qp: The problem of :func:`~reactive_stepping.footstep.qp.build_footstep_qp`,
            its sole / hull rows after the 2 n_u reach rows (``extra_rows``).
        row_sections: Section bounded by each sole / hull row of ``qp``.
        config: The slack weight (``slack_weight`` [1/m]).
    """
    L = layout
    n, k = L.n, L.k
    idx = L.variable_index(qp)
    H = np.zeros((n, n))
    H[np.ix_(idx, idx)] = qp.H
    g = np.zeros(n)
    g[idx] = qp.g
    used = np.zeros(n, dtype=bool)
    used[idx] = True
    sig = L.sigma0 + np.arange(qp.m)
    used[sig] = True
    free = np.flatnonzero(~used)
    H[free, free] = 1.0  # unused slots: minimum at 0
    H[sig, sig] = SLACK_REGULARIZATION
    g[sig] = config.slack_weight

    # eq. (30) as (34)-(35), in metres (terminal position / capture point) and m/s
    A = np.zeros((N_EQ, n))
    b = np.zeros(N_EQ)
    r = qp.A_eq.shape[0] // N_PLANES
    for p in range(N_PLANES):
        for i in range(r):
            row = qp.A_eq[p * r + i]
            A[2 * p + i, idx] = row  # [m] or [m/s]: the tolerance is physical
            b[2 * p + i] = qp.b_eq[p * r + i]
        if r == 1:
            A[2 * p + 1, n - N_PAD + p] = 1.0  # pins the pad variable: 0 = 0

    C = np.zeros((L.n_in, n))
    lo = np.full(L.n_in, -INF)
    hi = np.full(L.n_in, INF)
    n_r = 2 * qp.n_u  # reach / no-crossing (hard)
    C[:n_r, idx] = qp.C_in[:n_r]
    lo[:n_r] = qp.l_in[:n_r]
    hi[:n_r] = qp.u_in[:n_r]
    # fluctuation amplitude of section j, plane p (elastic): rows fluct0 + 4 j + 2 p (+1)
    j = np.arange(qp.m)
    for p in range(N_PLANES):
        col = p * k + L.n_u + j
        s_col = p * qp.k + qp.n_u + j
        row = L.fluct0 + 4 * j + 2 * p
        C[row, col] = 1.0
        C[row, L.sigma0 + j] = -1.0
        hi[row] = qp.ub[s_col]
        C[row + 1, col] = 1.0
        C[row + 1, L.sigma0 + j] = 1.0
        lo[row + 1] = qp.lb[s_col]
    # sole / hull rows (elastic): each finite side of row e as its own row, e in order
    u_z, l_z = qp.u_in[n_r:], qp.l_in[n_r:]
    sides = np.flatnonzero(np.column_stack([np.isfinite(u_z), np.isfinite(l_z)]).ravel())
    e = sides // 2
    upper = sides % 2 == 0
    rows = L.zmp0 + np.arange(sides.size)
    C[np.ix_(rows, idx)] = qp.C_in[n_r + e]
    C[rows, L.sigma0 + np.asarray(row_sections, dtype=int)[e]] = np.where(upper, -1.0, 1.0)
    hi[rows[upper]] = u_z[e[upper]]
    lo[rows[~upper]] = l_z[e[~upper]]

    lb = np.full(n, -INF)
    ub = np.full(n, INF)
    hard_box = np.ones(qp.n, dtype=bool)  # the fluctuation boxes became elastic rows
    for p in range(N_PLANES):
        hard_box[p * qp.k + qp.n_u : p * qp.k + qp.n_u + qp.m] = False
    lb[idx[hard_box]] = qp.lb[hard_box]  # swing-speed box (eq. 42)
    ub[idx[hard_box]] = qp.ub[hard_box]
    lb[sig] = 0.0
    return ElasticProblem(
        layout=L, qp=qp, index=idx, H=H, g=g, A=A, b=b, C=C, l=lo, u=hi, lb=lb, ub=ub
    )


class FootstepSolver:
    """The footstep step of every tick: one proxsuite problem, counters, last status.

    The proxsuite object is created once per :class:`ElasticLayout` (counted in
    :attr:`structures`) and then only updated. WARM_START_WITH_PREVIOUS_RESULT is
    set after its first solve (before it, proxsuite segfaults); after a failure the
    next solve starts cold.
    """

    def __init__(self, config: FootstepQPConfig | None = None, n_steps_ahead: int = 3) -> None:
        self.config = config if config is not None else FootstepQPConfig()
        self.n_steps_ahead = n_steps_ahead
        self.layout: ElasticLayout | None = None
        self._qp: proxqp.dense.QP | None = None
        self._warm = False
        self._skeleton: object = None
        self.structures = 0  # proxsuite problems created
        self.qp_solves = 0
        self.slack_solves = 0
        self.failures = 0
        self.closed_form_solves = 0
        self.held_solutions = 0
        self.last_status = FootstepStatus.NONE
        self.last_slack = 0.0  # [m] largest slack of the last solve
        self.last_iterations = 0
        self.max_iterations = 0
        self.last_problem: ElasticProblem | None = None
        self._last_warning = -math.inf  # [s] monotonic

    def reset(self) -> None:
        """Start the next solve cold (the structure is kept)."""
        if self._qp is not None and self._warm:
            self._qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        self._warm = False

    def set_config(self, config: FootstepQPConfig) -> None:
        """New weights / limits / solver settings (the next solve re-creates the problem)."""
        self.config = config
        self._qp = None
        self._warm = False

    def _solver_for(self, problem: ElasticProblem) -> proxqp.dense.QP:
        L = problem.layout
        if self._qp is not None:
            self._qp.update(
                H=problem.H,
                g=problem.g,
                A=problem.A,
                b=problem.b,
                C=problem.C,
                l=problem.l,
                u=problem.u,
                l_box=problem.lb,
                u_box=problem.ub,
                update_preconditioner=False,  # computed at init; measured no better per tick
            )
            return self._qp
        qp = proxqp.dense.QP(L.n, N_EQ, L.n_in, True, proxqp.dense.HessianType.Dense)
        qp.settings.eps_abs = self.config.elastic_eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.eps_primal_inf = INFEASIBILITY_EPS
        qp.settings.eps_dual_inf = INFEASIBILITY_EPS
        qp.settings.max_iter = self.config.max_iter
        qp.settings.max_iter_in = MAX_INNER_ITER  # bounded time per tick
        qp.settings.verbose = False
        qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        qp.init(
            problem.H,
            problem.g,
            problem.A,
            problem.b,
            problem.C,
            problem.l,
            problem.u,
            problem.lb,
            problem.ub,
        )
        self._qp = qp
        self._warm = False
        self.structures += 1
        return qp

    def build(self, qp: FootstepQP, row_sections: np.ndarray) -> ElasticProblem:
        """The tick's :class:`ElasticProblem` in the current layout (grown if needed)."""
        n_zmp = zmp_row_count(qp)
        if self.layout is None or not self.layout.fits(qp, n_zmp):
            self.layout = layout_for(qp, n_zmp, self.n_steps_ahead)
            self._qp = None
        return build_elastic(self.layout, qp, row_sections, self.config)

    def solve(
        self, qp: FootstepQP, row_sections: np.ndarray, skeleton: object = None
    ) -> FootstepSolution:
        """One solve of the elastic problem of ``qp`` (never a retry).

        Warm-started from the previous solve when ``skeleton`` (e.g. the horizon's end
        phases) is the previous solve's, cold otherwise.

        Returns the solution with status "qp" (bounds met), "soft" (slack used, see
        :attr:`last_slack`) or "fallback" (solver failure: footsteps clamped into
        reach, eq. (24) fluctuation; counted and warned, rate-limited).
        """
        problem = self.build(qp, row_sections)
        self.last_problem = problem
        if skeleton != self._skeleton:
            self.reset()  # the previous solution belongs to other sections
        self._skeleton = skeleton
        solver = self._solver_for(problem)
        solver.solve()
        info = solver.results.info
        self.qp_solves += 1
        self.last_iterations = int(info.iter)
        self.max_iterations = max(self.max_iterations, self.last_iterations)
        x = np.array(solver.results.x)
        if info.status == proxqp.QPSolverOutput.PROXQP_SOLVED and np.all(np.isfinite(x)):
            if not self._warm:
                solver.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                self._warm = True
            slack = problem.slack_of(x)
            self.last_slack = float(np.max(slack)) if slack.size else 0.0
            if self.last_slack > SLACK_TOL:
                self.slack_solves += 1
                self.last_status = FootstepStatus.SOLVED_WITH_SLACK
                return solution_of(qp, problem.s_of(x), "soft", self.last_iterations)
            self.last_status = FootstepStatus.SOLVED
            return solution_of(qp, problem.s_of(x), "qp", self.last_iterations)
        self.reset()
        self.failures += 1
        self.last_status = FootstepStatus.FAILED
        self.last_slack = 0.0
        now = time.monotonic()
        if now - self._last_warning >= WARNING_PERIOD:
            self._last_warning = now
            log.warning(
                "footstep QP failed (%s after %d iterations); clamped footsteps used "
                "(%d failures so far)",
                info.status,
                self.last_iterations,
                self.failures,
            )
        return solve_fixed_footsteps(qp, clamp_footsteps(qp, qp.footsteps_of(qp.s_ref)))

    def kkt_residual(self) -> tuple[float, float, float]:
        """(stationarity, primal equality, primal inequality) residuals of the last solve,
        on the production problem (:attr:`last_problem`) with proxsuite's multipliers."""
        if self._qp is None or self.last_problem is None:
            raise ValueError("no solve yet")
        pb = self.last_problem
        res = self._qp.results
        x, y, z = np.array(res.x), np.array(res.y), np.array(res.z)
        n_in = pb.C.shape[0]
        grad = pb.H @ x + pb.g + pb.A.T @ y + pb.C.T @ z[:n_in] + z[n_in:]
        cx = pb.C @ x
        prim_in = max(
            float(np.max(np.maximum(pb.l - cx, 0.0))),
            float(np.max(np.maximum(cx - pb.u, 0.0))),
            float(np.max(np.maximum(pb.lb - x, 0.0))),
            float(np.max(np.maximum(x - pb.ub, 0.0))),
        )
        return (
            float(np.max(np.abs(grad))),
            float(np.max(np.abs(pb.A @ x - pb.b))),
            prim_in,
        )

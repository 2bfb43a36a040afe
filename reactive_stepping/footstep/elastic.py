"""The production footstep QP: one elastic problem per tick, of a fixed structure, solved once.

:func:`reactive_stepping.footstep.qp.build_footstep_qp` poses eq. (31) with the
dimensions of the current horizon. Here that problem is made *elastic* and put
in proxsuite form:

* Fixed structure. The posed problem has a constant number of variables and rows
  over a phase: the sole rows always sample ``len(ZMP_SAMPLES)`` (+
  ``len(EARLY_SAMPLES)`` in the current section) times and the support hull always
  has ``HULL_EDGES_MAX`` edges (:mod:`reactive_stepping.footstep.rows`: duplicates,
  the same bounds). One proxsuite object is created per structure
  (:class:`ElasticLayout`: the dimensions) and updated in place afterwards, never
  re-created; its equilibration is computed once, at creation (measured: refreshing
  it every tick does not reduce the iterations). No padding: in proxsuite's dense
  backend every row, even an inactive one, enters the KKT factorization (measured on
  a 50-variable problem: 106 rows 2.2 ms, the same with 52 zero rows 7.5 ms; the 50
  box constraints 7.9 ms), so the few bounds on single variables are rows too.
* The rows a solve carries. For the same reason a solve carries only the hard rows,
  sigma >= 0 and the ``screened_rows`` elastic rows nearest to their bounds, in a
  proxsuite object of that fixed size; rows its solution violates are brought in and
  the solve continues, and the result is the whole problem's optimum
  (:mod:`reactive_stepping.footstep.screening`).
* Built once per structure. The Hessian (eq. 36 plus the slack weights), the rows that
  do not depend on the tick (swing-box and sigma >= 0 rows, the fluctuation rows, the
  slack coefficients of the sole / hull rows) and the index arrays of the rest are a
  template (:class:`_Template`, cached per structure and bound pattern); a tick copies
  it and writes only the reach and sole / hull coefficients of the posed problem and the
  vectors (measured: 160 -> 50 us p50 thread CPU for this embedding). proxsuite's
  ``update`` still gets every matrix (passing None where unchanged measured 3 us less).
* Conditioning. Every variable is in metres (footholds, fluctuation amplitudes
  f = P4 dT^4 / 16 instead of P4, shifts, slacks) and every row in metres (or m/s
  for a terminal velocity).
* Elastic. The ZMP bounds of section j (its fluctuation amplitudes, sole and
  support-hull rows) are widened by a slack sigma_j >= 0 [m] paid with
  ``w sigma_j + 1/2 sigma_j^2 [1/m^2]`` (``footstep.slack_weight`` = w [1/m]); reach,
  no crossing and the swing-speed box (eq. 42) stay hard. The problem is feasible
  whenever the hard part is (the fluctuation is free once its bound is elastic), and
  with w above the bounds' multipliers the solution is the hard QP's whenever that
  one is feasible (exact penalty). One problem, no retry with other bounds.
* Warm start. From the previous solve of the same structure when the horizon has the
  same sections (skeleton). When the horizon moves (a phase starts), from the last
  solution read through keys that name each variable and row independently of its
  position (:mod:`reactive_stepping.footstep.warm_start`: primal *and* dual; a primal
  start alone measured as many iterations as cold, 30-50). Cold only when there is no
  previous solution.

Variables: ``x = [s (qp.n, the layout of build_footstep_qp), sigma (m)]``.

Equality rows: eq. (30) as (34)-(35), ``A_eq`` of the posed problem.

Inequality rows, in this order:

* ``2 n_u`` reach rows (2i: forward, 2i+1: lateral / no crossing of footstep i in the
  previous foothold's frame). Hard.
* the box of every variable of s that has a finite one other than a fluctuation: the
  swing-speed box of u_0 (eq. 42), x then y. Hard.
* ``m`` rows ``sigma_j >= 0``.
* per fluctuation amplitude with a finite limit (x plane then y, section order):
  ``f - sigma_j <= limit`` then ``f + sigma_j >= -limit``.
* the sole / hull rows of the posed problem in their order, each bounded side as its own
  row ``G s - sigma_j <= hi`` or ``G s + sigma_j >= lo`` (j: the section the row bounds).

A later decision variable (e.g. an online step-timing variable) goes after sigma, with
its rows after the sole / hull rows: the positions above do not move.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from proxsuite import proxqp

from reactive_stepping.footstep import screening
from reactive_stepping.footstep.qp import (  # FootstepStatus: re-exported
    N_PLANES,
    FootstepQP,
    FootstepQPConfig,
    FootstepSolution,
    FootstepStatus,
    clamp_footsteps,
    solution_of,
    solve_fixed_footsteps,
)
from reactive_stepping.footstep.warm_start import (
    HorizonKeys,
    ProblemKeys,
    elastic_keys,
    map_solution,
    posed_keys,
)

log = logging.getLogger(__name__)

INF = math.inf
WARNING_PERIOD = 1.0  # [s] at most one failure warning per period
SLACK_TOL = 1e-7  # [m] a slack above this is reported (status SOLVED_WITH_SLACK)
INFEASIBILITY_EPS = 1e-12  # [-] proxsuite's primal/dual infeasibility thresholds: the elastic
# problem is feasible by construction, so a verdict is false (default 1e-4 and 1e-6 declared
# warm-started, feasible ticks infeasible; in the pushed walk of test_elastic_qp, 1e-9: 2 failed
# ticks, 1e-12: 1)
MAX_INNER_ITER = 30  # [-] proxsuite inner iterations per outer one (default 1500)
SLACK_REGULARIZATION = 1.0  # [1/m^2] quadratic weight on each slack (keeps H definite)
SCREEN_SOLVES = 6  # [-] solves on the carried rows before one on every row
SCREEN_TOL_FACTOR = 10.0  # [-] a row not carried may be violated by this x elastic_eps_abs [m]


@dataclass(frozen=True)
class ElasticLayout:
    """The structure of an elastic problem: what its proxsuite object is created for."""

    n: int  # variables: qp.n + m
    n_eq: int  # equality rows
    n_in: int  # inequality rows
    m: int  # sections (slacks)


@dataclass
class ElasticProblem:
    """The elastic problem of one tick (dense, proxsuite form), built by :func:`build_elastic`.

    min 1/2 x^T H x + g^T x  s.t.  A x = b,  l <= C x <= u.
    """

    layout: ElasticLayout
    qp: FootstepQP  # the problem as posed
    row_sections: np.ndarray  # section bounded by each sole / hull row of qp
    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 - proxsuite's name
    u: np.ndarray
    x: np.ndarray | None = None  # the solution, once solved
    skeleton: object = None  # what the solve was told (the horizon's end phases)
    template: _Template | None = None

    def keys(self) -> ProblemKeys | None:
        """What each variable and row stands for (:mod:`~reactive_stepping.footstep.
        warm_start`), when the problem was built for a :class:`HorizonKeys`."""
        if not isinstance(self.skeleton, HorizonKeys) or self.template is None:
            return None
        t = self.template
        # The keys depend only on the structure (the template) and what the horizon is:
        # computed once per phase, not on every mapped start.
        memo_key = (self.skeleton, tuple(self.qp.shifts))
        keys = t.keys_memo.get(memo_key)
        if keys is not None:
            return keys
        if len(t.keys_memo) >= _KEYS_MEMO_SIZE:
            t.keys_memo.clear()
        keys = t.keys_memo[memo_key] = elastic_keys(
            posed_keys(self.qp, self.row_sections, self.skeleton),
            self.skeleton,
            self.layout.n_in,
            t.box_rows,
            t.box,
            t.sigma_rows,
            (
                (t.fu_rows, t.fu, "up", True),
                (t.fl_rows, t.fl, "lo", True),
                (t.zu_rows, t.zu_src, "up", False),
                (t.zl_rows, t.zl_src, "lo", False),
            ),
        )
        return keys

    def s_of(self, x: np.ndarray) -> np.ndarray:
        """qp's decision vector s (see :mod:`reactive_stepping.footstep.qp`) from x."""
        return x[: self.qp.n]

    def slack_of(self, x: np.ndarray) -> np.ndarray:
        """(qp.m,) slack sigma_j [m] of each section's ZMP bounds."""
        return x[self.qp.n : self.qp.n + self.qp.m]


def fluctuation_mask(qp: FootstepQP) -> np.ndarray:
    """(qp.n,) True at the fluctuation amplitudes f of s."""
    mask = np.zeros(qp.n, dtype=bool)
    for p in range(N_PLANES):
        mask[p * qp.k + qp.n_u : p * qp.k + qp.n_u + qp.m] = True
    return mask


@dataclass(frozen=True)
class _Template:
    """What :func:`build_elastic` fills every tick, built once per structure and bound
    pattern: the Hessian, the constant rows (box, sigma >= 0, the fluctuation rows, the
    slack coefficients of the sole / hull rows) and the index arrays the tick's vectors and
    its reach and sole / hull coefficients are copied through. Its arrays are read-only:
    a tick copies them."""

    layout: ElasticLayout
    posed_hessian: np.ndarray  # the posed Hessian H was built from
    H: np.ndarray
    g: np.ndarray  # g with its s part 0: w [1/m] per sigma_j (eq. 31 made elastic)
    C: np.ndarray  # constant part of C (reach and sole / hull coefficients 0)
    lo: np.ndarray
    hi: np.ndarray
    n_r: int  # reach rows
    box_rows: np.ndarray
    box: np.ndarray  # variables of s with a hard box
    sigma_rows: np.ndarray  # sigma_j >= 0
    fu_rows: np.ndarray  # f - sigma <= ub rows and their variables
    fu: np.ndarray
    fl_rows: np.ndarray  # f + sigma >= lb
    fl: np.ndarray
    z_rows: np.ndarray  # sole / hull rows and their row of C_in
    z_src: np.ndarray
    zu_rows: np.ndarray  # their upper sides: rows of C, rows of u_in
    zu_src: np.ndarray
    zl_rows: np.ndarray  # lower sides
    zl_src: np.ndarray
    pinned: np.ndarray  # (n_in,) the hard and sigma >= 0 rows: carried by every solve
    keys_memo: dict[object, ProblemKeys] = field(default_factory=dict, compare=False)


_KEYS_MEMO_SIZE = 16  # [-] horizons whose keys a template keeps (one per phase)


_TEMPLATES: dict[tuple[object, ...], _Template] = {}
_TEMPLATES_SIZE = 64  # [-] cached templates (one per structure and bound pattern: a few)


def _template(
    qp: FootstepQP, row_sections: np.ndarray, config: FootstepQPConfig, key: tuple[object, ...]
) -> _Template:
    n_s, m = qp.n, qp.m
    n = n_s + m
    sig = n_s + np.arange(m)
    H = np.zeros((n, n))
    H[:n_s, :n_s] = qp.H  # eq. (36)
    H[sig, sig] = SLACK_REGULARIZATION
    g = np.zeros(n)
    g[sig] = config.slack_weight  # eq. (31) made elastic (module docstring)
    fluct = fluctuation_mask(qp)
    box = np.flatnonzero(~fluct & (np.isfinite(qp.lb) | np.isfinite(qp.ub)))
    f_idx = np.flatnonzero(fluct)
    f_sec = np.tile(np.arange(m), N_PLANES)
    f_hi = np.isfinite(qp.ub[f_idx])
    f_lo = np.isfinite(qp.lb[f_idx])
    n_r = 2 * qp.n_u
    u_z, l_z = qp.u_in[n_r:], qp.l_in[n_r:]
    sides = np.flatnonzero(np.column_stack([np.isfinite(u_z), np.isfinite(l_z)]).ravel())
    f_sides = np.flatnonzero(np.column_stack([f_hi, f_lo]).ravel())
    n_in = n_r + box.size + m + f_sides.size + sides.size
    C = np.zeros((n_in, n))
    lo = np.full(n_in, -INF)
    hi = np.full(n_in, INF)
    r0 = n_r  # rows [0, n_r): reach / no crossing (hard), filled per tick
    box_rows = r0 + np.arange(box.size)  # swing-speed box, eq. (42) (hard)
    C[box_rows, box] = 1.0
    r0 += box.size
    rows = sigma_rows = r0 + np.arange(m)  # sigma >= 0 [m]
    C[rows, sig] = 1.0
    lo[rows] = 0.0
    r0 += m
    e = f_sides // 2  # fluctuation amplitudes (elastic)
    upper = f_sides % 2 == 0
    rows = r0 + np.arange(f_sides.size)
    C[rows, f_idx[e]] = 1.0
    C[rows, n_s + f_sec[e]] = np.where(upper, -1.0, 1.0)
    fu_rows, fu = rows[upper], f_idx[e[upper]]
    fl_rows, fl = rows[~upper], f_idx[e[~upper]]
    r0 += f_sides.size
    e = sides // 2  # sole / hull rows (elastic)
    upper = sides % 2 == 0
    rows = r0 + np.arange(sides.size)
    C[rows, n_s + row_sections[e]] = np.where(upper, -1.0, 1.0)
    pinned = np.zeros(n_in, dtype=bool)  # footstep/screening.py
    pinned[:n_r] = True
    pinned[box_rows] = True
    pinned[sigma_rows] = True
    arrays = (H, g, C, lo, hi, pinned)
    for a in arrays:
        a.setflags(write=False)
    tmpl = _Template(
        layout=ElasticLayout(n=n, n_eq=qp.A_eq.shape[0], n_in=n_in, m=m),
        posed_hessian=qp.H.copy(),
        H=H,
        g=g,
        C=C,
        lo=lo,
        hi=hi,
        n_r=n_r,
        box_rows=box_rows,
        box=box,
        sigma_rows=sigma_rows,
        fu_rows=fu_rows,
        fu=fu,
        fl_rows=fl_rows,
        fl=fl,
        z_rows=rows,
        z_src=n_r + e,
        zu_rows=rows[upper],
        zu_src=n_r + e[upper],
        zl_rows=rows[~upper],
        zl_src=n_r + e[~upper],
        pinned=pinned,
    )
    if len(_TEMPLATES) >= _TEMPLATES_SIZE:
        _TEMPLATES.clear()
    _TEMPLATES[key] = tmpl
    return tmpl


def build_elastic(
    qp: FootstepQP, row_sections: np.ndarray, config: FootstepQPConfig
) -> ElasticProblem:
    """The elastic problem of ``qp`` (module docstring: variables and row order).

    The matrices' constant part comes from a template built once per structure and bound
    pattern (:class:`_Template`); per tick only the reach and sole / hull coefficients of
    ``qp`` and the vectors are copied in.

    Args:
        qp: The problem of :func:`~reactive_stepping.footstep.qp.build_footstep_qp`,
            its sole / hull rows after the 2 n_u reach rows (``extra_rows``).
        row_sections: Section bounded by each sole / hull row of ``qp``.
        config: The slack weight (``slack_weight`` [1/m]).
    """
    row_sections = np.asarray(row_sections, dtype=int)
    key = (
        qp.n_u,
        qp.m,
        qp.n_o,
        qp.A_eq.shape[0],
        config.slack_weight,
        np.isfinite(qp.lb).tobytes(),
        np.isfinite(qp.ub).tobytes(),
        np.isfinite(qp.l_in).tobytes(),
        np.isfinite(qp.u_in).tobytes(),
        row_sections.tobytes(),
    )
    tmpl = _TEMPLATES.get(key)
    if tmpl is None or not np.array_equal(tmpl.posed_hessian, qp.H):
        tmpl = _template(qp, row_sections, config, key)
    n_s, n_r = qp.n, tmpl.n_r
    g = tmpl.g.copy()
    g[:n_s] = qp.g
    A = np.zeros((qp.A_eq.shape[0], tmpl.layout.n))
    A[:, :n_s] = qp.A_eq  # eq. (30) as (34)-(35) [m, m/s]
    C = tmpl.C.copy()
    lo = tmpl.lo.copy()
    hi = tmpl.hi.copy()
    C[:n_r, :n_s] = qp.C_in[:n_r]  # reach / no crossing (hard)
    lo[:n_r] = qp.l_in[:n_r]
    hi[:n_r] = qp.u_in[:n_r]
    lo[tmpl.box_rows] = qp.lb[tmpl.box]  # swing-speed box, eq. (42)
    hi[tmpl.box_rows] = qp.ub[tmpl.box]
    hi[tmpl.fu_rows] = qp.ub[tmpl.fu]  # |f| <= limit, widened by sigma
    lo[tmpl.fl_rows] = qp.lb[tmpl.fl]
    C[tmpl.z_rows, :n_s] = qp.C_in[tmpl.z_src]  # sole / hull rows, widened by sigma
    hi[tmpl.zu_rows] = qp.u_in[tmpl.zu_src]
    lo[tmpl.zl_rows] = qp.l_in[tmpl.zl_src]
    return ElasticProblem(
        layout=tmpl.layout,
        qp=qp,
        row_sections=row_sections,
        H=tmpl.H.copy(),  # ~1 us; the problem is the caller's to keep or pass on
        g=g,
        A=A,
        b=qp.b_eq.copy(),
        C=C,
        l=lo,
        u=hi,
        template=tmpl,
    )


@dataclass
class _Slot:
    """The proxsuite objects of one structure and their warm-start state.

    ``qp`` carries the rows ``rows`` of the problem (:mod:`~reactive_stepping.footstep.
    screening`; all of them when the problem has no more); ``full`` every row, created the
    first time screening does not settle a solve.
    """

    qp: proxqp.dense.QP
    rows: np.ndarray  # (n_w,) row of the problem carried at each position
    warm: bool = False
    skeleton: object = None
    x: np.ndarray | None = None  # last solution of qp
    z: np.ndarray | None = None  # (n_w,) its multipliers, per position
    full: proxqp.dense.QP | None = None


@dataclass
class _Attempt:
    """What a solve returned, in the whole problem's layout."""

    ok: bool
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray  # (n_in,) multipliers of every row (0 for rows not carried)
    status: object
    iterations: int

    @classmethod
    def of(
        cls, qp: proxqp.dense.QP, rows: np.ndarray, n_in: int, ok: bool, iterations: int
    ) -> _Attempt:
        """The results of ``qp``, which carries the rows ``rows`` of ``n_in``."""
        res = qp.results
        z = np.zeros(n_in)
        z[rows] = res.z
        return cls(ok, np.array(res.x), np.array(res.y), z, res.info.status, iterations)


class FootstepSolver:
    """The footstep step of every tick: one proxsuite object per structure, counters, status.

    A proxsuite object is created once per :class:`ElasticLayout` (counted in
    :attr:`structures`) and then only updated; it carries the hard rows and the
    ``screened_rows`` elastic rows nearest to their bounds (footstep/screening.py), and a
    solve whose solution violates a row it does not carry continues with that row
    (:attr:`screen_rounds`), up to ``SCREEN_SOLVES`` solves, then on every row
    (:attr:`full_solves`). WARM_START_WITH_PREVIOUS_RESULT is set after an object's first
    solve (before it, proxsuite segfaults); after a failure, or for a horizon with other
    sections, the solve starts from the last solution mapped through the keys, or cold.
    """

    def __init__(self, config: FootstepQPConfig | None = None) -> None:
        self.config = config if config is not None else FootstepQPConfig()
        self._slots: dict[ElasticLayout, _Slot] = {}
        self._slot: _Slot | None = None  # of the last solve
        self.structures = 0  # proxsuite objects created (screened; one per structure)
        self.full_structures = 0  # proxsuite objects of every row (created when first needed)
        self.qp_solves = 0
        self.slack_solves = 0
        self.failures = 0
        self.closed_form_solves = 0
        self.held_solutions = 0
        self.held_after_failure = 0  # failed solves whose tick kept the previous plan
        self.screen_rounds = 0  # solves continued with rows found violated
        self.last_rows_carried = 0  # [-] inequality rows the last solve's proxsuite object has
        self.full_solves = 0  # solves finished on every row
        self.last_status = FootstepStatus.NONE
        self.last_slack = 0.0  # [m] largest slack of the last solve
        self.last_iterations = 0
        self.max_iterations = 0
        self.last_problem: ElasticProblem | None = None
        self.mapped_starts = 0  # solves warm-started through the keys (a new horizon)
        self._last_solved: tuple[ElasticProblem, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._last_attempt: _Attempt | None = None
        self._last_warning = -math.inf  # [s] monotonic

    def reset(self) -> None:
        """Start the next solves cold (the proxsuite objects are kept)."""
        for slot in self._slots.values():
            _cold(slot)
        self._last_solved = None

    def set_config(self, config: FootstepQPConfig) -> None:
        """New weights / limits / solver settings (the objects are created again)."""
        self.config = config
        self._slots.clear()
        self._slot = None
        self._last_solved = None

    def _new_qp(self, problem: ElasticProblem, rows: np.ndarray) -> proxqp.dense.QP:
        L = problem.layout
        qp = proxqp.dense.QP(L.n, L.n_eq, rows.size, False, proxqp.dense.HessianType.Dense)
        qp.settings.eps_abs = self.config.elastic_eps_abs
        qp.settings.eps_rel = 0.0
        qp.settings.eps_primal_inf = INFEASIBILITY_EPS
        qp.settings.eps_dual_inf = INFEASIBILITY_EPS
        qp.settings.max_iter = self.config.elastic_max_iter  # outer iterations
        qp.settings.max_iter_in = MAX_INNER_ITER  # bounded time per tick
        qp.settings.verbose = False
        qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        pb = problem
        qp.init(pb.H, pb.g, pb.A, pb.b, pb.C[rows], pb.l[rows], pb.u[rows])
        return qp

    def _carry(self, slot: _Slot, problem: ElasticProblem, rows: np.ndarray) -> None:
        """Give ``slot.qp`` this tick's problem with the rows ``rows``."""
        pb = problem
        moved = not np.array_equal(rows, slot.rows)
        slot.rows = rows
        # Every matrix is passed: with H, A, C None (proxsuite keeps its copies) the update
        # measured 14.6 us instead of 17.5 us (41 x 119, thread CPU); 3 us does not pay for
        # tracking which matrix changed (A and C change every tick).
        slot.qp.update(
            H=pb.H,
            g=pb.g,
            A=pb.A,
            b=pb.b,
            C=pb.C[rows],
            l=pb.l[rows],
            u=pb.u[rows],
            # The equilibration scales each position's row: computed again only when a
            # position takes another row (measured no better per tick otherwise).
            update_preconditioner=moved,
        )

    def solve(
        self, qp: FootstepQP, row_sections: np.ndarray, skeleton: object = None
    ) -> FootstepSolution:
        """One solve of the elastic problem of ``qp`` (never a retry with other bounds).

        Warm-started from the previous solve of the same structure when ``skeleton``
        (e.g. the horizon's end phases) is that solve's; otherwise, when both this
        problem and the last solved one were built for a :class:`HorizonKeys`, from the
        last solution mapped through the keys (:mod:`~reactive_stepping.footstep.
        warm_start`); cold when there is none.

        Returns the solution with status SOLVED (every bound met), SOLVED_WITH_SLACK (see
        :attr:`last_slack`) or FAILED (solver failure: footsteps clamped into
        reach, eq. (24) fluctuation; counted and warned, rate-limited).
        """
        problem = build_elastic(qp, row_sections, self.config)
        self.last_problem = problem
        problem.skeleton = skeleton
        attempt = self._solve_screened(problem, skeleton)
        self._last_attempt = attempt
        self.qp_solves += 1
        self.last_iterations = attempt.iterations
        self.max_iterations = max(self.max_iterations, self.last_iterations)
        x = attempt.x
        problem.x = x
        if attempt.ok:
            self._last_solved = (problem, x, attempt.y, attempt.z)
            slack = problem.slack_of(x)
            self.last_slack = float(np.max(slack)) if slack.size else 0.0
            if self.last_slack > SLACK_TOL:
                self.slack_solves += 1
                self.last_status = FootstepStatus.SOLVED_WITH_SLACK
                return solution_of(
                    qp, problem.s_of(x), FootstepStatus.SOLVED_WITH_SLACK, self.last_iterations
                )
            self.last_status = FootstepStatus.SOLVED
            return solution_of(qp, problem.s_of(x), FootstepStatus.SOLVED, self.last_iterations)
        self._last_solved = None
        self.failures += 1
        self.last_status = FootstepStatus.FAILED
        self.last_slack = 0.0
        now = time.monotonic()
        if now - self._last_warning >= WARNING_PERIOD:
            self._last_warning = now
            log.warning(
                "footstep QP failed (%s after %d iterations); clamped footsteps used "
                "(%d failures so far)",
                attempt.status,
                self.last_iterations,
                self.failures,
            )
        return solve_fixed_footsteps(qp, clamp_footsteps(qp, qp.footsteps_of(qp.s_ref)))

    def _solve_screened(self, problem: ElasticProblem, skeleton: object) -> _Attempt:
        """The solve of ``problem`` on a working set of its rows (module footstep/
        screening.py), continued with the rows it violates, then on every row."""
        L = problem.layout
        tmpl = problem.template
        assert tmpl is not None
        pinned = tmpl.pinned
        size = L.n_in
        if self.config.screened_rows > 0:
            size = min(L.n_in, int(np.count_nonzero(pinned)) + self.config.screened_rows)
        slot = self._slots.get(L)
        same = slot is not None and slot.warm and skeleton == slot.skeleton
        start = None
        if not same:
            if slot is not None:
                _cold(slot)
            start = self._mapped_start(problem)
        if same:
            assert slot is not None and slot.x is not None and slot.z is not None
            distance = screening.row_distances(problem.C, problem.l, problem.u, slot.x)
            rows = screening.refresh_rows(slot.rows, slot.z, pinned, distance)
        else:
            x_from = start[0] if start is not None else self._default_x(problem)
            distance = screening.row_distances(problem.C, problem.l, problem.u, x_from)
            if start is not None:  # the mapped active rows first
                distance[np.abs(start[2]) > screening.ACTIVE_MULTIPLIER] = -math.inf
            rows = screening.initial_rows(pinned, distance, size)
        if slot is None:
            slot = self._slots[L] = _Slot(self._new_qp(problem, rows), rows)
            self.structures += 1
        else:
            self._carry(slot, problem, rows)
        self._slot = slot
        slot.skeleton = skeleton
        self.last_rows_carried = rows.size
        qp = slot.qp
        if start is None:
            qp.solve()
        else:
            self.mapped_starts += 1
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START
            qp.solve(start[0], start[1], start[2][rows])  # proxsuite's default mu (measured)
            qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        iterations = int(qp.results.info.iter)
        tol = SCREEN_TOL_FACTOR * self.config.elastic_eps_abs  # [m]
        keep = pinned  # rows that may not leave the carried set
        for n_solves in range(1, SCREEN_SOLVES + 1):
            info = qp.results.info
            x = np.array(qp.results.x)
            z_w = np.array(qp.results.z)
            if info.status != proxqp.QPSolverOutput.PROXQP_SOLVED or not np.all(np.isfinite(x)):
                _cold(slot)
                return _Attempt.of(qp, rows, L.n_in, False, iterations)
            if not slot.warm:
                qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                slot.warm = True
            slot.x, slot.z = x, z_w
            violated = np.flatnonzero(
                screening.violations(problem.C, problem.l, problem.u, x) > tol
            )
            if violated.size == 0:
                return _Attempt.of(qp, rows, L.n_in, True, iterations)
            if n_solves == SCREEN_SOLVES:
                break
            distance = screening.row_distances(problem.C, problem.l, problem.u, x)
            # Rows brought in during this solve stay (no row goes out and back in).
            rows, complete = screening.admit_violated(rows, z_w, keep, distance, violated)
            if not complete:
                break
            keep = keep.copy() if keep is pinned else keep
            keep[violated] = True
            self.screen_rounds += 1
            self._carry(slot, problem, rows)
            # From the solution, with the new rows' multipliers 0 (their positions' were) and
            # proxsuite's default proximal parameters: from its previous result they are
            # those it converged with (seen: mu_in 1e-8), and the new rows, violated by
            # up to tenths of a metre, then took 10 000 iterations in a test at 1e-11.
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START
            qp.solve(x, np.array(qp.results.y), z_w)
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            iterations += int(qp.results.info.iter)
        return self._solve_full(slot, problem, iterations)

    def _solve_full(self, slot: _Slot, problem: ElasticProblem, iterations: int) -> _Attempt:
        """The solve on every row (``iterations``: those of the screened solves)."""
        self.full_solves += 1
        pb = problem
        every = np.arange(pb.layout.n_in)
        if slot.full is None:
            slot.full = self._new_qp(pb, every)
            self.full_structures += 1
        else:
            slot.full.update(
                H=pb.H, g=pb.g, A=pb.A, b=pb.b, C=pb.C, l=pb.l, u=pb.u, update_preconditioner=False
            )
        full = slot.full
        self.last_rows_carried = every.size
        full.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        full.solve()  # cold: from the screened solve's (x, y, z) it measured worse (a case of
        # 1 000 iterations without converging where the cold solve takes 58)
        res = full.results
        # The screened object's previous result is not this one: its next solve maps.
        _cold(slot)
        x = np.array(res.x)
        ok = res.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED and bool(np.all(np.isfinite(x)))
        return _Attempt(
            ok,
            x,
            np.array(res.y),
            np.array(res.z),
            res.info.status,
            iterations + int(res.info.iter),
        )

    @staticmethod
    def _default_x(problem: ElasticProblem) -> np.ndarray:
        x = np.zeros(problem.layout.n)
        x[: problem.qp.n] = problem.qp.s_ref  # eq. (33); slacks 0
        return x

    def _mapped_start(
        self, problem: ElasticProblem
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(x, y, z) of the last solution in ``problem``'s layout, or None (no previous
        solution, or one of the two without keys)."""
        if self._last_solved is None or not self.config.warm_start_new_horizon:
            return None
        old, x, y, z = self._last_solved
        old_keys = old.keys()
        new_keys = problem.keys()
        if old_keys is None or new_keys is None:
            return None
        return map_solution(old_keys, x, y, z, new_keys, self._default_x(problem))

    def kkt_residual(self) -> KKTResidual:
        """KKT residuals of the last solve on the production problem (:attr:`last_problem`)
        with proxsuite's multipliers: small on every one is a certificate that the solution
        is the problem's optimum (the problem is convex)."""
        if self._last_attempt is None or self.last_problem is None:
            raise ValueError("no solve yet")
        pb = self.last_problem
        a = self._last_attempt
        x, y, z = a.x, a.y, a.z  # z: every row's (0 for the rows the solve did not carry)
        grad = pb.H @ x + pb.g + pb.A.T @ y + pb.C.T @ z
        cx = pb.C @ x
        ineq = max(float(np.max(pb.l - cx)), float(np.max(cx - pb.u)), 0.0)
        # proxsuite's sign convention: z > 0 on an active upper bound, z < 0 on a lower one;
        # |z| times the distance to that bound, |z| itself on an infinite one.
        gap = np.where(z > 0.0, pb.u - cx, cx - pb.l)
        gap = np.where(np.isfinite(gap), np.abs(gap), 1.0)
        comp = float(np.max(np.abs(z) * gap, initial=0.0))
        return KKTResidual(
            float(np.max(np.abs(grad))), float(np.max(np.abs(pb.A @ x - pb.b))), ineq, comp
        )


class KKTResidual(NamedTuple):
    """KKT residuals of a footstep QP solution (max norms, in the problem's units)."""

    stationarity: float  # |H x + g + A^T y + C^T z|
    equality: float  # |A x - b|
    inequality: float  # violation of l <= C x <= u
    complementarity: float  # |z_i| times the distance to the bound its sign makes active


def _cold(slot: _Slot) -> None:
    if slot.warm:
        slot.qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        slot.warm = False

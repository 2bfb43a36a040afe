"""Footstep + ZMP-fluctuation QP of Section III.A (eqs. 25–36).

The analytic planner of Section II always reaches the terminal COG condition by
adding ZMP fluctuation P4 (eq. 24). Here the future foot placements ``u`` are
decision variables too, so a push is absorbed by moving footsteps and only as
much fluctuation as needed:

    min  1/2 (u - u_ref)^T Q1 (u - u_ref) + 1/2 P4^T Q2 P4          eq. (31)
    s.t. M s = N                                                    eqs. (30), (34), (35)
         reach / no-crossing / swing-speed bounds on u, |fluctuation| <= limit

Decision vector (both planes stacked, same section timing and omega, so the
composition matrices are shared)::

    s = [u_x (n_u), f_x (m), o_x (n_o), u_y (n_u), f_y (m), o_y (n_o)]

where ``f_j = P4_j dT_j^4 / 16`` is the *ZMP fluctuation amplitude* of section j
[m]: adding P4 with the section's boundary ZMP fixed (eq. 14) adds
``P4 tau^2 (tau - dT)^2`` to the ZMP, whose peak is ``P4 dT^4 / 16``. This
diagonal change of variables of eq. (33) makes Q2 and the admissible-fluctuation
bounds physical (1/m^2 and m) and keeps the QP well conditioned when a section is
short. :attr:`FootstepSolution.p4` gives the P4 coefficients back. The optional
``o`` shift single-support pass points inside their sole (the ZMP offsets v_i,
v_f of eqs. 25–26 become decisions within the sole; argument ``shifts``),
weighted by Q3.

Pass points (eq. 29): every ZMP pass point position is either fixed or
``sum_k w_k u_k + v_bar_j`` over decision footsteps (``K`` of eq. 29; the final
point between two feet has weights 1/2, 1/2). The terminal condition is the COG
at rest over a point that may itself depend on a decision footstep (docs/equations.md,
terminal condition): that dependence is moved into M, so

    M = [B_p K - E K_T,  C_hat S]           E = [1, 0]^T              eq. (34)
    N = X_T,fixed - A_hat X1 - B_p v_bar - B_i p_ini - B_v p_vel      eq. (35)

Optionally (``capture_omega``) only the terminal capture point is constrained,
one row per plane instead of two. Q1 is ``q1 I`` (the paper) or ``q1 D^T D`` on
the step displacements (``FootstepQPConfig.footstep_cost``).

Build the problem with :func:`build_footstep_qp`, solve it with
:class:`reactive_stepping.footstep.elastic.FootstepSolver` (the planner's per-tick
solve), :func:`reactive_stepping.footstep.reference_solver.solve_footstep_qp` (the
analysis solver: closed form (32), proxsuite, soft retry, clamped fallback) or
:func:`solve_closed_form`. The weights and limits are
:class:`reactive_stepping.footstep.config.FootstepQPConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from reactive_stepping.errors import InvalidInputError, SolverError
from reactive_stepping.footstep.config import FootstepQPConfig
from reactive_stepping.types import Side

N_PLANES = 2  # x and y
FLUCTUATION_PEAK = 1.0 / 16.0  # max of tau^2 (tau - dT)^2 / dT^4 over a section, at tau = dT/2
BOUND_TOL = 1e-9  # [m] slack when checking whether a closed-form solution respects a bound
INF = math.inf

__all__ = [
    "DecisionFootstep",
    "FootstepQP",
    "FootstepQPConfig",
    "FootstepSolution",
    "QPMatrices",
    "build_footstep_qp",
    "clamp_footsteps",
    "solution_of",
    "solve_closed_form",
    "solve_fixed_footsteps",
]


@dataclass(frozen=True)
class DecisionFootstep:
    """A future foothold the QP may move.

    Attributes:
        side: Which foot lands there.
        reference: (2,) [m] u_ref of eq. (31), world frame.
        yaw: Sole yaw [rad] (not a decision variable).
    """

    side: Side
    reference: np.ndarray
    yaw: float


@dataclass
class QPMatrices:
    """A dense QP in proxsuite form (what :class:`FootstepSolverState` solves).

    min 1/2 x^T H x + g^T x  s.t.  A_eq x = b_eq,  l_in <= C_in x <= u_in,  lb <= x <= ub.
    """

    H: np.ndarray
    g: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    C_in: np.ndarray
    l_in: np.ndarray
    u_in: np.ndarray
    lb: np.ndarray
    ub: np.ndarray


@dataclass
class FootstepQP(QPMatrices):
    """The QP of eq. (31) in proxsuite form.

    min 1/2 s^T H s + g^T s  s.t.  A_eq s = b_eq,  l_in <= C_in s <= u_in,  lb <= s <= ub.

    Attributes:
        n_u: Decision footsteps per plane.
        m: Sections (fluctuation variables per plane).
        scale: (m,) f = P4 * scale (fluctuation amplitude per unit P4) [s^4].
        M: (r, n_u + m) eq. (34), shared by both planes (r = 2, or 1 with a
            capture-point terminal condition).
        N: (r, 2) eq. (35), one column per plane.
        Q: (n_u + m, n_u + m) eq. (36) for one plane: Q1 on the footsteps (see
            ``FootstepQPConfig.footstep_cost``), Q2 diagonal on the fluctuation.
        Q_inv: its inverse.
        s_ref: (n,) eq. (33) stacked.
    """

    n_u: int
    m: int
    scale: np.ndarray
    M: np.ndarray
    N: np.ndarray
    Q: np.ndarray
    Q_inv: np.ndarray
    s_ref: np.ndarray
    footsteps: tuple[DecisionFootstep, ...] = ()
    previous_foothold: np.ndarray = field(default_factory=lambda: np.zeros(2))
    previous_yaw: float = 0.0
    n_o: int = 0
    shifts: tuple[int, ...] = ()

    @property
    def k(self) -> int:
        """Decision variables per plane: n_u footsteps, m fluctuations, n_o pass-point shifts."""
        return self.n_u + self.m + self.n_o

    @property
    def n(self) -> int:
        """Number of decision variables (both planes)."""
        return N_PLANES * self.k

    def plane_slice(self, plane: int) -> slice:
        """Slice of plane 0 (x) or 1 (y) in s."""
        return slice(plane * self.k, (plane + 1) * self.k)

    def footsteps_of(self, s: np.ndarray) -> np.ndarray:
        """(n_u, 2) foot placements [m] contained in s."""
        k = self.k
        return np.stack([s[: self.n_u], s[k : k + self.n_u]], axis=1)

    def fluctuation_of(self, s: np.ndarray) -> np.ndarray:
        """(m, 2) ZMP fluctuation amplitudes [m] contained in s."""
        k, a, b = self.k, self.n_u, self.n_u + self.m
        return np.stack([s[a:b], s[k + a : k + b]], axis=1)

    def shift_of(self, s: np.ndarray) -> np.ndarray:
        """(n_o, 2) shifts [m] of the pass points ``shifts`` inside their soles."""
        k, b = self.k, self.n_u + self.m
        return np.stack([s[b:k], s[k + b :]], axis=1)

    def violation(self, s: np.ndarray) -> float:
        """Largest violation of the inequality bounds by s [m] (0 when feasible)."""
        viol = 0.0
        if self.C_in.shape[0]:
            cs = self.C_in @ s
            viol = max(viol, float(np.max(self.l_in - cs)), float(np.max(cs - self.u_in)))
        viol = max(viol, float(np.max(self.lb - s)), float(np.max(s - self.ub)))
        return max(viol, 0.0)


class FootstepStatus(StrEnum):
    """Outcome of the footstep step of one tick."""

    NONE = "none"  # no tick yet
    CLOSED_FORM = "closed_form"  # the analytic plan is inside every bound: eq. (32), no solve
    HELD = "held"  # the previous QP plan continued (still inside every bound)
    SOLVED = "solved"  # one proxsuite solve, every bound met
    SOLVED_WITH_SLACK = "solved_with_slack"  # ZMP bounds widened by the reported slack
    FAILED = "failed"  # proxsuite did not converge: clamped footsteps, eq. (24) fluctuation


@dataclass
class FootstepSolution:
    """Result of one footstep QP.

    Attributes:
        s: (n,) the decision vector (see module docstring).
        footsteps: (n_u, 2) foot placements [m], world frame.
        fluctuation: (m, 2) ZMP fluctuation amplitude per section and plane [m].
        p4: (m, 2) the P4 coefficients of eq. (19) per plane [m/s^4].
        status: CLOSED_FORM (eq. 32, no bound active), SOLVED (proxsuite),
            SOLVED_WITH_SLACK (infeasible as posed: ZMP bounds widened), or FAILED
            (no solve converged: clamped closed form).
        iterations: proxsuite iterations (0 when not called).
        equality_residual: max |M s - N| [m, m/s].
        shift: (n_o, 2) shifts of single-support ZMP pass points inside their soles [m].
    """

    s: np.ndarray
    footsteps: np.ndarray
    fluctuation: np.ndarray
    p4: np.ndarray
    status: FootstepStatus
    iterations: int = 0
    equality_residual: float = 0.0
    shift: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


def _DtD(n: int) -> np.ndarray:
    """D^T D of the first-difference matrix D (D u = [u_1, u_2 - u_1, ...])."""
    out = 2.0 * np.eye(n)
    out[-1, -1] = 1.0
    i = np.arange(n - 1)
    out[i, i + 1] = -1.0
    out[i + 1, i] = -1.0
    return out


_COSTS: dict[tuple[object, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
_COSTS_SIZE = 64  # [-] cached (Q, Q^-1, H) triples: one per horizon dimension and weights


def _cost_matrices(
    config: FootstepQPConfig, n_u: int, m: int, n_o: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, Q^-1, H) of eq. (36) for one plane (Q) and both (H = diag(Q, Q)).

    They depend only on the weights and the horizon's dimensions (the phase skeleton), so
    they are built once per dimension (read-only here; each problem gets copies, ~1 us).
    """
    key = (config.footstep_cost, config.q1, config.q2, config.q3, n_u, m, n_o)
    cached = _COSTS.get(key)
    if cached is not None:
        return cached
    k = n_u + m + n_o
    # eq. (36): Q = diag(Q1, Q2). Q1 = q1 I ("absolute": each foothold stays near its
    # reference) or q1 D^T D with D the first difference ("relative": each step keeps its
    # displacement from the previous foothold, so after a push the later steps follow
    # the moved one instead of stepping back to where they were).
    Q = np.zeros((k, k))
    Q_inv = np.zeros((k, k))
    if config.footstep_cost == "relative":
        L = np.tril(np.ones((n_u, n_u)))  # D^-1: u = L (step displacements)
        Q[:n_u, :n_u] = config.q1 * _DtD(n_u)
        Q_inv[:n_u, :n_u] = (L @ L.T) / config.q1
    else:
        Q[:n_u, :n_u] = config.q1 * np.eye(n_u)
        Q_inv[:n_u, :n_u] = np.eye(n_u) / config.q1
    idx = np.arange(n_u, n_u + m)
    Q[idx, idx] = config.q2
    Q_inv[idx, idx] = 1.0 / config.q2
    if n_o:
        o_idx = np.arange(n_u + m, k)
        Q[o_idx, o_idx] = config.q3
        Q_inv[o_idx, o_idx] = 1.0 / config.q3
    H = np.zeros((N_PLANES * k, N_PLANES * k))
    H[:k, :k] = Q
    H[k:, k:] = Q
    for a in (Q, Q_inv, H):
        a.setflags(write=False)
    if len(_COSTS) >= _COSTS_SIZE:
        _COSTS.clear()
    _COSTS[key] = (Q, Q_inv, H)
    return Q, Q_inv, H


def _check_finite(name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)):
        raise InvalidInputError(name, value, "must be finite")


def build_footstep_qp(
    *,
    A_hat: np.ndarray,
    B_hat: np.ndarray,
    C_hat: np.ndarray,
    durations: np.ndarray,
    com_state: np.ndarray,
    K: np.ndarray,
    pass_offset: np.ndarray,
    pass_velocity: np.ndarray,
    terminal_weights: np.ndarray,
    terminal_offset: np.ndarray,
    terminal_velocity: np.ndarray,
    footsteps: list[DecisionFootstep] | tuple[DecisionFootstep, ...],
    previous_foothold: np.ndarray,
    previous_yaw: float,
    nominal_separation: float,
    config: FootstepQPConfig,
    swing_box: tuple[np.ndarray, np.ndarray] | None = None,
    first_section_zmp: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    fluctuation_ref: np.ndarray | None = None,
    fluctuation_limits: np.ndarray | None = None,
    n_fixed: int = 0,
    capture_omega: float | None = None,
    shifts: Sequence[int] = (),
    extra_rows: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> FootstepQP:
    """Assemble eqs. (29)–(36) and the bounds of (31) for both planes.

    Args:
        A_hat: (2, 2) eq. (20).
        B_hat: (2, 2(m+1)) eq. (21), columns [p_1, pdot_1, ..., p_{m+1}, pdot_{m+1}].
        C_hat: (2, m) eq. (22).
        durations: (m,) section durations dT_j [s].
        com_state: (2, 2) initial COG state X(T1) (eqs. 37–38), column per plane:
            [[x, y], [xdot, ydot]] [m, m/s].
        K: (m+1, n_u) eq. (29): pass point j is ``K[j] @ u + pass_offset[j]`` (the final
            point between two feet has weights 1/2, 1/2; fixed points have a zero row).
        pass_offset: (m+1, 2) [m] v_bar (eqs. 25–26) plus every fixed contribution.
        pass_velocity: (m+1, 2) [m/s] p_vel, ZMP velocities at the pass points.
        terminal_weights: (n_u,) the terminal COG position is
            ``terminal_weights @ u + terminal_offset`` (docs/equations.md: it moves with the last
            foothold), its velocity ``terminal_velocity``.
        terminal_offset: (2,) [m].
        terminal_velocity: (2,) [m/s].
        footsteps: The n_u decision footsteps in landing order.
        previous_foothold: (2,) [m] the foothold the first decision footstep steps from
            (the stance foot), world frame.
        previous_yaw: Its yaw [rad].
        nominal_separation: Nominal lateral distance between the feet [m].
        config: Weights and limits.
        swing_box: Optional ((2,), (2,)) [m] box reachable by the first decision footstep
            (the current swing foot) in the remaining swing time (eq. 42).
        first_section_zmp: Optional (G (r, 2), lo (r,), hi (r,)): rows
            ``lo <= G @ (f_x1, f_y1) <= hi`` on the fluctuation of the current section,
            e.g. the ZMP kept inside the stance foot at sample times (the caller
            folds the fluctuation-free ZMP into lo and hi).
        fluctuation_ref: Optional (m, 2) [m] reference fluctuation amplitudes (the
            fluctuation part of s_ref, eq. 33; default 0). Passing the analytic plan's
            own fluctuation (eq. 24) makes s_ref satisfy (30) when nothing disturbs
            the plan, so the QP then changes nothing.
        fluctuation_limits: Optional (m, 2) [m] admissible |amplitude| per section and
            plane (default: ``config.max_fluctuation_x/y`` everywhere).
        n_fixed: Leading sections whose fluctuation is fixed at ``fluctuation_ref``
            (sections too short to carry any, see ``planner.plan_horizon``).
        shifts: Pass points (rows of K) that may shift inside their sole: one shift
            variable per plane each, after the fluctuation (layout: u, f, o per plane),
            weighted by ``config.q3``.
        extra_rows: Optional (G (r, 2 k), lo (r,), hi (r,)) general rows on s in this
            layout (k = n_u + m + n_shifts), e.g. the ZMP of every single-support
            section inside its sole and the shifts' own bounds.
        capture_omega: When given [1/s], the terminal condition is relaxed from "at rest
            over the target" to "capture point over the target" (one row per plane).

    Returns:
        The problem, ready for :func:`solve_footstep_qp` or :func:`solve_closed_form`.
    """
    m = C_hat.shape[1]
    n_u = len(footsteps)
    if K.shape != (m + 1, n_u):
        raise InvalidInputError("K", K.shape, f"expected (m+1, n_u) = ({m + 1}, {n_u})")
    if B_hat.shape != (2, 2 * (m + 1)):
        raise InvalidInputError("B_hat", B_hat.shape, f"expected (2, {2 * (m + 1)})")
    _check_finite("com_state", com_state)
    n_o = len(shifts)
    k = n_u + m + n_o
    B_pos = B_hat[:, 0::2]  # B_i and B_p columns (position of each pass point)
    B_vel = B_hat[:, 1::2]  # B_v
    scale = FLUCTUATION_PEAK * np.asarray(durations, dtype=float) ** 4  # f = P4 * scale

    # eq. (34) with the terminal dependence moved into M (docs/equations.md)
    M = np.empty((2, k))
    M[:, :n_u] = B_pos @ K
    M[0, :n_u] -= terminal_weights  # X_T depends on u: moved from N into M
    M[:, n_u : n_u + m] = C_hat / scale  # C_hat P4 = (C_hat / scale) f
    for q, j in enumerate(shifts):
        M[:, n_u + m + q] = B_pos[:, j]
        if j == m:  # the terminal target sits on the last pass point: it shifts too
            M[0, n_u + m + q] -= 1.0

    # eq. (35): N, one column per plane
    X_T = np.zeros((2, N_PLANES))
    X_T[0] = terminal_offset
    X_T[1] = terminal_velocity
    N = X_T - A_hat @ com_state - B_pos @ pass_offset - B_vel @ pass_velocity
    _check_finite("N", N)

    # eq. (36): Q = diag(Q1, Q2). Q1 = q1 I ("absolute": each foothold stays near its
    # reference) or q1 D^T D with D the first difference ("relative": each step keeps its
    # displacement from the previous foothold, so after a push the later steps follow
    # the moved one instead of stepping back to where they were).
    Q, Q_inv, H = (a.copy() for a in _cost_matrices(config, n_u, m, n_o))  # writable copies
    u_ref = np.array([f.reference for f in footsteps], dtype=float).reshape(n_u, N_PLANES)
    s_ref = np.zeros(N_PLANES * k)
    s_ref[:n_u] = u_ref[:, 0]
    s_ref[k : k + n_u] = u_ref[:, 1]
    if fluctuation_ref is not None:
        s_ref[n_u : n_u + m] = fluctuation_ref[:, 0]
        s_ref[k + n_u : k + n_u + m] = fluctuation_ref[:, 1]
    g = -(H @ s_ref)

    if capture_omega is not None:
        # Terminal capture point instead of rest: x + xdot / omega = target (one row per
        # plane). The COG then converges to the target with the ZMP held there: the
        # horizon's end state is 0-step capturable, which is all the next re-plan needs.
        E_c = np.array([[1.0, 1.0 / capture_omega]])
        M = E_c @ M
        N = E_c @ N
    r = M.shape[0]
    A_eq = np.zeros((r * N_PLANES, N_PLANES * k))
    A_eq[:r, :k] = M
    A_eq[r:, k:] = M
    b_eq = np.concatenate([N[:, 0], N[:, 1]])

    # Box bounds: swing-speed feasibility on the first footstep, admissible fluctuation.
    lb = np.full(N_PLANES * k, -INF)
    ub = np.full(N_PLANES * k, INF)
    fx = slice(n_u, n_u + m)
    fy = slice(k + n_u, k + n_u + m)
    if fluctuation_limits is None:
        ub[fx] = config.max_fluctuation_x
        ub[fy] = config.max_fluctuation_y
    else:
        ub[fx] = fluctuation_limits[:, 0]
        ub[fy] = fluctuation_limits[:, 1]
    lb[fx] = -ub[fx]
    lb[fy] = -ub[fy]
    for j in range(min(n_fixed, m)):
        for i_fix in (n_u + j, k + n_u + j):
            lb[i_fix] = ub[i_fix] = s_ref[i_fix]
    if swing_box is not None and n_u > 0:
        lo, hi = swing_box
        lb[0], ub[0] = lo[0], hi[0]
        lb[k], ub[k] = lo[1], hi[1]

    # Reach and no-crossing (general rows, they couple x and y through the yaw).
    lateral_low = max(nominal_separation - config.reach_inward, config.min_foot_separation)
    lateral_high = max(nominal_separation + config.reach_outward, lateral_low)
    n_zmp = 0 if first_section_zmp is None else first_section_zmp[0].shape[0]
    n_extra = 0 if extra_rows is None else extra_rows[0].shape[0]
    n_in = 2 * n_u + n_zmp + n_extra
    C_in = np.zeros((n_in, N_PLANES * k))
    l_in = np.empty(n_in)
    u_in = np.empty(n_in)
    z0 = 2 * n_u
    if first_section_zmp is not None:
        G, lo_z, hi_z = first_section_zmp
        C_in[z0 : z0 + n_zmp, n_u] = G[:, 0]
        C_in[z0 : z0 + n_zmp, k + n_u] = G[:, 1]
        l_in[z0 : z0 + n_zmp] = lo_z
        u_in[z0 : z0 + n_zmp] = hi_z
    if extra_rows is not None:
        e0 = n_in - n_extra
        C_in[e0:] = extra_rows[0]
        l_in[e0:] = extra_rows[1]
        u_in[e0:] = extra_rows[2]
    prev_pos = np.asarray(previous_foothold, dtype=float)
    prev_yaw = previous_yaw
    for i, fs in enumerate(footsteps):
        cy, sy = math.cos(prev_yaw), math.sin(prev_yaw)
        sign = fs.side.lateral_sign
        forward = (cy, sy)
        lateral = (-sy * sign, cy * sign)  # outward direction for this foot
        for r, (ax, ay), lo_r, hi_r in (
            (2 * i, forward, -config.reach_backward, config.reach_forward),
            (2 * i + 1, lateral, lateral_low, lateral_high),
        ):
            C_in[r, i] = ax
            C_in[r, k + i] = ay
            if i == 0:  # relative to the fixed stance foot
                off = ax * prev_pos[0] + ay * prev_pos[1]
            else:  # relative to the previous decision footstep
                C_in[r, i - 1] = -ax
                C_in[r, k + i - 1] = -ay
                off = 0.0
            l_in[r] = lo_r + off
            u_in[r] = hi_r + off
        prev_yaw = fs.yaw
    return FootstepQP(
        n_u=n_u,
        m=m,
        scale=scale,
        M=M,
        N=N,
        Q=Q,
        Q_inv=Q_inv,
        s_ref=s_ref,
        H=H,
        g=g,
        A_eq=A_eq,
        b_eq=b_eq,
        C_in=C_in,
        l_in=l_in,
        u_in=u_in,
        lb=lb,
        ub=ub,
        footsteps=tuple(footsteps),
        previous_foothold=prev_pos.copy(),
        previous_yaw=previous_yaw,
        n_o=n_o,
        shifts=tuple(shifts),
    )


def _equality_ls(M: np.ndarray, Qinv: np.ndarray, s_ref: np.ndarray, N: np.ndarray) -> np.ndarray:
    """eq. (32) for one plane: s_ref - Q^-1 M^T (M Q^-1 M^T)^-1 (M s_ref - N)."""
    MQ = M @ Qinv if Qinv.ndim == 2 else M * Qinv  # M Q^-1
    lam = np.linalg.solve(MQ @ M.T, M @ s_ref - N)
    return s_ref - MQ.T @ lam


def solution_of(
    qp: FootstepQP, s: np.ndarray, status: FootstepStatus, iterations: int = 0
) -> FootstepSolution:
    k = qp.k
    fluct = qp.fluctuation_of(s)
    res = max(
        float(np.max(np.abs(qp.M @ s[:k] - qp.N[:, 0]))),
        float(np.max(np.abs(qp.M @ s[k:] - qp.N[:, 1]))),
    )
    return FootstepSolution(
        s=s,
        footsteps=qp.footsteps_of(s),
        fluctuation=fluct,
        p4=fluct / qp.scale[:, None],
        status=status,
        iterations=iterations,
        equality_residual=res,
        shift=qp.shift_of(s),
    )


def solve_closed_form(qp: FootstepQP) -> FootstepSolution:
    """eq. (32) for both planes: the optimum of (31) when no bound is active.

    Raises:
        SolverError: when M Q^-1 M^T is singular or the result is not finite.
    """
    k = qp.k
    Qinv = qp.Q_inv
    try:
        s = np.concatenate(
            [
                _equality_ls(qp.M, Qinv, qp.s_ref[:k], qp.N[:, 0]),
                _equality_ls(qp.M, Qinv, qp.s_ref[k:], qp.N[:, 1]),
            ]
        )
    except np.linalg.LinAlgError as exc:
        raise SolverError(f"eq. (32): M Q^-1 M^T is singular: {exc}") from exc
    if not np.all(np.isfinite(s)):
        raise SolverError("eq. (32) produced a non-finite solution")
    return solution_of(qp, s, FootstepStatus.CLOSED_FORM)


def clamp_footsteps(qp: FootstepQP, footsteps: np.ndarray) -> np.ndarray:
    """Project foot placements, in landing order, into their reach regions and boxes.

    Each footstep is clamped in the frame of the (already clamped) previous
    foothold: forward in [-backward, forward], lateral in [low, high] (the rows of
    ``C_in``), then into the swing box. Returns a new (n_u, 2) array.
    """
    out = np.array(footsteps, dtype=float).reshape(qp.n_u, N_PLANES)
    k = qp.k
    prev = qp.previous_foothold
    for i in range(qp.n_u):
        rel = out[i] - prev
        for r in (2 * i, 2 * i + 1):
            axis = np.array([qp.C_in[r, i], qp.C_in[r, k + i]])
            off = qp.l_in[r] - (axis @ prev if i == 0 else 0.0)
            hi = qp.u_in[r] - (axis @ prev if i == 0 else 0.0)
            proj = float(axis @ rel)
            rel = rel + axis * (min(max(proj, off), hi) - proj)
        out[i] = prev + rel
        out[i, 0] = min(max(out[i, 0], qp.lb[i]), qp.ub[i])
        out[i, 1] = min(max(out[i, 1], qp.lb[k + i]), qp.ub[k + i])
        prev = out[i]
    return out


def solve_fixed_footsteps(qp: FootstepQP, footsteps: np.ndarray) -> FootstepSolution:
    """Footsteps given; the least-Q2 fluctuation that meets eq. (30) (unbounded).

    Used by the fallback: the terminal condition still holds exactly; only the
    fluctuation bound may be exceeded.
    """
    k = qp.k
    u = np.asarray(footsteps, dtype=float).reshape(qp.n_u, N_PLANES)
    s = np.zeros(qp.n)  # pass-point shifts stay 0
    f_cols = slice(qp.n_u, qp.n_u + qp.m)
    Mf = qp.M[:, f_cols]
    Qinv = np.diag(qp.Q)[f_cols] ** -1.0  # Q2 is diagonal
    for plane in range(N_PLANES):
        rhs = qp.N[:, plane] - qp.M[:, : qp.n_u] @ u[:, plane]
        f = _equality_ls(Mf, Qinv, np.zeros(qp.m), rhs)
        s[plane * k : plane * k + qp.n_u] = u[:, plane]
        s[plane * k + qp.n_u : plane * k + qp.n_u + qp.m] = f
    if not np.all(np.isfinite(s)):
        raise SolverError("fixed-footstep fluctuation is not finite")
    return solution_of(qp, s, FootstepStatus.FAILED)

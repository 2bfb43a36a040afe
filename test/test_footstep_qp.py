"""Footstep QP (eqs. 29–36): closed form (32) vs proxsuite, equality (30), KKT, bounds, fallback."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import qpsolvers

from reactive_stepping.footstep.qp import (
    DecisionFootstep,
    FootstepQP,
    FootstepQPConfig,
    FootstepStatus,
    build_footstep_qp,
    clamp_footsteps,
    solve_closed_form,
)
from reactive_stepping.footstep.reference_solver import (
    FootstepSolverState,
    soften_footstep_qp,
    solve_footstep_qp,
)
from reactive_stepping.planning.gait import GaitConfig, nominal_walk
from reactive_stepping.planning.planner import HorizonPlan, PlannerConfig, plan_horizon

LOOSE = FootstepQPConfig(
    reach_forward=1.0,
    reach_backward=1.0,
    reach_outward=1.0,
    reach_inward=1.0,
    min_foot_separation=0.0,
    max_fluctuation_x=0.5,
    max_fluctuation_y=0.5,
    max_fluctuation_double_x=0.5,
    max_fluctuation_double_y=0.5,
)
T_SINGLE = 1.0  # [s] a time inside the first single support of the nominal walk
PUSH = (0.25, 0.15)  # [m/s] COG velocity offset of the pushed cases


def horizon(
    t: float = T_SINGLE, push: tuple[float, float] = (0.0, 0.0)
) -> tuple[HorizonPlan, list]:
    """An analytic plan of the nominal walk at ``t``, from the nominal state plus a push."""
    cfg = PlannerConfig(gait=GaitConfig())
    walk = nominal_walk(cfg.gait, 6)
    from reactive_stepping.planning.planner import SequentialPlanner

    planner = SequentialPlanner(walk, cfg)
    tick = 5e-3  # [s]
    k = 0
    while k * tick < t - 1e-9:
        planner.update(k * tick)
        k += 1
    cx, cy, zx, zy = planner.commanded(t)
    cx = (cx[0], cx[1] + push[0])
    cy = (cy[0], cy[1] + push[1])
    base = plan_horizon(walk, walk.footsteps, t, cx, cy, zx, zy, cfg)
    return base, list(walk.footsteps)


def build(base: HorizonPlan, footsteps: list, cfg: FootstepQPConfig, **kw: object) -> FootstepQP:
    pp = base.pass_points
    free = pp.free_steps
    decisions = [
        DecisionFootstep(footsteps[k].side, np.array(footsteps[k].position[:2]), footsteps[k].yaw)
        for k in free
    ]
    prev = footsteps[free[0] - 1]
    com = np.array(
        [[base.com_start_x[0], base.com_start_y[0]], [base.com_start_x[1], base.com_start_y[1]]]
    )
    comp = base.composition
    return build_footstep_qp(
        A_hat=comp.A_hat,
        B_hat=comp.B_hat,
        C_hat=comp.C_hat,
        durations=np.asarray(base.durations),
        com_state=com,
        K=pp.K,
        pass_offset=pp.offset,
        pass_velocity=pp.velocity,
        terminal_weights=pp.K[-1],
        terminal_offset=pp.offset[-1],
        terminal_velocity=np.zeros(2),
        footsteps=decisions,
        previous_foothold=np.array(prev.position[:2]),
        previous_yaw=prev.yaw,
        nominal_separation=GaitConfig().step_width,
        config=cfg,
        **kw,  # type: ignore[arg-type]
    )


def terminal_residual(base: HorizonPlan, qp: FootstepQP, s: np.ndarray) -> float:
    """Eq. (17) evaluated independently with the composition: X(T_{m+1}) - target."""
    comp = base.composition
    u = qp.footsteps_of(s)
    p4 = qp.fluctuation_of(s) / qp.scale[:, None]
    pp = base.pass_points
    pos = pp.K @ u + pp.offset
    worst = 0.0
    for plane, start in ((0, base.com_start_x), (1, base.com_start_y)):
        p_hat = np.column_stack([pos[:, plane], pp.velocity[:, plane]]).ravel()
        x_end = comp.A_hat @ np.array(start) + comp.B_hat @ p_hat + comp.C_hat @ p4[:, plane]
        target = np.array([pos[-1, plane], 0.0])  # at rest over the moved last pass point
        worst = max(worst, float(np.max(np.abs(x_end - target))))
    return worst


@pytest.mark.parametrize(("cost", "tol"), [("absolute", 1e-8), ("relative", 1e-7)])
def test_no_bound_active_qp_equals_closed_form(cost: str, tol: float) -> None:
    """Paper's diagonal Q1 to 1e-8; the step-displacement Q1 is worse conditioned."""
    base, steps = horizon(push=PUSH)
    qp = build(
        base, steps, dataclasses.replace(LOOSE, footstep_cost=cost)
    )  # paper's s_ref = [u_ref; 0], eq. (33)
    closed = solve_closed_form(qp)
    assert qp.violation(closed.s) == 0.0  # truly no bound active
    state = FootstepSolverState(FootstepQPConfig(eps_abs=1e-12))
    sol = solve_footstep_qp(qp, state, skip_qp_when_inactive=False)
    assert sol.status is FootstepStatus.SOLVED
    np.testing.assert_allclose(sol.s, closed.s, atol=tol, rtol=0.0)  # eq. (32)
    assert closed.equality_residual < 1e-8  # eq. (30) as assembled (entries ~ e^{omega T})
    assert terminal_residual(base, qp, closed.s) < 1e-8  # eq. (30) from the composition
    # The push moved footsteps (it is not the trivial solution).
    assert np.max(np.abs(closed.footsteps - qp.footsteps_of(qp.s_ref))) > 1e-3


def test_terminal_target_moves_with_last_foothold() -> None:
    """Corrected eq. (34): X(T_{m+1}) depends on the decision; left in N the COG misses the foot."""
    base, steps = horizon(push=PUSH)
    qp = build(base, steps, LOOSE)
    sol = solve_closed_form(qp)
    assert terminal_residual(base, qp, sol.s) < 1e-8
    # Same problem with the terminal dependence dropped from M (the naive eq. 34):
    naive = build(base, steps, LOOSE)
    naive.M[0, : naive.n_u] += base.pass_points.K[-1]
    k = naive.n_u + naive.m
    naive.A_eq[:2, :k] = naive.M
    naive.A_eq[2:, k:] = naive.M
    wrong = solve_closed_form(naive)
    assert terminal_residual(base, naive, wrong.s) > 1e-3


def kkt_residuals(qp: FootstepQP, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> dict[str, float]:
    n_in = qp.C_in.shape[0]
    z_in, z_box = z[:n_in], z[n_in:]
    stat = qp.H @ x + qp.g + qp.A_eq.T @ y + qp.C_in.T @ z_in + z_box
    cx = qp.C_in @ x
    # complementarity: positive multipliers at upper bounds, negative at lower ones
    comp_in = np.where(
        z_in > 0, z_in * (qp.u_in - cx), np.where(z_in < 0, z_in * (qp.l_in - cx), 0.0)
    )
    finite_ub = np.where(np.isfinite(qp.ub), qp.ub, x)
    finite_lb = np.where(np.isfinite(qp.lb), qp.lb, x)
    comp_box = np.where(
        z_box > 0, z_box * (finite_ub - x), np.where(z_box < 0, z_box * (finite_lb - x), 0.0)
    )
    return {
        "stationarity": float(np.max(np.abs(stat))),
        "equality": float(np.max(np.abs(qp.A_eq @ x - qp.b_eq))),
        "inequality": qp.violation(x),
        "complementarity": float(
            max(np.max(np.abs(comp_in), initial=0.0), np.max(np.abs(comp_box)))
        ),
    }


@pytest.mark.parametrize("push", [(0.0, 0.2), (0.1, 0.1), (-0.1, -0.1)])
def test_bounds_active_kkt_and_bounds_respected(push: tuple[float, float]) -> None:
    tight = FootstepQPConfig()
    base, steps = horizon(push=push)
    half = (0.095, 0.055)  # [m] stance sole minus margin
    sx = base.section_x(0)
    qp = build(
        base,
        steps,
        tight,
        swing_box=(np.array([0.05, 0.0]), np.array([0.30, 0.25])),
        first_section_zmp=_sole_rows(base, steps, half),
    )
    closed = solve_closed_form(qp)
    assert qp.violation(closed.s) > 1e-3  # the bounds matter here
    state = FootstepSolverState(FootstepQPConfig(eps_abs=1e-10))
    sol = solve_footstep_qp(qp, state)
    assert sol.status is FootstepStatus.SOLVED
    y, z = state.multipliers()
    res = kkt_residuals(qp, sol.s, y, z)
    assert res["stationarity"] < 1e-6, res
    assert res["equality"] < 1e-8, res
    assert res["inequality"] < 1e-8, res
    assert res["complementarity"] < 1e-6, res
    # Same optimum from an independent solver (DAQP, active set).
    ref = qpsolvers.solve_qp(
        qp.H,
        qp.g,
        np.vstack([qp.C_in, -qp.C_in]),
        np.concatenate([qp.u_in, -qp.l_in]),
        qp.A_eq,
        qp.b_eq,
        qp.lb,
        qp.ub,
        solver="daqp",
    )
    assert ref is not None
    np.testing.assert_allclose(sol.s, ref, atol=1e-6)
    # Bounds, checked on the physical quantities.
    u = sol.footsteps
    assert 0.05 - 1e-8 <= u[0, 0] <= 0.30 + 1e-8 and 0.0 - 1e-8 <= u[0, 1] <= 0.25 + 1e-8
    assert np.all(np.abs(sol.fluctuation[1:, 0]) <= tight.max_fluctuation_double_x + 1e-8)
    assert np.all(np.abs(sol.fluctuation[1:, 1]) <= tight.max_fluctuation_double_y + 1e-8)
    assert terminal_residual(base, qp, sol.s) < 1e-7
    del sx


def _sole_rows(base: HorizonPlan, steps: list, half: tuple[float, float]) -> tuple[np.ndarray, ...]:
    from reactive_stepping.footstep.rows import stance_zmp_rows

    stance = steps[0]  # T_SINGLE is in single support 1, on footsteps[0]
    return stance_zmp_rows(base, (np.array(stance.position[:2]), stance.yaw, *half))[:3]


def test_stance_zmp_rows_keep_the_zmp_in_the_sole() -> None:
    base, steps = horizon(push=(0.0, 0.2))
    half = (0.095, 0.055)
    qp = build(base, steps, FootstepQPConfig(), first_section_zmp=_sole_rows(base, steps, half))
    sol = solve_footstep_qp(qp, FootstepSolverState())
    assert sol.status is FootstepStatus.SOLVED
    # Rebuild the first section's ZMP with the solution and sample it densely.
    from reactive_stepping.planning.lipm import SectionTrajectory

    stance = np.array(steps[0].position[:2])
    pp = base.pass_points
    pos = pp.K @ sol.footsteps + pp.offset
    d = base.durations[0]
    for plane, start, half_p in ((0, base.com_start_x, half[0]), (1, base.com_start_y, half[1])):
        sec = SectionTrajectory.from_boundary(
            d,
            base.omega,
            start,
            (pos[0, plane], pp.velocity[0, plane]),
            (pos[1, plane], pp.velocity[1, plane]),
            sol.p4[0, plane],
        )
        zmp = np.array([sec.zmp_position(tau) for tau in np.linspace(0.0, d, 201)])
        # sampled rows at 1/4, 1/2, 3/4: allow the small overshoot between samples
        assert np.max(np.abs(zmp - stance[plane])) <= half_p + 0.01


def test_clamped_fallback_is_finite_and_meets_the_terminal_condition() -> None:
    base, steps = horizon(push=(0.6, 0.6))
    impossible = FootstepQPConfig(
        reach_forward=0.05,
        reach_backward=0.0,
        reach_outward=0.0,
        reach_inward=0.0,
        max_fluctuation_x=0.0,
        max_fluctuation_y=0.0,
        max_fluctuation_double_x=0.0,
        max_fluctuation_double_y=0.0,
        soft_bound_weight=0.0,  # no soft retry: straight to the fallback
    )
    qp = build(base, steps, impossible)
    state = FootstepSolverState(impossible)
    sol = solve_footstep_qp(qp, state)
    assert sol.status is FootstepStatus.FAILED
    assert state.fallbacks == 1
    assert np.all(np.isfinite(sol.s))
    assert sol.equality_residual < 1e-8  # fluctuation re-solved: the COG still ends at rest
    clamped = clamp_footsteps(qp, sol.footsteps)
    np.testing.assert_allclose(clamped, sol.footsteps, atol=1e-12)  # inside reach


def test_warm_start_reuses_the_solver_and_counts() -> None:
    tight = FootstepQPConfig()
    state = FootstepSolverState(tight)
    iters = []
    for dv in (0.18, 0.19, 0.20):
        base, steps = horizon(push=(0.0, dv))
        qp = build(base, steps, tight)
        sol = solve_footstep_qp(qp, state)
        assert sol.status is FootstepStatus.SOLVED
        iters.append(sol.iterations)
    assert state.qp_solves == 3 and state.fallbacks == 0
    assert math.isfinite(sum(iters))


def _solve_daqp(p: object) -> np.ndarray:
    """The same problem by an independent solver (DAQP, active set), through qpsolvers."""
    ref = qpsolvers.solve_qp(
        p.H,
        p.g,
        np.vstack([p.C_in, -p.C_in]),
        np.concatenate([p.u_in, -p.l_in]),  # type: ignore[attr-defined]
        p.A_eq,
        p.b_eq,
        p.lb,
        p.ub,
        solver="daqp",  # type: ignore[attr-defined]
    )
    assert ref is not None
    return np.asarray(ref)


def test_infeasible_zmp_bounds_are_solved_soft_with_reach_and_terminal_kept() -> None:
    """No fluctuation allowed, a large push: infeasible as posed, solved with soft bounds.

    The equality (terminal condition, eq. 30) and the reach rows hold exactly; the
    ZMP bounds are violated by the slack, which is the least-squares violation
    (same optimum as DAQP on the softened problem).
    """
    base, steps = horizon(push=(0.6, 0.6))
    cfg = FootstepQPConfig(
        max_fluctuation_x=0.0,
        max_fluctuation_y=0.0,
        max_fluctuation_double_x=0.0,
        max_fluctuation_double_y=0.0,
        soft_bound_weight=1e5,
    )
    qp = build(base, steps, cfg)
    state = FootstepSolverState(dataclasses.replace(cfg, soft_bound_weight=0.0))
    assert solve_footstep_qp(qp, state).status is FootstepStatus.FAILED  # infeasible as posed
    state = FootstepSolverState(cfg)
    sol = solve_footstep_qp(qp, state)
    assert sol.status is FootstepStatus.SOLVED_WITH_SLACK
    assert state.soft_solves == 1 and state.fallbacks == 0
    assert sol.equality_residual < 1e-8
    assert terminal_residual(base, qp, sol.s) < 1e-7
    n_reach = 2 * qp.n_u
    reach = qp.C_in[:n_reach] @ sol.s
    assert np.all(reach >= qp.l_in[:n_reach] - 1e-8) and np.all(reach <= qp.u_in[:n_reach] + 1e-8)
    assert qp.violation(sol.s) > 1e-3  # the ZMP bounds are what gave way
    soft = soften_footstep_qp(qp, cfg.soft_bound_weight)
    ref = _solve_daqp(soft)
    np.testing.assert_allclose(sol.s, ref[: qp.n], atol=1e-6)
    # Each slack is the violation of its bound: l <= a^T s + sigma <= u, and no more.
    sigma = ref[qp.n :]
    assert sigma.size == soft.H.shape[0] - qp.n and np.abs(sigma).max() > 1e-3


def test_soft_problem_keeps_the_optimum_of_a_feasible_qp() -> None:
    """A feasible QP with active bounds: softening it moves the optimum by O(1/w) at most."""
    base, steps = horizon(push=(0.0, 0.2))
    half = (0.095, 0.055)
    qp = build(base, steps, FootstepQPConfig(), first_section_zmp=_sole_rows(base, steps, half))
    hard = solve_footstep_qp(qp, FootstepSolverState())
    assert hard.status is FootstepStatus.SOLVED
    for weight in (1e5, 1e7):
        ref = _solve_daqp(soften_footstep_qp(qp, weight))
        assert np.max(np.abs(ref[: qp.n] - hard.s)) < 10.0 / weight
        assert np.max(np.abs(ref[qp.n :])) < 10.0 / weight  # slacks ~ 0: nothing violated

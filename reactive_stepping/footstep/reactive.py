"""One reactive re-plan: the analytic plan (eq. 24), then the footstep QP (eqs. 29-36).

:func:`reactive_plan` is what :class:`~reactive_stepping.stepping.stepper.ReactiveStepper`
runs every walking tick (and ``reactive-stepping plan`` through
:func:`~reactive_stepping.stepping.replan.make_reactive_replan`).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Sequence

import numpy as np

from reactive_stepping.footstep.elastic import FootstepSolver, FootstepStatus
from reactive_stepping.footstep.feasibility import analytic_plan_feasible
from reactive_stepping.footstep.qp import (
    DecisionFootstep,
    FootstepQP,
    FootstepQPConfig,
    FootstepSolution,
    build_footstep_qp,
)
from reactive_stepping.footstep.rows import double_support_rows, single_sections, sole_rows
from reactive_stepping.footstep.warm_start import HorizonKeys
from reactive_stepping.planning.gait import PhaseKind, Walk
from reactive_stepping.planning.lipm import Float2
from reactive_stepping.planning.planner import HorizonPlan, PlannerConfig, plan_horizon
from reactive_stepping.reference import Footstep


def reactive_plan(
    walk: Walk,
    footsteps: Sequence[Footstep],
    t: float,
    com_x: Float2,
    com_y: Float2,
    zmp_x: Float2,
    zmp_y: Float2,
    planner_cfg: PlannerConfig,
    qp_cfg: FootstepQPConfig,
    solver: FootstepSolver,
    *,
    swing_box: tuple[np.ndarray, np.ndarray]
    | Callable[[], tuple[np.ndarray, np.ndarray]]
    | None = None,
    sole_half_extents: tuple[float, float] | None = None,
    current_p4: Float2 | None = None,
    previous_qp_plan: HorizonPlan | None = None,
) -> tuple[HorizonPlan, tuple[Footstep, ...], FootstepSolution | None]:
    """One reactive re-plan: eq. (24) plan for the structure, then the footstep QP.

    Args:
        walk, footsteps, t, com_x, com_y, zmp_x, zmp_y, planner_cfg: as
            :func:`reactive_stepping.planning.planner.plan_horizon` (footsteps = current plan).
        qp_cfg: Weights and limits.
        solver: Warm-start memory.
        swing_box: Landing box of the current swing foot (eq. 42), world [m], or a
            function computing it (called only when the QP is needed).
        sole_half_extents: (half length, half width) [m] of the region of the stance
            sole the ZMP must stay in while the first section is (or ends with) a
            single support; None: only the amplitude bounds.
        current_p4: (x, y) P4 being executed (see ``plan_horizon``).
        previous_qp_plan: The previous tick's QP plan, when nothing disturbed the plan
            since: if the horizon has the same sections, its continuation is the same
            trajectory (same P4 and pass points from the current ZMP on); while it still
            respects every bound it is kept and the QP is not solved again (a plan
            solved with slack is not held: re-solving it from the next state measured
            better in the paper's left push, which fell when it was held). When the
            solve fails (status FAILED, counted and warned by ``solver``) its
            continuation is the plan, reported HELD; without one, clamped footsteps.

    Returns:
        (plan, footsteps with the QP's placements, solution or None when no
        footstep is free).
    """
    base = plan_horizon(
        walk,
        footsteps,
        t,
        com_x,
        com_y,
        zmp_x,
        zmp_y,
        planner_cfg,
        current_p4=current_p4,
        check=False,
    )
    pp = base.pass_points
    free = pp.free_steps
    if not free:
        return base, tuple(footsteps), None
    if analytic_plan_feasible(base, walk, footsteps, t, qp_cfg, sole_half_extents):
        # s_ref = (u_ref, eq. 24 fluctuation) satisfies (30) by construction; inside every
        # bound it is the optimum of (31) (eq. 32's correction term vanishes): no QP.
        solver.closed_form_solves += 1
        solver.last_status = FootstepStatus.CLOSED_FORM
        return base, tuple(footsteps), None
    held = _continue_plan(previous_qp_plan, base)
    if held is not None and analytic_plan_feasible(
        held, walk, footsteps, t, qp_cfg, sole_half_extents
    ):
        solver.held_solutions += 1
        solver.last_status = FootstepStatus.HELD
        return held, tuple(footsteps), None
    if callable(swing_box):
        swing_box = swing_box()
    comp = base.composition
    K = pp.K
    col = {kk: c for c, kk in enumerate(free)}
    decisions = [
        DecisionFootstep(
            footsteps[kk].side, np.array(footsteps[kk].position[:2]), footsteps[kk].yaw
        )
        for kk in free
    ]
    prev = footsteps[free[0] - 1]
    com_state = np.array([[com_x[0], com_y[0]], [com_x[1], com_y[1]]])
    ox, oy = planner_cfg.terminal_com_offset
    term_off = pp.offset[-1] + np.array([ox, oy])
    durations = np.asarray(base.durations)

    def build() -> tuple[FootstepQP, tuple[int, ...], np.ndarray]:
        shifts: tuple[int, ...] = ()
        extra = None
        row_sections = np.zeros(0, dtype=int)  # section bounded by each sole / hull row
        ss_sections: list[int] = []
        ds_rows = None
        if sole_half_extents is not None:
            ss_sections = single_sections(base, walk)
            if ss_sections:
                shifts, extra, row_sections = sole_rows(
                    base,
                    walk,
                    footsteps,
                    free,
                    t,
                    ss_sections,
                    sole_half_extents,
                    shift=qp_cfg.shift_pass_point,
                )
            ds_rows = double_support_rows(base, walk, footsteps, free, t, sole_half_extents, shifts)
            if ds_rows is not None:
                row_sections = np.concatenate(
                    [row_sections, np.zeros(ds_rows[0].shape[0], dtype=int)]
                )
                if extra is None:
                    extra = ds_rows
                else:
                    extra = (
                        np.vstack([extra[0], ds_rows[0]]),
                        np.concatenate([extra[1], ds_rows[1]]),
                        np.concatenate([extra[2], ds_rows[2]]),
                    )
        limits = np.empty((len(durations), 2))
        for j, q in enumerate(base.end_phases):
            single = q >= 0 and walk.phases[q].kind is PhaseKind.SINGLE
            limits[j] = (
                (qp_cfg.max_fluctuation_x, qp_cfg.max_fluctuation_y)
                if single
                else (qp_cfg.max_fluctuation_double_x, qp_cfg.max_fluctuation_double_y)
            )
        for j in ss_sections:
            limits[j] = math.inf  # the sole rows bound the whole ZMP, not only the fluctuation
        if ds_rows is not None:
            limits[0] = math.inf  # the hull rows bound the double-support ZMP
        qp = build_footstep_qp(
            A_hat=comp.A_hat,
            B_hat=comp.B_hat,
            C_hat=comp.C_hat,
            durations=durations,
            com_state=com_state,
            K=K,
            pass_offset=pp.offset,
            pass_velocity=pp.velocity,
            terminal_weights=K[-1],
            terminal_offset=term_off,
            terminal_velocity=np.asarray(planner_cfg.terminal_com_velocity, dtype=float),
            footsteps=decisions,
            previous_foothold=np.array(prev.position[:2]),
            previous_yaw=prev.yaw,
            nominal_separation=walk.config.step_width,
            config=qp_cfg,
            swing_box=swing_box if col.get(free[0]) == 0 else None,
            fluctuation_ref=f_ref,
            fluctuation_limits=limits,
            n_fixed=0,  # the QP may change what a short section executes (its ZMP is bounded)
            capture_omega=capture_omega,
            shifts=shifts,
            extra_rows=extra,
        )
        return qp, shifts, row_sections

    ends_walk = base.end_phases[-1] < 0 or walk.phases[base.end_phases[-1]].kind is PhaseKind.SETTLE
    capture_omega = None if (qp_cfg.terminal == "rest" or ends_walk) else base.omega
    f_ref = np.column_stack([base.p4_x, base.p4_y]) * (durations**4 / 16.0)[:, None]
    qp, shifts, row_sections = build()
    horizon = HorizonKeys(
        end_phases=tuple(base.end_phases),
        free=tuple(free),
        first_double=base.end_phases[0] >= 0
        and walk.phases[base.end_phases[0]].kind is not PhaseKind.SINGLE,
    )
    sol = solver.solve(qp, row_sections, horizon)  # one elastic solve, no retry
    if sol.status is FootstepStatus.FAILED and held is not None:
        # The previous QP plan continued to this tick (same sections, same start; computed
        # above): the failure is counted and warned by the solver, the plan reports HELD.
        solver.held_solutions += 1
        solver.held_after_failure += 1
        solver.last_status = FootstepStatus.HELD
        return held, tuple(footsteps), None
    new_steps = list(footsteps)
    for kk in free:
        c = col[kk]
        f = footsteps[kk]
        new_steps[kk] = dataclasses.replace(
            f, position=(float(sol.footsteps[c, 0]), float(sol.footsteps[c, 1]), f.position[2])
        )
    if sol.status is FootstepStatus.FAILED:
        # No plan to continue: clamped footsteps (inside reach, swing speed) with the
        # analytic fluctuation of eq. (24): the terminal condition holds; only the ZMP
        # bound may be exceeded.
        plan = plan_horizon(
            walk,
            new_steps,
            t,
            com_x,
            com_y,
            zmp_x,
            zmp_y,
            planner_cfg,
            current_p4=current_p4,
            check=False,
        )
        return plan, tuple(new_steps), sol
    pos = K @ sol.footsteps + pp.offset  # eq. (29)
    for q, j in enumerate(shifts):
        pos[j] += sol.shift[q]  # pass point moved inside its sole
    vel = pp.velocity
    p_hat_x = [v for j in range(pos.shape[0]) for v in (float(pos[j, 0]), float(vel[j, 0]))]
    p_hat_y = [v for j in range(pos.shape[0]) for v in (float(pos[j, 1]), float(vel[j, 1]))]
    p4_x = [float(v) for v in sol.p4[:, 0]]
    p4_y = [float(v) for v in sol.p4[:, 1]]
    end = pos[-1] + np.array([ox, oy])
    tv = planner_cfg.terminal_com_velocity
    plan = _with_solution(
        base,
        p4_x=p4_x,
        p4_y=p4_y,
        p_hat_x=p_hat_x,
        p_hat_y=p_hat_y,
        com_end_x=(float(end[0]), tv[0]),
        com_end_y=(float(end[1]), tv[1]),
    )
    return plan, tuple(new_steps), sol


HOLD_TOLERANCE = 1e-6  # [m, m/s] a held plan must still meet its terminal condition


def _continue_plan(previous: HorizonPlan | None, base: HorizonPlan) -> HorizonPlan | None:
    """The previous QP plan continued from ``base``'s start, or None if the horizon changed.

    Same sections (end phases) and the same COG/ZMP start as the previous plan at this
    time: the continuation is the same trajectory, so eq. (30) still holds (checked).
    """
    if previous is None or previous.end_phases != base.end_phases:
        return None
    p_hat_x = list(previous.p_hat_x)
    p_hat_y = list(previous.p_hat_y)
    p_hat_x[0:2] = base.p_hat_x[0:2]  # the current ZMP (the previous plan's, at this time)
    p_hat_y[0:2] = base.p_hat_y[0:2]
    held = _with_solution(
        base,
        p4_x=previous.p4_x,
        p4_y=previous.p4_y,
        p_hat_x=p_hat_x,
        p_hat_y=p_hat_y,
        com_end_x=previous.com_end_x,
        com_end_y=previous.com_end_y,
    )
    for states, end in ((held.com_x, previous.com_end_x), (held.com_y, previous.com_end_y)):
        x_end, v_end = states[-1]
        if abs(x_end + v_end / held.omega - (end[0] + end[1] / held.omega)) > HOLD_TOLERANCE:
            return None  # terminal capture point no longer met (numerical drift)
    return held


_PLAN_FIELDS = tuple(p for p in inspect.signature(HorizonPlan.__init__).parameters if p != "self")


def _with_solution(base: HorizonPlan, **overrides: object) -> HorizonPlan:
    """``base`` with the QP's pass points and P4 (same sections, composition, timing)."""
    kwargs = {}
    for name in _PLAN_FIELDS:
        if name in overrides:
            kwargs[name] = overrides[name]
        elif hasattr(base, name):
            kwargs[name] = getattr(base, name)
        else:  # stored privately (e.g. the reduced section matrices)
            kwargs[name] = getattr(base, f"_{name}")
    return HorizonPlan(**kwargs)  # type: ignore[arg-type]

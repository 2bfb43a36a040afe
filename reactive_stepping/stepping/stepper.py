"""The reactive stepper: analytic planner + footstep QP + swing feet, one call per tick.

:class:`ReactiveStepper` is what a control loop (``planner_node``, the MuJoCo
runner, the LIPM envelope harness) calls every tick::

    stepper = ReactiveStepper(StepperConfig())
    stepper.reset(t, com_in_world, left_foot=(p_l, yaw_l), right_foot=(p_r, yaw_r))
    ref = stepper.update(t, trunk_error)      # reactive_stepping.reference.Reference

Every tick (Fig. 3, Section III):

1. The commanded COG/ZMP state is the previous plan at ``t`` (x_cmd).
2. The trunk error (desired − measured) becomes the dead-zone compensation
   x_cmp (eqs. 37–38, :mod:`reactive_stepping.planning.compensation`); the plan restarts
   from x_cmd + x_cmp.
3. The next N steps are re-planned analytically (:func:`planner.plan_horizon`,
   eq. 24) and, unless ``stepping.fixed_footsteps``, checked against the bounds
   of the footstep QP (eqs. 29–36, :mod:`reactive_stepping.footstep.qp`): the
   ZMP of every single-support section inside its sole (sampled), the
   fluctuation of double-support sections, reach and no leg crossing. The
   analytic plan is the QP's reference s_ref = (u_ref, eq. 24 fluctuation); it
   satisfies eq. (30) by construction, so when it is inside every bound it *is*
   the optimum (eq. 32's correction vanishes) and nothing moves. Otherwise the
   QP moves the future footholds, redistributes the fluctuation and shifts the
   single-support ZMP pass points inside their soles, with the swing-speed
   bound (eq. 42) on the current swing foot; before the end of the walk the
   terminal condition is the capture point over the last pass point
   (``footstep.terminal``). Q1 weighs each step's displacement from the
   previous foothold (``footstep.footstep_cost``), so the later steps follow a
   moved one. While nothing disturbs the plan again, the QP's plan is held
   (its continuation is the same trajectory) as long as it respects every
   bound, so the QP runs only in the ticks that need a new solution. If the QP
   is infeasible it is retried with only the executing section's ZMP bounds;
   if that fails too, the footholds are clamped into reach and the analytic
   plan (eq. 24) is used with them (counted).
4. The swing foot is retargeted mid-swing (:meth:`SwingTrajectory.retarget`).

Modes:

* **Standing** (after :meth:`reset` without a walk, or once a walk has settled):
  the COG is held over the middle of the feet. With ``stepping.on_demand`` a
  compensation beyond the dead zone starts stepping in place. The first swing
  foot is chosen from the push direction (the lateral capture-point offset
  ``x_cmp + xdot_cmp / omega``): the foot on the *other* side swings first, so
  the robot stands on the foot the COG is pushed toward — its ZMP can catch the
  capture point during the single support — and the pushed-side foot then
  steps outward. (Swinging the pushed-side foot first would put the ZMP on the
  far foot for a whole single support and accelerate the COG further away.)
* **Walking**: :class:`WalkCommand` given to :meth:`reset` (N steps of a given
  length along the stance foot's heading; the last step closes the feet).
  While disturbed, in-place steps are appended so that N steps always remain;
  after ``stepping.quiet_steps`` landings without compensation the appended
  steps are dropped and the robot returns to standing after the next landing.

Never NaN: when a tick fails, the last valid plan continues (counted in
:attr:`StepperStats.planner_failures`).
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.errors import InvalidInputError, ReactiveSteppingError
from reactive_stepping.footstep.qp import (
    DecisionFootstep,
    FootstepQP,
    FootstepQPConfig,
    FootstepSolution,
    FootstepSolverState,
    build_footstep_qp,
    solve_footstep_qp,
)
from reactive_stepping.geometry import convex_hull_2d
from reactive_stepping.params import config_from_mapping, load_node_params, param, validate_config
from reactive_stepping.planning.compensation import (
    ZERO_COMPENSATION,
    Compensation,
    CompensationConfig,
    compensation,
    initial_com_state,
)
from reactive_stepping.planning.gait import GaitConfig, Phase, PhaseKind, Retiming, Walk, schedule
from reactive_stepping.planning.lipm import Float2
from reactive_stepping.planning.planner import (
    HorizonPlan,
    PlannerConfig,
    ReplanFn,
    SequentialPlanner,
    plan_horizon,
)
from reactive_stepping.planning.swing import SwingConfig, SwingTrajectory
from reactive_stepping.reference import FootReference, Footstep, Reference, TrunkError
from reactive_stepping.types import Side, Support

log = logging.getLogger(__name__)

MOVED_TOLERANCE = 1e-3  # [m] a footstep that lands farther than this from its first plan "moved"
ZMP_SAMPLES = (
    0.25,
    0.5,
    0.75,
)  # fractions of a single-support section where the ZMP is kept in the sole
EARLY_SAMPLES = (0.005, 0.015, 0.04, 0.1)  # [s] extra samples at the start of the current section


def _sample_times(d: float, tau0: float, first: bool) -> list[float]:
    """Local times [s] of the ZMP-in-sole rows of a single-support section."""
    taus = [tau0 + a * (d - tau0) for a in ZMP_SAMPLES]
    if first:
        taus += [tau0 + e for e in EARLY_SAMPLES if tau0 + e < taus[0]]
    return taus


CAPTURE_SIDE_EPS = 1e-6  # [m] below this lateral capture offset the default first swing is used
WARNING_PERIOD = 1.0  # [s] rate limit of planner-failure warnings
CHANGE_TOLERANCE = 1e-12  # [m] smaller footstep updates are rounding, not modifications
PREPARE_FRACTION = 0.5  # [-] elapsed part of a phase after which the next one is prepared


@dataclass(frozen=True)
class SteppingConfig:
    """Stepping modes and the stance-foot geometry used by the bounds."""

    fixed_footsteps: bool = param(
        False, description="keep foot placements, use only eq. (24) fluctuation (paper Fig. 7)"
    )
    on_demand: bool = param(
        True, description="while standing, a compensation beyond the dead zone starts stepping"
    )
    quiet_steps: int = param(
        2,
        low=0,
        high=50,
        description="landings without compensation before returning to standing",
    )
    min_section_duration: float = param(
        1e-3,
        unit="s",
        low=1e-4,
        high=0.1,
        description="a remainder of the current phase shorter than this merges into the next",
    )
    foot_length: float = param(
        0.21, unit="m", low=0.02, high=1.0, description="sole length (ZMP support region)"
    )
    foot_width: float = param(
        0.13, unit="m", low=0.02, high=1.0, description="sole width (ZMP support region)"
    )
    zmp_margin: float = param(
        0.005,
        unit="m",
        low=0.0,
        high=0.2,
        description="the planned single-support ZMP is kept this far inside the sole edges",
    )
    on_demand_double_support: float = param(
        0.1,
        unit="s",
        low=0.02,
        high=2.0,
        description="double support before the first on-demand step",
    )
    recovery_single_support: float = param(
        0.0,
        unit="s",
        low=0.0,
        high=2.0,
        description="after a push detected in single support, the following single supports "
        "last this long (0: unchanged)",
    )
    recovery_double_support: float = param(
        0.0,
        unit="s",
        low=0.0,
        high=2.0,
        description="after a push detected in single support, the double supports from the "
        "next landing on last this long (0: unchanged)",
    )
    recovery_landing_time: float = param(
        0.0,
        unit="s",
        low=0.0,
        high=2.0,
        description="after a push toward the stance foot's outer side detected in single "
        "support, the swing foot lands this long after the detection if that is earlier "
        "(0: unchanged)",
    )

    def check(self) -> None:
        """Cross-field rules."""
        from reactive_stepping.errors import ConfigError

        if 2.0 * self.zmp_margin >= min(self.foot_length, self.foot_width):
            raise ConfigError(
                "stepping.zmp_margin", self.zmp_margin, "must be < half the sole size"
            )


@dataclass(frozen=True)
class StepperConfig:
    """Everything :class:`ReactiveStepper` uses (``planner_node`` parameters)."""

    gait: GaitConfig = field(default_factory=GaitConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    footstep: FootstepQPConfig = field(default_factory=FootstepQPConfig)
    compensation: CompensationConfig = field(default_factory=CompensationConfig)
    stepping: SteppingConfig = field(default_factory=SteppingConfig)

    def planner_config(self) -> PlannerConfig:
        """The analytic planner's configuration."""
        return PlannerConfig(
            gait=self.gait, min_section_duration=self.stepping.min_section_duration
        )


@dataclass(frozen=True)
class WalkCommand:
    """A walk to start from :meth:`ReactiveStepper.reset`.

    Attributes:
        n_steps: Landings (>= 1). The last one lands beside the previous foot.
        step_length: Forward distance between successive feet [m] (None: gait config).
        first_side: First swing foot (None: ``gait.first_swing``).
    """

    n_steps: int
    step_length: float | None = None
    first_side: Side | None = None

    @classmethod
    def to_distance(
        cls, distance: float, step_length: float, first_side: Side | None = None
    ) -> WalkCommand:
        """Enough steps of ``step_length`` [m] to advance ``distance`` [m] (then close the feet)."""
        if not (math.isfinite(distance) and math.isfinite(step_length)) or step_length <= 0.0:
            raise InvalidInputError("step_length", step_length, "must be finite and > 0 [m]")
        n = max(1, math.ceil(abs(distance) / step_length - 1e-9)) + 1
        return cls(n, math.copysign(step_length, distance), first_side)


@dataclass
class StepperStats:
    """Counters of :class:`ReactiveStepper` (published in ``/diagnostics``)."""

    updates: int = 0
    qp_solves: int = 0
    closed_form_solves: int = 0
    qp_fallbacks: int = 0
    relaxed_solves: int = 0
    soft_solves: int = 0  # infeasible QPs solved with soft ZMP bounds
    held_solutions: int = 0
    last_qp_status: str = "none"
    footsteps_modified: int = 0
    largest_footstep_change: float = 0.0  # [m]
    on_demand_starts: int = 0
    planner_failures: int = 0
    nonfinite_trunk_errors: int = 0
    compensated_ticks: int = 0


@dataclass
class _Step:
    """Mutable planned footstep of the current walk."""

    side: Side
    position: np.ndarray  # (3,) [m]
    yaw: float  # [rad]
    relative: tuple[float, float]  # nominal offset from the previous foothold, its frame [m]
    first_plan: np.ndarray  # (3,) where it was first planned [m]
    commanded: bool  # part of the commanded walk (not an appended in-place step)


OUTWARD_PUSH_COS = 0.5  # [-] cos 60 deg: a capture shift this close to the stance's outward axis


def _pushed_outward(comp: Compensation, omega: float, stance: Side, stance_yaw: float) -> bool:
    """True if the compensation moves the capture point toward the stance foot's outer side.

    Capture-point shift (eqs. 37-38, world) against the stance sole's outward lateral
    axis (+y of its frame for the left foot, -y for the right).
    """
    dxi = comp.capture_shift(omega)
    norm = float(np.hypot(dxi[0], dxi[1]))
    if norm <= 0.0:
        return False
    outward = stance.lateral_sign * _rot(stance_yaw, (0.0, 1.0))
    return float(dxi @ outward) > OUTWARD_PUSH_COS * norm


def _rot(yaw: float, v: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _hermite(p0: Float2, p1: Float2, d: float, tau: float) -> float:
    """Cubic Hermite ZMP from (p, pdot) = p0 to p1 over ``d`` at ``tau`` (P4 = 0, eq. 14)."""
    s = tau / d
    s2 = s * s
    s3 = s2 * s
    return (
        (2 * s3 - 3 * s2 + 1) * p0[0]
        + (s3 - 2 * s2 + s) * d * p0[1]
        + (-2 * s3 + 3 * s2) * p1[0]
        + (s3 - s2) * d * p1[1]
    )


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
    solver: FootstepSolverState,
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
            respects every bound it is kept and the QP is not solved again.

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
    if _analytic_plan_feasible(base, walk, footsteps, t, qp_cfg, sole_half_extents):
        # s_ref = (u_ref, eq. 24 fluctuation) satisfies (30) by construction; inside every
        # bound it is the optimum of (31) (eq. 32's correction term vanishes): no QP.
        solver.closed_form_solves += 1
        solver.last_status = "closed_form"
        return base, tuple(footsteps), None
    held = _continue_plan(previous_qp_plan, base)
    if held is not None and _analytic_plan_feasible(
        held, walk, footsteps, t, qp_cfg, sole_half_extents
    ):
        solver.held_solutions += 1
        solver.last_status = "held"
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

    def build(sections_filter: bool) -> tuple[FootstepQP, tuple[int, ...]]:
        shifts: tuple[int, ...] = ()
        extra = None
        ss_sections: list[int] = []
        ds_rows = None
        if sole_half_extents is not None:
            ss_sections = _single_sections(base, walk)
            if sections_filter:  # relaxed retry: only the section being executed
                ss_sections = [j for j in ss_sections if j == 0]
            if ss_sections:
                shifts, extra = _sole_rows(
                    base,
                    walk,
                    footsteps,
                    free,
                    t,
                    ss_sections,
                    sole_half_extents,
                    shift=qp_cfg.shift_pass_point,
                )
            ds_rows = _double_support_rows(
                base, walk, footsteps, free, t, sole_half_extents, shifts
            )
            if ds_rows is not None:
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
            if sections_filter and j > 0:
                limits[j] = math.inf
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
        return qp, shifts

    ends_walk = base.end_phases[-1] < 0 or walk.phases[base.end_phases[-1]].kind is PhaseKind.SETTLE
    capture_omega = None if (qp_cfg.terminal == "rest" or ends_walk) else base.omega
    f_ref = np.column_stack([base.p4_x, base.p4_y]) * (durations**4 / 16.0)[:, None]
    qp, shifts = build(False)
    sol = solve_footstep_qp(qp, solver)
    if sol.status == "fallback":
        # Later sections are re-planned before they run: drop their bounds and keep the
        # current section, reach and swing speed hard.
        solver.fallbacks -= 1  # one tick counts at most one fallback (the retry's)
        qp, shifts = build(True)
        sol = solve_footstep_qp(qp, solver)
        if sol.status != "fallback":
            solver.relaxed_solves += 1
            solver.last_status = "relaxed"
    new_steps = list(footsteps)
    for kk in free:
        c = col[kk]
        f = footsteps[kk]
        new_steps[kk] = dataclasses.replace(
            f, position=(float(sol.footsteps[c, 0]), float(sol.footsteps[c, 1]), f.position[2])
        )
    if sol.status == "fallback":
        # Clamped footsteps (inside reach, swing speed) with the analytic fluctuation of
        # eq. (24): the terminal condition holds; only the ZMP bound may be exceeded.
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


@dataclass(slots=True)
class _FeasibilityTail:
    """What :func:`_analytic_plan_feasible` checks that does not change within a phase.

    Sections 2..m of a horizon (their timing, pass points and stance soles come from
    the planner's per-phase skeleton) and the reach of the free footsteps depend on
    the tick only through P4, so their Hermite parts are evaluated once per skeleton.
    The entry holds the objects whose identity keys it, so their ids are not reused.
    """

    end_phases: list[int]
    footsteps: Sequence[Footstep]
    walk: Walk
    qp_cfg: FootstepQPConfig
    fluctuation: list[tuple[int, float, float, float]]  # (section, scale, lx, ly), j >= 1
    sole: list[tuple[int, float, float, float, float, float, float, float]]
    # per sample of a single support j >= 1: (j, Hermite x, Hermite y, bump, cos, sin,
    # sole x, sole y) with the Hermite sums in the order of the per-tick formula
    reach_ok: bool


_FEASIBILITY_TAILS: dict[tuple[object, ...], _FeasibilityTail] = {}
_FEASIBILITY_CACHE_SIZE = 64  # [-] entries (a few per phase: base and held plans)
FEASIBILITY_TOL = 1e-9  # [m] slack of the bound checks of the analytic plan


def _reach_ok(
    base: HorizonPlan, walk: Walk, footsteps: Sequence[Footstep], qp_cfg: FootstepQPConfig
) -> bool:
    """Reach and no-crossing of every free footstep relative to its predecessor."""
    tol = FEASIBILITY_TOL
    width = walk.config.step_width
    lat_lo = max(width - qp_cfg.reach_inward, qp_cfg.min_foot_separation)
    lat_hi = max(width + qp_cfg.reach_outward, lat_lo)
    for k in base.pass_points.free_steps:
        prev = footsteps[k - 1]
        cur = footsteps[k]
        dx = cur.position[0] - prev.position[0]
        dy = cur.position[1] - prev.position[1]
        c, s = math.cos(prev.yaw), math.sin(prev.yaw)
        fwd = c * dx + s * dy
        lat = cur.side.lateral_sign * (-s * dx + c * dy)
        if not (-qp_cfg.reach_backward - tol <= fwd <= qp_cfg.reach_forward + tol):
            return False
        if not (lat_lo - tol <= lat <= lat_hi + tol):
            return False
    return True


def _fluctuation_limits(single: bool, qp_cfg: FootstepQPConfig) -> tuple[float, float]:
    if single:
        return qp_cfg.max_fluctuation_x, qp_cfg.max_fluctuation_y
    return qp_cfg.max_fluctuation_double_x, qp_cfg.max_fluctuation_double_y


def _checks_sole(j: int, q: int, walk: Walk, sole: bool) -> bool:
    """Whether section j's ZMP is checked against a sole/hull instead of its fluctuation."""
    return sole and q >= 0 and (j == 0 or walk.phases[q].kind is PhaseKind.SINGLE)


def _feasibility_tail(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    qp_cfg: FootstepQPConfig,
    sole_half_extents: tuple[float, float] | None,
) -> _FeasibilityTail:
    key = (
        id(base.end_phases),
        id(footsteps),
        id(walk),
        id(qp_cfg),
        sole_half_extents,
        tuple(base.p_hat_x[2:]),
        tuple(base.p_hat_y[2:]),
        tuple(base.durations[1:]),
    )
    entry = _FEASIBILITY_TAILS.get(key)
    if (
        entry is not None
        and entry.end_phases is base.end_phases
        and entry.footsteps is footsteps
        and entry.walk is walk
        and entry.qp_cfg is qp_cfg
    ):
        return entry
    phases = walk.phases
    sole = sole_half_extents is not None
    fluctuation = []
    for j in range(1, len(base.durations)):
        q = base.end_phases[j]
        if _checks_sole(j, q, walk, sole):
            continue  # checked on the ZMP itself
        d = base.durations[j]
        lx, ly = _fluctuation_limits(q >= 0 and phases[q].kind is PhaseKind.SINGLE, qp_cfg)
        fluctuation.append((j, d * d * d * d / 16.0, lx, ly))
    samples = []
    if sole:
        px, py = base.p_hat_x, base.p_hat_y
        for j in _single_sections(base, walk):
            if j == 0:
                continue  # the current section: its start changes every tick
            phase = phases[base.end_phases[j]]
            stance = footsteps[phase.step - 1]
            d = base.durations[j]
            c, s = math.cos(stance.yaw), math.sin(stance.yaw)
            i = 2 * j
            p0x, v0x, p1x, v1x = px[i], px[i + 1], px[i + 2], px[i + 3]
            p0y, v0y, p1y, v1y = py[i], py[i + 1], py[i + 2], py[i + 3]
            for tau in _sample_times(d, 0.0, False):
                u = tau / d
                h00, h10, h01, h11 = _hermite_basis(u, d)  # P4 = 0, eq. (14)
                bump = tau * tau * (d - tau) * (d - tau)  # the P4 term of eq. (2) with (14)
                hx = h00 * p0x + h10 * v0x + h01 * p1x + h11 * v1x
                hy = h00 * p0y + h10 * v0y + h01 * p1y + h11 * v1y
                samples.append((j, hx, hy, bump, c, s, stance.position[0], stance.position[1]))
    entry = _FeasibilityTail(
        end_phases=base.end_phases,
        footsteps=footsteps,
        walk=walk,
        qp_cfg=qp_cfg,
        fluctuation=fluctuation,
        sole=samples,
        reach_ok=_reach_ok(base, walk, footsteps, qp_cfg),
    )
    if len(_FEASIBILITY_TAILS) >= _FEASIBILITY_CACHE_SIZE:
        _FEASIBILITY_TAILS.clear()
    _FEASIBILITY_TAILS[key] = entry
    return entry


def _analytic_plan_feasible(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    t: float,
    qp_cfg: FootstepQPConfig,
    sole_half_extents: tuple[float, float] | None,
) -> bool:
    """Whether the analytic plan (eq. 24 with the current footsteps) respects the QP's
    fluctuation, stance-ZMP and reach bounds (the same bounds as :func:`reactive_plan`).

    What does not change within a phase is prepared once (:class:`_FeasibilityTail`);
    per tick only the P4 terms and the current section are evaluated.
    """
    tail = _feasibility_tail(base, walk, footsteps, qp_cfg, sole_half_extents)
    if not tail.reach_ok:
        return False
    tol = FEASIBILITY_TOL
    phases = walk.phases
    p4x, p4y = base.p4_x, base.p4_y
    for j, scale, lx, ly in tail.fluctuation:
        if abs(p4x[j]) * scale > lx + tol or abs(p4y[j]) * scale > ly + tol:
            return False
    q0 = base.end_phases[0]
    if not _checks_sole(0, q0, walk, sole_half_extents is not None):
        d = base.durations[0]
        lx, ly = _fluctuation_limits(q0 >= 0 and phases[q0].kind is PhaseKind.SINGLE, qp_cfg)
        scale = d * d * d * d / 16.0
        if abs(p4x[0]) * scale > lx + tol or abs(p4y[0]) * scale > ly + tol:
            return False
    if sole_half_extents is None:
        return True
    hl, hw = sole_half_extents[0] + tol, sole_half_extents[1] + tol
    for j, hx, hy, bump, c, s, sx0, sy0 in tail.sole:
        dx = hx + p4x[j] * bump - sx0
        dy = hy + p4y[j] * bump - sy0
        if abs(c * dx + s * dy) > hl or abs(-s * dx + c * dy) > hw:
            return False
    if q0 < 0:
        return True
    phase = phases[q0]
    if phase.kind is PhaseKind.SINGLE:  # the current single support, from now on
        stance = footsteps[phase.step - 1]
        d = base.durations[0]
        tau0 = max(phase.t_start - t, 0.0)
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)
        px, py = base.p_hat_x, base.p_hat_y
        p0x, v0x, p1x, v1x = px[0], px[1], px[2], px[3]
        p0y, v0y, p1y, v1y = py[0], py[1], py[2], py[3]
        q4x, q4y = p4x[0], p4y[0]
        sx0, sy0 = stance.position[0], stance.position[1]
        for tau in _sample_times(d, tau0, True):
            u = tau / d
            h00, h10, h01, h11 = _hermite_basis(u, d)  # P4 = 0, eq. (14)
            bump = tau * tau * (d - tau) * (d - tau)  # the P4 term of eq. (2) with (14)
            dx = h00 * p0x + h10 * v0x + h01 * p1x + h11 * v1x + q4x * bump - sx0
            dy = h00 * p0y + h10 * v0y + h01 * p1y + h11 * v1y + q4y * bump - sy0
            if abs(c * dx + s * dy) > hl or abs(-s * dx + c * dy) > hw:
                return False
        return True
    feet = _double_support_feet(walk, footsteps, q0)
    if feet is not None:  # the current double support: ZMP inside both soles' hull
        edges = _support_hull_edges(feet, sole_half_extents)
        d = base.durations[0]
        a0, a1, a2, a3 = base.p_hat_x[0], base.p_hat_x[1], base.p_hat_x[2], base.p_hat_x[3]
        b0, b1, b2, b3 = base.p_hat_y[0], base.p_hat_y[1], base.p_hat_y[2], base.p_hat_y[3]
        q4x, q4y = p4x[0], p4y[0]
        for tau in _sample_times(d, 0.0, True):
            u = tau / d
            g00, g10, g01, g11 = _hermite_basis(u, d)  # P4 = 0, eq. (14)
            tu = u * d
            bump = (tu * tu) * ((d - tu) * (d - tu))  # the P4 term of eq. (2) with (14)
            zx = a0 * g00 + a1 * g10 + a2 * g01 + a3 * g11 + q4x * bump
            zy = b0 * g00 + b1 * g10 + b2 * g01 + b3 * g11 + q4y * bump
            for n0, n1, c in edges:
                if n0 * zx + n1 * zy > c + tol:
                    return False
    return True


def _hermite_basis(u: Any, d: float) -> tuple[Any, Any, Any, Any]:
    """Cubic Hermite basis (h00, h10, h01, h11) at u = tau / d of a section of length d [s].

    The ZMP of a section with P4 = 0 (eq. 2 with P2, P3 from eq. 14) is
    h00 p0 + h10 pdot0 + h01 p1 + h11 pdot1; ``u`` may be a float or an array.
    """
    u2 = u * u
    u3 = u2 * u
    h00 = 2.0 * u3 - 3.0 * u2 + 1.0
    return h00, (u3 - 2.0 * u2 + u) * d, 1.0 - h00, (u3 - u2) * d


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


def _double_support_feet(
    walk: Walk, footsteps: Sequence[Footstep], q: int
) -> tuple[Footstep, Footstep] | None:
    """The two landed feet of double-support phase ``q`` (None for a single support)."""
    phase = walk.phases[q]
    if phase.kind is PhaseKind.SINGLE:
        return None
    if phase.kind is PhaseKind.INITIAL:
        return footsteps[0], walk.initial_swing_foot
    k = phase.step
    return footsteps[k], footsteps[k - 1]


def _support_hull(
    feet: tuple[Footstep, Footstep], half: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes ``N p <= c`` of the convex hull of both soles (shrunk to ``half``)."""
    a, b = feet
    return _support_hull_cached(
        (a.position[0], a.position[1], a.yaw, b.position[0], b.position[1], b.yaw), half
    )


def _support_hull_edges(
    feet: tuple[Footstep, Footstep], half: tuple[float, float]
) -> tuple[tuple[float, float, float], ...]:
    """:func:`_support_hull` as (n_x, n_y, c) per edge, plain floats (per-tick checks)."""
    a, b = feet
    return _support_hull_edges_cached(
        (a.position[0], a.position[1], a.yaw, b.position[0], b.position[1], b.yaw), half
    )


@functools.lru_cache(maxsize=64)
def _support_hull_edges_cached(
    poses: tuple[float, float, float, float, float, float], half: tuple[float, float]
) -> tuple[tuple[float, float, float], ...]:
    hull = _hull_vertices(poses, half)
    edges = []
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        nx, ny = b[1] - a[1], a[0] - b[0]  # outward for a counter-clockwise hull
        norm = math.sqrt(nx * nx + ny * ny)
        nx, ny = nx / norm, ny / norm
        edges.append((nx, ny, nx * a[0] + ny * a[1]))
    return tuple(edges)


def _hull_vertices(
    poses: tuple[float, float, float, float, float, float], half: tuple[float, float]
) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull of the corners of both soles (monotone chain)."""
    pts = []
    for x0, y0, yaw in (poses[:3], poses[3:]):
        c, s = math.cos(yaw), math.sin(yaw)
        for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1)):
            dx, dy = sx * half[0], sy * half[1]
            pts.append((x0 + c * dx - s * dy, y0 + s * dx + c * dy))
    return convex_hull_2d(pts)


@functools.lru_cache(maxsize=64)
def _support_hull_cached(
    poses: tuple[float, float, float, float, float, float], half: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    hull = _hull_vertices(poses, half)  # counter-clockwise
    normals = []
    offsets = []
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        n = np.array([b[1] - a[1], a[0] - b[0]])  # outward for a counter-clockwise hull
        n /= np.linalg.norm(n)
        normals.append(n)
        offsets.append(float(n @ np.array(a)))
    return np.array(normals), np.array(offsets)


def _double_support_rows(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    free: tuple[int, ...],
    t: float,
    half: tuple[float, float],
    shifts: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """ZMP of the first section inside both soles' hull when it is a double support."""
    q0 = base.end_phases[0]
    if q0 < 0:
        return None
    feet = _double_support_feet(walk, footsteps, q0)
    if feet is None:
        return None
    normals, offsets = _support_hull(feet, half)
    pp = base.pass_points
    K, off, vel = pp.K, pp.offset, pp.velocity
    n_u, m = len(free), base.m
    k = n_u + m + len(shifts)
    o1 = n_u + m + shifts.index(1) if 1 in shifts else -1
    d = base.durations[0]
    x = np.array(_sample_times(d, 0.0, True)) / d
    x2, x3 = x * x, x * x * x
    h00 = 2 * x3 - 3 * x2 + 1
    h10 = (x3 - 2 * x2 + x) * d
    h01 = 1.0 - h00
    h11 = (x3 - x2) * d
    b = 16.0 * x2 * (1.0 - x) ** 2
    coef_u = np.outer(h00, K[0]) + np.outer(h01, K[1])  # (n_s, n_u)
    fixed = (
        np.outer(h00, off[0])
        + np.outer(h01, off[1])
        + np.outer(h10, vel[0])
        + np.outer(h11, vel[1])
    )  # (n_s, 2)
    n_s, n_e = x.size, normals.shape[0]
    g = np.zeros((n_s, n_e, 2 * k))
    for plane in (0, 1):
        n_p = normals[:, plane]
        c0 = plane * k
        g[:, :, c0 : c0 + n_u] = coef_u[:, None, :] * n_p[None, :, None]
        g[:, :, c0 + n_u] = b[:, None] * n_p[None, :]
        if o1 >= 0:
            g[:, :, c0 + o1] = h01[:, None] * n_p[None, :]
    hi = offsets[None, :] - fixed @ normals.T  # (n_s, n_e)
    return g.reshape(n_s * n_e, 2 * k), np.full(n_s * n_e, -math.inf), hi.ravel()


def _single_sections(base: HorizonPlan, walk: Walk) -> list[int]:
    """Sections of the horizon that end a single support (their ZMP must stay in the sole;
    the leading ``n_fixed`` ones keep the fluctuation they execute, see ``plan_horizon``)."""
    out = []
    for j, q in enumerate(base.end_phases):
        if q >= 0 and walk.phases[q].kind is PhaseKind.SINGLE:
            out.append(j)
    return out


def _sole_rows(
    base: HorizonPlan,
    walk: Walk,
    footsteps: Sequence[Footstep],
    free: tuple[int, ...],
    t: float,
    sections: list[int],
    half: tuple[float, float],
    *,
    shift: bool,
) -> tuple[tuple[int, ...], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """ZMP of every single-support section inside its sole, with shiftable pass points.

    Section j runs from pass point j to j+1 (rows of K). Its ZMP is the Hermite
    interpolation of the end points (P4 = 0, eq. 14) plus the fluctuation bump
    ``f b(tau)``; pass points on a sole may shift by o inside it (the ZMP offsets
    v_i, v_f of eqs. 25–26 become decisions within the sole). Relative to the sole
    the footstep itself cancels (both ends move with it), so the rows act on f and o.
    Returns (shifted pass-point rows, (G, lo, hi)) in the layout of
    :func:`build_footstep_qp`.
    """
    pp = base.pass_points
    K = pp.K
    off = pp.offset
    vel = pp.velocity
    n_u = len(free)
    m = base.m
    col = {kk: c for c, kk in enumerate(free)}
    shifted: list[int] = []
    if shift:
        for j in sections:
            for r in (j, j + 1):
                if r >= 1 and r not in shifted:
                    shifted.append(r)
        shifted.sort()
    n_o = len(shifted)
    k = n_u + m + n_o
    o_col = {r: n_u + m + q for q, r in enumerate(shifted)}
    blocks: list[np.ndarray] = []
    lo_parts: list[np.ndarray] = []
    hi_parts: list[np.ndarray] = []
    half_arr = np.array(half)
    for j in sections:
        phase = walk.phases[base.end_phases[j]]
        s_k = phase.step - 1  # stance footstep of this single support
        stance = footsteps[s_k]
        c, sn = math.cos(stance.yaw), math.sin(stance.yaw)
        axes = np.array([[c, sn], [-sn, c]])  # sole forward, lateral (rows)
        fixed_center = np.zeros(2) if s_k in col else np.array(stance.position[:2])
        d = base.durations[j]
        tau0 = max(phase.t_start - t, 0.0) if j == 0 else 0.0
        x = np.array(_sample_times(d, tau0, j == 0)) / d
        x2 = x * x
        h00, h10, h01, h11 = _hermite_basis(x, d)  # P4 = 0, eq. (14)
        b = 16.0 * x2 * (1.0 - x) ** 2  # fluctuation bump, peak 1 at mid-section
        coef_u = np.outer(h00, K[j]) + np.outer(h01, K[j + 1])  # (n_s, n_u)
        if s_k in col:
            coef_u[:, col[s_k]] -= 1.0  # relative to the (moving) sole: cancels
        fixed = (
            np.outer(h00, off[j])
            + np.outer(h01, off[j + 1])
            + np.outer(h10, vel[j])
            + np.outer(h11, vel[j + 1])
            - fixed_center
        )  # (n_s, 2)
        n_s = x.size
        g = np.zeros((n_s, 2, 2 * k))  # sample, sole axis, decision
        for plane in (0, 1):
            a_p = axes[:, plane]  # (2,) component of each sole axis on this plane
            c0 = plane * k
            g[:, :, c0 : c0 + n_u] += coef_u[:, None, :] * a_p[None, :, None]
            g[:, :, c0 + n_u + j] = b[:, None] * a_p[None, :]
            if j in o_col:
                g[:, :, c0 + o_col[j]] += h00[:, None] * a_p[None, :]
            if j + 1 in o_col:
                g[:, :, c0 + o_col[j + 1]] += h01[:, None] * a_p[None, :]
        val = fixed @ axes.T  # (n_s, 2)
        blocks.append(g.reshape(2 * n_s, 2 * k))
        lo_parts.append((-half_arr[None, :] - val).ravel())
        hi_parts.append((half_arr[None, :] - val).ravel())
        # the shifted pass points stay inside this sole
        for r in (j, j + 1):
            if r not in o_col:
                continue
            rel = off[r] - fixed_center  # v_bar of the point
            gs = np.zeros((2, 2 * k))
            gs[:, o_col[r]] = axes[:, 0]
            gs[:, k + o_col[r]] = axes[:, 1]
            v = axes @ rel
            blocks.append(gs)
            lo_parts.append(-half_arr - v)
            hi_parts.append(half_arr - v)
    return tuple(shifted), (np.vstack(blocks), np.concatenate(lo_parts), np.concatenate(hi_parts))


def _stance_zmp_rows(
    base: HorizonPlan, stance_sole: tuple[np.ndarray, float, float, float], tau0: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows keeping the first section's ZMP inside the stance sole at sample times
    of its single-support part ``[tau0, dT]``.

    ZMP(tau) = H(tau) + h01(tau) o + f b(tau) with H the fluctuation-free Hermite part
    (end points of a single support on a landed foot), o the shift of the end pass
    point and b = 16 tau^2 (dT - tau)^2 / dT^4. Returns (G_f, lo, hi, G_o).
    """
    center, yaw, half_l, half_w = stance_sole
    d = base.durations[0]
    px, py = base.p_hat_x, base.p_hat_y
    axes = (np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)]))
    rows: list[np.ndarray] = []
    rows_o: list[np.ndarray] = []
    lo: list[float] = []
    hi: list[float] = []
    for a in ZMP_SAMPLES:
        tau = tau0 + a * (d - tau0)
        frac = tau / d
        h = np.array(
            [
                _hermite((px[0], px[1]), (px[2], px[3]), d, tau),
                _hermite((py[0], py[1]), (py[2], py[3]), d, tau),
            ]
        )
        b = 16.0 * frac * frac * (1.0 - frac) * (1.0 - frac)
        h01 = -2.0 * frac**3 + 3.0 * frac**2
        for axis, half in zip(axes, (half_l, half_w), strict=True):
            off = float(axis @ (h - center))
            rows.append(b * axis)
            rows_o.append(h01 * axis)
            lo.append(-half - off)
            hi.append(half - off)
    return np.array(rows), np.array(lo), np.array(hi), np.array(rows_o)


def _stance_foot_reference(position: np.ndarray, yaw: float) -> FootReference:
    """A support foot at rest at ``position`` [m] (its own copy), ``yaw`` [rad]."""
    return FootReference(
        position=position.copy(),
        yaw=yaw,
        velocity=np.zeros(3),
        acceleration=np.zeros(3),
        in_contact=True,
    )


def _is_finite(ref: Reference) -> bool:
    """Finiteness of what :meth:`ReactiveStepper._reference` did not check already: the
    swing foot's sample (the plan sample is checked there; stance feet are validated
    inputs or landed swing targets)."""
    total = ref.t + ref.phase_elapsed
    for f in (ref.left_foot, ref.right_foot):
        if not f.in_contact:
            p, v, a = f.position, f.velocity, f.acceleration
            total += (
                p[0] + p[1] + p[2] + v[0] + v[1] + v[2] + a[0] + a[1] + a[2] + f.yaw + f.yaw_rate
            )
    return math.isfinite(float(total))


class ReactiveStepper:
    """Reactive stepping planner (Sections II–IV); see the module docstring."""

    def __init__(self, config: StepperConfig | None = None) -> None:
        cfg = config if config is not None else StepperConfig()
        validate_config(cfg)
        self._cfg = cfg
        self._planner_cfg = cfg.planner_config()
        self._solver = FootstepSolverState(cfg.footstep)
        self._stats = StepperStats()
        self._executed: list[Footstep] = []
        self._walk: Walk | None = None
        self._steps: list[_Step] = []
        self._fs: list[Footstep] = []
        self._fs_tuple: tuple[Footstep, ...] | None = None  # snapshot of _fs (None: stale)
        self._prepared: tuple[Walk, tuple[Footstep, ...], int] | None = None  # next phase done
        self._initial_swing: Footstep | None = None
        self._feet: dict[Side, tuple[np.ndarray, float]] = {}
        self._swing: SwingTrajectory | None = None
        self._swing_step = 0
        self._landed = 0
        self._quiet = 0
        self._disturbed = False
        self._retiming: Retiming | None = None  # phase durations changed after a push
        self._plan: HorizonPlan | None = None
        self._plan_from_qp = False
        self._stand_point = np.zeros(2)
        self._com_z = 0.0
        self._ground_z = 0.0
        self._t_last = -math.inf
        self._t_phase0 = 0.0
        self._last_ref: Reference | None = None
        self._last_warning = -math.inf
        self._ready = False

    # ------------------------------------------------------------------ config
    @property
    def config(self) -> StepperConfig:
        """The configuration in use."""
        return self._cfg

    def set_config(self, config: StepperConfig) -> None:
        """Apply a new configuration (thresholds, weights, limits) from the next tick.

        Gait timing and geometry changes apply to walks started afterwards.
        """
        validate_config(config)
        self._cfg = config
        self._planner_cfg = dataclasses.replace(
            self._planner_cfg, min_section_duration=config.stepping.min_section_duration
        )
        if config.footstep != self._solver.config:
            self._solver.config = config.footstep
            self._solver.reset()

    @property
    def stats(self) -> StepperStats:
        """Counters (QP solves, fallbacks, last status, footsteps modified, ...)."""
        s = self._stats
        s.qp_solves = self._solver.qp_solves
        s.closed_form_solves = self._solver.closed_form_solves
        s.qp_fallbacks = self._solver.fallbacks
        s.relaxed_solves = self._solver.relaxed_solves
        s.soft_solves = self._solver.soft_solves
        s.held_solutions = self._solver.held_solutions
        s.last_qp_status = self._solver.last_status
        return s

    @property
    def executed_footsteps(self) -> list[Footstep]:
        """Footholds as executed: both initial feet (index 0), then every landing."""
        return list(self._executed)

    @property
    def planned_footsteps(self) -> list[Footstep]:
        """Landings not done yet, as currently planned (all of the walk)."""
        return self._future_footsteps(len(self._steps))

    @property
    def walking(self) -> bool:
        """True while a walk (commanded or on-demand) is in progress."""
        return self._walk is not None

    @property
    def plan(self) -> HorizonPlan | None:
        """The plan made by the last :meth:`update` (None while standing still)."""
        return self._plan

    @property
    def omega(self) -> float:
        """sqrt(g / z~) [1/s]."""
        return self._cfg.gait.omega

    # ------------------------------------------------------------------- reset
    def reset(
        self,
        t: float,
        com_in_world: np.ndarray,
        left_foot: tuple[np.ndarray, float],
        right_foot: tuple[np.ndarray, float],
        walk: WalkCommand | None = None,
    ) -> None:
        """Start standing (COG at rest at ``com_in_world``) or walking with ``walk``.

        Args:
            t: Current time [s].
            com_in_world: (3,) COG position [m]; its height sets the plan's COG z.
            left_foot: (position (3,) [m], yaw [rad]) of the left sole, world frame.
            right_foot: Same for the right sole.
            walk: Optional walk to start now.
        """
        com = np.asarray(com_in_world, dtype=float).reshape(3)
        feet = {}
        for side, (pos, yaw) in ((Side.LEFT, left_foot), (Side.RIGHT, right_foot)):
            p = np.asarray(pos, dtype=float).reshape(3)
            if not (np.all(np.isfinite(p)) and math.isfinite(yaw)):
                raise InvalidInputError(f"{side.value}_foot", (p, yaw), "must be finite")
            feet[side] = (p.copy(), float(yaw))
        if not (math.isfinite(t) and np.all(np.isfinite(com))):
            raise InvalidInputError("com_in_world", com, "must be finite")
        self._feet = feet
        self._ground_z = 0.5 * (feet[Side.LEFT][0][2] + feet[Side.RIGHT][0][2])
        self._com_z = float(com[2])
        self._executed = [
            Footstep(0, side, t, tuple(float(v) for v in feet[side][0]), feet[side][1])  # type: ignore[arg-type]
            for side in (Side.LEFT, Side.RIGHT)
        ]
        self._walk = None
        self._steps = []
        self._swing = None
        self._landed = 0
        self._quiet = 0
        self._disturbed = False
        self._plan = None
        self._solver.reset()
        self._cmd = ((float(com[0]), 0.0), (float(com[1]), 0.0))
        mid = 0.5 * (feet[Side.LEFT][0][:2] + feet[Side.RIGHT][0][:2])
        self._zmp_cmd = ((float(mid[0]), 0.0), (float(mid[1]), 0.0))
        self._stand_point = mid
        self._t_last = t
        self._t_phase0 = t
        self._last_ref = None
        self._ready = True
        if walk is not None:
            self._start_walk(t, walk.n_steps, walk.step_length, walk.first_side, commanded=True)

    # ------------------------------------------------------------------ walks
    def _start_walk(
        self,
        t: float,
        n_steps: int,
        step_length: float | None,
        first: Side | None,
        *,
        commanded: bool,
        initial_ds: float | None = None,
    ) -> None:
        gait = self._cfg.gait
        if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
            raise InvalidInputError("walk.n_steps", n_steps, "must be an integer >= 1")
        first = first if first is not None else Side(gait.first_swing)
        length = gait.step_length if step_length is None else float(step_length)
        if not math.isfinite(length):
            raise InvalidInputError("walk.step_length", step_length, "must be finite [m]")
        self._gait_walk = dataclasses.replace(
            gait,
            first_swing=first.value,
            initial_double_support_duration=(
                gait.initial_double_support_duration if initial_ds is None else initial_ds
            ),
        )
        self._walk_t0 = t
        self._retiming = None
        stance_pos, stance_yaw = self._feet[first.other]
        swing_pos, swing_yaw = self._feet[first]
        self._steps = [
            _Step(first.other, stance_pos.copy(), stance_yaw, (0.0, 0.0), stance_pos.copy(), True)
        ]
        self._initial_swing = Footstep(0, first, t, tuple(float(v) for v in swing_pos), swing_yaw)  # type: ignore[arg-type]
        width = gait.step_width
        for k in range(1, n_steps + 1):
            side = first if k % 2 == 1 else first.other
            rel = (length if k < n_steps else 0.0, side.lateral_sign * width)
            self._append_step(side, rel, commanded)
        self._landed = 0
        self._quiet = 0
        self._swing = None
        self._rebuild_walk()

    def _append_step(self, side: Side, rel: tuple[float, float], commanded: bool) -> None:
        prev = self._steps[-1]
        pos = prev.position.copy()
        pos[:2] += _rot(prev.yaw, rel)
        self._steps.append(_Step(side, pos, prev.yaw, rel, pos.copy(), commanded))

    def _rebuild_walk(self) -> None:
        n = len(self._steps) - 1
        phases = schedule(self._gait_walk, n, self._walk_t0, self._retiming)
        assert self._initial_swing is not None
        self._fs = list(self._footsteps_tuple(phases))
        self._fs_tuple = None
        self._plan_from_qp = False
        self._walk = Walk(self._gait_walk, phases, tuple(self._fs), self._initial_swing)

    def _footsteps_tuple(self, phases: Sequence[Phase] | None = None) -> tuple[Footstep, ...]:
        if phases is not None:
            ph = phases
        else:
            assert self._walk is not None
            ph = self._walk.phases
        out = []
        for k, s in enumerate(self._steps):
            t_land = self._walk_t0 if k == 0 else ph[2 * k - 1].t_end
            out.append(
                Footstep(
                    k,
                    s.side,
                    t_land,
                    (float(s.position[0]), float(s.position[1]), float(s.position[2])),
                    s.yaw,
                )
            )
        return tuple(out)

    def _future_footsteps(self, count: int) -> list[Footstep]:
        if self._walk is None:
            return []
        return self._fs[self._landed + 1 : self._landed + 1 + count]

    def _adapt_timing_to_push(self, t: float, comp: Compensation) -> None:
        """Step timing after the first push detected in a single support of this walk.

        * ``recovery_single_support`` / ``recovery_double_support``: the single supports
          after the current one, and the double supports from the next one on, last
          that long (the next steps come sooner);
        * ``recovery_landing_time``: when the push moves the capture point toward the
          outer side of the stance foot (within 60 deg of its outward lateral axis),
          where the swing foot cannot catch it, the swing foot lands that long after
          the detection (if earlier than planned) so that the stance foot can step out.
        """
        st = self._cfg.stepping
        durations = (
            st.recovery_single_support,
            st.recovery_double_support,
            st.recovery_landing_time,
        )
        if self._retiming is not None or not any(d > 0.0 for d in durations):
            return
        assert self._walk is not None
        phase = self._walk.phases[self._walk.phase_index_at(t)]
        if phase.kind is not PhaseKind.SINGLE:
            return
        k = phase.step
        singles: dict[int, float] = {}
        stance = phase.support.stance
        swing = self._swing
        if (
            st.recovery_landing_time > 0.0
            and stance is not None
            and swing is not None
            and self._swing_step == k
            and _pushed_outward(comp, self.omega, stance, self._feet[stance][1])
        ):
            retimed = swing.retime(t, t + st.recovery_landing_time)
            if retimed is not swing:
                self._swing = retimed
                singles[k] = retimed.t_end - phase.t_start
        self._retiming = Retiming(
            singles_from=(k + 1, st.recovery_single_support)
            if st.recovery_single_support > 0.0
            else None,
            doubles_from=(k, st.recovery_double_support)
            if st.recovery_double_support > 0.0
            else None,
            singles=singles,
        )
        self._rebuild_walk()

    def _extend_for_disturbance(self, t: float) -> None:
        """While disturbed, keep N steps ahead by appending in-place steps."""
        assert self._walk is not None
        i = self._walk.phase_index_at(t)
        n = len(self._steps) - 1
        if i >= 2 * n:  # final double support / settle: too late to extend this walk
            return
        need = self._landed + 1 + self._cfg.gait.n_steps_ahead
        if n >= need:
            return
        width = self._cfg.gait.step_width
        while len(self._steps) - 1 < need:
            side = self._steps[-1].side.other
            self._append_step(side, (0.0, side.lateral_sign * width), False)
        self._rebuild_walk()

    def _truncate_when_quiet(self) -> None:
        """After ``quiet_steps`` quiet landings, drop appended steps after the next one."""
        keep = self._landed + 1
        n = len(self._steps) - 1
        while n > keep and not self._steps[n].commanded:
            n -= 1
        if n < len(self._steps) - 1:
            del self._steps[n + 1 :]
            self._rebuild_walk()

    # ----------------------------------------------------------------- advance
    def _advance(self, t: float) -> None:
        """Landings and lift-offs up to ``t``; end of the walk."""
        walk = self._walk
        if walk is None:
            return
        n = len(self._steps) - 1
        while self._landed < n and t >= walk.phases[2 * self._landed + 1].t_end:
            self._land(self._landed + 1)
            walk = self._walk
            assert walk is not None
            n = len(self._steps) - 1
        if t >= walk.t_end:
            a = self._feet[Side.LEFT][0][:2]
            b = self._feet[Side.RIGHT][0][:2]
            self._stand_point = 0.5 * (a + b)
            self._walk = None
            self._steps = []
            self._swing = None
            self._t_phase0 = walk.t_end
            return
        i = walk.phase_index_at(t)
        phase = walk.phases[i]
        if phase.kind is PhaseKind.SINGLE and (
            self._swing is None or self._swing_step != phase.step
        ):
            k = phase.step
            step = self._steps[k]
            start_pos, start_yaw = self._feet[step.side]
            self._swing = SwingTrajectory.plan(
                start_pos,
                start_yaw,
                step.position,
                step.yaw,
                phase.t_start,
                phase.duration,
                self._cfg.swing,
            )
            self._swing_step = k

    def _land(self, k: int) -> None:
        step = self._steps[k]
        walk = self._walk
        assert walk is not None
        if self._swing is not None and self._swing_step == k:
            step.position = np.array(self._swing.target_position, dtype=float)
            step.yaw = self._swing.target_yaw
        self._feet[step.side] = (step.position.copy(), step.yaw)
        t_land = walk.phases[2 * k - 1].t_end
        p = step.position
        landed = Footstep(k, step.side, t_land, (float(p[0]), float(p[1]), float(p[2])), step.yaw)
        if landed != self._fs[k]:  # equal: keep the snapshot (and the caches keyed by it)
            self._fs[k] = landed
            self._fs_tuple = None
        self._executed.append(self._fs[k])  # the same landing (frozen)
        dx = float(p[0] - step.first_plan[0])
        dy = float(p[1] - step.first_plan[1])
        change = math.sqrt(dx * dx + dy * dy)
        if change > MOVED_TOLERANCE:
            self._stats.footsteps_modified += 1
        self._stats.largest_footstep_change = max(self._stats.largest_footstep_change, change)
        self._landed = k
        self._swing = None
        self._quiet = 0 if self._disturbed else self._quiet + 1
        self._disturbed = False
        if self._quiet >= self._cfg.stepping.quiet_steps:
            self._truncate_when_quiet()

    # ------------------------------------------------------------------ update
    def update(self, t: float, trunk_error: TrunkError | None) -> Reference:
        """Re-plan at ``t`` [s] from the commanded state plus the compensation of ``trunk_error``.

        Returns the reference at ``t``. A non-finite trunk error is ignored (counted);
        if planning fails the last valid plan continues; the result is never NaN.

        Raises:
            InvalidInputError: ``t`` not finite, or :meth:`reset` never called.
        """
        if not self._ready:
            raise InvalidInputError("stepper", None, "reset() must be called before update()")
        if not math.isfinite(t):
            raise InvalidInputError("t", t, "must be finite [s]")
        self._stats.updates += 1
        if trunk_error is not None and not trunk_error.is_finite():
            self._stats.nonfinite_trunk_errors += 1
            trunk_error = None
        comp = compensation(trunk_error, self._cfg.compensation)
        try:
            ref = self._tick(t, comp)
        except (ReactiveSteppingError, ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
            self._stats.planner_failures += 1
            self._warn(f"planning failed at t = {t:.4f} s ({exc}); last plan kept")
            ref = self._reference_from_last(t)
        if not _is_finite(ref):
            self._stats.planner_failures += 1
            self._warn(f"non-finite reference at t = {t:.4f} s; last plan kept")
            ref = self._reference_from_last(t)
        else:
            self._last_ref = ref
        self._t_last = t
        return ref

    def _warn(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warning >= WARNING_PERIOD:
            self._last_warning = now
            log.warning(text)

    def _sole_half_extents(self) -> tuple[float, float]:
        st = self._cfg.stepping
        return (0.5 * st.foot_length - st.zmp_margin, 0.5 * st.foot_width - st.zmp_margin)

    def _current_p4(self, t: float) -> Float2 | None:
        return None if self._plan is None else self._plan.current_p4(t)

    def _commanded(self, t: float) -> tuple[Float2, Float2, Float2, Float2]:
        if self._plan is None:
            return self._cmd[0], self._cmd[1], self._zmp_cmd[0], self._zmp_cmd[1]
        return self._plan.com_zmp_xy(t)

    def _tick(self, t: float, comp: Compensation) -> Reference:
        cx, cy, zx, zy = self._commanded(t)
        cfg = self._cfg
        disturbed = comp is not ZERO_COMPENSATION and not comp.is_zero
        if disturbed:
            self._stats.compensated_ticks += 1
            x1 = initial_com_state(np.array([cx[0], cy[0]]), np.array([cx[1], cy[1]]), comp)
            com_x = (float(x1[0, 0]), float(x1[1, 0]))
            com_y = (float(x1[0, 1]), float(x1[1, 1]))
        else:  # eqs. (37)-(38) with x_cmp = 0 (same float sums as initial_com_state)
            com_x = (float(cx[0] + 0.0), float(cx[1] + 0.0))
            com_y = (float(cy[0] + 0.0), float(cy[1] + 0.0))
        self._advance(t)
        if self._walk is None and disturbed and cfg.stepping.on_demand:
            self._stats.on_demand_starts += 1
            capture_y = float(comp.capture_shift(self.omega)[1])
            first = None
            if abs(capture_y) > CAPTURE_SIDE_EPS:
                first = Side.RIGHT if capture_y > 0.0 else Side.LEFT  # stand on the pushed side
            n = cfg.gait.n_steps_ahead + 1
            self._start_walk(
                t,
                n,
                0.0,
                first,
                commanded=False,
                initial_ds=cfg.stepping.on_demand_double_support,
            )
            for s in self._steps[1:]:
                s.commanded = False
            self._advance(t)
        if self._walk is not None and disturbed:
            self._disturbed = True
            self._adapt_timing_to_push(t, comp)
            self._extend_for_disturbance(t)
        if self._walk is None:
            plan = self._standing_plan(t, com_x, com_y, zx, zy)
            self._plan_from_qp = False
        else:
            plan = self._walking_plan(t, com_x, com_y, zx, zy, disturbed)
        self._plan = plan
        return self._reference(t)

    def _standing_plan(
        self, t: float, com_x: Float2, com_y: Float2, zx: Float2, zy: Float2
    ) -> HorizonPlan:
        """Hold the COG over the middle of the feet: a one-step-free settle horizon."""
        gait = self._cfg.gait
        cfg = self._planner_cfg
        a = self._feet[Side.LEFT]
        b = self._feet[Side.RIGHT]
        stance = Footstep(0, Side.RIGHT, t, tuple(float(v) for v in b[0]), b[1])  # type: ignore[arg-type]
        other = Footstep(1, Side.LEFT, t, tuple(float(v) for v in a[0]), a[1])  # type: ignore[arg-type]
        g = dataclasses.replace(
            gait,
            initial_double_support_duration=cfg.min_section_duration,
            single_support_duration=cfg.min_section_duration,
            final_double_support_duration=cfg.min_section_duration,
        )
        phases = schedule(g, 1, t - 3.0 * cfg.min_section_duration - 1e-9)  # t in SETTLE
        walk = Walk(g, phases, (stance, other), stance)
        return plan_horizon(walk, walk.footsteps, t, com_x, com_y, zx, zy, cfg, check=False)

    def _walking_plan(
        self, t: float, com_x: Float2, com_y: Float2, zx: Float2, zy: Float2, disturbed: bool
    ) -> HorizonPlan:
        walk = self._walk
        assert walk is not None
        cfg = self._cfg
        # An immutable snapshot: plan_horizon caches its per-phase skeleton by identity.
        footsteps = self._fs_tuple
        if footsteps is None:
            footsteps = self._fs_tuple = tuple(self._fs)
        if cfg.stepping.fixed_footsteps:
            self._plan_from_qp = False
            return plan_horizon(
                walk,
                footsteps,
                t,
                com_x,
                com_y,
                zx,
                zy,
                self._planner_cfg,
                current_p4=self._current_p4(t),
                check=False,
            )
        i = walk.phase_index_at(t)
        phase = walk.phases[i]
        swing_box = None
        swing = self._swing
        if phase.kind is PhaseKind.SINGLE and swing is not None:
            swing_box = lambda: swing.reachable_box(t)  # noqa: E731 - only if the QP runs
        plan, new_steps, _sol = reactive_plan(
            walk,
            footsteps,
            t,
            com_x,
            com_y,
            zx,
            zy,
            self._planner_cfg,
            cfg.footstep,
            self._solver,
            swing_box=swing_box,
            sole_half_extents=self._sole_half_extents(),
            current_p4=self._current_p4(t),
            previous_qp_plan=self._plan if (self._plan_from_qp and not disturbed) else None,
        )
        self._plan_from_qp = (_sol is not None and _sol.status != "fallback") or (
            _sol is None and self._solver.last_status == "held"
        )
        self._apply_footsteps(t, plan, new_steps)
        if _sol is None and self._solver.last_status == "closed_form":
            self._prepare_next_phase(t, i)
        return plan

    def _prepare_next_phase(self, t: float, i: int) -> None:
        """Fill the per-phase caches of phase ``i + 1`` in a light tick of phase ``i``.

        The first tick of a phase otherwise builds the planner's skeleton (sections
        2..m) and the bound-check data of those sections on top of its own work. Done
        once per (walk, footsteps, phase) from the middle of the current phase; if the
        footsteps change afterwards the caches simply miss, as without this. Only
        caches are written: the plan of this tick is already made.
        """
        walk = self._walk
        assert walk is not None
        phases = walk.phases
        if i + 1 >= len(phases):
            return
        phase = phases[i]
        if t - phase.t_start < PREPARE_FRACTION * phase.duration:
            return
        footsteps = self._fs_tuple
        if footsteps is None:
            footsteps = self._fs_tuple = tuple(self._fs)
        done = self._prepared
        if done is not None and done[0] is walk and done[1] is footsteps and done[2] == i + 1:
            return
        self._prepared = (walk, footsteps, i + 1)
        t_next = phases[i + 1].t_start
        still = (0.0, 0.0)  # any state: the caches depend only on timing and footsteps
        try:
            base = plan_horizon(
                walk, footsteps, t_next, still, still, still, still, self._planner_cfg, check=False
            )
            _analytic_plan_feasible(
                base, walk, footsteps, t_next, self._cfg.footstep, self._sole_half_extents()
            )
        except (ReactiveSteppingError, ArithmeticError, ValueError):
            pass  # the next phase's first tick will report it with its own state

    def _apply_footsteps(
        self, t: float, plan: HorizonPlan, new_steps: tuple[Footstep, ...]
    ) -> None:
        """Store the QP's footholds, retarget the swing foot, carry the tail along."""
        free = plan.pass_points.free_steps
        if not free:
            return
        changed = False
        for k in free:
            new = new_steps[k].position
            pos = self._steps[k].position
            if abs(new[0] - pos[0]) > CHANGE_TOLERANCE or abs(new[1] - pos[1]) > CHANGE_TOLERANCE:
                pos[0], pos[1] = new[0], new[1]
                changed = True
        if not changed:
            return
        last = free[-1]
        for k in range(last + 1, len(self._steps)):
            prev = self._steps[k - 1]
            s = self._steps[k]
            s.position[:2] = prev.position[:2] + _rot(prev.yaw, s.relative)
        if self._swing is not None and self._swing_step in free:
            step = self._steps[self._swing_step]
            self._swing = self._swing.retarget(t, step.position, step.yaw)
            # The swing may freeze an axis near landing: plan with where it will land.
            step.position[:2] = self._swing.target_position[:2]
        assert self._walk is not None
        phases = self._walk.phases
        for k in range(free[0], len(self._steps)):
            st = self._steps[k]
            p = st.position
            self._fs[k] = Footstep(
                k, st.side, phases[2 * k - 1].t_end, (float(p[0]), float(p[1]), float(p[2])), st.yaw
            )
        self._fs_tuple = None

    # --------------------------------------------------------------- reference
    def _reference(self, t: float) -> Reference:
        plan = self._plan
        assert plan is not None
        (x, xd), (y, yd), (px, pxd), (py, pyd) = plan.com_zmp_xy(t)
        w2 = plan.omega * plan.omega
        ax, ay = w2 * (x - px), w2 * (y - py)  # eq. (1)
        if not math.isfinite(x + xd + y + yd + px + pxd + py + pyd):
            raise InvalidInputError("plan", (x, xd, y, yd, px, py), "non-finite plan sample")
        support = Support.DOUBLE
        elapsed = t - self._t_phase0
        duration = 0.0
        walk = self._walk
        if walk is not None:
            phase = walk.phases[walk.phase_index_at(t)]
            support = phase.support
            elapsed = t - phase.t_start
            duration = phase.duration
        # the swing foot is the one that is not the stance foot of a single support
        swinging = None
        if self._swing is not None:
            if support is Support.LEFT:
                swinging = Side.RIGHT
            elif support is Support.RIGHT:
                swinging = Side.LEFT
        feet = self._feet
        if swinging is Side.LEFT:
            assert self._swing is not None
            left = self._swing.foot_reference(t)
        else:
            pos, yaw = feet[Side.LEFT]
            left = _stance_foot_reference(pos, yaw)
        if swinging is Side.RIGHT:
            assert self._swing is not None
            right = self._swing.foot_reference(t)
        else:
            pos, yaw = feet[Side.RIGHT]
            right = _stance_foot_reference(pos, yaw)
        landed = self._landed
        return Reference(
            t=t,
            com_position=np.array((x, y, self._com_z)),
            com_velocity=np.array((xd, yd, 0.0)),
            com_acceleration=np.array((ax, ay, 0.0)),
            zmp=np.array((px, py, self._ground_z)),
            zmp_velocity=np.array((pxd, pyd, 0.0)),
            left_foot=left,
            right_foot=right,
            support=support,
            phase_elapsed=elapsed,
            phase_duration=duration,
            footsteps=(  # planned landings ahead (the next N steps)
                self._fs[landed + 1 : landed + 1 + self._cfg.gait.n_steps_ahead]
                if walk is not None
                else []
            ),
        )

    def _reference_from_last(self, t: float) -> Reference:
        if self._plan is not None:
            try:
                ref = self._reference(t)
                if ref.is_finite():
                    return ref
            except (ReactiveSteppingError, ArithmeticError, ValueError):
                pass
        if self._last_ref is not None:
            return dataclasses.replace(self._last_ref, t=t)
        mid = self._stand_point
        return Reference(
            t=t,
            com_position=np.array([self._cmd[0][0], self._cmd[1][0], self._com_z]),
            zmp=np.array([mid[0], mid[1], self._ground_z]),
        )


STEPPER_SECTIONS = ("gait", "swing", "footstep", "compensation", "stepping")


def load_stepper_config(
    path: str | Path,
    node_name: str = "planner_node",
    sections: tuple[str, ...] = STEPPER_SECTIONS,
) -> StepperConfig:
    """The :class:`StepperConfig` sections of a parameter file (other keys ignored).

    Args:
        path: ROS 2 parameter YAML.
        node_name: Its section.
        sections: The StepperConfig sections to read (the rest keeps the defaults).

    Raises:
        ConfigError: malformed file, or a bad value in one of the sections (names the key).
    """
    raw = load_node_params(path, node_name)
    mine = {k: v for k, v in raw.items() if k.split(".", 1)[0] in sections}
    return config_from_mapping(StepperConfig, mine)


def make_reactive_replan(config: StepperConfig | None = None) -> ReplanFn:
    """A ``replan`` hook for :func:`~reactive_stepping.planning.planner.simulate_walk` (``plan``).

    Each tick re-plans with the footstep QP and stores the moved footsteps in the
    planner, so ``planner.footsteps`` ends as the footsteps finally executed. The
    swing-speed bound needs swing trajectories, which ``simulate_walk`` does not
    model; the ZMP of the current single support is kept inside the stance sole.
    """
    cfg = config if config is not None else StepperConfig()
    solver = FootstepSolverState(cfg.footstep)

    def replan(
        planner: SequentialPlanner, t: float, com_offset: tuple[Float2, Float2] | None
    ) -> HorizonPlan:
        cx, cy, zx, zy = planner.commanded(t)
        if com_offset is not None:
            (dx, dvx), (dy, dvy) = com_offset
            cx = (cx[0] + dx, cx[1] + dvx)  # eq. (37)/(38)
            cy = (cy[0] + dy, cy[1] + dvy)
        st = cfg.stepping
        half = (0.5 * st.foot_length - st.zmp_margin, 0.5 * st.foot_width - st.zmp_margin)
        plan, steps, _ = reactive_plan(
            planner.walk,
            planner.footsteps,
            t,
            cx,
            cy,
            zx,
            zy,
            planner.cfg,
            cfg.footstep,
            solver,
            sole_half_extents=half,
            current_p4=planner.current_p4(t),
        )
        planner.footsteps = steps
        planner.plan = plan
        return plan

    return replan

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
import logging
import math
import time

import numpy as np

from reactive_stepping.errors import InvalidInputError, ReactiveSteppingError
from reactive_stepping.footstep.elastic import FootstepSolver, FootstepStatus
from reactive_stepping.footstep.feasibility import analytic_plan_feasible
from reactive_stepping.footstep.reactive import reactive_plan
from reactive_stepping.params import validate_config
from reactive_stepping.planning.compensation import (
    ZERO_COMPENSATION,
    Compensation,
    compensation,
    initial_com_state,
)
from reactive_stepping.planning.gait import PhaseKind, Walk, schedule
from reactive_stepping.planning.lipm import Float2
from reactive_stepping.planning.planner import HorizonPlan, plan_horizon
from reactive_stepping.reference import FootReference, Footstep, Reference, TrunkError
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.online_timing import box_step_model, prepare_capture_margins
from reactive_stepping.stepping.walk import StepperStats, WalkBookkeeping, _rot
from reactive_stepping.types import Side, Support

log = logging.getLogger(__name__)

CAPTURE_SIDE_EPS = 1e-6  # [m] below this lateral capture offset the default first swing is used
WARNING_PERIOD = 1.0  # [s] rate limit of planner-failure warnings
CHANGE_TOLERANCE = 1e-12  # [m] smaller footstep updates are rounding, not modifications
PREPARE_FRACTION = 0.5  # [-] elapsed part of a phase after which the next one is prepared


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


class ReactiveStepper(WalkBookkeeping):
    """Reactive stepping planner (Sections II–IV); see the module docstring."""

    def __init__(self, config: StepperConfig | None = None) -> None:
        cfg = config if config is not None else StepperConfig()
        validate_config(cfg)
        self._cfg = cfg
        self._planner_cfg = cfg.planner_config()
        self._solver = FootstepSolver(cfg.footstep)
        self._stats = StepperStats()
        self._executed = []
        self._walk = None
        self._steps = []
        self._fs = []
        self._fs_tuple = None  # snapshot of _fs (None: stale)
        self._prepared: tuple[Walk, tuple[Footstep, ...], int] | None = None  # next phase done
        self._initial_swing = None
        self._feet = {}
        self._swing = None
        self._swing_step = 0
        self._landed = 0
        self._quiet = 0
        self._disturbed = False
        self._timing_active = False
        self._retiming = None  # phase durations changed after a push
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
        self._prepare_capture_margins()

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
            self._solver.set_config(config.footstep)
        self._prepare_capture_margins()

    def _prepare_capture_margins(self) -> None:
        """(T15)'s box-LIPM values built at configuration time, not in a tick."""
        cfg = self._cfg
        model = box_step_model(
            cfg.gait.omega,
            self._sole_half_extents(),
            cfg.gait.step_width,
            cfg.footstep,
            cfg.swing.v_max,
        )
        prepare_capture_margins(model, cfg.timing)

    @property
    def stats(self) -> StepperStats:
        """Counters (QP solves, fallbacks, last status, footsteps modified, ...)."""
        s = self._stats
        s.qp_solves = self._solver.qp_solves
        s.closed_form_solves = self._solver.closed_form_solves
        s.qp_fallbacks = self._solver.failures
        s.soft_solves = self._solver.slack_solves
        s.held_solutions = self._solver.held_solutions
        s.last_qp_status = self._solver.last_status
        s.last_qp_slack = self._solver.last_slack
        s.last_qp_iterations = self._solver.last_iterations
        s.qp_iterations_max = self._solver.max_iterations
        s.qp_structures = self._solver.structures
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
        self._timing_active = False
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
        return self._cfg.stepping.zmp_half_extents()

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
        elif self._walk is not None:
            self._keep_adapting_landing_time(t)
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
        status = self._solver.last_status
        self._plan_from_qp = status is FootstepStatus.HELD or (
            _sol is not None and status is not FootstepStatus.FAILED
        )

        self._apply_footsteps(t, plan, new_steps)
        if _sol is None and status is FootstepStatus.CLOSED_FORM:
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
            analytic_plan_feasible(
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

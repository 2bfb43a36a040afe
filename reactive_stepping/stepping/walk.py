"""Walk bookkeeping of the reactive stepper: planned steps, landings, lift-offs, retiming.

:class:`WalkBookkeeping` holds the methods of
:class:`~reactive_stepping.stepping.stepper.ReactiveStepper` that manage the
current walk (which steps remain, which foot swings, when a push shortens the
following phases, when appended in-place steps are dropped); the facade owns
the state they act on (declared here).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.footstep.elastic import FootstepStatus
from reactive_stepping.planning.compensation import (
    ZERO_COMPENSATION,
    Compensation,
    initial_com_state,
)
from reactive_stepping.planning.gait import GaitConfig, Phase, PhaseKind, Retiming, Walk, schedule
from reactive_stepping.planning.planner import HorizonPlan
from reactive_stepping.planning.step_timing import TimingDecision, next_single_support
from reactive_stepping.planning.swing import SwingTrajectory
from reactive_stepping.reference import Footstep
from reactive_stepping.stepping.config import StepperConfig
from reactive_stepping.stepping.online_timing import landing_time, reach_box
from reactive_stepping.types import Side

MOVED_TOLERANCE = 1e-3  # [m] a footstep that lands farther than this from its first plan "moved"


@dataclass
class StepperStats:
    """Counters of :class:`ReactiveStepper` (published in ``/diagnostics``)."""

    updates: int = 0
    qp_solves: int = 0
    closed_form_solves: int = 0
    qp_fallbacks: int = 0
    soft_solves: int = 0  # infeasible QPs solved with soft ZMP bounds
    held_solutions: int = 0
    last_qp_status: FootstepStatus = FootstepStatus.NONE
    last_qp_slack: float = 0.0  # [m] largest ZMP-bound slack of the last QP solve
    last_qp_iterations: int = 0  # proxsuite iterations of the last QP solve
    qp_iterations_max: int = 0  # most proxsuite iterations of any QP solve
    qp_structures: int = 0  # proxsuite objects created (one per problem structure)
    footsteps_modified: int = 0
    largest_footstep_change: float = 0.0  # [m]
    on_demand_starts: int = 0
    planner_failures: int = 0
    nonfinite_trunk_errors: int = 0
    compensated_ticks: int = 0
    timing_retimes: int = 0  # landings moved earlier by the online timing decision
    timing_next_changes: int = 0  # following single supports re-chosen online (T10)


@dataclass
class _Step:
    """Mutable planned footstep of the current walk."""

    side: Side
    position: np.ndarray  # (3,) [m]
    yaw: float  # [rad]
    relative: tuple[float, float]  # nominal offset from the previous foothold, its frame [m]
    first_plan: np.ndarray  # (3,) where it was first planned [m]
    commanded: bool  # part of the commanded walk (not an appended in-place step)


def _pinned(
    durations: Mapping[int, float], walk: Walk, first: int, k: int, kind: PhaseKind
) -> dict[int, float]:
    """``durations`` (step -> single or double support [s], ``kind``) of the steps up to
    ``k``, with what ``walk`` executed for the steps ``first..k`` they lack; a step whose
    phase is not of that kind (the walk's last has no double support) stays out."""
    offset = -1 if kind is PhaseKind.SINGLE else 0  # phases: 2j - 1 single, 2j double
    out = {j: d for j, d in durations.items() if j <= k}
    for j in range(first, k + 1):
        phase = walk.phases[2 * j + offset]
        if phase.kind is kind:
            out.setdefault(j, phase.duration)
    return out


def _rot(yaw: float, v: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


class WalkBookkeeping:
    """The walk-management half of :class:`~reactive_stepping.stepping.stepper.ReactiveStepper`."""

    _cfg: StepperConfig
    _stats: StepperStats
    _executed: list[Footstep]
    _walk: Walk | None
    _gait_walk: GaitConfig
    _walk_t0: float
    _steps: list[_Step]
    _fs: list[Footstep]
    _fs_tuple: tuple[Footstep, ...] | None
    _initial_swing: Footstep | None
    _feet: dict[Side, tuple[np.ndarray, float]]
    _swing: SwingTrajectory | None
    _swing_step: int
    _landed: int
    _quiet: int
    _disturbed: bool
    _retiming: Retiming | None
    _plan: HorizonPlan | None
    _timing_active: bool  # the online timing decision runs on every single-support tick
    _plan_from_qp: bool
    _stand_point: np.ndarray
    _t_phase0: float

    @property
    def omega(self) -> float:
        """sqrt(g / z~) [1/s]."""
        return self._cfg.gait.omega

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
        """Step timing after a push: the online decision (planning/step_timing.py)."""
        if self._cfg.timing.enabled and not self._cfg.stepping.fixed_footsteps:
            self._timing_active = True  # until quiet_steps landings without compensation
            self._adapt_landing_time(t, comp)

    def _keep_adapting_landing_time(self, t: float) -> None:
        """Ticks without compensation while recovering: the decision on the re-planned state.

        After a push the plan restarts from the compensated state (eqs. 37-38), so the
        trunk error (and the compensation) vanish while the plan still carries the push;
        the decision keeps running on the commanded state until the walk is quiet again.
        """
        timing = self._cfg.timing
        if self._timing_active and timing.enabled and timing.while_recovering:
            self._adapt_landing_time(t, ZERO_COMPENSATION)

    def _adapt_landing_time(self, t: float, comp: Compensation) -> None:
        """Online landing time of the current swing (planning/step_timing.py).

        From the compensated COG state of eqs. (37)-(38); lands earlier than planned
        (:meth:`SwingTrajectory.retime`, continuous) when the decision says so.
        """
        walk = self._walk
        swing = self._swing
        plan = self._plan
        if walk is None or plan is None:
            return
        phase = walk.phases[walk.phase_index_at(t)]
        if phase.kind in (PhaseKind.INITIAL, PhaseKind.DOUBLE):
            self._adapt_next_support_in_double(t, comp, phase)
            return
        stance = phase.support.stance
        if (
            swing is None
            or phase.kind is not PhaseKind.SINGLE
            or stance is None
            or self._swing_step != phase.step
        ):
            return
        cx, cy, _, _ = plan.com_zmp_xy(t)
        x1 = initial_com_state(np.array([cx[0], cy[0]]), np.array([cx[1], cy[1]]), comp)
        k = phase.step
        gait = self._cfg.gait
        st = self._cfg.stepping
        timing = self._cfg.timing
        stance_pos, stance_yaw = self._feet[stance]
        out = landing_time(
            t=t,
            com_x=(float(x1[0, 0]), float(x1[1, 0])),
            com_y=(float(x1[0, 1]), float(x1[1, 1])),
            swing=swing,
            lateral_sign=stance.other.lateral_sign,
            stance_in_world=stance_pos,
            stance_yaw=stance_yaw,
            nominal_step_in_stance=self._steps[k].relative,
            nominal_single_support=gait.single_support_duration,
            step_width=gait.step_width,
            omega=self.omega,
            qp=self._cfg.footstep,
            config=self._cfg.timing,
            sole_half_extents=st.zmp_half_extents(),
        )
        if out is None:
            return
        retimed, decision = out
        old = self._retiming if self._retiming is not None else Retiming()
        singles = dict(old.singles)
        singles_from = old.singles_from
        changed = False
        if retimed is not None:
            self._swing = retimed
            singles[k] = retimed.t_end - phase.t_start
            self._stats.timing_retimes += 1
            changed = True
        if timing.next_supports and k + 1 < len(self._steps):
            nxt = self._next_single_support(k, stance, decision)
            current = old.durations(k + 1, gait.single_support_duration, 1.0)[0]
            if abs(nxt - current) > timing.retime_tolerance:
                # Pin every step up to the current one: only the future ones change.
                singles = _pinned(singles, walk, 1, k, PhaseKind.SINGLE)
                singles_from = (k + 1, nxt)
                self._stats.timing_next_changes += 1
                changed = True
        if changed:
            new = dataclasses.replace(old, singles=singles, singles_from=singles_from)
            if singles_from is not None and singles_from[0] == k + 1:
                new = self._doubles_following(new, walk, k, singles_from[1])
            self._retiming = new
            self._rebuild_walk()

    def _doubles_following(self, r: Retiming, walk: Walk, k: int, single: float) -> Retiming:
        """(T11) In the single support of step ``k``, with the following single supports
        chosen to last ``single`` [s] (T10): the double supports from the coming one
        (after landing ``k``) on last ``timing.min_double_support`` while that is shorter
        than the gait's single support, the gait's otherwise; those executed keep their
        length."""
        d = self._cfg.timing.min_double_support
        g = self._cfg.gait
        if d <= 0.0 or d >= g.double_support_duration:
            return r
        if single < g.single_support_duration - self._cfg.timing.retime_tolerance:
            if r.doubles_from is not None and r.doubles_from[0] <= k:
                return r
            return dataclasses.replace(r, doubles_from=(k, d))
        return self._nominal_doubles_after(r, walk, k - 1)

    def _adapt_next_support_in_double(self, t: float, comp: Compensation, phase: Phase) -> None:
        """In a double support (or the initial one of an on-demand walk), the duration of
        the coming single support from the DCM offset at its lift-off (T10 with
        b = ξ(lift-off) − stance foot).

        A push toward the outer side of the coming stance foot (no step of the swing foot
        catches it) gives the shortest support: a fast step, then the freed foot steps out.
        """
        timing = self._cfg.timing
        walk = self._walk
        plan = self._plan
        assert walk is not None and plan is not None
        k = phase.step  # the step that just landed (0: the initial double support)
        if not timing.next_supports or k + 1 >= len(self._steps):
            return
        nxt = self._steps[k + 1]
        stance = nxt.side.other
        stance_pos, stance_yaw = self._feet[stance]
        # ξ at the coming lift-off: the plan's (its ZMP moves onto the stance foot during
        # the double support), plus this tick's compensation grown by e^{ω Δt} (T2: a
        # DCM perturbation grows so whatever the ZMP path).
        # In the initial double support of an on-demand walk (from standing) the COG is
        # still between the feet: ξ now, as pushed (the plan's lift-off state assumes the
        # COG shifted onto the stance foot in that short double support).
        omega = self.omega
        if phase.kind is PhaseKind.INITIAL:
            cx, cy, _, _ = plan.com_zmp_xy(t)
            x1 = initial_com_state(np.array([cx[0], cy[0]]), np.array([cx[1], cy[1]]), comp)
            xi = np.array([x1[0, 0] + x1[1, 0] / omega, x1[0, 1] + x1[1, 1] / omega])  # (T1)
        else:
            t_lift = walk.phases[phase.index + 1].t_start
            cx, cy, _, _ = plan.com_zmp_xy(t_lift)
            xi = np.array([cx[0] + cx[1] / omega, cy[0] + cy[1] / omega])  # (T1)
            if not comp.is_zero:
                xi = xi + comp.capture_shift(omega) * math.exp(omega * max(t_lift - t, 0.0))
        start = self._feet[nxt.side][0][:2] - stance_pos[:2]
        c, s = math.cos(stance_yaw), math.sin(stance_yaw)
        gait = self._cfg.gait
        duration = next_single_support(
            dcm_offset=xi - stance_pos[:2],
            stance_yaw=stance_yaw,
            nominal_step_in_stance=nxt.relative,
            reach=reach_box(nxt.side.lateral_sign, gait.step_width, self._cfg.footstep),
            omega=omega,
            nominal_single_support=gait.single_support_duration,
            config=timing,
            swing=self._cfg.swing,
            swing_start_in_stance=(c * start[0] + s * start[1], -s * start[0] + c * start[1]),
        )
        old = self._retiming if self._retiming is not None else Retiming()
        current = old.durations(k + 1, gait.single_support_duration, 1.0)[0]
        if abs(duration - current) <= timing.retime_tolerance:
            return
        singles = _pinned(old.singles, walk, 1, k, PhaseKind.SINGLE)
        self._retiming = dataclasses.replace(old, singles=singles, singles_from=(k + 1, duration))
        self._stats.timing_next_changes += 1
        self._rebuild_walk()

    def _restore_nominal_supports(self, k: int) -> None:
        """The push is absorbed (quiet landings): the single supports the online decision
        shortened (T10) and the double supports shortened while recovering (T11) after
        landing ``k`` are nominal again; the phases up to ``k`` (the double support that
        starts at this landing included) keep what they executed."""
        old = self._retiming
        walk = self._walk
        if old is None or walk is None:
            return
        new = self._nominal_doubles_after(old, walk, k)
        if old.singles_from is not None and self._cfg.timing.next_supports:
            singles = _pinned(old.singles, walk, 1, k, PhaseKind.SINGLE)
            new = dataclasses.replace(new, singles=singles, singles_from=None)
        if new is not old:
            self._retiming = new
            self._rebuild_walk()

    @staticmethod
    def _nominal_doubles_after(old: Retiming, walk: Walk, k: int) -> Retiming:
        """``old`` with the gait's double supports after landing ``k``; those up to ``k``
        (the one that starts at this landing included) keep what they executed."""
        if old.doubles_from is None:
            return old
        doubles = _pinned(old.doubles, walk, old.doubles_from[0], k, PhaseKind.DOUBLE)
        return dataclasses.replace(old, doubles=doubles, doubles_from=None)

    def _next_single_support(self, k: int, stance: Side, decision: TimingDecision) -> float:
        """Single supports after landing ``k`` from the decision's DCM offset (T10)."""
        gait = self._cfg.gait
        step = self._steps[k]
        nxt = self._steps[k + 1]
        start = self._feet[stance][0][:2] - decision.footstep_in_world
        c, s = math.cos(step.yaw), math.sin(step.yaw)
        return next_single_support(
            dcm_offset=decision.dcm_offset,
            stance_yaw=step.yaw,
            nominal_step_in_stance=nxt.relative,
            reach=reach_box(stance.lateral_sign, gait.step_width, self._cfg.footstep),
            omega=self.omega,
            nominal_single_support=gait.single_support_duration,
            config=self._cfg.timing,
            swing=self._cfg.swing,
            swing_start_in_stance=(c * start[0] + s * start[1], -s * start[0] + c * start[1]),
        )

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
            if self._timing_active:
                self._restore_nominal_supports(k)
            self._timing_active = False
            self._truncate_when_quiet()

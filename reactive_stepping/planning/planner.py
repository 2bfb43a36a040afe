"""Sequential analytic COG/ZMP planning over N steps (paper Section II, Fig. 3).

Every control tick the planner re-plans the COG and ZMP of the next N steps
from the current COG state: the first section is the remainder of the current
phase, the following ones are the next phases of the
:class:`~reactive_stepping.planning.gait.Walk`, up to the end of the N-th single support
ahead (m = 2N+1 sections from a single support as in the paper, 2N from a double
support), so the terminal condition (COG at rest over the last pass point) is
reached at the end of a long section. Both horizontal planes use the same
section timing and omega, so one :class:`~reactive_stepping.planning.lipm.Composition`
serves x and y.

Vanishing remainders. The fluctuation P4 of eq. (24) sits on the first section
lasting at least ``min_fluctuation_duration`` (and on the last one): a short
remainder has almost no authority over the terminal state, so solving P4 on it
would explode. Leading short sections keep the quartic they are executing
(``current_p4``; then a re-plan without disturbance reproduces the previous plan
exactly). A remainder below ``min_section_duration`` (default 1 us: only
rounding-size remainders) is merged into the next section, so no section is ever
of zero length. Where fewer than two sections can carry P4 (end of the walk),
hold sections (double support, ZMP fixed at the final point) are appended.

API::

    cfg = PlannerConfig()                       # gait: GaitConfig, p4_method, ...
    cfg = load_planner_config("config/planner.yaml")
    walk = nominal_walk(cfg.gait, n_steps)      # schedule + footsteps (gait.py)
    plan = plan_horizon(walk, footsteps, t, com_x, com_y, zmp_x, zmp_y, cfg,
                        current_p4=...)         # HorizonPlan; footsteps may be modified
    plan.durations, plan.starts, plan.omega     # section timing (both planes)
    plan.section_x(j), plan.x, plan.y           # SectionTrajectory per section and plane
    plan.p4_x, plan.p4_y, plan.n_fixed          # P4_hat per plane (leading kept sections)
    plan.p_hat_x, plan.p_hat_y                  # pass points of eq. (18) per plane
    plan.com_end_x, plan.com_end_y              # terminal conditions X(T_{m+1})
    plan.composition                            # A_hat, B_hat, C_hat, phi (both planes)
    plan.pass_points                            # PassPoints: position, velocity, K, offset
    plan.com_zmp_xy(t), plan.sample(t)          # COG/ZMP at time t
    plan.replace(p_hat_x=..., p4_x=..., ...)    # same sections, other solution

    planner = SequentialPlanner(walk, cfg)      # keeps the commanded trajectory
    plan = planner.update(t, com_offset=...)    # eqs. (37)-(38) offset, optional footsteps

    log = simulate_walk(cfg, n_steps, push=Push((vx, vy), t), dt=1e-3)  # ``plan`` command
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from reactive_stepping.errors import ConfigError, InvalidInputError
from reactive_stepping.params import config_from_mapping, load_node_params, param
from reactive_stepping.planning.gait import GaitConfig, PhaseKind, Walk, nominal_walk
from reactive_stepping.planning.gait import initial_zmp as walk_initial_zmp
from reactive_stepping.planning.lipm import (
    Composition,
    Float2,
    Float4,
    P4Method,
    ReducedSection,
    SectionTrajectory,
    chain_states,
    compose_durations,
    hyperbolic_tails,
    prepend_section,
    reduced_section,
    solve_p4,
)
from reactive_stepping.reference import Footstep
from reactive_stepping.types import Support

_METHODS = {m.value: m for m in P4Method}
HOLD = -1  # end_phase of an appended hold section (ZMP held at the final point)


@dataclass(frozen=True)
class PlannerConfig:
    """Configuration of the sequential planner (``planner_node`` parameters)."""

    gait: GaitConfig = field(default_factory=GaitConfig)
    p4_method: str = param(
        "first_last", choices=("first_last", "all"),
        description="ZMP fluctuation: first+last sections (eq. 24) or all (eq. 23)",
    )
    min_section_duration: float = param(
        1e-6, unit="s", low=1e-9, high=0.1,
        description="a remainder of the current phase shorter than this merges into the next "
        "(merging stretches that section: the plan changes in proportion; keep it < 1 tick)",
    )
    min_fluctuation_duration: float = param(
        0.2, unit="s", low=0.0, high=1.0,
        description="shortest section that carries the ZMP fluctuation P4 of eq. (24); a "
        "shorter first section keeps the quartic it is executing",
    )
    control_period: float = param(
        1e-3, unit="s", low=1e-4, high=0.1, description="re-planning period (one control tick)"
    )
    terminal_com_offset: tuple[float, float] = param(
        (0.0, 0.0), unit="m", low=-0.5, high=0.5,
        description="terminal COG position relative to the last ZMP pass point",
    )
    terminal_com_velocity: tuple[float, float] = param(
        (0.0, 0.0), unit="m/s", low=-2.0, high=2.0, description="terminal COG velocity"
    )

    def check(self) -> None:
        """Cross-field rules."""
        if self.min_fluctuation_duration > self.gait.settle_duration:
            raise ConfigError(
                "min_fluctuation_duration", self.min_fluctuation_duration,
                f"must be <= gait.settle_duration = {self.gait.settle_duration} [s]",
                self.gait.settle_duration,
            )

    @property
    def method(self) -> P4Method:
        """``p4_method`` as an enum."""
        return _METHODS[self.p4_method]


PLANNER_NODE_SECTION = "planner_node"  # section of config/planner.yaml


def planner_config_from_params(params: Mapping[str, Any]) -> PlannerConfig:
    """PlannerConfig from dotted ``planner_node`` parameters.

    ``gait.*`` keys build :class:`GaitConfig`; ``planner.*`` keys set the other
    fields of :class:`PlannerConfig` (``planner.p4_method`` ...). Keys of other
    components' sections (``swing.*``, ``footstep.*``, node keys ...) are ignored;
    an unknown key inside ``gait`` or ``planner`` raises ConfigError naming it.
    """
    mine: dict[str, Any] = {}
    for key, value in params.items():
        if key.startswith("gait."):
            mine[key] = value
        elif key.startswith("planner."):
            name = key[len("planner.") :]
            if name.startswith("gait."):
                raise ConfigError(key, value, "use the top-level gait section")
            mine[name] = value
    return config_from_mapping(PlannerConfig, mine)


def load_planner_config(path: str | Path) -> PlannerConfig:
    """PlannerConfig from the ``planner_node`` section of a parameter YAML file."""
    return planner_config_from_params(load_node_params(path, PLANNER_NODE_SECTION))


# ------------------------------------------------------------------ pass points


class PassPoints:
    """ZMP pass points p_1..p_{m+1} of a horizon and how they depend on footsteps.

    For pass point j (0-based row, j = 0 is the current ZMP at T_1):
    ``position[j] = sum_k K[j, k] u[free_steps[k]] + offset[j]`` where u are the
    horizontal sole origins of the footsteps that have not landed yet (eq. 29 with
    weights; rows of fixed points are zero and their offset is their value).

    Attributes:
        position: (m+1, 2) x, y [m].
        velocity: (m+1, 2) [m/s] (ZMP velocities, p_vel).
        footstep_index: per row, the latest future footstep it depends on, or -1.
        free_steps: footstep indices of the columns of K.
        K: (m+1, len(free_steps)).
        offset: (m+1, 2) v_bar [m] (rotated sole offsets, eqs. 25–26).
    """

    __slots__ = ("__dict__", "_first_pos", "_first_vel", "_tail_pos", "_tail_rows", "_tail_vel")

    def __init__(
        self,
        first_pos: Float2,
        first_vel: Float2,
        tail_pos: list[Float2],
        tail_vel: list[Float2],
        tail_rows: list[tuple[tuple[tuple[int, float], ...], Float2]],
    ) -> None:
        self._first_pos = first_pos  # the current ZMP, p_1 (fixed)
        self._first_vel = first_vel
        self._tail_pos = tail_pos  # p_2 .. p_{m+1}
        self._tail_vel = tail_vel
        self._tail_rows = tail_rows  # (future weights, offset) per pass point

    @cached_property
    def pos_xy(self) -> list[Float2]:
        """(x, y) per pass point [m]."""
        return [self._first_pos, *self._tail_pos]

    @cached_property
    def vel_xy(self) -> list[Float2]:
        """(xdot, ydot) per pass point [m/s]."""
        return [self._first_vel, *self._tail_vel]

    @cached_property
    def _rows(self) -> list[tuple[tuple[tuple[int, float], ...], Float2]]:
        return [((), self._first_pos), *self._tail_rows]

    @cached_property
    def free_steps(self) -> tuple[int, ...]:
        """Indices of the future footsteps the pass points depend on (columns of K)."""
        return tuple(sorted({k for w, _ in self._rows for k, _ in w}))

    @cached_property
    def footstep_index(self) -> tuple[int, ...]:
        """Per pass point, the latest future footstep it depends on, or -1 when fixed."""
        return tuple(max((k for k, _ in w), default=-1) for w, _ in self._rows)

    @cached_property
    def position(self) -> np.ndarray:
        """(m+1, 2) [m]."""
        return np.array(self.pos_xy)

    @cached_property
    def velocity(self) -> np.ndarray:
        """(m+1, 2) [m/s]."""
        return np.array(self.vel_xy)

    @cached_property
    def offset(self) -> np.ndarray:
        """(m+1, 2) v_bar [m]."""
        return np.array([off for _, off in self._rows])

    @cached_property
    def K(self) -> np.ndarray:
        """(m+1, n_free) weights of the future footsteps."""
        col = {k: c for c, k in enumerate(self.free_steps)}
        out = np.zeros((len(self._rows), len(self.free_steps)))
        for j, (weights, _) in enumerate(self._rows):
            for k, w in weights:
                out[j, col[k]] += w
        return out


# ------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class PlanSample:
    """The plan at one instant (world frame).

    Attributes:
        t: [s]. com_position, com_velocity, com_acceleration: (3,) [m, m/s, m/s^2].
        zmp_position, zmp_velocity: (2,) [m, m/s].
    """

    t: float
    com_position: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    zmp_position: np.ndarray
    zmp_velocity: np.ndarray


class HorizonPlan:
    """One re-plan: m sections from ``t0`` in both planes.

    Attributes:
        t0: T_1 [s]. com_height: constant COG height [m]. omega: [1/s] (all sections).
        durations: per section [s]. starts: T_1..T_m [s].
        end_phases: per section, the walk phase whose end closes it (HOLD = -1).
        merged: True when the remainder of the current phase was merged.
        n_fixed: leading sections whose P4 was kept (too short to carry it).
        p4_x, p4_y: P4_hat per plane [m/s^4].
        p_hat_x, p_hat_y: 2(m+1) pass-point values [p_1, pdot_1, ...] (eq. 18).
        com_start_x, com_start_y: X(T_1) per plane.
        com_x, com_y: COG states X(T_1) .. X(T_{m+1}) per plane (computed on access).
        com_end_x, com_end_y: terminal conditions X(T_{m+1}).
        composition: eqs. (17)-(22), shared by x and y.
        pass_points: :class:`PassPoints`.
        x, y: SectionTrajectory per section (built on first access).
    """

    __slots__ = (
        "_com_x", "_com_y", "_reduced", "_sx", "_sy", "com_end_x", "com_end_y", "com_height",
        "com_start_x", "com_start_y", "composition",
        "durations", "end_phases", "merged", "n_fixed", "omega", "p4_x", "p4_y", "p_hat_x",
        "p_hat_y", "pass_points", "starts", "t0",
    )

    def __init__(
        self,
        t0: float,
        com_height: float,
        omega: float,
        durations: list[float],
        starts: list[float],
        end_phases: list[int],
        merged: bool,
        n_fixed: int,
        p4_x: list[float],
        p4_y: list[float],
        p_hat_x: list[float],
        p_hat_y: list[float],
        com_start_x: Float2,
        com_start_y: Float2,
        reduced: tuple[ReducedSection, ...],
        com_end_x: Float2,
        com_end_y: Float2,
        composition: Composition,
        pass_points: PassPoints,
    ) -> None:
        self.t0 = t0
        self.com_height = com_height
        self.omega = omega
        self.durations = durations
        self.starts = starts
        self.end_phases = end_phases
        self.merged = merged
        self.n_fixed = n_fixed
        self.p4_x = p4_x
        self.p4_y = p4_y
        self.p_hat_x = p_hat_x
        self.p_hat_y = p_hat_y
        self.com_start_x = com_start_x
        self.com_start_y = com_start_y
        self._reduced = reduced
        self._com_x: list[Float2] | None = None
        self._com_y: list[Float2] | None = None
        self.com_end_x = com_end_x
        self.com_end_y = com_end_y
        self.composition = composition
        self.pass_points = pass_points
        self._sx: list[SectionTrajectory | None] = [None] * len(durations)
        self._sy: list[SectionTrajectory | None] = [None] * len(durations)

    _INIT_FIELDS = (
        "t0", "com_height", "omega", "durations", "starts", "end_phases", "merged", "n_fixed",
        "p4_x", "p4_y", "p_hat_x", "p_hat_y", "com_start_x", "com_start_y", "reduced",
        "com_end_x", "com_end_y", "composition", "pass_points",
    )

    def replace(self, **overrides: Any) -> HorizonPlan:
        """A copy with some constructor arguments replaced (same sections and timing).

        E.g. the footstep QP's pass points and fluctuations:
        ``plan.replace(p_hat_x=..., p_hat_y=..., p4_x=..., p4_y=..., com_end_x=..., ...)``.
        """
        kwargs = {}
        for name in self._INIT_FIELDS:
            if name in overrides:
                kwargs[name] = overrides.pop(name)
            else:
                kwargs[name] = getattr(self, "_reduced" if name == "reduced" else name)
        if overrides:
            raise InvalidInputError("overrides", sorted(overrides), "unknown HorizonPlan fields")
        return HorizonPlan(**kwargs)

    @property
    def com_x(self) -> list[Float2]:
        """COG states X(T_1) .. X(T_{m+1}) of the x plane (eq. 15)."""
        if self._com_x is None:
            self._com_x = chain_states(self._reduced, self.com_start_x, self.p_hat_x, self.p4_x)
        return self._com_x

    @property
    def com_y(self) -> list[Float2]:
        """COG states X(T_1) .. X(T_{m+1}) of the y plane (eq. 15)."""
        if self._com_y is None:
            self._com_y = chain_states(self._reduced, self.com_start_y, self.p_hat_y, self.p4_y)
        return self._com_y

    @property
    def m(self) -> int:
        """Number of sections."""
        return len(self.durations)

    @property
    def omegas(self) -> list[float]:
        """omega per section [1/s]."""
        return [self.omega] * len(self.durations)

    @property
    def t_end(self) -> float:
        """T_{m+1} [s]."""
        return self.starts[-1] + self.durations[-1]

    def _section(self, j: int, plane: int) -> SectionTrajectory:
        cache = self._sx if plane == 0 else self._sy
        traj = cache[j]
        if traj is None:
            p_hat = self.p_hat_x if plane == 0 else self.p_hat_y
            p4 = self.p4_x if plane == 0 else self.p4_y
            if j == 0:
                start = self.com_start_x if plane == 0 else self.com_start_y
            else:
                start = (self.com_x if plane == 0 else self.com_y)[j]
            k = 2 * j
            traj = SectionTrajectory.from_boundary(
                self.durations[j], self.omega, start, (p_hat[k], p_hat[k + 1]),
                (p_hat[k + 2], p_hat[k + 3]), p4[j],
            )
            cache[j] = traj
        return traj

    def section_x(self, j: int) -> SectionTrajectory:
        """Section ``j`` (0-based) of the x plane."""
        return self._section(j, 0)

    def section_y(self, j: int) -> SectionTrajectory:
        """Section ``j`` (0-based) of the y plane."""
        return self._section(j, 1)

    @property
    def x(self) -> list[SectionTrajectory]:
        """All sections of the x plane."""
        return [self._section(j, 0) for j in range(len(self.durations))]

    @property
    def y(self) -> list[SectionTrajectory]:
        """All sections of the y plane."""
        return [self._section(j, 1) for j in range(len(self.durations))]

    def locate(self, t: float) -> tuple[int, float]:
        """(section, local time) of absolute time ``t``, clamped to the horizon."""
        starts = self.starts
        j = len(starts) - 1
        while j > 0 and t < starts[j]:
            j -= 1
        tau = t - starts[j]
        d = self.durations[j]
        return j, (0.0 if tau < 0.0 else (d if tau > d else tau))

    def com_zmp_xy(self, t: float) -> tuple[Float2, Float2, Float2, Float2]:
        """((x, xd), (y, yd)) of the COG and ((px, pxd), (py, pyd)) of the ZMP at ``t``.

        Same closed forms as :class:`SectionTrajectory` (eqs. 2, 4, 14), evaluated
        without building the section objects (the per-tick hot path).
        """
        j, tau = self.locate(t)
        w = self.omega
        d = self.durations[j]
        tails = hyperbolic_tails(w * tau)
        if j == 0:
            start_x, start_y = self.com_start_x, self.com_start_y
        else:
            start_x, start_y = self.com_x[j], self.com_y[j]
        k = 2 * j
        cx, zx = _axis_state(d, w, start_x, self.p_hat_x, k, self.p4_x[j], tails, tau)
        cy, zy = _axis_state(d, w, start_y, self.p_hat_y, k, self.p4_y[j], tails, tau)
        return cx, cy, zx, zy

    def current_p4(self, t: float) -> Float2:
        """(x, y) quartic coefficient of the ZMP executed at ``t``."""
        j, _ = self.locate(t)
        return (self.p4_x[j], self.p4_y[j])

    def sample(self, t: float) -> PlanSample:
        """COG position/velocity/acceleration and ZMP position/velocity at ``t``."""
        cx, cy, zx, zy = self.com_zmp_xy(t)
        w2 = self.omega * self.omega
        return PlanSample(
            t=t,
            com_position=np.array([cx[0], cy[0], self.com_height]),
            com_velocity=np.array([cx[1], cy[1], 0.0]),
            com_acceleration=np.array([w2 * (cx[0] - zx[0]), w2 * (cy[0] - zy[0]), 0.0]),  # eq. (1)
            zmp_position=np.array([zx[0], zy[0]]),
            zmp_velocity=np.array([zx[1], zy[1]]),
        )


def _axis_state(
    d: float,
    w: float,
    start: Float2,
    p_hat: list[float],
    k: int,
    p4: float,
    tails: tuple[float, float, float, float, float, float, float],
    tau: float,
) -> tuple[Float2, Float2]:
    """COG (x, xd) and ZMP (p, pd) at ``tau`` of the section whose pass points are
    ``p_hat[k:k+4]`` (eq. 14 for P2, P3; eq. 4 in the form of
    :meth:`SectionTrajectory.com_state_from_tails`)."""
    p0 = p_hat[k]
    p1 = p_hat[k + 1]
    d2 = d * d
    r0 = p_hat[k + 2] - p0 - d * p1 - d2 * d2 * p4
    r1 = p_hat[k + 3] - p1 - 4.0 * d2 * d * p4
    p2 = 3.0 * r0 / d2 - r1 / d
    p3 = -2.0 * r0 / (d2 * d) + r1 / d2
    c, s, cm1, cm2, cm4, sm1, sm3 = tails
    x0, v0 = start
    w2 = w * w
    w3 = w2 * w
    pos = (
        x0 * c + v0 * s / w - p0 * cm1 - p1 * sm1 / w - 2.0 * p2 * cm2 / w2
        - 6.0 * p3 * sm3 / w3 - 24.0 * p4 * cm4 / (w2 * w2)
    )
    vel = (
        x0 * w * s + v0 * c - p0 * w * s - p1 * cm1 - 2.0 * p2 * sm1 / w
        - 6.0 * p3 * cm2 / w2 - 24.0 * p4 * sm3 / w3
    )
    zmp = p0 + tau * (p1 + tau * (p2 + tau * (p3 + tau * p4)))
    zmp_vel = p1 + tau * (2.0 * p2 + tau * (3.0 * p3 + tau * 4.0 * p4))
    return (pos, vel), (zmp, zmp_vel)


def _check_state(name: str, values: Float2) -> Float2:
    try:
        a, b = values
    except (TypeError, ValueError):
        raise InvalidInputError(name, values, "expected (position, velocity)") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise InvalidInputError(name, values, "must be finite")
    if type(values) is tuple and type(a) is float and type(b) is float:
        return values
    return (float(a), float(b))


def horizon_last_phase(walk: Walk, phase_index: int) -> int:
    """Index of the last phase of the horizon that starts in phase ``phase_index``.

    The horizon ends with the N-th single support ahead, so its last section is
    long (a terminal condition at the end of a 0.1 s double support would need a
    huge P4 in eq. 24): from single support k it spans SS_k .. SS_{k+N}
    (m = 2N+1 sections, as in the paper), from double support k DS_k .. SS_{k+N}
    (m = 2N). Once SS_{k+N} would be the last step (or beyond), the horizon
    runs to the end of the walk (settle phase).
    """
    phase = walk.phases[phase_index]
    n_ahead = walk.config.n_steps_ahead
    if phase.kind in (PhaseKind.FINAL, PhaseKind.SETTLE):
        return len(walk.phases) - 1
    k = phase.step  # SINGLE: the swinging step; INITIAL/DOUBLE: the last landed step
    if k + n_ahead >= walk.n_steps:
        return len(walk.phases) - 1
    return 2 * (k + n_ahead) - 1  # phase index of SS_{k+N}


def plan_horizon(
    walk: Walk,
    footsteps: Sequence[Footstep],
    t: float,
    com_x: Float2,
    com_y: Float2,
    zmp_x: Float2,
    zmp_y: Float2,
    cfg: PlannerConfig,
    *,
    terminal: tuple[Float2, Float2] | None = None,
    current_p4: Float2 | None = None,
    check: bool = True,
) -> HorizonPlan:
    """Plan the COG and ZMP of the next N steps from the current state (Fig. 3).

    Args:
        walk: Schedule (phase timing) of the walk.
        footsteps: Footsteps to plan with (``walk.footsteps`` or modified ones,
            same count and order; see :mod:`reactive_stepping.planning.gait`).
        t: Current time T_1 [s].
        com_x, com_y: Current COG (position, velocity) per plane [m, m/s].
        zmp_x, zmp_y: Current ZMP (position, velocity), pass point p_1 [m, m/s].
        cfg: Planner configuration.
        terminal: X(T_{m+1}) per plane; default: at rest over the last pass point
            (plus ``cfg.terminal_com_offset`` / ``terminal_com_velocity``).
        current_p4: (x, y) quartic coefficient of the ZMP being executed. A first
            section shorter than ``cfg.min_fluctuation_duration`` keeps it (0 if
            None) and the fluctuation of eq. (24) moves to the next long section:
            a vanishing remainder has no authority over the COG, so solving P4 on
            it would explode. With the executed quartic the re-plan reproduces the
            previous plan exactly when nothing was disturbed.
        check: Validate inputs (keep True unless they were just validated).

    Raises:
        InvalidInputError: non-finite time, states or footsteps.
    """
    if check:
        if not math.isfinite(t):
            raise InvalidInputError("t", t, "must be finite [s]")
        com_x = _check_state("com_x", com_x)
        com_y = _check_state("com_y", com_y)
        zmp_x = _check_state("zmp_x", zmp_x)
        zmp_y = _check_state("zmp_y", zmp_y)
        if len(footsteps) != len(walk.footsteps):
            walk.check_footsteps(footsteps)  # raises, naming the count
    gait = walk.config
    phases = walk.phases
    i = walk.phase_index_at(t)
    omega = gait.omega  # constant COG height over flat ground: eq. (3) gives one omega

    # First section: the remainder of phase i, merged into the next phase (or the
    # final hold) when shorter than min_section_duration.
    first = phases[i].t_end - t
    if first < 0.0:
        first = 0.0
    merged = first < cfg.min_section_duration
    k = i
    if merged:
        k = i + 1 if i + 1 < len(phases) else HOLD
        first += phases[k].duration if k != HOLD else gait.settle_duration
    first_short = first < cfg.min_fluctuation_duration
    sk = _skeleton(walk, footsteps, cfg, i, k, first_short)

    n_fixed = sk.n_fixed
    fixed_x: list[float] = [0.0] * n_fixed
    fixed_y: list[float] = [0.0] * n_fixed
    if n_fixed and current_p4 is not None and not merged:
        fixed_x[0], fixed_y[0] = current_p4

    # Pass points (eq. 18): the current ZMP, then the (cached) ends of the sections.
    p_hat_x = [zmp_x[0], zmp_x[1], *sk.p_hat_x]
    p_hat_y = [zmp_y[0], zmp_y[1], *sk.p_hat_y]
    pass_points = PassPoints(
        (zmp_x[0], zmp_y[0]), (zmp_x[1], zmp_y[1]), sk.pos_xy, sk.vel_xy, sk.rows
    )
    if terminal is None:
        end_x, end_y = sk.terminal
    else:
        end_x = _check_state("terminal[0]", terminal[0])
        end_y = _check_state("terminal[1]", terminal[1])

    # eqs. (17)-(22): the sections after the first are cached in the skeleton
    first_reduced = reduced_section(first, omega)  # changes every tick: not cached
    comp = prepend_section(first_reduced, sk.tail_comp)
    reduced = (first_reduced, *sk.tail_reduced)
    method = cfg.method
    # X(T_{m+1}) - A_hat X(T_1) - B_hat p_hat, with the pass points p_3.. summed once
    # per skeleton (their blocks of B_hat do not depend on the first section).
    a = comp.a_hat
    b0, b1 = comp.b_blocks[0], comp.b_blocks[1]
    p2x, v2x, p2y, v2y = p_hat_x[2], p_hat_x[3], p_hat_y[2], p_hat_y[3]
    sx, sy = sk.tail_sum_x, sk.tail_sum_y
    res_x = (
        end_x[0] - a[0] * com_x[0] - a[1] * com_x[1] - b0[0] * zmp_x[0] - b0[1] * zmp_x[1]
        - b1[0] * p2x - b1[1] * v2x - sx[0],
        end_x[1] - a[2] * com_x[0] - a[3] * com_x[1] - b0[2] * zmp_x[0] - b0[3] * zmp_x[1]
        - b1[2] * p2x - b1[3] * v2x - sx[1],
    )
    res_y = (
        end_y[0] - a[0] * com_y[0] - a[1] * com_y[1] - b0[0] * zmp_y[0] - b0[1] * zmp_y[1]
        - b1[0] * p2y - b1[1] * v2y - sy[0],
        end_y[1] - a[2] * com_y[0] - a[3] * com_y[1] - b0[2] * zmp_y[0] - b0[3] * zmp_y[1]
        - b1[2] * p2y - b1[3] * v2y - sy[1],
    )
    p4_x = solve_p4(comp, res_x, method, fixed=fixed_x)  # eq. (24) / (23)
    p4_y = solve_p4(comp, res_y, method, fixed=fixed_y)
    t2 = t + first
    return HorizonPlan(  # positional: this is the per-tick hot path
        t,  # t0
        gait.com_height,
        omega,
        [first, *sk.tail_durations],  # durations
        [t] + [t2 + o for o in sk.tail_offsets],  # starts
        sk.end_phases,
        merged,
        n_fixed,
        p4_x,
        p4_y,
        p_hat_x,
        p_hat_y,
        com_x,  # com_start_x
        com_y,  # com_start_y
        reduced,
        end_x,  # com_end_x
        end_y,  # com_end_y
        comp,  # composition
        pass_points,
    )


@dataclass(slots=True)
class _Skeleton:
    """What a horizon shares from tick to tick within one phase (sections 2..m)."""

    walk: Walk
    footsteps: Sequence[Footstep]
    cfg: PlannerConfig
    end_phases: list[int]
    n_fixed: int
    tail_durations: tuple[float, ...]
    tail_offsets: tuple[float, ...]
    tail_comp: Composition
    tail_reduced: tuple[ReducedSection, ...]
    pos_xy: list[Float2]
    vel_xy: list[Float2]
    rows: list[tuple[tuple[tuple[int, float], ...], Float2]]
    p_hat_x: list[float]
    p_hat_y: list[float]
    tail_sum_x: Float2
    tail_sum_y: Float2
    terminal: tuple[Float2, Float2]


_SKELETONS: dict[tuple[int, int, int, int, int, bool], _Skeleton] = {}
_SKELETON_CACHE_SIZE = 64  # [-] entries; a walk uses a handful per phase


def _skeleton(
    walk: Walk,
    footsteps: Sequence[Footstep],
    cfg: PlannerConfig,
    i: int,
    k: int,
    first_short: bool,
) -> _Skeleton:
    """Sections 2..m, pass points p_2..p_{m+1} and the terminal condition (cached).

    Cached only for tuples of footsteps (immutable); the entry keeps references
    to the walk and footsteps so their ids cannot be reused while cached.
    """
    key = (id(walk), id(footsteps), id(cfg), i, k, first_short)
    cacheable = isinstance(footsteps, tuple)
    if cacheable:
        sk = _SKELETONS.get(key)
        if sk is not None and sk.walk is walk and sk.footsteps is footsteps and sk.cfg is cfg:
            return sk
    gait = walk.config
    phases = walk.phases
    omega = gait.omega

    # Sections after the first: the next phases up to the N-th single support
    # ahead (eq. 17; m = 2N+1 from single support, 2N from double support).
    end_phases: list[int] = [k]
    tail: list[float] = []
    if k != HOLD:
        for q in range(k + 1, horizon_last_phase(walk, i) + 1):
            tail.append(phases[q].duration)
            end_phases.append(q)
    # The fluctuation (eq. 24) sits on the first section long enough to carry it
    # and on the last one; append hold sections until there are two such sections.
    min_f = cfg.min_fluctuation_duration
    n_fixed = 0
    if first_short:
        n_fixed = 1
        while n_fixed - 1 < len(tail) and tail[n_fixed - 1] < min_f:
            n_fixed += 1
    while 1 + len(tail) - n_fixed < 2:
        tail.append(gait.settle_duration)  # >= min_f (PlannerConfig.check)
        end_phases.append(HOLD)

    # Pass points p_2..p_{m+1} (eqs. 25-29) and their dependence on future footsteps.
    specs = walk.end_specs
    final_spec = specs[len(phases) - 1]
    pos_xy: list[Float2] = []
    rows: list[tuple[tuple[tuple[int, float], ...], Float2]] = []
    p_hat_x: list[float] = []
    p_hat_y: list[float] = []
    for q in end_phases:
        spec = final_spec if q == HOLD else specs[q]
        ox, oy = spec.rotated_offset(footsteps)
        px, py = ox, oy
        future: list[tuple[int, float]] = []
        for step, w in spec.weights:
            pos = footsteps[step].position
            px += w * pos[0]
            py += w * pos[1]
            if walk.is_future_step(step, i):
                future.append((step, w))
            else:
                ox += w * pos[0]
                oy += w * pos[1]
        if not (math.isfinite(px) and math.isfinite(py)):
            raise InvalidInputError("footsteps", [f.position for f in footsteps], "must be finite")
        pos_xy.append((px, py))
        rows.append((tuple(future), (ox, oy)))
        p_hat_x += (px, 0.0)  # ZMP at rest at pass points
        p_hat_y += (py, 0.0)

    offsets = [0.0]
    for d in tail[:-1]:
        offsets.append(offsets[-1] + d)
    tail_comp, tail_reduced = compose_durations(tuple(tail), omega)
    ox, oy = cfg.terminal_com_offset
    vx, vy = cfg.terminal_com_velocity
    sk = _Skeleton(
        walk=walk,
        footsteps=footsteps,
        cfg=cfg,
        end_phases=end_phases,
        n_fixed=n_fixed,
        tail_durations=tuple(tail),
        tail_offsets=tuple(offsets),
        tail_comp=tail_comp,
        tail_reduced=tail_reduced,
        pos_xy=pos_xy,
        vel_xy=[(0.0, 0.0)] * len(pos_xy),
        rows=rows,
        p_hat_x=p_hat_x,
        p_hat_y=p_hat_y,
        tail_sum_x=_block_sum(tail_comp.b_blocks, p_hat_x),
        tail_sum_y=_block_sum(tail_comp.b_blocks, p_hat_y),
        # COG at rest over the last pass point (docs/equations.md, terminal condition)
        terminal=((pos_xy[-1][0] + ox, vx), (pos_xy[-1][1] + oy, vy)),
    )
    if cacheable:
        if len(_SKELETONS) >= _SKELETON_CACHE_SIZE:
            _SKELETONS.clear()
        _SKELETONS[key] = sk
    return sk


def _block_sum(blocks: list[Float4], p_hat: list[float]) -> Float2:
    """sum_{k >= 1} blocks[k] (p_hat[2k], p_hat[2k+1]): B_hat p_hat without its first block."""
    s0 = s1 = 0.0
    for k in range(1, len(blocks)):
        b = blocks[k]
        p = p_hat[2 * k]
        v = p_hat[2 * k + 1]
        s0 += b[0] * p + b[1] * v
        s1 += b[2] * p + b[3] * v
    return (s0, s1)


# ------------------------------------------------------------- sequential planner


class SequentialPlanner:
    """Re-plans every tick from the commanded COG state (Fig. 3, eqs. 37–38).

    The initial state of each re-plan is the previous plan's COG at ``t``
    (x_cmd) plus an optional compensation x_cmp; the current ZMP (position and
    velocity) is the previous plan's, so the ZMP stays continuous.
    """

    def __init__(
        self,
        walk: Walk,
        cfg: PlannerConfig,
        com_start: tuple[Float2, Float2] | None = None,
        zmp_start: tuple[Float2, Float2] | None = None,
    ) -> None:
        self.walk = walk
        self.cfg = cfg
        zx, zy = walk_initial_zmp(walk)
        self._com = com_start if com_start is not None else ((zx, 0.0), (zy, 0.0))
        self._zmp = zmp_start if zmp_start is not None else ((zx, 0.0), (zy, 0.0))
        self.footsteps: tuple[Footstep, ...] = walk.footsteps
        self.plan: HorizonPlan | None = None

    def commanded(self, t: float) -> tuple[Float2, Float2, Float2, Float2]:
        """x_cmd: COG (x, y) and ZMP (x, y) states of the last plan at ``t``."""
        if self.plan is None:
            return self._com[0], self._com[1], self._zmp[0], self._zmp[1]
        return self.plan.com_zmp_xy(t)

    def update(
        self,
        t: float,
        com_offset: tuple[Float2, Float2] | None = None,
        footsteps: Sequence[Footstep] | None = None,
    ) -> HorizonPlan:
        """Re-plan at ``t`` from x_cmd (+ ``com_offset`` = x_cmp per plane, eqs. 37–38)."""
        plan = self.plan
        if plan is None:
            cx, cy, zx, zy = self._com[0], self._com[1], self._zmp[0], self._zmp[1]
            p4 = None
        else:
            cx, cy, zx, zy = plan.com_zmp_xy(t)
            p4 = plan.current_p4(t)
        if com_offset is not None:
            (dx, dvx), (dy, dvy) = com_offset
            cx = (cx[0] + dx, cx[1] + dvx)  # eq. (37)/(38)
            cy = (cy[0] + dy, cy[1] + dvy)
        if footsteps is not None:
            self.footsteps = tuple(footsteps)
        self.plan = plan_horizon(
            self.walk, self.footsteps, t, cx, cy, zx, zy, self.cfg, current_p4=p4
        )
        return self.plan

    def current_p4(self, t: float) -> Float2 | None:
        """(x, y) quartic coefficient of the ZMP the last plan executes at ``t``."""
        if self.plan is None:
            return None
        return self.plan.current_p4(t)


# ------------------------------------------------------------------- simulation


@dataclass(frozen=True)
class Push:
    """A COG velocity offset (vx, vy) [m/s] applied once at time ``t`` [s]."""

    velocity: Float2
    t: float


@dataclass
class PlanLog:
    """What the planner commanded along a walk, sampled every ``dt``.

    Attributes:
        t: (n,) [s]. com: (n, 3) [m]. com_velocity: (n, 3) [m/s].
        com_acceleration: (n, 3) [m/s^2]. zmp: (n, 2) [m]. zmp_velocity: (n, 2).
        support: per sample. footsteps: as executed. walk: the schedule.
        omega: [1/s]. max_abs_p4: largest |P4| over all re-plans [m/s^4].
        n_replans: number of re-plans.
    """

    t: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    zmp: np.ndarray
    zmp_velocity: np.ndarray
    support: list[Support]
    footsteps: tuple[Footstep, ...]
    walk: Walk
    omega: float
    max_abs_p4: float
    n_replans: int


ReplanFn = Callable[[SequentialPlanner, float, "tuple[Float2, Float2] | None"], HorizonPlan]


def nominal_replan(
    planner: SequentialPlanner, t: float, com_offset: tuple[Float2, Float2] | None
) -> HorizonPlan:
    """The default tick: re-plan with the planned footsteps (no footstep adaptation)."""
    return planner.update(t, com_offset)


def simulate_walk(
    cfg: PlannerConfig,
    n_steps: int,
    push: Push | None = None,
    dt: float = 1e-3,
    *,
    replan: ReplanFn = nominal_replan,
    walk: Walk | None = None,
) -> PlanLog:
    """Re-plan every control tick along a nominal walk and sample the commands every ``dt``.

    Args:
        cfg: Planner configuration (``cfg.control_period`` is the tick).
        n_steps: Landings of the walk (>= 1).
        push: Optional COG velocity offset applied at the first tick at or after
            ``push.t`` (as the compensation of eqs. 37–38 would).
        dt: Output sampling period [s].
        replan: One tick of planning; the reactive stepper plugs in here.
        walk: Schedule and footsteps (default: :func:`nominal_walk`).

    Returns:
        The log until the end of the walk (COG at rest over the final point).
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise InvalidInputError("dt", dt, "must be a finite period > 0 [s]")
    if push is not None:
        _check_state("push.velocity", push.velocity)
        if not math.isfinite(push.t):
            raise InvalidInputError("push.t", push.t, "must be finite [s]")
    if walk is None:
        walk = nominal_walk(cfg.gait, n_steps)
    planner = SequentialPlanner(walk, cfg)
    tick = cfg.control_period
    t_end = walk.t_end
    n_samples = math.floor(t_end / dt + 1e-9) + 1
    sample_t = [i * dt for i in range(n_samples)]
    if t_end - sample_t[-1] > 1e-9:
        sample_t.append(t_end)
    rows: list[tuple[float, ...]] = []
    support: list[Support] = []
    pushed = push is None
    max_p4 = 0.0
    n_replans = 0
    s = 0
    k = 0
    while s < len(sample_t):
        t_tick = k * tick
        offset = None
        if not pushed and push is not None and t_tick >= push.t - 1e-12:
            offset = ((0.0, push.velocity[0]), (0.0, push.velocity[1]))
            pushed = True
        if t_tick < t_end or planner.plan is None:
            plan = replan(planner, t_tick, offset)
            n_replans += 1
            max_p4 = max(max_p4, max(map(abs, plan.p4_x)), max(map(abs, plan.p4_y)))
        else:
            plan = planner.plan  # past the end: keep the last plan
        t_next = (k + 1) * tick
        while s < len(sample_t) and (sample_t[s] < t_next - 1e-12 or t_tick >= t_end):
            ts = sample_t[s]
            cx, cy, zx, zy = plan.com_zmp_xy(ts)
            w2 = plan.omega * plan.omega
            rows.append(
                (ts, cx[0], cy[0], cx[1], cy[1], w2 * (cx[0] - zx[0]), w2 * (cy[0] - zy[0]),
                 zx[0], zy[0], zx[1], zy[1])
            )
            support.append(walk.support_at(ts))
            s += 1
        k += 1
    arr = np.array(rows)
    n = len(rows)
    height = np.full(n, cfg.gait.com_height)
    zeros = np.zeros(n)
    return PlanLog(
        t=arr[:, 0],
        com=np.column_stack([arr[:, 1], arr[:, 2], height]),
        com_velocity=np.column_stack([arr[:, 3], arr[:, 4], zeros]),
        com_acceleration=np.column_stack([arr[:, 5], arr[:, 6], zeros]),
        zmp=arr[:, 7:9].copy(),
        zmp_velocity=arr[:, 9:11].copy(),
        support=support,
        footsteps=planner.footsteps,
        walk=walk,
        omega=cfg.gait.omega,
        max_abs_p4=max_p4,
        n_replans=n_replans,
    )


__all__ = [
    "HOLD",
    "PLANNER_NODE_SECTION",
    "HorizonPlan",
    "PassPoints",
    "PhaseKind",
    "PlanLog",
    "PlanSample",
    "PlannerConfig",
    "Push",
    "ReplanFn",
    "SequentialPlanner",
    "horizon_last_phase",
    "load_planner_config",
    "nominal_replan",
    "plan_horizon",
    "planner_config_from_params",
    "simulate_walk",
]

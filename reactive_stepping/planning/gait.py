"""Gait schedule, footstep sequence and ZMP pass points (paper Section II and eqs. 25–29).

A walk alternates double and single support::

    phase 0            initial double support  (both initial feet)
    phase 2k-1, k=1..n single support of step k: stance footsteps[k-1], step k swings
    phase 2k,   k<n    double support after step k lands
    phase 2n           final double support after the last landing
    phase 2n+1         settle: double support, ZMP held at the final point while the
                       COG comes to rest over it (the end of the walk)

Footsteps (``reactive_stepping.reference.Footstep``): ``footsteps[0]`` is the initial
foot that supports the first single support (index 0), ``footsteps[k]`` is landing
``k`` (index k, landing at the end of phase 2k-1). The other initial foot is
``Walk.initial_swing_foot`` (index 0).

ZMP pass points sit at phase boundaries (eqs. 25–26): a single support on
footstep ``u`` with sole yaw ``R`` starts at ``u + R v_i`` and ends at ``u + R v_f``;
a double support moves the ZMP between the two. The final point is the middle of
the last two footholds. Pass-point ZMP velocities are zero. Every pass point is a
linear function of the footsteps, ``p = sum_k w_k u_k + v_bar`` (eq. 29 with
weights; the final point has weights 1/2, 1/2) — :class:`ZmpPoint` holds that.
"""

from __future__ import annotations

import bisect
import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.params import param
from reactive_stepping.reference import Footstep
from reactive_stepping.types import Side, Support

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class GaitConfig:
    """Timing and geometry of the nominal walk (Talos-like defaults)."""

    single_support_duration: float = param(
        0.7, unit="s", low=0.05, high=5.0, description="duration of a single support phase"
    )
    double_support_duration: float = param(
        0.1, unit="s", low=0.02, high=5.0, description="duration of a double support phase"
    )
    initial_double_support_duration: float = param(
        0.7, unit="s", low=0.05, high=5.0,
        description="first double support: the COG shifts toward the first stance foot",
    )
    final_double_support_duration: float = param(
        0.1, unit="s", low=0.02, high=5.0, description="double support after the last landing"
    )
    settle_duration: float = param(
        1.0, unit="s", low=0.1, high=10.0,
        description="last section: ZMP held at the final point, COG brought to rest over it",
    )
    step_length: float = param(
        0.2, unit="m", low=-0.5, high=0.6, description="forward distance between successive feet"
    )
    step_width: float = param(
        0.17, unit="m", low=0.05, high=0.5,
        description="lateral distance between the sole origins (Talos hips are 0.17 m apart)",
    )
    com_height: float = param(
        0.87, unit="m", low=0.1, high=3.0, description="COG height above the ground (eq. 3)"
    )
    n_steps_ahead: int = param(
        3, low=1, high=10, description="N, steps planned ahead; m = 2N+1 sections"
    )
    zmp_offset_initial: tuple[float, float, float] = param(
        (-0.02, 0.0, 0.0), unit="m", low=-0.3, high=0.3,
        description="v_i, ZMP at the start of single support in the sole frame (eq. 25)",
    )
    zmp_offset_final: tuple[float, float, float] = param(
        (0.02, 0.0, 0.0), unit="m", low=-0.3, high=0.3,
        description="v_f, ZMP at the end of single support in the sole frame (eq. 26)",
    )
    first_swing: str = param(
        "left", choices=("left", "right"), description="foot that takes the first step"
    )
    gravity: float = param(9.81, unit="m/s^2", low=0.1, high=30.0, description="g of eq. (1)")

    @property
    def omega(self) -> float:
        """sqrt(g / z~) with a constant COG height (eqs. 1, 3) [1/s]."""
        return math.sqrt(self.gravity / self.com_height)

    @property
    def n_sections(self) -> int:
        """m = 2N + 1."""
        return 2 * self.n_steps_ahead + 1


class PhaseKind(enum.Enum):
    """Role of a phase in the walk."""

    INITIAL = "initial"
    SINGLE = "single"
    DOUBLE = "double"
    FINAL = "final"
    SETTLE = "settle"


@dataclass(frozen=True)
class Phase:
    """One support phase of the schedule.

    Attributes:
        index: Position in the schedule.
        kind: Role.
        support: Contact (``Support.LEFT`` = stance on the left foot).
        t_start: [s].
        duration: [s].
        step: SINGLE: the swinging footstep's index k; DOUBLE/FINAL: the step that
            just landed; INITIAL/SETTLE: 0 / n.
    """

    index: int
    kind: PhaseKind
    support: Support
    t_start: float
    duration: float
    step: int

    @property
    def t_end(self) -> float:
        """[s]."""
        return self.t_start + self.duration


@dataclass(frozen=True)
class ZmpPoint:
    """A ZMP pass point as a linear function of footsteps: ``sum_k w_k u_k + offset``.

    Attributes:
        weights: ((footstep index, weight), ...) over the horizontal sole origins.
        offset: Rotated sole offset v_bar (eqs. 25–26) [m], (x, y).
    """

    weights: tuple[tuple[int, float], ...]
    offset: tuple[float, float]

    def value(self, footsteps: Sequence[Footstep]) -> tuple[float, float]:
        """(x, y) of the point for these footsteps [m]."""
        x, y = self.offset
        for k, w in self.weights:
            pos = footsteps[k].position
            x += w * pos[0]
            y += w * pos[1]
        return (x, y)


@dataclass(frozen=True)
class PassPointSpec:
    """How a pass point follows the footsteps: ``sum_k w_k u_k + R(yaw_sole) v_sole``.

    Attributes:
        weights: ((footstep index, weight), ...).
        sole_offset: v_i, v_f or zero, in the sole frame [m].
        sole: Footstep whose yaw rotates ``sole_offset`` (-1: none).
    """

    weights: tuple[tuple[int, float], ...]
    sole_offset: tuple[float, float, float]
    sole: int

    def rotated_offset(self, footsteps: Sequence[Footstep]) -> tuple[float, float]:
        """v_bar = R v (eqs. 25–26) for these footsteps [m]."""
        v = self.sole_offset
        if self.sole < 0:
            return (v[0], v[1])
        yaw = footsteps[self.sole].yaw
        if yaw == 0.0:
            return (v[0], v[1])
        return rotate_offset(yaw, v)

    def resolve(self, footsteps: Sequence[Footstep]) -> ZmpPoint:
        """The point for these footsteps."""
        return ZmpPoint(self.weights, self.rotated_offset(footsteps))


def rotate_offset(yaw: float, offset: Vec3 | tuple[float, ...]) -> tuple[float, float]:
    """R(yaw) v restricted to x, y: the rotated sole offset v_bar of eqs. (25)-(26) [m]."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    return (c * offset[0] - s * offset[1], s * offset[0] + c * offset[1])


@dataclass(frozen=True)
class Walk:
    """A planned walk: the phase schedule, the footsteps and the initial swing foot."""

    config: GaitConfig
    phases: tuple[Phase, ...]
    footsteps: tuple[Footstep, ...]
    initial_swing_foot: Footstep

    _starts: tuple[float, ...] = field(init=False, repr=False, compare=False)
    end_specs: tuple[PassPointSpec, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_starts", tuple(p.t_start for p in self.phases))
        object.__setattr__(
            self, "end_specs", tuple(_phase_end_spec(self, q) for q in range(len(self.phases)))
        )

    @property
    def n_steps(self) -> int:
        """Number of landings n."""
        return len(self.footsteps) - 1

    @property
    def t_end(self) -> float:
        """End of the settle phase: the COG is at rest over the final point [s]."""
        return self.phases[-1].t_end

    def phase_index_at(self, t: float) -> int:
        """Index of the phase containing ``t`` (clamped to the first/last phase)."""
        i = bisect.bisect_right(self._starts, t) - 1
        return min(max(i, 0), len(self.phases) - 1)

    def support_at(self, t: float) -> Support:
        """Contact phase at ``t``."""
        return self.phases[self.phase_index_at(t)].support

    def is_future_step(self, step: int, phase_index: int) -> bool:
        """Whether footstep ``step`` has not landed yet during phase ``phase_index``."""
        return step >= 1 and phase_index <= 2 * step - 1

    def phase_end_point(
        self, phase_index: int, footsteps: Sequence[Footstep] | None = None
    ) -> ZmpPoint:
        """The ZMP pass point at the end of phase ``phase_index`` (eqs. 25–26).

        ``footsteps`` (default: the walk's) supply the sole yaws of the offsets.
        """
        steps = self.footsteps if footsteps is None else footsteps
        return self.end_specs[phase_index].resolve(steps)

    def check_footsteps(self, footsteps: Sequence[Footstep]) -> None:
        """Raise unless ``footsteps`` matches this walk (count, indices, finite poses)."""
        if len(footsteps) != len(self.footsteps):
            raise InvalidInputError(
                "footsteps",
                len(footsteps),
                f"expected {len(self.footsteps)} (initial stance + landings)",
            )
        for k, f in enumerate(footsteps):
            if f.index != k:
                raise InvalidInputError(f"footsteps[{k}].index", f.index, f"must be {k}")
            vals = (*f.position, f.yaw)
            if not all(math.isfinite(v) for v in vals):
                raise InvalidInputError(f"footsteps[{k}]", vals, "position and yaw must be finite")


def _phase_end_spec(walk: Walk, phase_index: int) -> PassPointSpec:
    cfg = walk.config
    phase = walk.phases[phase_index]
    n = walk.n_steps
    if phase.kind is PhaseKind.INITIAL:
        stance = 0  # start of single support 1 on footsteps[0]: u + R v_i, eq. (25)
        return PassPointSpec(((stance, 1.0),), cfg.zmp_offset_initial, stance)
    if phase.kind is PhaseKind.SINGLE:
        stance = phase.step - 1  # end of single support: u + R v_f, eq. (26)
        return PassPointSpec(((stance, 1.0),), cfg.zmp_offset_final, stance)
    if phase.kind is PhaseKind.DOUBLE:
        stance = phase.step  # start of the next single support on the landed foot, eq. (25)
        return PassPointSpec(((stance, 1.0),), cfg.zmp_offset_initial, stance)
    # FINAL and SETTLE: middle of the last two footholds
    return PassPointSpec(((n - 1, 0.5), (n, 0.5)), (0.0, 0.0, 0.0), -1)


def check_gait(cfg: GaitConfig) -> None:
    """Physical validity of a gait (also for configs built without validation,
    e.g. by ``dataclasses.replace``): durations > 0, N >= 1, COG height > 0."""
    for name in (
        "single_support_duration",
        "double_support_duration",
        "initial_double_support_duration",
        "final_double_support_duration",
        "settle_duration",
    ):
        value = getattr(cfg, name)
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidInputError(f"gait.{name}", value, "must be a finite duration > 0 [s]")
    n = cfg.n_steps_ahead
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InvalidInputError("gait.n_steps_ahead", n, "must be an integer N >= 1")
    for name in ("com_height", "gravity"):
        value = getattr(cfg, name)
        if not (math.isfinite(value) and value > 0.0):
            raise InvalidInputError(f"gait.{name}", value, "must be finite and > 0")


@dataclass(frozen=True)
class Retiming:
    """Phase durations of a walk changed after a push (step timing adaptation).

    Attributes:
        singles_from: (k, d): the single supports of steps >= k last d [s].
        doubles_from: (k, d): the double supports after the single supports of steps
            >= k last d [s].
        singles: step -> duration [s] of its single support (applied last: an early
            landing of the step being executed).
        doubles: step -> duration [s] of the double support after its single support
            (applied last: those already executed when ``doubles_from`` ends).
    """

    singles_from: tuple[int, float] | None = None
    doubles_from: tuple[int, float] | None = None
    singles: Mapping[int, float] = field(default_factory=dict)
    doubles: Mapping[int, float] = field(default_factory=dict)

    def durations(self, k: int, single: float, double: float) -> tuple[float, float]:
        """(single, double) support durations [s] of step ``k`` given the nominal ones."""
        if self.singles_from is not None and k >= self.singles_from[0]:
            single = self.singles_from[1]
        if self.doubles_from is not None and k >= self.doubles_from[0]:
            double = self.doubles_from[1]
        single = self.singles.get(k, single)
        double = self.doubles.get(k, double)
        for name, d in (("single", single), ("double", double)):
            if not (math.isfinite(d) and d > 0.0):
                raise InvalidInputError(f"retiming.{name}[{k}]", d, "must be finite and > 0 [s]")
        return single, double


def schedule(
    cfg: GaitConfig,
    n_steps: int,
    t_start: float = 0.0,
    retiming: Retiming | None = None,
) -> tuple[Phase, ...]:
    """The phases of a walk of ``n_steps`` landings starting at ``t_start`` [s].

    ``retiming``: durations changed after a push (:class:`Retiming`).
    """
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        raise InvalidInputError("n_steps", n_steps, "must be an integer >= 1")
    if not math.isfinite(t_start):
        raise InvalidInputError("t_start", t_start, "must be finite [s]")
    check_gait(cfg)
    first = Side(cfg.first_swing)
    phases: list[Phase] = []
    t = t_start

    def add(kind: PhaseKind, support: Support, duration: float, step: int) -> None:
        nonlocal t
        phases.append(Phase(len(phases), kind, support, t, duration, step))
        t += duration

    add(PhaseKind.INITIAL, Support.DOUBLE, cfg.initial_double_support_duration, 0)
    for k in range(1, n_steps + 1):
        swing = first if k % 2 == 1 else first.other
        ss = cfg.single_support_duration
        ds = cfg.double_support_duration
        if retiming is not None:
            ss, ds = retiming.durations(k, ss, ds)
        add(PhaseKind.SINGLE, Support.single(swing.other), ss, k)
        if k < n_steps:
            add(PhaseKind.DOUBLE, Support.DOUBLE, ds, k)
    add(PhaseKind.FINAL, Support.DOUBLE, cfg.final_double_support_duration, n_steps)
    add(PhaseKind.SETTLE, Support.DOUBLE, cfg.settle_duration, n_steps)
    return tuple(phases)


def nominal_walk(
    cfg: GaitConfig,
    n_steps: int,
    start: tuple[float, float] = (0.0, 0.0),
    t_start: float = 0.0,
) -> Walk:
    """A straight walk along world x from feet side by side around ``start`` [m].

    Every step advances ``step_length`` beyond the stance foot except the last,
    which lands beside it (the walk ends with the feet together).
    """
    phases = schedule(cfg, n_steps, t_start)
    first = Side(cfg.first_swing)
    half = 0.5 * cfg.step_width
    x0, y0 = start

    def foot(index: int, side: Side, t_land: float, x: float) -> Footstep:
        return Footstep(index, side, t_land, (x, y0 + side.lateral_sign * half, 0.0), 0.0)

    stance0 = foot(0, first.other, t_start, x0)
    swing0 = foot(0, first, t_start, x0)
    steps = [stance0]
    for k in range(1, n_steps + 1):
        side = first if k % 2 == 1 else first.other
        t_land = phases[2 * k - 1].t_end
        x = x0 + (k if k < n_steps else k - 1) * cfg.step_length  # last step closes
        steps.append(foot(k, side, t_land, x))
    return Walk(cfg, phases, tuple(steps), swing0)


def initial_zmp(walk: Walk) -> tuple[float, float]:
    """Middle of the two initial feet (where the COG starts at rest) [m]."""
    a = walk.footsteps[0].position
    b = walk.initial_swing_foot.position
    return (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]))

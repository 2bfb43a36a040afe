"""Online step timing: the landing time of the current swing chosen every tick (beyond the paper).

The paper fixes the step timing and moves only the footsteps (eqs. 29–36). After a
strong push late in a swing, or toward the stance side, no footstep inside the reach
limits catches the capture point at the nominal landing time; landing *earlier* does,
because the divergent component of motion (DCM, the capture point of eq. 3's LIPM)
grows like ``e^{ω t}`` while the foot is in the air. This module chooses the landing
time together with the next footstep from the compensated state of eqs. (37)–(38),
following Khadiv et al., "Walking control based on step timing adaptation" (2020).
The derivation and the convergence argument are in docs/equations.md, section
"Step timing (beyond the paper)"; the equation tags (T1)–(T8) below refer to it.

Model (point-foot LIPM, ZMP held at the stance point ``p`` until landing):

    ξ = x + ẋ / ω                                                          (T1)
    ξ(T) = p + (ξ(t) − p) e^{ω (T − t)}                                     (T2)

with ``T`` the landing time measured from lift-off and ``t`` the time elapsed since
lift-off. Decision variables: the next footstep ``u`` (world, horizontal) and
``τ = e^{ω T}``; the DCM offset at landing ``b = ξ(T) − u`` is affine in ``(u, τ)``
(Khadiv's variable change that keeps the problem a QP). Cost (T4):

    J = w_step ‖u − u_nom‖² + w_dcm ‖b − b_nom‖² + w_time (τ/τ_nom − 1)²

with ``b_nom`` the DCM offset of the periodic nominal gait (T3), subject to

    u ∈ reach box (previous foothold frame) ∩ swing-speed box(T)            (T5)
    T ∈ [T_min, T_max],   T_min from the swing's earliest landing and the
                           swing-foot speed/acceleration limits            (T6)

The swing-speed box depends on ``T`` through the remaining swing time (4-1-4 profile,
:func:`reactive_stepping.planning.swing.reachable_interval` and an acceleration limit),
which is not affine in ``τ``; the problem is therefore solved **exactly on the tick
grid**: the candidate landing times are the control ticks in ``[T_min, T_max]`` (plus
the nominal one), and for each candidate the footstep is the closed-form minimiser of
a separable convex quadratic over a box (T7, a clamp per axis). All candidates are
evaluated in one vectorised pass (~100 landing times, ~20 µs) and the cheapest is
taken. A landing time that a controller ticking every ``Δt`` cannot realise is never
chosen, and with no push the nominal landing time and footstep give ``J = 0``: the
nominal timing is the unique optimum (T8).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.params import param
from reactive_stepping.planning.swing import SwingConfig

__all__ = [
    "ReachBox",
    "StepTimingConfig",
    "SwingAxes",
    "TimingDecision",
    "contraction_factor",
    "decide_step_timing",
    "next_single_support",
    "periodic_dcm_offset",
    "swing_speed_half_width",
]

ACC_PEAK_FACTOR = 1.5  # [-] peak |acceleration| of a rest-to-rest 4th-order period = 1.5 |V| / ta
TIME_EPS = 1e-9  # [s] tolerance when comparing candidate landing times
UNBOUNDED_ACC = 1e12  # [m/s^2] no acceleration bound (keeping the planned landing)


@dataclass(frozen=True)
class StepTimingConfig:
    """Bounds and weights of the online step-timing decision (T4–T6)."""

    enabled: bool = param(
        True,
        description="choose the current swing's landing time online after a push (reactive "
        "arm only; fixed_footsteps keeps the paper's timing)",
    )
    while_recovering: bool = param(
        True,
        description="also decide on the ticks without compensation after a push, until "
        "stepping.quiet_steps quiet landings (the re-planned state still carries the push; "
        "on-demand first swings)",
    )
    min_single_support: float = param(
        0.25,
        unit="s",
        low=0.05,
        high=5.0,
        description="shortest single support the timing decision may choose (T6)",
    )
    max_single_support: float = param(
        0.7,
        unit="s",
        low=0.05,
        high=5.0,
        description="longest single support the timing decision may choose, at least the "
        "nominal (T6; the stepper only lands earlier than planned)",
    )
    swing_acc_max: float = param(
        100.0,
        unit="m/s^2",
        low=0.1,
        high=1000.0,
        description="swing-foot acceleration limit per horizontal axis: the cruise speed of a "
        "shorter swing is also bounded by swing_acc_max * (T2 - T1) / 1.5 (T5)",
    )
    weight_step: float = param(
        1.0,
        unit="1/m^2",
        low=1e-9,
        high=1e9,
        description="w_step: weight on the footstep's deviation from its nominal (T4)",
    )
    weight_dcm: float = param(
        1000.0,
        unit="1/m^2",
        low=1e-9,
        high=1e9,
        description="w_dcm: weight on the DCM offset at landing's deviation from the nominal "
        "gait's (T4); w_dcm / w_step > e^(2 omega T_nom) - 1 makes the recovery contract (T9)",
    )
    weight_time: float = param(
        0.1,
        low=0.0,
        high=1e9,
        description="w_time: weight on (tau / tau_nom - 1)^2, tau = e^(omega T) (T4)",
    )
    time_resolution: float = param(
        0.005,
        unit="s",
        low=1e-4,
        high=0.1,
        description="candidate landing times are this far apart (the control period)",
    )
    weight_zmp: float = param(
        1.0,
        unit="1/m^2",
        low=0.0,
        high=1e9,
        description="w_zmp: weight on holding the ZMP away from the stance point until "
        "landing (T4)",
    )
    next_supports: bool = param(
        True,
        description="also choose the following single supports online: the longest "
        "duration up to the nominal from which the next step can still catch the DCM "
        "predicted at the current landing inside reach_fraction of its reach box (T10)",
    )
    reach_fraction: float = param(
        0.3,
        low=0.05,
        high=1.0,
        description="part of the reach box around the nominal step the next step may use "
        "when the following single supports are chosen (T10)",
    )
    min_double_support: float = param(
        0.05,
        unit="s",
        low=0.0,
        high=1.0,
        description="double supports before the single supports the online decision "
        "shortens (T10) (T11: the decision's model (T2) has none; the nominal one lets the "
        "DCM error grow by e^(omega T_ds) between a landing and the next lift-off); 0 or "
        "not below the gait's: unchanged",
    )
    retime_tolerance: float = param(
        0.01,
        unit="s",
        low=0.0,
        high=1.0,
        description="a chosen landing earlier than the planned one by less than this keeps "
        "the current swing",
    )
    capture_margin: float = param(
        0.08,
        unit="m",
        low=0.0,
        high=1.0,
        description="(T15) with the DCM beyond the stance foot's centre away from the swing "
        "foot, a planned landing whose box-LIPM capture region (T13-T14: later supports at "
        "min_single_support / min_double_support) holds the DCM by less than this moves to "
        "the candidate time with the largest margin (0: off; only with next_supports)",
    )

    def check(self) -> None:
        """Cross-field rules."""
        from reactive_stepping.errors import ConfigError

        if self.min_single_support > self.max_single_support:
            raise ConfigError(
                "timing.min_single_support",
                self.min_single_support,
                "must be <= timing.max_single_support",
            )


@dataclass(frozen=True)
class ReachBox:
    """Landing positions allowed by the reach limits, in the previous foothold's frame.

    Attributes:
        forward: (lowest, highest) forward displacement [m] (lowest < 0: backward).
        lateral: (lowest, highest) lateral displacement [m], +y of that frame.
    """

    forward: tuple[float, float]
    lateral: tuple[float, float]

    @classmethod
    def for_swing(
        cls,
        lateral_sign: float,
        reach_forward: float,
        reach_backward: float,
        lateral_min: float,
        lateral_max: float,
    ) -> ReachBox:
        """Box of a swing foot on side ``lateral_sign`` (+1 left) of the stance foot.

        ``lateral_min``/``lateral_max`` [m]: smallest/largest foot separation (no crossing
        / outward reach); ``reach_forward``/``reach_backward`` [m] >= 0.
        """
        lo, hi = sorted((lateral_sign * lateral_min, lateral_sign * lateral_max))
        return cls((-reach_backward, reach_forward), (lo, hi))

    def world_bounds(
        self, stance_in_world: np.ndarray, stance_yaw: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world box [m] (exact for yaw a multiple of pi/2, else its hull)."""
        c, s = math.cos(stance_yaw), math.sin(stance_yaw)
        xs = [c * fx - s * ly for fx in self.forward for ly in self.lateral]
        ys = [s * fx + c * ly for fx in self.forward for ly in self.lateral]
        x0, y0 = float(stance_in_world[0]), float(stance_in_world[1])
        return np.array([x0 + min(xs), y0 + min(ys)]), np.array([x0 + max(xs), y0 + max(ys)])


@dataclass(frozen=True)
class SwingAxes:
    """Horizontal state of the swing foot now (world frame; x, y per column).

    Attributes:
        position: (2,) [m].
        velocity: (2,) [m/s].
        acceleration: (2,) [m/s^2].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @classmethod
    def at_rest(cls, position: np.ndarray) -> SwingAxes:
        """A foot not moving (before lift-off)."""
        p = np.asarray(position, dtype=float)[:2].copy()
        return cls(p, np.zeros(2), np.zeros(2))


@dataclass(frozen=True)
class TimingDecision:
    """The chosen landing time and footstep.

    Attributes:
        single_support: Chosen single-support duration T [s] (from lift-off).
        remaining: T − elapsed [s]: time to landing from now.
        footstep_in_world: (2,) chosen landing position [m].
        zmp_in_world: (2,) ZMP held in the stance sole until landing [m] (T2).
        dcm_offset: (2,) b = ξ(T) − u [m] at the chosen landing (T2).
        tau: e^{ω T} [-].
        cost: J of (T4) at the optimum [-].
        nominal: True when the nominal landing time was chosen.
        feasible: False when no candidate satisfied the swing-speed box (the reach box
            alone was then used).
    """

    single_support: float
    remaining: float
    footstep_in_world: np.ndarray
    zmp_in_world: np.ndarray
    dcm_offset: np.ndarray
    tau: float
    cost: float
    nominal: bool
    feasible: bool


def periodic_dcm_offset(
    step_in_world: np.ndarray, single_support: float, omega: float
) -> np.ndarray:
    """DCM offset b_nom [m] at landing of the periodic gait with this step (T3).

    A gait repeating the step ``(L, W)`` (``L`` along the walking direction, the lateral
    ``W`` alternating in sign) with the ZMP on each foot is periodic when
    ``b τ − s = b`` along ``L`` and ``b τ − s = −b`` along ``W`` (mirrored):
    ``b = (L / (τ − 1), −W / (1 + τ))``. Here the step is split along world x (walking
    direction) and world y (lateral); ``τ = e^{ω T}``.

    Args:
        step_in_world: (2,) nominal displacement from the stance foot to the new foot [m].
        single_support: Nominal single support T [s] > 0.
        omega: sqrt(g / z) [1/s].
    """
    if not (single_support > 0.0 and omega > 0.0):
        raise InvalidInputError("single_support", single_support, "must be > 0 [s]")
    tau = math.exp(omega * single_support)
    s = np.asarray(step_in_world, dtype=float)[:2]
    return np.array([s[0] / (tau - 1.0), -s[1] / (1.0 + tau)])


def contraction_factor(config: StepTimingConfig, single_support: float, omega: float) -> float:
    """ρ = τ_nom sqrt(w_step / (w_step + w_dcm)) of the convergence argument (T9).

    After each landing inside the viable set the DCM-offset error satisfies
    ``‖e_{k+1}‖ <= ρ ‖e_k‖``; ρ < 1 is the convergence condition.
    """
    tau = math.exp(omega * single_support)
    return tau * math.sqrt(config.weight_step / (config.weight_step + config.weight_dcm))


def swing_speed_half_width(
    horizontal_time: np.ndarray, swing: SwingConfig, acc_max: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per candidate: (half width [m], ta [s], T_eff [s]) of the swing-speed box (T5).

    ``horizontal_time`` [s]: remaining duration of the horizontal 4-1-4 profile. The
    cruise speed is bounded by ``v_max`` and by the acceleration limit of the
    4th-order acceleration period (peak 1.5 |V| / ta for a rest start).
    """
    h = np.maximum(horizontal_time, 0.0)
    ta = swing.accel_fraction * h
    t_eff = h * (1.0 - 0.5 * (swing.accel_fraction + swing.decel_fraction))
    v_eff = np.minimum(swing.v_max, acc_max * ta / ACC_PEAK_FACTOR)
    return v_eff * t_eff, ta, t_eff


def _box_qp_2(
    c: np.ndarray,
    k: np.ndarray,
    u_nom: np.ndarray,
    p_nom: np.ndarray,
    u_lo: np.ndarray,
    u_hi: np.ndarray,
    p_lo: np.ndarray,
    p_hi: np.ndarray,
    ws: float,
    wd: float,
    wp: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact minimiser of ``f = ws (u−un)² + wd (c − u − k p)² + wp (p − pn)²`` over a box (T7).

    Element-wise over arrays of the same shape (candidates × axes; ``k`` broadcasts).
    ``f`` is strictly convex (ws, wp > 0), so the minimiser is found in closed form by
    partial minimisation (docs/equations.md, T7):

    1. over u ∈ R, p ∈ [p_lo, p_hi]: the joint minimiser (u_g, p_g) if p_g is inside,
       else p on the bound it violates (the only constraint, so it is active) and u its
       1-D minimiser there;
    2. J(u) = min_p f(u, p) is strictly convex in u with its minimum at u_g, so over
       [u_lo, u_hi] the minimiser is u_g clamped, and p the clamped 1-D minimiser of
       f(u, ·).
    """
    a12 = wd * k
    a22 = a12 * k + wp
    det = np.maximum((ws + wd) * a22 - a12 * a12, 1e-300)  # > 0 for ws > 0, (k, wp) != 0
    r1 = ws * u_nom + wd * c
    r2 = a12 * c + wp * p_nom
    p_free = ((ws + wd) * r2 - a12 * r1) / det  # joint minimiser, step 1
    p_step1 = np.minimum(np.maximum(p_free, p_lo), p_hi)
    u_step1 = np.where(
        p_step1 == p_free, (a22 * r1 - a12 * r2) / det, (r1 - a12 * p_step1) / (ws + wd)
    )
    u = np.minimum(np.maximum(u_step1, u_lo), u_hi)  # step 2
    p = np.minimum(np.maximum((a12 * (c - u) + wp * p_nom) / a22, p_lo), p_hi)
    return u, p


def decide_step_timing(
    *,
    dcm_in_world: np.ndarray,
    stance_zmp_in_world: np.ndarray,
    stance_in_world: np.ndarray,
    stance_yaw: float,
    elapsed: float,
    nominal_single_support: float,
    nominal_footstep_in_world: np.ndarray,
    nominal_dcm_offset: np.ndarray,
    reach: ReachBox,
    swing_axes: SwingAxes,
    swing: SwingConfig,
    omega: float,
    config: StepTimingConfig,
    sole_half_extents: tuple[float, float] = (0.0, 0.0),
    earliest_remaining: float = 0.0,
    latest_single_support: float | None = None,
) -> TimingDecision:
    """Choose the landing time and footstep of the current swing (T2–T8).

    Args:
        dcm_in_world: (2,) ξ now [m] (the compensated state of eqs. 37–38, T1).
        stance_zmp_in_world: (2,) ZMP held until landing, p of (T2) [m].
        stance_in_world: (>=2,) stance sole origin [m] (reach box origin).
        stance_yaw: Stance sole yaw [rad].
        elapsed: Time since lift-off [s] (>= 0; 0 before lift-off).
        nominal_single_support: Nominal T [s].
        nominal_footstep_in_world: (2,) u_nom [m].
        nominal_dcm_offset: (2,) b_nom [m] (:func:`periodic_dcm_offset`).
        reach: Reach box in the stance frame.
        swing_axes: Swing foot's horizontal state now.
        swing: Swing shape (period fractions, margins, v_max).
        omega: sqrt(g / z) [1/s].
        config: Bounds and weights.
        sole_half_extents: (half length, half width) [m] of the region around
            ``stance_zmp_in_world`` where the ZMP may be held (axis-aligned; (0, 0): a
            point foot).
        earliest_remaining: Landing no sooner than this from now [s] (e.g. the swing's
            :meth:`~reactive_stepping.planning.swing.SwingTrajectory.earliest_landing`).
        latest_single_support: Upper bound on T [s] besides ``config`` (e.g. the planned
            landing: only earlier). None: ``config.max_single_support``.

    Returns:
        The decision; with ξ on the nominal trajectory it is the nominal (T, u_nom).

    Raises:
        InvalidInputError: non-finite inputs or no admissible landing time.
    """
    xi = np.asarray(dcm_in_world, dtype=float)[:2]
    p = np.asarray(stance_zmp_in_world, dtype=float)[:2]
    u_nom = np.asarray(nominal_footstep_in_world, dtype=float)[:2]
    b_nom = np.asarray(nominal_dcm_offset, dtype=float)[:2]
    total = float(xi @ xi + p @ p + u_nom @ u_nom + b_nom @ b_nom) + elapsed  # one finiteness test
    if not (math.isfinite(total) and omega > 0.0):
        raise InvalidInputError("step_timing", (xi, p, u_nom, b_nom, elapsed), "must be finite")
    t_el = max(float(elapsed), 0.0)
    dt = config.time_resolution
    t_nom = float(nominal_single_support)
    t_hi = max(config.max_single_support, t_nom)  # the nominal timing is always admissible
    if latest_single_support is not None:
        t_hi = min(t_hi, float(latest_single_support))
    # The planned landing (t_hi) stays admissible when retiming can no longer shorten it.
    t_lo = min(max(config.min_single_support, t_el + max(earliest_remaining, 0.0)), t_hi)
    # Candidate landing times (T6, T7): ticks from lift-off, plus the nominal one.
    k_lo = math.ceil((t_lo - TIME_EPS) / dt)
    k_hi = math.floor((t_hi + TIME_EPS) / dt)
    times = np.arange(k_lo, k_hi + 1, dtype=float) * dt
    if t_lo - TIME_EPS <= t_nom <= t_hi + TIME_EPS:
        times = np.concatenate((times, (t_nom,)))
    if times.size == 0:
        times = np.array([max(t_lo, min(t_hi, t_nom)) if t_lo <= t_hi else t_lo])
    remaining = times - t_el
    growth = np.exp(omega * remaining)[:, None]  # e^{ω (T − t)}, (T2); a column
    # Swing-speed box per candidate (T5): horizontal window [lm T, (1 − tdm) T].
    h_end = (1.0 - swing.touchdown_margin) * times
    h_start = np.maximum(t_el, swing.liftoff_margin * times)
    # Keeping the planned landing (t_hi) needs only the speed bound the footstep QP uses
    # (the swing follows its own profile); shorter swings also the acceleration bound.
    acc_max = np.where(times < t_hi - TIME_EPS, config.swing_acc_max, UNBOUNDED_ACC)
    half, ta, _ = swing_speed_half_width(h_end - h_start, swing, acc_max)
    ta = ta[:, None]
    half = half[:, None]
    # x_coast = x + v ta / 2 + a ta² / 12: the centre of the box (docs/equations.md, eq. 42).
    coast = swing_axes.position + ta * (
        0.5 * swing_axes.velocity + ta * swing_axes.acceleration / 12.0
    )
    moving = (t_el > swing.liftoff_margin * times)[:, None]  # else from rest at lift-off pose
    center = np.where(moving, coast, swing_axes.position)
    r_lo, r_hi = reach.world_bounds(np.asarray(stance_in_world, dtype=float), stance_yaw)
    lo = np.maximum(r_lo, center - half)
    hi = np.minimum(r_hi, center + half)
    ok = (lo <= hi).all(axis=1)
    feasible = bool(ok.any())
    if not feasible:  # nothing satisfies the swing speed: reach box only
        lo = np.broadcast_to(r_lo, (times.size, 2))
        hi = np.broadcast_to(r_hi, (times.size, 2))
        ok = np.ones(times.shape, dtype=bool)
    # Closed-form footstep and ZMP per candidate (T7): per axis a strictly convex
    # quadratic in (u, p) over a box, minimised exactly by partial minimisation.
    ws, wd, wt, wp = config.weight_step, config.weight_dcm, config.weight_time, config.weight_zmp
    half_sole = np.asarray(sole_half_extents, dtype=float)
    u, zmp = _box_qp_2(
        xi * growth - b_nom,  # c: ξ(T) = c + b_nom − (g − 1) p, (T2)
        growth - 1.0,
        u_nom,
        p,
        lo,
        hi,
        p - half_sole,
        p + half_sole,
        ws,
        wd,
        wp,
    )
    b = zmp + (xi - zmp) * growth - u  # ξ(T) − u, (T2) with the chosen ZMP
    # (T4): the squared deviations of both axes weighted, then the timing term;
    # τ / τ_nom = e^{ω (T − T_nom)}.
    deviations = np.hstack((u - u_nom, b - b_nom, zmp - p))
    cost = np.square(deviations) @ np.array((ws, ws, wd, wd, wp, wp))
    cost += wt * np.square(np.exp(omega * (times - t_nom)) - 1.0)
    cost[~ok] = np.inf
    j = int(cost.argmin())
    return TimingDecision(
        single_support=float(times[j]),
        remaining=float(remaining[j]),
        footstep_in_world=u[j].copy(),
        zmp_in_world=zmp[j].copy(),
        dcm_offset=b[j].copy(),
        tau=math.exp(omega * float(times[j])),
        cost=float(cost[j]),
        nominal=abs(float(times[j]) - t_nom) <= TIME_EPS,
        feasible=feasible,
    )


def next_single_support(
    *,
    dcm_offset: np.ndarray,
    stance_yaw: float,
    nominal_step_in_stance: tuple[float, float],
    reach: ReachBox,
    omega: float,
    nominal_single_support: float,
    config: StepTimingConfig,
    swing: SwingConfig | None = None,
    swing_start_in_stance: tuple[float, float] | None = None,
) -> float:
    """Duration [s] of the single supports after the current landing (T10).

    ``dcm_offset`` (2, world) [m] is the DCM offset b = ξ(T) − u predicted at the
    current landing (:attr:`TimingDecision.dcm_offset`), u the new stance foot. With
    the ZMP on it, the next landing gives ξ(T') − u' = b τ' − s (T2) for the step s
    (new stance frame), τ' = e^{ω T'}; the step that puts the DCM at the nominal
    gait's offset b_nom of (T3) is s = b τ' − b_nom. The duration is the longest T'
    on the tick grid in [min_single_support, T_nom] for which that s lies inside the
    part ``reach_fraction`` of the reach box around the nominal step, i.e. the next
    step catches the push in one step and leaves margin. When none does, the shortest
    T' (the error grows least, e^{ω T'}, before the next foot lands). With b = b_nom
    (no push) s = s_nom: T_nom (T8).

    Args:
        dcm_offset: (2,) b [m], world frame.
        stance_yaw: Yaw of the new stance foot [rad].
        nominal_step_in_stance: Nominal next step (new stance frame) [m].
        reach: Reach box of the next step (new stance frame).
        omega: sqrt(g / z) [1/s].
        nominal_single_support: T_nom [s].
        config: Bounds (min_single_support, time_resolution, reach_fraction).
        swing: Swing shape; with ``swing_start_in_stance`` the step must also be one a
            swing of duration T' can make from rest (the swing-speed box of T5).
        swing_start_in_stance: Where the next swing foot starts (the current stance
            foot), new stance frame [m].
    """
    b_w = np.asarray(dcm_offset, dtype=float)[:2]
    if not (np.all(np.isfinite(b_w)) and omega > 0.0 and nominal_single_support > 0.0):
        raise InvalidInputError("next_single_support", (b_w, omega), "must be finite")
    c, s = math.cos(stance_yaw), math.sin(stance_yaw)
    b = np.array([c * b_w[0] + s * b_w[1], -s * b_w[0] + c * b_w[1]])  # new stance frame
    t_nom = float(nominal_single_support)
    with_swing = swing is not None and swing_start_in_stance is not None
    times, tau, half = _next_support_grid(t_nom, omega, config, swing if with_swing else None)
    s_nom = np.asarray(nominal_step_in_stance, dtype=float)
    # Target: the nominal gait's offset (T3 at T_nom), as the decision's own (T4): the
    # supports return to T_nom afterwards, so the next landing should be on that gait.
    tau_nom = math.exp(omega * t_nom)
    b_nom = np.array([s_nom[0] / (tau_nom - 1.0), -s_nom[1] / (1.0 + tau_nom)])  # (T3)
    need = b * tau - b_nom  # s = b tau' - b_nom, per candidate (rows)
    f = config.reach_fraction
    lo = s_nom + f * (np.array([reach.forward[0], reach.lateral[0]]) - s_nom) - 1e-12
    hi = s_nom + f * (np.array([reach.forward[1], reach.lateral[1]]) - s_nom) + 1e-12
    inside = ((need >= lo) & (need <= hi)).all(axis=1)
    if half is not None:  # a swing of duration T' from rest can make the step (T5)
        gap = np.abs(need - np.asarray(swing_start_in_stance, dtype=float))
        inside &= (gap <= half).all(axis=1)
    if not inside.any():
        return float(times[0])
    return float(times[inside].max())


@functools.lru_cache(maxsize=16)
def _next_support_grid(
    nominal_single_support: float, omega: float, config: StepTimingConfig, swing: SwingConfig | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Candidates of (T10), fixed by the configuration: (times T' [s], column e^{ω T'},
    column half width [m] of the swing-speed box of a swing from rest, or None)."""
    t_nom = nominal_single_support
    t_lo = min(config.min_single_support, t_nom)
    dt = config.time_resolution
    k_lo = math.ceil((t_lo - TIME_EPS) / dt)
    k_hi = math.floor((t_nom + TIME_EPS) / dt)
    times = np.concatenate((np.arange(k_lo, k_hi + 1, dtype=float) * dt, (t_nom,)))
    tau = np.exp(omega * times)[:, None]
    half = None
    if swing is not None:
        window = (1.0 - swing.liftoff_margin - swing.touchdown_margin) * times
        half = swing_speed_half_width(window, swing, config.swing_acc_max)[0][:, None] + 1e-12
    for array in (times, tau, half):
        if array is not None:
            array.flags.writeable = False  # shared between calls
    return times, tau, half

"""The stepper's use of the online step-timing decision (planning/step_timing.py).

Each tick with an active compensation (a push beyond the dead zone, eqs. 37–38) in a
single support, :func:`landing_time` asks :func:`decide_step_timing` for the landing
time of the current swing from the compensated COG state, and returns the retimed
swing (:meth:`SwingTrajectory.retime`: same target, earlier landing, position,
velocity and acceleration continuous) when the decision lands earlier than planned by
more than ``timing.retime_tolerance``. The footstep positions stay the footstep QP's
(eqs. 29–36); the decision's footstep and ZMP are only the means of choosing the time.
Only the reactive arm calls it: ``stepping.fixed_footsteps`` keeps the paper's timing.
"""

from __future__ import annotations

import math

import numpy as np

from reactive_stepping.footstep.qp import FootstepQPConfig
from reactive_stepping.planning.capture_region import (
    BoxStepModel,
    FirstLandingValues,
    capture_margins,
    first_landing_values,
)
from reactive_stepping.planning.step_timing import (
    ReachBox,
    StepTimingConfig,
    SwingAxes,
    TimingDecision,
    decide_step_timing,
    periodic_dcm_offset,
)
from reactive_stepping.planning.swing import SwingTrajectory

__all__ = [
    "box_step_model",
    "capture_margin_landing",
    "landing_time",
    "lateral_limits",
    "prepare_capture_margins",
    "reach_box",
]


CAPTURE_MARGIN_STEPS = 4  # [-] steps of the box-LIPM region of (T15)
CAPTURE_MARGIN_CANDIDATES = 6  # [-] landing times from the earliest to the planned one (T15)
CAPTURE_MARGIN_GAIN = 1e-4  # [m] a candidate replaces the best only if this much better
MIN_REMAINING = 0.005  # [s] shortest remaining swing a candidate of (T15) has


def lateral_limits(step_width: float, qp: FootstepQPConfig) -> tuple[float, float]:
    """(min, max) [m] outward foot separation of the footstep QP (min: no crossing)."""
    lateral_min = max(step_width - qp.reach_inward, qp.min_foot_separation)
    return lateral_min, max(step_width + qp.reach_outward, lateral_min)


def reach_box(lateral_sign: float, step_width: float, qp: FootstepQPConfig) -> ReachBox:
    """The footstep QP's reach and no-crossing limits as a box (previous foothold frame)."""
    lateral_min, lateral_max = lateral_limits(step_width, qp)
    return ReachBox.for_swing(
        lateral_sign, qp.reach_forward, qp.reach_backward, lateral_min, lateral_max
    )


def box_step_model(
    omega: float,
    sole_half_extents: tuple[float, float],
    step_width: float,
    qp: FootstepQPConfig,
    swing_speed: float,
) -> BoxStepModel:
    """The box-LIPM limits of (T15): ω [1/s], the ZMP region of a sole [m], the footstep
    QP's reach, the swing's speed limit [m/s]."""
    lateral_min, lateral_max = lateral_limits(step_width, qp)
    return BoxStepModel(
        omega=float(omega),
        sole_half_extents=(float(sole_half_extents[0]), float(sole_half_extents[1])),
        reach_forward=qp.reach_forward,
        reach_backward=qp.reach_backward,
        lateral_min=lateral_min,
        lateral_max=lateral_max,
        swing_speed=float(swing_speed),
    )


def _first_landing_values(
    model: BoxStepModel, lateral_sign: float, config: StepTimingConfig
) -> FirstLandingValues:
    return first_landing_values(
        model,
        float(lateral_sign),
        config.min_single_support,
        config.min_double_support,
        CAPTURE_MARGIN_STEPS,
    )


def prepare_capture_margins(model: BoxStepModel, config: StepTimingConfig) -> None:
    """Build (T15)'s first-landing values of both swing sides now (a few ms), not on the
    first tick that needs them (cached by :func:`first_landing_values`)."""
    if config.enabled and config.next_supports and config.capture_margin > 0.0:
        for lateral_sign in (1.0, -1.0):
            _first_landing_values(model, lateral_sign, config)


def capture_margin_landing(
    *,
    t: float,
    xi_in_stance: np.ndarray,
    swing: SwingTrajectory,
    swing_in_stance: np.ndarray,
    lateral_sign: float,
    step_width: float,
    omega: float,
    qp: FootstepQPConfig,
    config: StepTimingConfig,
    sole_half_extents: tuple[float, float],
) -> float | None:
    """(T15) The latest single support [s] the decision may choose, or None (no limit).

    Toward the stance side (the DCM beyond the stance foot's centre, away from the swing
    foot) no landing of the swing foot catches the DCM; the freed stance foot must step
    out, and the planned landing is kept only while its box-LIPM capture region
    (planning/capture_region.py, the later supports at their shortest) holds the DCM by
    ``config.capture_margin``. Otherwise the landing time of the candidates from the
    earliest to the planned one with the largest margin bounds the decision. Only with
    ``config.next_supports`` (T10 then shortens the following supports as the region
    assumes).
    """
    if (
        config.capture_margin <= 0.0
        or not config.next_supports  # the region has the following supports at their shortest
        or -lateral_sign * float(xi_in_stance[1]) <= 0.0
    ):
        return None
    elapsed = t - swing.t_start
    planned = swing.t_end - swing.t_start - elapsed  # [s] remaining
    earliest = max(
        config.min_single_support - elapsed, swing.earliest_landing(t) - t, MIN_REMAINING
    )
    if planned <= earliest + config.retime_tolerance:
        return None
    model = box_step_model(omega, sole_half_extents, step_width, qp, swing.config.v_max)
    values = _first_landing_values(model, lateral_sign, config)
    candidates = np.linspace(earliest, planned, CAPTURE_MARGIN_CANDIDATES)
    margins = capture_margins(model, values, candidates, swing_in_stance, xi_in_stance)
    best_margin, best = float(margins[-1]), planned
    if best_margin >= config.capture_margin:
        return None
    for remaining, margin in zip(candidates[:-1], margins[:-1], strict=True):
        if margin > best_margin + CAPTURE_MARGIN_GAIN:
            best_margin, best = float(margin), float(remaining)
    return None if best >= planned else elapsed + best


def landing_time(
    *,
    t: float,
    com_x: tuple[float, float],
    com_y: tuple[float, float],
    swing: SwingTrajectory,
    lateral_sign: float,
    stance_in_world: np.ndarray,
    stance_yaw: float,
    nominal_step_in_stance: tuple[float, float],
    nominal_single_support: float,
    step_width: float,
    omega: float,
    qp: FootstepQPConfig,
    config: StepTimingConfig,
    sole_half_extents: tuple[float, float],
) -> tuple[SwingTrajectory | None, TimingDecision] | None:
    """(The retimed swing or None when the planned landing stays, the decision); None
    outside the swing.

    Args:
        t: Now [s].
        com_x: (x [m], xdot [m/s]) compensated COG state, eq. (37)–(38).
        com_y: Same for y.
        swing: The current swing (lift-off at its ``t_start``).
        lateral_sign: +1 when the left foot swings.
        stance_in_world: (3,) stance sole origin [m].
        stance_yaw: [rad].
        nominal_step_in_stance: Nominal displacement stance -> landing, stance frame [m].
        nominal_single_support: Nominal single support [s] (the gait's).
        step_width: Nominal foot separation [m].
        omega: sqrt(g / z) [1/s].
        qp: Reach limits.
        config: Bounds and weights of the decision.
        sole_half_extents: ZMP region of the stance sole around its origin [m].
    """
    elapsed = t - swing.t_start
    planned = swing.t_end - swing.t_start
    if elapsed <= 0.0 or t >= swing.t_end:
        return None
    xi = np.array([com_x[0] + com_x[1] / omega, com_y[0] + com_y[1] / omega])  # (T1)
    c, s = math.cos(stance_yaw), math.sin(stance_yaw)
    rel = nominal_step_in_stance
    step = np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])
    stance = np.asarray(stance_in_world, dtype=float)
    sample = swing.evaluate(t)

    def in_stance(point: np.ndarray) -> np.ndarray:  # world -> stance frame (x, y) [m]
        dx, dy = float(point[0] - stance[0]), float(point[1] - stance[1])
        return np.array([c * dx + s * dy, -s * dx + c * dy])

    latest = capture_margin_landing(
        t=t,
        xi_in_stance=in_stance(xi),
        swing=swing,
        swing_in_stance=in_stance(sample.position),
        lateral_sign=lateral_sign,
        step_width=step_width,
        omega=omega,
        qp=qp,
        config=config,
        sole_half_extents=sole_half_extents,
    )
    decision = decide_step_timing(
        dcm_in_world=xi,
        stance_zmp_in_world=stance[:2],
        stance_in_world=stance,
        stance_yaw=stance_yaw,
        elapsed=elapsed,
        nominal_single_support=nominal_single_support,
        nominal_footstep_in_world=stance[:2] + step,
        nominal_dcm_offset=periodic_dcm_offset(step, nominal_single_support, omega),  # (T3)
        reach=reach_box(lateral_sign, step_width, qp),
        swing_axes=SwingAxes(sample.position[:2], sample.velocity[:2], sample.acceleration[:2]),
        swing=swing.config,
        omega=omega,
        config=config,
        sole_half_extents=sole_half_extents,
        earliest_remaining=swing.earliest_landing(t) - t,
        latest_single_support=planned if latest is None else min(planned, latest),
    )
    if decision.single_support >= planned - config.retime_tolerance:
        return None, decision
    retimed = swing.retime(t, swing.t_start + decision.single_support)
    if retimed is swing:
        return None, decision
    return retimed, decision

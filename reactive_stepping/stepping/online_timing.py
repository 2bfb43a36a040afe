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
from reactive_stepping.planning.step_timing import (
    ReachBox,
    StepTimingConfig,
    SwingAxes,
    TimingDecision,
    decide_step_timing,
    periodic_dcm_offset,
)
from reactive_stepping.planning.swing import SwingTrajectory

__all__ = ["landing_time", "reach_box"]


def reach_box(lateral_sign: float, step_width: float, qp: FootstepQPConfig) -> ReachBox:
    """The footstep QP's reach and no-crossing limits as a box (previous foothold frame)."""
    lateral_min = max(step_width - qp.reach_inward, qp.min_foot_separation)
    lateral_max = max(step_width + qp.reach_outward, lateral_min)
    return ReachBox.for_swing(
        lateral_sign, qp.reach_forward, qp.reach_backward, lateral_min, lateral_max
    )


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
        latest_single_support=planned,
    )
    if decision.single_support >= planned - config.retime_tolerance:
        return None, decision
    retimed = swing.retime(t, swing.t_start + decision.single_support)
    if retimed is swing:
        return None, decision
    return retimed, decision

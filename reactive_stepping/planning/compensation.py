"""Reflecting the stabilizer's COG errors into the planner (Section III.B, eqs. 37–38).

The stabilizer keeps balance by trunk motion; what it measures as trunk error
(``TrunkError``: desired minus measured, see :mod:`reactive_stepping.reference`)
restarts the plan from where the robot really is:

    x(T1)    = x_cmd    + x_cmp                                    eq. (37)
    xdot(T1) = xdot_cmd + xdot_cmp                                 eq. (38)

with a dead zone (eq. 38 and docs/equations.md): errors up to a threshold are left to
the stabilizer (they include modelling, estimation and sensor errors), only
the part beyond it is compensated. Position and velocity have their own
thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.params import param
from reactive_stepping.reference import TrunkError, compensation_from_trunk_error

N_PLANES = 2  # x, y: the planner's horizontal planes


@dataclass(frozen=True)
class CompensationConfig:
    """Dead-zone thresholds of eqs. (37)–(38).

    The paper's reason for the dead zone is that the trunk error also holds
    modelling, estimation and tracking errors. The defaults sit above the
    stabilizer's normal tracking error on Talos in MuJoCo (COG velocity error
    p95 5.4 cm/s, max 7.6 cm/s laterally while stepping in place): with 0.02 m
    and 0.05 m/s the planner chased that noise and stepping in place fell at
    5.3 s; with 0.03 m and 0.15 m/s 20 steps in place and a 2 m walk stand, while
    the paper's push (about 0.47 m/s of COG velocity) is well beyond it.
    """

    position_threshold: float = param(
        0.03,
        unit="m",
        low=0.0,
        high=0.5,
        description="dead zone of the trunk position error before it moves the plan (eq. 38)",
    )
    velocity_threshold: float = param(
        0.15,
        unit="m/s",
        low=0.0,
        high=2.0,
        description="dead zone of the trunk velocity error before it moves the plan (eq. 38)",
    )
    enabled: bool = param(True, description="reflect trunk errors into the plan at all")


@dataclass(frozen=True)
class Compensation:
    """x_cmp and xdot_cmp of eqs. (37)–(38) in the horizontal plane (world frame).

    Attributes:
        position: (2,) [m].
        velocity: (2,) [m/s].
    """

    position: np.ndarray
    velocity: np.ndarray

    @property
    def is_zero(self) -> bool:
        """True when nothing is compensated (everything inside the dead zone)."""
        return not (np.any(self.position) or np.any(self.velocity))

    def capture_shift(self, omega: float) -> np.ndarray:
        """(2,) [m] shift of the capture point, ``x_cmp + xdot_cmp / omega`` (omega [1/s])."""
        return self.position + self.velocity / omega


ZERO_COMPENSATION = Compensation(np.zeros(N_PLANES), np.zeros(N_PLANES))


def compensation(error: TrunkError | None, config: CompensationConfig) -> Compensation:
    """Dead-zone compensation of a trunk error (eq. 38 for position and for velocity).

    Args:
        error: Desired minus measured trunk state, or None (no measurement).
        config: Thresholds.

    Returns:
        The horizontal compensation; zero when ``error`` is None or disabled.

    Raises:
        InvalidInputError: when ``error`` is not finite (callers drop such inputs first).
    """
    if error is None or not config.enabled:
        return ZERO_COMPENSATION
    if not error.is_finite():
        raise InvalidInputError("trunk_error", (error.position, error.velocity), "must be finite")
    pos = compensation_from_trunk_error(error.position[:N_PLANES], config.position_threshold)
    vel = compensation_from_trunk_error(error.velocity[:N_PLANES], config.velocity_threshold)
    return Compensation(pos, vel)


def initial_com_state(
    com_cmd: np.ndarray, com_vel_cmd: np.ndarray, comp: Compensation
) -> np.ndarray:
    """X(T1) per plane, eqs. (37)–(38): ``[[x, y], [xdot, ydot]]`` = commanded + compensation.

    Args:
        com_cmd: (>=2,) commanded COG position [m] (the previous plan at this time).
        com_vel_cmd: (>=2,) commanded COG velocity [m/s].
        comp: The compensation.
    """
    out = np.empty((2, N_PLANES))
    out[0] = com_cmd[:N_PLANES] + comp.position  # eq. (37)
    out[1] = com_vel_cmd[:N_PLANES] + comp.velocity  # eq. (38)
    return out

"""Closed forms of the disturbance pendulum (a rigid body swinging about a pivot).

The bob is released from rest at angle ``theta0`` from the vertical and strikes
at the bottom of its swing. With ``I`` the inertia about the pivot, ``m`` the
swinging mass and ``l`` the distance pivot–centre of mass (= rod length, the
rod being massless), energy conservation gives the speed of the bob centre at
the bottom, ``v = omega * l``::

    m g l (1 - cos theta0) = 1/2 I omega^2
    =>  1 - cos theta0 = I v^2 / (2 m g l^3)

and the time from release to the bottom is a quarter of the large-amplitude
period::

    T = sqrt(I / (m g l)) * K(sin^2(theta0 / 2))

with ``K(m)`` the complete elliptic integral of the first kind (parameter m).
"""

from __future__ import annotations

import math

from scipy.special import ellipk

from reactive_stepping.errors import InvalidInputError


def pivot_inertia(mass: float, rod_length: float, bob_radius: float) -> float:
    """Inertia [kg*m^2] of a solid sphere bob on a massless rod, about the pivot."""
    return mass * rod_length**2 + 0.4 * mass * bob_radius**2


def release_angle(speed: float, mass: float, rod_length: float, inertia: float, g: float) -> float:
    """Release angle [rad] from the vertical giving ``speed`` [m/s] at the bottom."""
    one_minus_cos = inertia * speed**2 / (2.0 * mass * g * rod_length**3)
    if not 0.0 < one_minus_cos < 2.0:
        raise InvalidInputError(
            "push.speed",
            speed,
            f"unreachable with rod_length = {rod_length} m (needs 1 - cos = {one_minus_cos:.3f})",
        )
    return math.acos(1.0 - one_minus_cos)


def quarter_swing_time(
    theta0: float, mass: float, rod_length: float, inertia: float, g: float
) -> float:
    """Time [s] from release at rest at ``theta0`` [rad] to the bottom of the swing."""
    k2 = math.sin(theta0 / 2.0) ** 2
    return math.sqrt(inertia / (mass * g * rod_length)) * float(ellipk(k2))

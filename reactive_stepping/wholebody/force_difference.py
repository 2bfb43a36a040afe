"""Foot force difference control (Kajita et al. 2010, sec. III-C): the stabilizer's vertical split.

With both soles on the ground, a position-controlled robot splits its weight between
them by the legs' kinematics (sub-millimetre height differences under stiff joints and
contacts), not by where the planned ZMP is. In the MuJoCo Talos, walking in 0.2 m steps
with 0.1 s double supports, the trailing foot still carried weight 25 ms after its
reference lifted it: the measured ZMP lagged the planned transfer by ~50 ms, the DCM
entered each single support 2–3 cm outside its reference, the commanded ZMP saturated at
the stance sole's front-outer corner, the robot tipped about it (1.8°), and the lateral
sway grew step by step until the trunk error reached the dead zone of eq. (38) with no
push at all (docs/equations.md, "Foot force difference control").

This module drives the difference of the feet's heights so that the difference of their
vertical forces follows the split the commanded ZMP asks for:

    d(Δz)/dt = A_z ((f_L − f_R) − (f_L − f_R)_d) − Δz / T_z,       |Δz| <= Δz_max

(the left sole's target raised by Δz/2, the right one's lowered by Δz/2). The desired
difference is (2 s − 1)(f_L + f_R) with s the left share: along the segment between the
sole centres in a double support of the reference (:func:`double_support_share`, the
foot damping's split), 1 or 0 when the reference supports on one foot (a foot the
reference lifts but that still carries weight is raised off it). It acts only while
both soles are measured in contact; otherwise Δz returns to zero with T_z.
"""

from __future__ import annotations

import pinocchio as pin

__all__ = ["ForceDifferenceControl", "double_support_share"]


def double_support_share(zx: float, zy: float, left: pin.SE3, right: pin.SE3) -> float:
    """Part [0, 1] of the vertical force the left sole carries for the ZMP (zx, zy) [m].

    The ZMP's position along the segment from the right sole's centre to the left one's
    (Kajita 2010, sec. III-B), clamped to the segment; 0.5 for coincident soles.
    """
    clx, cly = left.translation[:2].tolist()
    crx, cry = right.translation[:2].tolist()
    ax, ay = clx - crx, cly - cry
    norm2 = ax * ax + ay * ay
    alpha = ((zx - crx) * ax + (zy - cry) * ay) / norm2 if norm2 > 1e-12 else 0.5
    return min(max(alpha, 0.0), 1.0)


class ForceDifferenceControl:
    """The feet's height difference Δz [m] (left minus right) of the control above."""

    def __init__(self, gain: float, time_constant: float, max_difference: float) -> None:
        self.configure(gain, time_constant, max_difference)
        self.height_difference = 0.0  # [m] Δz

    def configure(self, gain: float, time_constant: float, max_difference: float) -> None:
        """A_z [m/(N s)] (0: off), T_z [s] > 0 and Δz_max [m] >= 0."""
        self.gain = gain
        self.time_constant = time_constant
        self.max_difference = max_difference

    def reset(self) -> None:
        """Feet at their reference heights."""
        self.height_difference = 0.0

    def update(
        self,
        dt: float,
        left_share: float,
        normal_force: tuple[float, float],
        both_in_contact: bool,
    ) -> float:
        """Δz [m] after one tick of ``dt`` [s].

        Args:
            dt: Control period [s].
            left_share: Part of the vertical force the left sole should carry [-].
            normal_force: Measured vertical forces (left, right) [N] (negative read as 0).
            both_in_contact: Both soles measured in contact (else Δz only returns to 0).
        """
        dz = self.height_difference
        dz -= dt / self.time_constant * dz
        if self.gain > 0.0 and both_in_contact:
            f_l, f_r = max(normal_force[0], 0.0), max(normal_force[1], 0.0)
            desired = (2.0 * left_share - 1.0) * (f_l + f_r)  # f_L - f_R wanted [N]
            dz += dt * self.gain * ((f_l - f_r) - desired)
        dz = min(max(dz, -self.max_difference), self.max_difference)
        self.height_difference = dz
        return dz

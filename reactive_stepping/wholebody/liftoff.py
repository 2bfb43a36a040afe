"""Lift-off gate: a foot the reference lifts stays on the ground until the other one
carries the robot.

The planner's phases are timed: at the end of a double support the reference lifts the
trailing foot whether or not the leading one has touched down. A swing foot that lands
late (short of the floor, or a retimed swing) then leaves the robot on a foot that is
not loaded yet, and with the short double supports of a recovery (``timing.
min_double_support``, 0.05 s) the robot hops: in the MuJoCo grid both feet were off the
ground for 20-80 ms in every in-place case that fell, 0.36-1.9 s before the fall.

The gate keeps the lifting foot at its last ground pose (a contact for the ZMP clamp,
the foot damping and the IK) while the other foot carries less than
``liftoff_load_fraction`` of the robot's weight, for at most ``liftoff_hold_max``; it
then releases the foot onto its swing reference, blending the offset away linearly
over ``liftoff_release_time`` so that the IK target does not jump. Nothing changes when
the other foot is loaded in time (the usual case), and the planner is not told: its
timing stays the reference's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

__all__ = ["LiftoffGate"]


class LiftoffGate:
    """Holds a lifting foot on the ground while the other one is not loaded yet.

    Args:
        hold_max: Longest hold [s] (0: the gate is off).
        load_fraction: Part of the robot's weight the other foot must carry [-].
        release_time: Blend from the held pose to the swing reference [s].
    """

    def __init__(self, hold_max: float, load_fraction: float, release_time: float) -> None:
        self.configure(hold_max, load_fraction, release_time)
        self.holds = 0  # lift-offs held at least one tick
        self._ground: list[pin.SE3 | None] = [None, None]  # last pose on the ground per foot
        self._held_since: list[float | None] = [None, None]  # [s] hold start per foot
        self._release: list[tuple[float, np.ndarray] | None] = [None, None]  # (t [s], offset [m])
        self._was_contact = [True, True]

    def configure(self, hold_max: float, load_fraction: float, release_time: float) -> None:
        """New limits (see the class); the feet's history is kept."""
        self.hold_max = hold_max  # [s]
        self.load_fraction = load_fraction  # [-]
        self.release_time = release_time  # [s]

    def reset(self) -> None:
        """Forget the feet's history (both on the ground)."""
        self._ground = [None, None]
        self._held_since = [None, None]
        self._release = [None, None]
        self._was_contact = [True, True]

    def apply(
        self,
        t: float,
        reference_contact: Sequence[bool],
        feet: list[pin.SE3],
        normal_force: np.ndarray,
        weight: float,
    ) -> list[bool]:
        """The feet in contact after the gate; ``feet`` (left, right) updated in place.

        Args:
            t: Now [s].
            reference_contact: (left, right) contact flags of the reference.
            feet: (left, right) sole targets of this tick [m, rad]; a held foot gets its
                ground pose, a released one its swing target plus the blended offset.
            normal_force: (2,) measured vertical force per foot [N].
            weight: The robot's weight [N].
        """
        contact = [bool(c) for c in reference_contact]
        for i in (0, 1):
            if contact[i]:
                self._ground[i] = feet[i].copy()
                self._held_since[i] = None
                self._release[i] = None
                continue
            if self.hold_max > 0.0 and self._was_contact[i] and self._held_since[i] is None:
                self._held_since[i] = t  # the reference lifts this foot now
            since = self._held_since[i]
            ground = self._ground[i]
            if since is not None and ground is not None:
                other = 1 - i
                loaded = float(normal_force[other]) >= self.load_fraction * weight
                if not loaded and contact[other] and t - since < self.hold_max:
                    feet[i] = ground.copy()
                    contact[i] = True
                    if t == since:
                        self.holds += 1
                    continue
                if t > since:  # held at least one tick: blend back to the swing
                    offset = np.asarray(ground.translation - feet[i].translation, dtype=float)
                    self._release[i] = (t, offset)
                self._held_since[i] = None
            release = self._release[i]
            if release is not None:
                t0, offset = release
                w = 1.0 - (t - t0) / self.release_time if self.release_time > 0.0 else 0.0
                if w <= 0.0:
                    self._release[i] = None
                else:
                    feet[i].translation = feet[i].translation + w * offset
        self._was_contact = contact
        return contact

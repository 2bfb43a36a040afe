"""Test fixture: a nominal walking reference (no push reaction) for the stabilizer tests.

Only test code. It chains the planner core (``reactive_stepping.planning.planner``'s
analytic COG/ZMP plan over the walk of ``reactive_stepping.planning.gait``) with a
minimum-jerk swing foot, so the stabilizer can be exercised on stepping before
(and independently of) the product's reactive stepper.
"""

from __future__ import annotations

import numpy as np

from reactive_stepping.params import replace_config
from reactive_stepping.planning.gait import GaitConfig, nominal_walk
from reactive_stepping.planning.planner import PlannerConfig, SequentialPlanner
from reactive_stepping.reference import FootReference, Reference
from reactive_stepping.types import Side, Support

SWING_HEIGHT = 0.05  # [m] apex of the swing foot


def _min_jerk(tau: float) -> tuple[float, float, float]:
    """s, ds/dtau, d2s/dtau2 of the minimum-jerk blend on tau in [0, 1]."""
    tau = min(max(tau, 0.0), 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    dds = 60 * tau - 180 * tau**2 + 120 * tau**3
    return s, ds, dds


class WalkingReference:
    """Reference(t) of a straight walk (step_length 0: stepping in place)."""

    def __init__(
        self,
        n_steps: int,
        step_length: float,
        start_xy: tuple[float, float],
        com_height: float,
        single_support: float = 0.7,
        double_support: float = 0.1,
        initial_double_support: float = 1.0,
    ) -> None:
        gait = replace_config(
            GaitConfig(),
            {
                "step_length": step_length,
                "com_height": com_height,
                "single_support_duration": single_support,
                "double_support_duration": double_support,
                "initial_double_support_duration": initial_double_support,
            },
        )
        self.cfg = PlannerConfig(gait=gait, control_period=5e-3)
        self.walk = nominal_walk(gait, n_steps, start=start_xy)
        self.planner = SequentialPlanner(self.walk, self.cfg)
        self.com_height = com_height

    @property
    def t_end(self) -> float:
        """End of the walk (COG at rest) [s]."""
        return self.walk.t_end

    def _foot_positions(self, t: float) -> tuple[dict[Side, FootReference], Support, float, float]:
        walk = self.walk
        i = walk.phase_index_at(t)
        phase = walk.phases[i]
        steps = walk.footsteps
        # Latest landed footstep of each side before phase i.
        pos = {
            walk.initial_swing_foot.side: np.array(walk.initial_swing_foot.position),
            steps[0].side: np.array(steps[0].position),
        }
        for k in range(1, len(steps)):
            if 2 * k - 1 < i:  # landing k ends phase 2k - 1
                pos[steps[k].side] = np.array(steps[k].position)
        feet = {s: FootReference(position=pos[s].copy()) for s in Side}
        elapsed = t - phase.t_start
        if phase.support in (Support.LEFT, Support.RIGHT):
            k = phase.step
            swing = steps[k].side
            start, goal = pos[swing], np.array(steps[k].position)
            tau = elapsed / phase.duration
            s, ds, dds = _min_jerk(tau)
            d = phase.duration
            p = start + s * (goal - start)
            v = ds / d * (goal - start)
            a = dds / d**2 * (goal - start)
            bump = 64.0 * tau**3 * (1 - tau) ** 3  # 1 at mid-swing
            dbump = 64.0 * (3 * tau**2 * (1 - tau) ** 3 - 3 * tau**3 * (1 - tau) ** 2)
            p[2] += SWING_HEIGHT * bump
            v[2] += SWING_HEIGHT * dbump / d
            feet[swing] = FootReference(position=p, velocity=v, acceleration=a, in_contact=False)
        return feet, phase.support, elapsed, phase.duration

    def __call__(self, t: float) -> Reference:
        """The reference at time t [s] (re-planned from the commanded state, no compensation)."""
        plan = self.planner.update(t)
        sample = plan.sample(t)
        feet, support, elapsed, duration = self._foot_positions(t)
        com = np.array(sample.com_position, dtype=float)
        com[2] = self.com_height
        zmp = np.array([sample.zmp_position[0], sample.zmp_position[1], 0.0])
        return Reference(
            t=t,
            com_position=com,
            com_velocity=np.array([*np.asarray(sample.com_velocity)[:2], 0.0]),
            com_acceleration=np.array([*np.asarray(sample.com_acceleration)[:2], 0.0]),
            zmp=zmp,
            zmp_velocity=np.array([*np.asarray(sample.zmp_velocity)[:2], 0.0]),
            left_foot=feet[Side.LEFT],
            right_foot=feet[Side.RIGHT],
            support=support,
            phase_elapsed=elapsed,
            phase_duration=duration,
        )


def steps_landed(ref: WalkingReference, t: float) -> int:
    """Number of landings completed by time t [s]."""
    return sum(1 for f in ref.walk.footsteps[1:] if f.t_land <= t + 1e-9)

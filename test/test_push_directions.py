"""Push recovery in every direction, in-process: the paper's push, reactive on vs off.

The real MuJoCo Talos and the full controller (``ReactiveStepper`` + ``Stabilizer``)
in one process; ``test_ab.py`` shows that the three-process ROS run is this loop
tick for tick. For each of the eight directions of the paper's push (7.5 kg at
4.3 m/s into the chest, 0.5 s into a single support of stepping in place):

* reactive on: no fall, at least one footstep moved, and back to steady stepping or
  standing (trunk error inside the dead zone, reference ZMP inside the support
  polygon, for 1 s) within 5 s of the impact;
* reactive off (fixed footsteps, every other setting identical): the robot falls.
"""

from __future__ import annotations

import pytest

from reactive_stepping.cli.sweep import DIRECTIONS  # the eight paper_push_<direction> files
from sim_bridge.full_controller import with_reactive
from sim_bridge.robot.config import load_scenario
from sim_bridge.runner import simulate

pytestmark = [pytest.mark.sim, pytest.mark.slow]

ON_DURATION = 7.0  # [s] impact at 2.0 s, 5 s to recover (the 1 s steady window included)
OFF_DURATION = 4.0  # [s] the off arm falls by 3.4 s in every direction (measured)
RECOVERY_LIMIT = 5.0  # [s] after the first bob contact


# Measured with the online step timing (timing.enabled, the default since the scenario
# files lost their per-scenario recovery_single_support: 0.25, which the robustness grid
# prefers: 62 vs 38 of its 96 reduced cases survive): left no longer recovers within the
# 5 s (1 s steady window included). back_left, front_left and back_right did not either
# until the footstep QP carried a screened working set (footstep/screening.py, the same
# optimum; fewer failed solves): they now recover in 1.29, 1.84 and 2.47 s. Left recovers
# in 3.78 s since a swing retimed while rising keeps its clearance (SwingTrajectory.retime:
# before, the shortened swing stayed a few mm above the floor and dragged). Strict: a
# direction listed here fails the test as soon as it recovers, so its mark must then go.
NOT_RECOVERED_WITH_ONLINE_TIMING: dict[str, str] = {}
# front: in session 10 (the estimator's contact rules) it stood but kept stepping, its
# lateral velocity error at the 0.15 m/s dead zone step after step, and was steady only
# after 4.43 s. That error was the stabilizer's: the trailing foot still carried weight
# 25 ms into each single support (docs/equations.md "Foot force difference control").
# With the force difference control (session 11) front is steady after 1.24 s and needs
# no mark.
# right: since T11 (timing.min_double_support 0.05 s) it was marginal, steady after 2.08 s
# in some memory layouts and a fall at 6.96 s after 14 steps in others (numpy's SIMD sums
# round with the alignment, 1e-16, and 14 steps of stepping sideways amplified it). With
# the estimator's ballistic flight and the stabilizer's lift-off gate (session 9) it is
# steady after 1.105 s in every layout measured (8 of 8 CLI runs with different argument
# lengths, plain and setarch -R, identical, 8 steps), and needs no mark.

ON_CASES = [
    pytest.param(
        d,
        marks=pytest.mark.xfail(strict=True, reason=NOT_RECOVERED_WITH_ONLINE_TIMING[d]),
    )
    if d in NOT_RECOVERED_WITH_ONLINE_TIMING
    else d
    for d in DIRECTIONS
]


@pytest.mark.parametrize("direction", ON_CASES)
def test_reactive_on_recovers_within_5_s(direction: str) -> None:
    scenario = with_reactive(load_scenario(f"paper_push_{direction}"), True)
    result = simulate(scenario.with_duration(ON_DURATION))
    summary = result.summary
    result.sim.close()
    assert summary["push"]["contact_time"] is not None, summary["push"]
    assert summary["fell"] is False, summary
    assert summary["footsteps_modified"]["count"] >= 1
    recover = summary["time_to_recover"]
    assert recover is not None and recover <= RECOVERY_LIMIT, summary


@pytest.mark.parametrize("direction", DIRECTIONS)
def test_reactive_off_falls(direction: str) -> None:
    scenario = with_reactive(load_scenario(f"paper_push_{direction}"), False)
    result = simulate(scenario.with_duration(OFF_DURATION), stop_after_fall=0.0)
    summary = result.summary
    result.sim.close()
    assert summary["footsteps_modified"] == {"count": 0, "largest_change": 0.0}
    assert summary["fell"] is True, summary
    assert summary["fall_time"] > summary["push"]["contact_time"]

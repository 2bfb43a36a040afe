"""The robustness grid's rates on a reduced grid (issue 13): a regression floor, in MuJoCo.

4 directions x 2 moments (mid single support, mid double support) x 3 gaits, the paper's
push, reactive on; and the same in-place cases with fixed footsteps (the paper's mode).
The full grids are commands (``reactive-stepping robustness``, README "Current status").
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sim_bridge.grid.cases import Case, Gait, robustness_cases
from sim_bridge.grid.engine import run_cases
from sim_bridge.grid.store import CaseStatus, ResultStore

DIRECTIONS = 4  # [-] front, left, back, right
MOMENTS = 2  # [-] SS 0.50 and DS 0.50 (standing: the same impact times)
# Floors [cases of 8] on the reactive arm, steady (time_to_recover within the run):
# measured at d095de2 (session 11, foot force difference control): 8 / 6 / 6, in a plain
# and a setarch -R run alike (`reactive-stepping robustness --directions 4 --moments 2`);
# one below each for the run-to-run rounding (ASLR) of the contact dynamics, which flips
# about 4 % of the cases, and 18 of 24 in all (measured 20). 656daf6 (session 8) measured
# 7 / 6 / 2 and fails it; 81c34c1 (before T11) 4 / 5 / 1.
STEADY_FLOOR = {Gait.STANDING: 7, Gait.IN_PLACE: 5, Gait.WALKING: 5}
STEADY_FLOOR_ALL = 18


def _gait(case: Case) -> Gait:
    return Gait(case.labels["gait"])


@pytest.mark.sim
@pytest.mark.slow
def test_reduced_grid_rates(tmp_path: Path) -> None:
    """Reactive on keeps the robot up and steady in most of the reduced grid; fixed
    footsteps (off) lose every in-place case (the paper's Fig. 7) and always fewer."""
    cases = [
        c
        for c in robustness_cases(DIRECTIONS, MOMENTS, list(Gait))
        if c.reactive or _gait(c) is Gait.IN_PLACE
    ]
    report = run_cases(cases, ResultStore(tmp_path / "results.jsonl"), workers=2)
    assert report.errors == 0
    rows = ResultStore(tmp_path / "results.jsonl").read()
    assert all(rows[c.key]["status"] == CaseStatus.OK.value for c in cases)

    def count(gait: Gait, reactive: bool, steady: bool) -> int:
        return sum(
            1
            for c in cases
            if _gait(c) is gait
            and c.reactive is reactive
            and not rows[c.key]["fell"]
            and (not steady or rows[c.key]["time_to_recover"] is not None)
        )

    steady = {g: count(g, True, True) for g in Gait}
    assert all(steady[g] >= STEADY_FLOOR[g] for g in Gait), steady
    assert sum(steady.values()) >= STEADY_FLOOR_ALL, steady
    off = count(Gait.IN_PLACE, False, False)
    assert off == 0, off
    assert count(Gait.IN_PLACE, True, False) > off


"""``envelope --model mujoco``: the largest push the simulated Talos survives, by bisection.

A *cell* is (gait, moment, direction, reactive on/off). Per cell the bob speed
is bisected between :data:`SPEED_MIN` and ``speed_max`` (the bob mass fixed,
default the paper's 7.5 kg): round 0 tries ``speed_max`` (survived: the cell
is done at the bracket's top), then each round halves the bracket of every
open cell, all cells of a round running together on the grid engine (each
try is one case; speeds are rounded to :data:`SPEED_STEP` so a try is a
reproducible ``run`` command and ``--resume`` reuses the finished ones). The
figure reported is ``dv``: the strike's own velocity change, the bob's
horizontal impulse over the robot's mass (norm, ``push_velocity_change`` of the
run), of the largest survived push (and ``failed_dv`` of the smallest failed
one). ``com_dv`` / ``failed_com_dv`` are the true COM velocity changes over the
same strikes: they add the floor's impulse during the strike, which is each
arm's answer to it, so the same push gives the two arms different COM changes
(off / on 0.5–2.4 for the same speed in session 11's default envelope, against
0.94–1.41 for the impulse) and the A/B compares ``dv``.
:func:`arm_ratios` pairs the arms of each (gait, moment, direction): on / off of
``dv``, the issue's "≥ 2× in every direction at every moment".

Beside each single-support cell: the ideal-LIPM figures of ``envelope --model
lipm`` (:func:`reactive_stepping.cli.envelope.largest_push`, ``capture_bound``)
for the same gait (in place, or walking with the gait's step length) at the
same fraction of the single support and along the push direction (the bob
comes FROM azimuth, so it pushes along azimuth + 180°). The harness has no
double support push and no standing gait: those cells have ``lipm: null``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_bridge.grid.cases import (
    GAIT_SCENARIOS,
    POST_IMPACT,
    Case,
    Gait,
    robustness_cases,
)
from sim_bridge.grid.store import CaseStatus, ResultStore

SPEED_MIN = 0.5  # [m/s] bottom of the bracket (assumed survived; reported if nothing else is)
SPEED_MAX = 8.0  # [m/s] top of the bracket (the 2 m rod reaches at most 8.7 m/s)
SPEED_STEP = 0.01  # [m/s] tried speeds are rounded to this
DEFAULT_ITERATIONS = 4  # [-] halvings after the first try at the top
TARGET_RATIO = 2.0  # [-] issue 13: on survives >= 2x what off does, every cell


@dataclass
class Cell:
    """One bisection: the bracket and the rows of the tries."""

    base: Case  # the case at the paper's speed (gait, moment, direction, arm)
    lo: float  # [m/s] survived (SPEED_MIN: assumed)
    hi: float  # [m/s] fell (speed_max before it was tried)
    lo_row: dict[str, Any] | None = None
    hi_row: dict[str, Any] | None = None
    tried_top: bool = False
    error: str | None = None

    def next_speed(self) -> float:
        """The speed of this cell's next try [m/s]."""
        if not self.tried_top:
            return self.hi
        return round(0.5 * (self.lo + self.hi) / SPEED_STEP) * SPEED_STEP

    def open(self, rounds_done: int, iterations: int) -> bool:
        """Still bisecting."""
        if self.error is not None:
            return False
        if not self.tried_top:
            return True
        if self.hi_row is None:
            return False  # it survived the top of the bracket
        mid = self.next_speed()
        return rounds_done <= iterations and self.lo < mid < self.hi


def _case_at(base: Case, speed: float) -> Case:
    return Case(
        scenario=base.scenario,
        reactive=base.reactive,
        impact_time=base.impact_time,
        azimuth_deg=base.azimuth_deg,
        mass=base.mass,
        speed=round(speed, 2),
        duration=base.duration,
        stepper_set=base.stepper_set,
        labels=base.labels,
    )


def bisect(
    cells: Sequence[Cell],
    store: ResultStore,
    iterations: int,
    run_round: Callable[[list[Case], bool], None],
    resume: bool,
) -> None:
    """Bisect every cell; ``run_round(cases, resume)`` runs one round into ``store``."""
    rounds = 0
    while True:
        todo = [c for c in cells if c.open(rounds, iterations)]
        if not todo:
            return
        tries = {id(c): _case_at(c.base, c.next_speed()) for c in todo}
        run_round(list(tries.values()), resume or rounds > 0)
        results = store.read()
        for cell in todo:
            case = tries[id(cell)]
            row = results.get(case.key)
            speed = float(case.speed or 0.0)
            if row is None or row.get("status") != CaseStatus.OK.value:
                cell.error = "not run" if row is None else str(row.get("error"))
            elif row["fell"]:
                cell.hi, cell.hi_row = speed, row
            else:
                cell.lo, cell.lo_row = speed, row
            cell.tried_top = True
        rounds += 1


def lipm_figures(
    gait: Gait, support: str, fraction: float, azimuth_deg: float, iterations: int
) -> dict[str, float] | None:
    """Ideal-LIPM largest |Δv| [m/s] (reactive, fixed), the capture bound and the box-LIPM
    bound with free timing (``timing_bound``), or None."""
    if gait is Gait.STANDING or support != "single":
        return None
    from reactive_stepping.cli import envelope as lipm
    from reactive_stepping.stepping.stepper import StepperConfig

    step_length = 0.0 if gait is Gait.IN_PLACE else _step_length(gait)
    a = math.radians(azimuth_deg + 180.0)  # the push direction
    e = np.array([math.cos(a), math.sin(a)])
    out: dict[str, float] = {}
    base = StepperConfig()
    for name, fixed in (("reactive", False), ("fixed", True)):
        cfg = lipm.lipm_config(base, fixed=fixed)
        sc = lipm.scenario(cfg, fraction, step_length)
        out[name] = lipm.largest_push(sc, e, cfg, iterations)
        if not fixed:
            out["bound"] = lipm.capture_bound(sc, e, cfg)
            out["timing_bound"] = lipm.timing_capture_bound(sc, e, cfg).dv
    return out


def _step_length(gait: Gait) -> float:
    from sim_bridge.robot.config import load_scenario

    scenario = load_scenario(GAIT_SCENARIOS[gait])
    return float((scenario.gait or {}).get("step_length", 0.0))


def _norm_of(row: dict[str, Any] | None, key: str) -> float | None:
    """``row[key]["norm"]`` [m/s] (None: no row, or the run did not measure it)."""
    if row is None or row.get(key) is None:
        return None
    return float(row[key]["norm"])


def envelope_cells(
    n_directions: int,
    n_moments: int,
    gaits: Sequence[Gait],
    *,
    mass: float | None,
    speed_max: float = SPEED_MAX,
    post_impact: float = POST_IMPACT,
) -> list[Cell]:
    """One cell per case of the robustness grid (speed bisected instead of fixed)."""
    return [
        Cell(base=c, lo=SPEED_MIN, hi=speed_max)
        for c in robustness_cases(
            n_directions, n_moments, gaits, mass=mass, post_impact=post_impact
        )
    ]


def cell_result(cell: Cell, lipm_iterations: int | None) -> dict[str, Any]:
    """The JSON object of one cell (see :func:`bisect` and the module docstring)."""
    labels = dict(cell.base.labels)
    gait = Gait(labels["gait"])
    lipm = None
    if lipm_iterations:
        lipm = lipm_figures(
            gait,
            str(labels["support"]),
            float(labels["phase_fraction"]),
            float(cell.base.azimuth_deg or 0.0),
            lipm_iterations,
        )
    survived = cell.lo_row
    return {
        **labels,
        "azimuth_deg": cell.base.azimuth_deg,
        "impact_time": cell.base.impact_time,
        "reactive": cell.base.reactive,
        "mass": cell.base.mass,
        "speed": None if survived is None else cell.lo,  # [m/s] largest survived
        "dv": _norm_of(survived, "push_velocity_change"),  # [m/s]
        "com_dv": _norm_of(survived, "com_velocity_change"),  # [m/s]
        "failed_speed": None if cell.hi_row is None else cell.hi,  # [m/s] smallest failed
        "failed_dv": _norm_of(cell.hi_row, "push_velocity_change"),
        "failed_com_dv": _norm_of(cell.hi_row, "com_velocity_change"),
        "survived_top": cell.tried_top and cell.hi_row is None and cell.error is None,
        "error": cell.error,
        "command": None if survived is None else survived["command"],
        "lipm": lipm,
    }


def arm_ratios(cells: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """On / off of the largest survived ``dv`` per (gait, moment, direction).

    ``ratio`` (and ``speed_ratio``, the same of the bob speed) is None when an arm
    survived no measured try (its ``dv`` is None: it fell
    from the first speed above :data:`SPEED_MIN`); ``lower_bound`` is true when the on
    arm survived the bracket's top (the true ratio is at least ``ratio``)."""
    arms: dict[tuple[Any, ...], dict[bool, dict[str, Any]]] = {}
    for c in cells:
        key = (c["gait"], c["phase"], c["azimuth_deg"])
        arms.setdefault(key, {})[bool(c["reactive"])] = c
    out = []
    for (gait, phase, azimuth), pair in arms.items():
        on, off = pair.get(True), pair.get(False)
        if on is None or off is None:
            continue
        out.append(
            {
                "gait": gait,
                "phase": phase,
                "azimuth_deg": azimuth,
                "on_dv": on["dv"],  # [m/s]
                "off_dv": off["dv"],  # [m/s]
                "ratio": _ratio(on["dv"], off["dv"]),
                # the same on / off of the bisected input, the bob speed (its impulse also
                # depends a little on how the robot moves during the strike)
                "speed_ratio": _ratio(on["speed"], off["speed"]),
                "lower_bound": bool(on["survived_top"]),
            }
        )
    return out


def _ratio(on: float | None, off: float | None) -> float | None:
    """on / off, None unless both were measured and off > 0."""
    if on is None or off is None or off <= 0.0:
        return None
    return float(on) / float(off)


def ratio_summary(ratios: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The keys of envelope.json that sum :func:`arm_ratios` up (against TARGET_RATIO)."""
    by_dv = [r["ratio"] for r in ratios if r["ratio"] is not None]
    by_speed = [r["speed_ratio"] for r in ratios if r["speed_ratio"] is not None]
    return {
        "min_ratio_on_off": min(by_dv) if by_dv else None,
        "cells_at_least_2x": sum(1 for v in by_dv if v >= TARGET_RATIO),
        "cells_at_least_2x_speed": sum(1 for v in by_speed if v >= TARGET_RATIO),
        "cells_compared": len(ratios),
    }

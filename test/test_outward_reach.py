"""A push toward the stance side needs the outward reach (docs/equations.md (T12)).

On the ideal LIPM harness of ``reactive-stepping envelope``: the swing foot steps in,
then the freed stance foot must land beyond the DCM. (T12) bounds how far beyond the
stance sole the DCM may be at the inward landing by ``(w + r_out) e^{-omega T} - s_min``:
0.020 m with ``footstep.reach_outward`` = 0.2 m, 0.063 m with the default 0.3 m. A push
between the two is recovered with the default and not with 0.2 m, and the recovery uses
the reach beyond 0.2 m without leaving the default's.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from reactive_stepping.cli.envelope import (
    DT,
    MAX_SIM_TIME,
    PushOutcome,
    Scenario,
    lipm_config,
    scenario,
    simulate_push,
    step_offsets,
)
from reactive_stepping.reference import TrunkError
from reactive_stepping.stepping.config import StepperConfig
from reactive_stepping.stepping.online_timing import lateral_limits
from reactive_stepping.stepping.stepper import ReactiveStepper

PHASE = 0.4  # [-] of the single support at the push
DV = 0.25  # [m/s] toward the stance side (the LIPM envelope at SS 0.4: 0.2125 with 0.2 m)
NARROW = 0.2  # [m] the outward reach of sessions 1-16
GEOM_TOL = 1e-6  # [m]


def _toward_stance(cfg: StepperConfig) -> tuple[Scenario, np.ndarray]:
    sc = scenario(cfg, PHASE)
    return sc, np.array([0.0, sc.stance.lateral_sign * DV])  # the stance foot's outer side


def _after_push(sc: Scenario, dv: np.ndarray) -> ReactiveStepper:
    """The scenario's stepper pushed by ``dv`` [m/s] and run until it stands (or times out)."""
    stepper = copy.deepcopy(sc.stepper)
    t = sc.t_push
    stepper.update(t, TrunkError(np.zeros(3), -np.array([dv[0], dv[1], 0.0]), t))
    while stepper.walking and t < MAX_SIM_TIME:
        t += DT
        stepper.update(t, None)
    return stepper


def _widest_step(stepper: ReactiveStepper) -> float:
    """Largest outward lateral distance [m] of a landing from the foot it stepped from."""
    return max(lat for _, lat in step_offsets(stepper))


def test_a_stance_side_push_is_recovered_with_the_default_reach_only() -> None:
    cfg = lipm_config()
    sc, dv = _toward_stance(cfg)
    assert simulate_push(sc, dv, cfg).outcome is PushOutcome.RECOVERED
    narrow = dataclasses.replace(
        cfg, footstep=dataclasses.replace(cfg.footstep, reach_outward=NARROW)
    )
    sc_narrow, dv_narrow = _toward_stance(narrow)
    assert simulate_push(sc_narrow, dv_narrow, narrow).outcome is not PushOutcome.RECOVERED


def test_the_recovery_steps_beyond_the_narrow_reach_within_the_default() -> None:
    cfg = lipm_config()
    sc, dv = _toward_stance(cfg)
    stepper = _after_push(sc, dv)
    assert not stepper.walking
    width = cfg.gait.step_width
    widest = _widest_step(stepper)
    assert widest > width + NARROW + 0.01, widest  # [m] beyond what 0.2 m allows
    assert widest <= lateral_limits(width, cfg.footstep)[1] + GEOM_TOL, widest

"""One swing is one strike: impulse and COM velocity change over it, momentum balance."""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.robot.config import load_scenario
from sim_bridge.robot.sim import PARK_HEIGHT, TalosSim
from sim_bridge.summary import build_summary

pytestmark = pytest.mark.sim

RETURN_WINDOW = 2.5  # [s] after the strike: longer than the bob's swing out and back


@pytest.mark.parametrize("name", ["push_light", "paper_push_left"])
def test_strike_ends_at_separation_and_balances_momentum(name: str) -> None:
    scenario = load_scenario(name)
    push = scenario.push
    assert push is not None
    sim = TalosSim.from_scenario(scenario)
    bob = sim.talos.bob_geom
    obs = sim.reset()
    contacts_after = 0
    while obs.t < push.impact_time + RETURN_WINDOW:
        obs = sim.step(sim.q_nominal)
        rec = sim.log.pushes[0] if sim.log.pushes else None
        if rec is not None and rec.separation_time is not None:
            geom = sim.data.contact.geom[: sim.data.ncon]
            contacts_after += int(np.count_nonzero((geom[:, 0] == bob) | (geom[:, 1] == bob)))
    assert len(sim.log.pushes) == 1
    rec = sim.log.pushes[0]
    assert rec.contact_time is not None and rec.separation_time is not None
    assert 0.0 < rec.separation_time - rec.contact_time < 0.3  # [s] one short blow
    assert contacts_after == 0
    assert sim.data.geom_xpos[bob][2] > PARK_HEIGHT - 2.0 * push.rod_length  # [m] out of the scene
    # The robot: M dv_com = bob impulse + floor impulse (horizontal; gravity is vertical).
    dv = rec.com_velocity_change
    assert dv is not None
    mass = sim.info.robot_mass  # [kg]
    external = (rec.impulse + rec.floor_impulse)[:2]  # [N*s]
    assert np.linalg.norm(mass * dv[:2] - external) < 0.03 * np.linalg.norm(rec.impulse[:2])
    # The bob: along its swing direction only the robot's push acts (the rod is vertical).
    assert rec.bob_velocity_before is not None and rec.bob_velocity_after is not None
    swing = rec.bob_velocity_before[:2] / np.linalg.norm(rec.bob_velocity_before[:2])
    bob_change = push.mass * (rec.bob_velocity_after - rec.bob_velocity_before)[:2] @ swing
    assert -rec.impulse[:2] @ swing == pytest.approx(bob_change, rel=0.05)
    # The COM is pushed along the bob's motion, and the summary reports the strike.
    assert float(dv[:2] @ swing) > 0.0
    summary = build_summary(
        sim.log, scenario=name, transport="inproc", controller="none", real_time_factor=1.0
    )
    block = summary["push"]
    assert block["impulse"] == pytest.approx(float(np.linalg.norm(rec.impulse)))
    assert block["com_velocity_change"]["norm"] == pytest.approx(float(np.hypot(dv[0], dv[1])))
    # The strike's own velocity change: the bob's horizontal impulse over the robot's mass.
    own = block["push_velocity_change"]
    assert own["norm"] == pytest.approx(float(np.linalg.norm(rec.impulse[:2])) / mass)
    assert np.array([own["x"], own["y"]]) @ swing > 0.0
    assert block["separation_time"] == pytest.approx(rec.separation_time)


def test_reused_simulation_repeats_the_strike() -> None:
    """configure_push + reset on a compiled simulation = a new simulation (same bob)."""
    scenario = load_scenario("push_light")
    push = scenario.push
    assert push is not None
    moved = scenario.with_push(azimuth_deg=90.0)
    assert moved.push is not None
    fresh = TalosSim.from_scenario(moved)
    reused = TalosSim.from_scenario(scenario)
    reused.reset()
    reused.configure_push(moved.push)
    results = []
    for sim in (fresh, reused):
        obs = sim.reset()
        while obs.t < push.impact_time + 0.2:  # [s]
            obs = sim.step(sim.q_nominal)
        results.append(sim.log.pushes[0].impulse.copy())
    np.testing.assert_array_equal(results[0], results[1])
    assert abs(results[0][1]) > abs(results[0][0])  # from the left: pushed along -y


def test_a_graze_on_the_way_to_the_chest_is_not_the_end_of_the_strike() -> None:
    """Walking, bob from the right at mid single support: it touches the swinging arm
    for a few ms before the chest; the strike goes on to the chest blow."""
    from sim_bridge.grid.cases import Case
    from sim_bridge.grid.worker import CaseRunner

    impact = 1.85  # [s] half-way through the single support of the 2nd step
    case = Case(
        "robustness_walk", True, impact_time=impact, azimuth_deg=-90.0, duration=impact + 0.4
    )
    row = CaseRunner().run(case.to_dict())
    momentum = 7.5 * 4.3  # [kg*m/s] the bob's before the strike
    assert row["impulse"] > 0.8 * momentum  # [N*s] (the graze alone gave 4.5 N*s)
    assert row["separation_time"] - row["contact_time"] > 0.03  # [s]
    assert row["com_velocity_change"]["y"] > 0.3  # [m/s] pushed to the left

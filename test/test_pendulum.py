"""The disturbance pendulum: closed forms, speed at contact, impulse, and the Fig. 7 baseline."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reactive_stepping.errors import InvalidInputError, ModelError
from sim_bridge.robot.config import FallConfig, PendulumConfig, SimConfig, load_scenario
from sim_bridge.robot.observation import EVENT_IMPACT, EVENT_RELEASE, tilt_from_quat
from sim_bridge.robot.pendulum import pivot_inertia, quarter_swing_time, release_angle
from sim_bridge.robot.sim import TalosSim
from sim_bridge.runner import simulate

pytestmark = [pytest.mark.sim]

G = 9.81  # [m/s^2]


@pytest.mark.parametrize(
    ("mass", "speed", "length", "radius"), [(7.5, 4.3, 2.0, 0.08), (2.0, 2.0, 1.0, 0.2)]
)
def test_closed_forms_match_the_pendulum_ode(
    mass: float, speed: float, length: float, radius: float
) -> None:
    inertia = pivot_inertia(mass, length, radius)
    theta0 = release_angle(speed, mass, length, inertia, G)
    t_quarter = quarter_swing_time(theta0, mass, length, inertia, G)

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        return [
            y[1],
            -mass * G * length / inertia * math.sin(y[0]),
        ]  # I theta'' = -m g l sin(theta)

    def bottom(_t: float, y: np.ndarray) -> float:
        return float(y[0])

    bottom.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 10.0), [theta0, 0.0], events=bottom, rtol=1e-11, atol=1e-12)
    t_hit = float(sol.t_events[0][0])
    omega_hit = float(sol.y_events[0][0][1])
    assert t_hit == pytest.approx(t_quarter, rel=1e-7)
    assert abs(omega_hit) * length == pytest.approx(speed, rel=1e-7)


def test_unreachable_speed_is_refused() -> None:
    with pytest.raises(InvalidInputError, match=r"push\.speed"):
        release_angle(20.0, 1.0, 1.0, pivot_inertia(1.0, 1.0, 0.05), G)


def test_speed_at_contact_and_impulse() -> None:
    scenario = load_scenario("push_light")
    push = scenario.push
    assert push is not None
    sim = TalosSim.from_scenario(scenario)
    obs = sim.reset()
    events = []
    while obs.t < push.impact_time + 0.3:  # [s] the first blow only
        obs = sim.step(sim.q_nominal)
        events += [e.kind for e in obs.events]
    assert events.count(EVENT_RELEASE) == 1 and events.count(EVENT_IMPACT) == 1
    rec = sim.log.pushes[0]
    assert rec.release_time == pytest.approx(
        push.impact_time - sim.swing_time, abs=sim.cfg.timestep
    )
    assert rec.contact_speed == pytest.approx(push.speed, rel=0.02)
    assert rec.contact_time == pytest.approx(push.impact_time, abs=0.01)
    # A bob from the front pushes the robot backwards (-x): between a plastic
    # blow (m v) and an elastic one (2 m v).
    momentum = push.mass * push.speed  # [N*s]
    assert -rec.impulse[0] > 0.9 * momentum
    assert -rec.impulse[0] < 2.0 * momentum
    assert abs(rec.impulse[1]) < 0.1 * momentum


def test_fire_push_on_demand_from_the_left() -> None:
    cfg = PendulumConfig(enabled=False, mass=3.0, speed=3.0, azimuth_deg=90.0)
    sim = TalosSim(SimConfig(), push=cfg)
    obs = sim.reset()
    for _ in range(20):
        obs = sim.step(sim.q_nominal)
    assert not sim.log.pushes  # nothing scheduled
    predicted = sim.fire_push()
    assert predicted == pytest.approx(obs.t + sim.swing_time)
    while obs.t < predicted + 0.1:
        obs = sim.step(sim.q_nominal)
    rec = sim.log.pushes[0]
    assert rec.contact_time == pytest.approx(predicted, abs=0.01)
    assert rec.contact_speed == pytest.approx(cfg.speed, rel=0.02)
    assert -rec.impulse[1] > 0.9 * cfg.mass * cfg.speed  # from the left: pushed to -y


def test_aim_above_the_robot_is_refused() -> None:
    sim = TalosSim(SimConfig(), push=PendulumConfig(height=1.95))
    with pytest.raises(ModelError, match="misses the robot"):
        sim.reset()


def test_light_push_does_not_topple_posture() -> None:
    result = simulate(load_scenario("push_light").with_duration(3.5), "posture")
    s = result.summary
    assert s["push"]["speed"] == pytest.approx(4.3, rel=0.02)
    assert not s["fell"] and s["fall_time"] is None
    assert s["max_tilt_deg"] < 5.0


def test_paper_push_topples_posture() -> None:
    """The physical baseline of the paper's Fig. 7: without stepping, Talos falls."""
    result = simulate(load_scenario("paper_push_front"), "posture", stop_after_fall=0.0)
    s = result.summary
    assert s["push"]["speed"] == pytest.approx(4.3, rel=0.02)
    assert s["fell"]
    assert s["fall_time"] > s["push"]["contact_time"]
    assert s["push"]["impulse"] > 7.5 * 4.3 * 0.9


def test_fall_detected_by_a_body_touching_the_floor() -> None:
    """With tilt and height criteria disabled, the fall is caught by floor contact, later."""
    scenario = load_scenario("paper_push_front")
    by_tilt = simulate(scenario, "posture", stop_after_fall=0.0).summary
    only_contact = FallConfig(tilt_deg=90.0, height_ratio=0.0)
    sim = TalosSim(dataclasses.replace(SimConfig(), fall=only_contact), push=scenario.push)
    obs = sim.reset()
    while not obs.fallen and obs.t < scenario.duration:
        obs = sim.step(sim.q_nominal)
    assert obs.fallen and sim.log.fall_reason is not None
    assert "touches the floor" in sim.log.fall_reason
    assert "sole" not in sim.log.fall_reason
    assert obs.fall_time is not None and obs.fall_time > by_tilt["fall_time"]
    assert math.degrees(tilt_from_quat(obs.ground_truth.base_quat)) > 45.0  # it is lying down


def test_fire_push_refused_when_it_cannot_hit() -> None:
    sim = TalosSim(SimConfig(), push=PendulumConfig(enabled=False))
    sim.reset()
    sim.data.qpos[2] -= 0.8  # [m] the robot sunk: nothing at the aimed height
    mujoco.mj_forward(sim.model, sim.data)
    with pytest.raises(ModelError, match="misses the robot"):
        sim.fire_push()
    assert not sim.log.pushes

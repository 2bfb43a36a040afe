"""The MuJoCo Talos: mass, standing posture, sensors against ground truth, inputs, config."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from reactive_stepping.errors import ConfigError, InvalidInputError
from reactive_stepping.params import replace_config
from sim_bridge.robot.config import SimConfig, load_scenario, load_sim_config, scenario_from_mapping
from sim_bridge.robot.observation import Observation, tilt_from_quat
from sim_bridge.robot.sim import TalosSim

pytestmark = [pytest.mark.sim]

TALOS_MASS = 90.3  # [kg] example-robot-data Talos
STAND_TIME = 5.0  # [s]
G = 9.81  # [m/s^2]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.fixture(scope="module")
def standing() -> tuple[TalosSim, list[Observation]]:
    """5 s of half-sitting with the servos holding the posture."""
    sim = TalosSim(load_sim_config())
    obs = [sim.reset()]
    for _ in range(round(STAND_TIME / sim.cfg.control_period)):
        obs.append(sim.step(sim.q_nominal))
    return sim, obs


def test_total_mass_is_talos(standing: tuple[TalosSim, list[Observation]]) -> None:
    sim, _ = standing
    assert sim.info.robot_mass == pytest.approx(TALOS_MASS, rel=0.01)
    assert len(sim.joint_names) == sim.model.nu == 32


def test_reset_puts_flat_soles_on_the_floor(standing: tuple[TalosSim, list[Observation]]) -> None:
    sim, obs = standing
    sim.reset()
    for body in sim.talos.sole_bodies:
        z_axis = sim.data.xmat[body].reshape(3, 3)[:, 2]
        assert math.degrees(math.acos(min(1.0, z_axis[2]))) < 0.2  # [deg] flat
        assert abs(sim.data.xpos[body][2]) < 1e-3  # [m] sole frame on the floor
    assert obs[0].ground_truth.base_pos[2] == pytest.approx(sim.info.nominal_base_height)
    np.testing.assert_allclose(obs[0].q, sim.q_nominal)


def test_stands_five_seconds_with_posture(standing: tuple[TalosSim, list[Observation]]) -> None:
    _, obs = standing
    assert obs[-1].t == pytest.approx(STAND_TIME)
    assert not obs[-1].fallen and obs[-1].fall_time is None
    assert max(math.degrees(tilt_from_quat(o.ground_truth.base_quat)) for o in obs) < 1.0  # [deg]
    drift = obs[-1].ground_truth.base_pos - obs[0].ground_truth.base_pos
    assert np.linalg.norm(drift) < 5e-3  # [m]
    assert obs[-1].ground_truth.left_contact and obs[-1].ground_truth.right_contact


def test_vertical_foot_forces_carry_the_weight(
    standing: tuple[TalosSim, list[Observation]],
) -> None:
    sim, obs = standing
    weight = sim.info.robot_mass * G
    for o in obs[len(obs) // 2 :]:
        # The sole frames are level when standing, so sole-frame z is vertical.
        fz = o.left_wrench.force[2] + o.right_wrench.force[2]
        assert fz == pytest.approx(weight, rel=0.02)
        # The F/T sensors agree with the contact forces the simulator computed.
        gt = o.ground_truth
        assert fz == pytest.approx(gt.left_sole_force[2] + gt.right_sole_force[2], rel=5e-3)


def test_imu_orientation_equals_ground_truth(standing: tuple[TalosSim, list[Observation]]) -> None:
    _, obs = standing
    for o in obs:
        # same rotation (q and -q are the same orientation)
        assert abs(float(np.dot(o.imu.quat, o.ground_truth.base_quat))) == pytest.approx(
            1.0, abs=1e-9
        )
        R = quat_to_matrix(o.imu.quat)
        np.testing.assert_allclose(R @ o.imu.gyro, o.ground_truth.base_ang_vel, atol=1e-9)


def test_accelerometer_reads_gravity_at_rest(standing: tuple[TalosSim, list[Observation]]) -> None:
    _, obs = standing
    for o in obs[-100:]:
        R = quat_to_matrix(o.imu.quat)
        np.testing.assert_allclose(R @ o.imu.acc, [0.0, 0.0, G], atol=0.05)


def test_centre_of_pressure_from_wrench_matches_contacts() -> None:
    """Lean forward on the ankles: the CoP from the F/T torque follows the contact forces."""
    sim = TalosSim(SimConfig())
    sim.reset()
    q = sim.q_nominal.copy()
    for name in ("leg_left_5_joint", "leg_right_5_joint"):
        q[sim.joint_names.index(name)] -= 0.02  # [rad] ankle pitch: lean forward
    for _ in range(200):
        obs = sim.step(q)
    assert not obs.fallen
    d, tm = sim.data, sim.talos
    force6 = np.zeros(6)
    for side, (geom, body) in enumerate(zip(tm.sole_geoms, tm.sole_bodies, strict=True)):
        moment = np.zeros(3)
        total = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            if geom in (c.geom1, c.geom2) and tm.floor_geom in (c.geom1, c.geom2):
                mujoco.mj_contactForce(sim.model, d, i, force6)
                moment += force6[0] * c.pos
                total += force6[0]
        R = d.xmat[body].reshape(3, 3)
        cop_in_sole = R.T @ (moment / total - d.xpos[body])
        w = obs.left_wrench if side == 0 else obs.right_wrench
        cop_from_wrench = np.array([-w.torque[1], w.torque[0]]) / w.force[2]
        np.testing.assert_allclose(cop_from_wrench, cop_in_sole[:2], atol=2e-3)
        assert cop_in_sole[0] > 0.01  # [m] the lean moved it to the toes


def test_commands_are_checked() -> None:
    sim = TalosSim(SimConfig())
    sim.reset()
    with pytest.raises(InvalidInputError, match="expected 32"):
        sim.step(np.zeros(5))
    bad = sim.q_nominal.copy()
    bad[3] = math.nan
    with pytest.raises(InvalidInputError, match="head_2_joint"):
        sim.step(bad)
    far = sim.q_nominal.copy()
    far[0] = sim.upper[0] + 1.0  # [rad] beyond the limit
    sim.step(far)
    assert sim.clamped_commands == 1
    assert sim.data.ctrl[0] == pytest.approx(sim.upper[0])


def test_config_refuses_bad_values_naming_the_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="control_period"):
        replace_config(SimConfig(), {"control_period": 0.0025, "timestep": 0.001})
    with pytest.raises(ConfigError, match="pendulm"):
        scenario_from_mapping({"duration": 1.0, "pendulm": {}}, "x")
    with pytest.raises(ConfigError, match=r"push\.mass"):
        scenario_from_mapping({"duration": 1.0, "push": {"mass": -1.0}}, "x")
    with pytest.raises(ConfigError, match=r"sim\.gains\.legs\.kp"):
        scenario_from_mapping({"duration": 1.0, "sim": {"gains": {"legs": {"kp": "stiff"}}}}, "x")
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: [1.0\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_scenario(bad)


def test_every_scenario_loads() -> None:
    names = ["stand", "push_light"] + [
        f"paper_push_{kind}{d}"
        for kind in ("", "scaled_")
        for d in ("front", "back", "left", "right")
    ]
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name
    assert load_scenario("push_light").push.mass == 2.0  # type: ignore[union-attr]
    scaled = load_scenario("paper_push_scaled_front").push
    assert scaled is not None and scaled.mass == pytest.approx(7.5 * 90.3 / 58.0, rel=1e-6)
    assert load_scenario("paper_push_left").push.azimuth_deg == 90.0  # type: ignore[union-attr]


def test_scenario_gain_overrides_reach_the_servos() -> None:
    scenario = scenario_from_mapping(
        {"duration": 1.0, "sim": {"gains": {"arms": {"kp": 1234.0}}}}, "override"
    )
    cfg = scenario.sim_config(SimConfig())
    assert cfg.gains.arms.kp == 1234.0
    assert cfg.gains.legs.kp == SimConfig().gains.legs.kp  # the rest untouched
    sim = TalosSim(cfg)
    for i, name in enumerate(sim.joint_names):
        kp = sim.model.actuator_gainprm[i][0]
        bias = sim.model.actuator_biasprm[i][:3]  # tau = kp q_des - kp q - kv dq
        expected = (
            1234.0 if name.startswith("arm_") else (30000.0 if name.startswith("leg_") else 3000.0)
        )
        assert kp == expected and bias[1] == -expected
        assert sim.model.dof_armature[sim.talos.dof_adr[i]] == cfg.armature

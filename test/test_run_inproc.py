"""``reactive-stepping run --transport inproc``: determinism, summary contract, video, registry."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reactive_stepping.errors import ConfigError, InvalidInputError
from sim_bridge.controllers import controller_names, make_controller, register_controller
from sim_bridge.robot.config import load_scenario
from sim_bridge.robot.observation import Observation, SimInfo
from sim_bridge.runner import simulate
from sim_bridge.summary import SUMMARY_KEYS, build_summary

pytestmark = [pytest.mark.sim]

VENV_BIN = Path(sys.prefix) / "bin"
PUSH_KEYS = {"mass", "speed", "azimuth_deg", "height", "impulse"}


def test_two_inproc_runs_are_identical() -> None:
    scenario = load_scenario("push_light").with_duration(2.3)
    a = simulate(scenario)
    b = simulate(scenario)
    sa = {k: v for k, v in a.summary.items() if k != "real_time_factor"}
    sb = {k: v for k, v in b.summary.items() if k != "real_time_factor"}
    assert sa == sb
    assert sa["push"]["contact_time"] is not None  # the run includes the blow
    np.testing.assert_array_equal(a.sim.data.qpos, b.sim.data.qpos)
    assert len(a.sim.log.frames) == len(b.sim.log.frames)
    for fa, fb in zip(a.sim.log.frames, b.sim.log.frames, strict=True):
        np.testing.assert_array_equal(fa.qpos, fb.qpos)


@pytest.mark.slow
def test_cli_writes_summary_and_video(tmp_path: Path) -> None:
    env = dict(os.environ, MUJOCO_GL="osmesa", PYOPENGL_PLATFORM="osmesa")
    out = tmp_path / "run"
    cmd = [
        str(VENV_BIN / "reactive-stepping"),
        "run",
        "--scenario",
        "stand",
        "--transport",
        "inproc",
        "--duration",
        "0.5",
        "--out",
        str(out),
        "--video",
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(summary)
    assert summary["scenario"] == "stand" and summary["transport"] == "inproc"
    assert summary["controller"] == "posture"
    assert summary["duration"] == pytest.approx(0.5)
    assert summary["fell"] is False and summary["push"] is None
    assert summary["real_time_factor"] > 0.0

    import imageio.v2 as imageio

    reader = imageio.get_reader(str(out / "run.mp4"))
    frames = list(reader.iter_data())
    fps = 30.0  # [Hz] config/sim_bridge.yaml
    assert abs(len(frames) - (0.5 * fps + 1)) <= 1
    assert frames[0].shape == (480, 640, 3)
    assert float(np.std(frames[-1])) > 5.0  # a picture, not a blank frame


def test_cli_refuses_unknown_controller(tmp_path: Path) -> None:
    cmd = [
        str(VENV_BIN / "reactive-stepping"),
        "run",
        "--scenario",
        "stand",
        "--transport",
        "inproc",
    ]
    proc = subprocess.run(
        [*cmd, "--controller", "nope", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "nope" in proc.stderr and "posture" in proc.stderr


class CrouchController:
    """Bends both knees by 0.2 rad (and compensates at hip and ankle): the base must go down."""

    def __init__(self, scenario: object = None) -> None:
        self.q = np.zeros(0)

    def reset(self, obs: Observation, info: SimInfo) -> None:
        self.q = info.q_nominal.copy()
        for side in ("left", "right"):
            names = info.joint_names
            self.q[names.index(f"leg_{side}_3_joint")] -= 0.1
            self.q[names.index(f"leg_{side}_4_joint")] += 0.2
            self.q[names.index(f"leg_{side}_5_joint")] -= 0.1

    def step(self, obs: Observation) -> np.ndarray:
        return self.q


def test_registered_controller_drives_the_robot() -> None:
    register_controller("crouch_test", CrouchController)
    assert "crouch_test" in controller_names() and "posture" in controller_names()
    scenario = load_scenario("stand").with_duration(1.0)
    crouched = simulate(scenario, "crouch_test")
    standing = simulate(scenario, "posture")
    z_crouch = crouched.sim.data.qpos[2]
    z_stand = standing.sim.data.qpos[2]
    assert z_stand - z_crouch > 0.01  # [m]
    assert not crouched.summary["fell"]
    assert crouched.summary["controller"] == "crouch_test"


def test_registry_and_summary_refuse_bad_input() -> None:
    with pytest.raises(ConfigError, match="unknown controller"):
        make_controller("does_not_exist")
    result = simulate(load_scenario("stand").with_duration(0.05))
    with pytest.raises(InvalidInputError, match="fell"):
        build_summary(
            result.sim.log,
            scenario="stand",
            transport="inproc",
            controller="posture",
            real_time_factor=1.0,
            extra={"fell": False},
        )
    extended = build_summary(
        result.sim.log,
        scenario="stand",
        transport="inproc",
        controller="posture",
        real_time_factor=1.0,
        extra={"com_tracking_rms": 0.01},
    )
    assert extended["com_tracking_rms"] == 0.01


def test_push_block_has_the_contract_keys() -> None:
    s = simulate(load_scenario("push_light").with_duration(2.1)).summary
    assert set(s["push"]) >= PUSH_KEYS
    assert s["push"]["mass"] == 2.0 and s["push"]["azimuth_deg"] == 0.0

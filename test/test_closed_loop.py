"""Closed loop with the full controller (stepper + stabilizer) in MuJoCo, both transports.

Reduced forms of the walking scenarios (a few steps instead of 20, 0.6 m instead
of 2 m, product defaults: trunk-error feedback on, config/*.yaml gains): no fall,
the COG tracks its reference (RMS < 2 cm), every planned step is taken, the walk
ends near its target, and ``ros`` (three processes, lockstep) agrees with
``inproc``. Also the evaluation figures of :mod:`sim_bridge.evaluation` against
hand-computed geometry.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from reactive_stepping.reference import FootReference, Reference, TrunkError
from reactive_stepping.types import Support
from sim_bridge.evaluation import (
    EvaluationLog,
    EvaluationSettings,
    convex_hull,
    distance_outside,
    evaluate,
    recovery_time,
    zmp_inside_support,
)
from sim_bridge.robot.config import Scenario, scenario_from_mapping
from sim_bridge.runner import simulate

pytestmark = [pytest.mark.sim, pytest.mark.slow]

CLI = str(Path(sys.prefix) / "bin" / "reactive-stepping")
COM_RMS_LIMIT = 0.02  # [m] COG tracking bound
WALK_TARGET_TOLERANCE = 0.10  # [m] walk end point tolerance
RUN_TIMEOUT = 240.0  # [s] wall
N_STEPS = 4  # landings of the reduced step-in-place / walk
STEP_LENGTH = 0.2  # [m]
WALK_DISTANCE = 0.6  # [m] -> 4 landings, the last one closing the feet
DURATION = 5.0  # [s] 0.7 s initial DS + 4 x 0.8 s + final DS 0.1 s + settle 1 s
GAIT_TIMING = {"gait": {"single_support_duration": 0.7, "double_support_duration": 0.1}}
SETTINGS = EvaluationSettings(
    position_threshold=0.02, velocity_threshold=0.05, foot_length=0.2, foot_width=0.1,
    reactive=True,
)


def step_in_place_doc() -> dict:
    return {
        "name": "step_in_place_short",
        "duration": DURATION,
        "controller": "full",
        "gait": {"n_steps": N_STEPS, "step_length": 0.0, "stepper": GAIT_TIMING},
    }


def walk_doc() -> dict:
    return {
        "name": "walk_short",
        "duration": DURATION + 0.5,
        "controller": "full",
        "gait": {"distance": WALK_DISTANCE, "step_length": STEP_LENGTH, "stepper": GAIT_TIMING},
    }


def scenario(doc: dict) -> Scenario:
    return scenario_from_mapping(doc, doc["name"])


def run_cli(env: dict[str, str], scenario_file: Path, out: Path, transport: str) -> dict:
    cmd = [CLI, "run", "--scenario", str(scenario_file), "--controller", "full",
           "--transport", transport, "--out", str(out)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary: dict = json.loads((out / "summary.json").read_text())
    return summary


def assert_walked(summary: dict, steps: int, distance: float) -> None:
    assert summary["fell"] is False, summary
    assert summary["com_tracking_rms"] < COM_RMS_LIMIT, summary["com_tracking_rms"]
    assert summary["steps_taken"] >= steps  # every planned landing (disturbed walks add some)
    assert abs(summary["distance_travelled"] - distance) < WALK_TARGET_TOLERANCE
    assert summary["reactive"] is True
    assert summary["time_to_recover"] is None  # no push


# --------------------------------------------------------------------------- evaluation


def _reference(zmp: tuple[float, float], support: Support, contact: tuple[bool, bool]) -> Reference:
    left = FootReference(position=np.array([0.0, 0.1, 0.0]), in_contact=contact[0])
    right = FootReference(position=np.array([0.0, -0.1, 0.0]), in_contact=contact[1])
    return Reference(zmp=np.array([zmp[0], zmp[1], 0.0]), left_foot=left, right_foot=right,
                     support=support)


def test_support_polygon_geometry() -> None:
    square = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float))
    assert len(square) == 4  # the inner point is not a vertex
    assert distance_outside(np.array([0.5, 0.5]), square) == pytest.approx(-0.5)
    assert distance_outside(np.array([1.25, 0.5]), square) == pytest.approx(0.25)
    double = ((0.0, 0.1, 0.0), (0.0, -0.1, 0.0))
    # Between the feet: inside the hull of both soles, outside either sole alone.
    assert zmp_inside_support(np.zeros(3), double, SETTINGS)
    assert not zmp_inside_support(np.zeros(3), double[:1], SETTINGS)
    # A yawed sole: its corner (0.1, 0.05) rotated by 90 deg is (-0.05, 0.1).
    yawed = ((0.0, 0.0, math.pi / 2),)
    assert zmp_inside_support(np.array([-0.049, 0.099, 0.0]), yawed, SETTINGS)
    assert not zmp_inside_support(np.array([0.09, 0.0, 0.0]), yawed, SETTINGS)


def test_recovery_needs_one_second_of_steady_ticks() -> None:
    dt = 0.005  # [s]
    t = np.arange(0.0, 6.0, dt)
    steady = np.ones_like(t, dtype=bool)
    steady[(t >= 2.0) & (t < 3.2)] = False
    steady[(t >= 3.5) & (t < 3.6)] = False  # a relapse restarts the 1 s window
    assert recovery_time(t, steady, impact_time=2.0) == pytest.approx(1.6, abs=1e-9)
    assert recovery_time(t, steady, impact_time=5.5) is None  # window would end after the run


def test_evaluate_from_rows() -> None:
    log = EvaluationLog()
    dt = 0.005  # [s]
    for k in range(600):  # 3 s: the 1 s recovery window fits
        t = k * dt
        support = Support.LEFT if 100 <= k < 240 else Support.DOUBLE
        ref = _reference((0.0, 0.0), support, (True, True))
        ref.com_position = np.array([0.0, 0.0, 0.87])
        com_true = np.array([0.003, 0.004, 0.86])  # 5 mm horizontal error
        error = TrunkError(np.array([0.03 if k < 250 else 0.0, 0.0, 0.0]), np.zeros(3), t)
        log.append(t, ref, com_true, np.array([0.01 * t, 0.0, 1.0]), error)
        log.add_stepper_counters(t, 1 if t < 1.5 else 2, 0.03 if t < 1.5 else 0.07)
    out = evaluate(log, SETTINGS, impact_time=0.5, fall_time=None)
    assert out["com_tracking_rms"] == pytest.approx(0.005)
    assert out["steps_taken"] == 1
    assert out["distance_travelled"] == pytest.approx(0.01 * 599 * dt)
    assert out["footsteps_modified"] == {"count": 2, "largest_change": 0.07}
    assert out["time_to_recover"] == pytest.approx(250 * dt - 0.5)
    fell = evaluate(log, SETTINGS, impact_time=0.5, fall_time=1.0)
    assert fell["time_to_recover"] is None
    assert fell["steps_taken"] == 0  # the landing at 1.2 s came after the fall at 1.0 s
    assert fell["com_tracking_rms"] == pytest.approx(0.005)
    assert fell["footsteps_modified"] == {"count": 1, "largest_change": 0.03}  # at the fall


# --------------------------------------------------------------------------- closed loop


def test_inproc_steps_in_place_and_walks() -> None:
    steps = simulate(scenario(step_in_place_doc())).summary
    assert_walked(steps, N_STEPS, 0.0)
    walk = simulate(scenario(walk_doc())).summary
    assert_walked(walk, N_STEPS, WALK_DISTANCE)


def test_ros_three_processes_step_in_place_like_inproc(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    doc = step_in_place_doc()
    scenario_file = tmp_path / "step_in_place_short.yaml"
    scenario_file.write_text(yaml.safe_dump(doc))
    ros = run_cli(ros_env, scenario_file, tmp_path / "ros", "ros")
    inproc = simulate(scenario(doc)).summary
    for s in (ros, inproc):
        assert_walked(s, N_STEPS, 0.0)
    # Three processes over topics in lockstep: every tick answered, none held or clamped.
    ticks = round(DURATION / 5e-3)
    assert ros["ticks"] == ticks
    assert ros["commands"]["applied"] == ticks and ros["commands"]["timeouts"] == 0
    assert ros["commands"]["refused"] == 0 and ros["commands"]["clamped"] == 0
    assert ros["recording"]["lost"] == 0
    for log in ("planner_node.log", "stabilizer_node.log", "sim_bridge_node.log"):
        assert (tmp_path / "ros" / log).exists()
    # Same outcome and figures within what the transport's tick alignment explains.
    assert abs(ros["com_tracking_rms"] - inproc["com_tracking_rms"]) < 0.005
    assert abs(ros["max_tilt_deg"] - inproc["max_tilt_deg"]) < 2.0
    assert ros["real_time_factor"] > 0.0

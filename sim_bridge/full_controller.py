"""The ``full`` controller for in-process runs: reactive stepper + stabilizer, one loop.

Per control period (the same core objects the ROS nodes run, without topics):

1. the observation's sensors (joint encoders, IMU, sole F/T — never ground
   truth) are converted to :mod:`reactive_stepping.wholebody.estimator` conventions;
2. the :class:`~reactive_stepping.stepping.stepper.ReactiveStepper` re-plans from the
   previous tick's trunk error (desired − measured, eqs. 37–38) and gives the
   :class:`~reactive_stepping.reference.Reference` of this tick;
3. the :class:`~reactive_stepping.wholebody.stabilizer.Stabilizer` estimates the state,
   closes the balance loop and solves the whole-body IK -> joint command.

Scenario ``gait`` section (all optional; absent -> stand)::

    gait:
      n_steps: 20          # landings; 0 = stand (on-demand steps still react to pushes)
      step_length: 0.0     # [m] forward distance between successive feet
      distance: 2.0        # [m] alternative to n_steps: walk this far with step_length
      stepper: {...}       # StepperConfig overrides, nested or dotted (gait.step_width, ...)
      stabilizer: {...}    # StabilizerConfig overrides on top of config/stabilizer.yaml
      trunk_error_feedback: true  # feed the measured trunk error to the stepper (eqs. 37-38);
                                  # false: the nominal plan only (no reactive compensation)

Scenario top-level ``reactive: true|false`` (default true; ``reactive-stepping run
--reactive on|off`` sets it, :func:`with_reactive`): false is the planner's
``stepping.fixed_footsteps`` mode and the only thing that differs between the
two arms of the A/B (:func:`stepper_config_of` applies it here and, through the
planner's parameter file, in :mod:`sim_bridge.ros.full_ros`).

Ground truth is read only for the evaluation log (:attr:`FullController.evaluation`,
figures defined in :mod:`sim_bridge.evaluation`), never fed back.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from reactive_stepping.errors import ConfigError
from reactive_stepping.params import (
    config_from_mapping,
    flatten_mapping,
    load_config,
    replace_config,
)
from reactive_stepping.reference import Reference, TrunkError
from reactive_stepping.resources import config_path
from reactive_stepping.stepping.config import StepperConfig, WalkCommand
from reactive_stepping.stepping.stepper import ReactiveStepper
from reactive_stepping.types import Side
from reactive_stepping.wholebody.estimator import ImuSample, WrenchSample
from reactive_stepping.wholebody.robot_model import RobotModel, load_talos
from reactive_stepping.wholebody.stabilizer import Stabilizer, StabilizerConfig
from sim_bridge.evaluation import EvaluationLog, EvaluationSettings, settings_from_stepper
from sim_bridge.robot.observation import Observation, SimInfo

LOG = logging.getLogger(__name__)

STABILIZER_NODE = "stabilizer_node"
GAIT_KEYS = ("n_steps", "step_length", "distance", "stepper", "stabilizer", "trunk_error_feedback")
REACTIVE_KEY = "reactive"  # scenario top-level section: footstep modification on/off


def scenario_reactive(scenario: Any) -> bool:
    """The scenario's ``reactive`` flag (absent: true)."""
    sections: Mapping[str, Any] = getattr(scenario, "sections", None) or {}
    value = sections.get(REACTIVE_KEY, True)
    if not isinstance(value, bool):
        raise ConfigError(REACTIVE_KEY, value, "expected true or false")
    return value


def with_reactive(scenario: Any, reactive: bool | None) -> Any:
    """A copy of ``scenario`` with ``reactive`` set (None: unchanged)."""
    if reactive is None:
        return scenario
    sections = dict(getattr(scenario, "sections", None) or {})
    sections[REACTIVE_KEY] = bool(reactive)
    return dataclasses.replace(scenario, sections=sections)


def stepper_overrides_of(scenario: Any) -> dict[str, Any]:
    """Dotted StepperConfig overrides of a scenario: ``gait.stepper`` + the reactive flag."""
    gait: Mapping[str, Any] = dict(getattr(scenario, "gait", None) or {})
    overrides = flatten_mapping(dict(gait.get("stepper") or {}))
    overrides["stepping.fixed_footsteps"] = not scenario_reactive(scenario)
    return overrides


def with_stepper_overrides(scenario: Any, overrides: Mapping[str, Any]) -> Any:
    """A copy of ``scenario`` with dotted StepperConfig ``overrides`` on its ``gait.stepper``.

    Validated at once (an unknown key or a bad value raises ConfigError naming it);
    both transports then use them (in-process: :func:`stepper_config_of`; ROS: the
    planner's parameter file).
    """
    if not overrides:
        return scenario
    gait = dict(getattr(scenario, "gait", None) or {})
    merged = {**flatten_mapping(dict(gait.get("stepper") or {})), **dict(overrides)}
    config_from_mapping(StepperConfig, merged)  # refuse bad keys before anything runs
    gait["stepper"] = merged  # dotted keys: read back through flatten_mapping
    return dataclasses.replace(scenario, gait=gait)


def half_sitting_stance(robot: RobotModel) -> tuple[np.ndarray, dict[Side, np.ndarray], float]:
    """COM [m], sole positions [m] and COG height above the soles [m] of half-sitting.

    The controller's world frame: half-sitting with the base above the origin (the
    pose the bridge spawns the robot in), so the initial soles are known.
    """
    data = robot.model.createData()
    q0 = robot.q_half_sitting
    pin.framesForwardKinematics(robot.model, data, q0)
    com = np.array(pin.centerOfMass(robot.model, data, q0), dtype=float)
    feet = {s: np.array(data.oMf[robot.sole_frame_id[s]].translation, dtype=float) for s in Side}
    sole_z = 0.5 * float(feet[Side.LEFT][2] + feet[Side.RIGHT][2])
    return com, feet, float(com[2]) - sole_z


def stepper_config_of(scenario: Any, com_height: float | None = None) -> StepperConfig:
    """The StepperConfig both transports run for ``scenario``.

    ``com_height`` [m]: the LIPM height z~ (eq. 3) from the robot's half-sitting
    COG (:func:`half_sitting_stance`), unless the scenario sets one; None keeps the
    configured one.
    """
    overrides = stepper_overrides_of(scenario)
    if com_height is not None and "gait.com_height" not in overrides:
        overrides["gait.com_height"] = com_height
    return config_from_mapping(StepperConfig, overrides)


def load_stabilizer_config(overrides: Mapping[str, Any] | None = None) -> StabilizerConfig:
    """``config/stabilizer.yaml`` (section ``stabilizer_node``) with optional overrides."""
    cfg = load_config(StabilizerConfig, config_path("stabilizer.yaml"), STABILIZER_NODE)
    return replace_config(cfg, overrides) if overrides else cfg


def walk_from_gait(gait: Mapping[str, Any] | None) -> WalkCommand | None:
    """The walk a scenario's ``gait`` section asks for (None: stand)."""
    if not gait:
        return None
    for key in gait:
        if key not in GAIT_KEYS:
            raise ConfigError(f"gait.{key}", gait[key], f"unknown key (known: {list(GAIT_KEYS)})")
    step_length = float(gait.get("step_length", 0.0))
    if not math.isfinite(step_length) or abs(step_length) > 0.6:
        raise ConfigError("gait.step_length", step_length, "must be finite, |value| <= 0.6 [m]")
    if "distance" in gait:
        return WalkCommand.to_distance(float(gait["distance"]), step_length)
    n_steps = gait.get("n_steps", 0)
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 0:
        raise ConfigError("gait.n_steps", n_steps, "expected an integer >= 0")
    return WalkCommand(n_steps, step_length) if n_steps > 0 else None


class FullController:
    """ReactiveStepper + Stabilizer behind the in-process ``Controller`` protocol."""

    def __init__(self, scenario: Any = None) -> None:
        gait: Mapping[str, Any] = dict(getattr(scenario, "gait", None) or {})
        self.walk = walk_from_gait(gait)
        self.robot: RobotModel = load_talos()
        self.stabilizer = Stabilizer(self.robot, load_stabilizer_config(gait.get("stabilizer")))
        self._com0, self._feet0, com_height = half_sitting_stance(self.robot)
        stepper_cfg = stepper_config_of(scenario, com_height)
        self.reactive = not stepper_cfg.stepping.fixed_footsteps
        self.stepper = ReactiveStepper(stepper_cfg)
        self.evaluation = EvaluationLog()
        self.evaluation_settings: EvaluationSettings = settings_from_stepper(
            stepper_cfg, self.reactive
        )
        self._to_model: np.ndarray | None = None  # sim order -> model order
        self._to_sim: np.ndarray | None = None  # model order -> sim order
        self._trunk_error: TrunkError | None = None
        self.last_reference: Reference | None = None
        feedback = gait.get("trunk_error_feedback", True)
        if not isinstance(feedback, bool):
            raise ConfigError("gait.trunk_error_feedback", feedback, "expected true or false")
        self.feedback_trunk_error = feedback

    def reset(self, obs: Observation, info: SimInfo) -> None:
        """Map the joint order, start the stepper at the half-sitting stance."""
        robot = self.robot
        self._to_sim = np.array([robot.joint_index(n) for n in info.joint_names], dtype=int)
        to_model = np.empty(robot.n_joints, dtype=int)
        to_model[self._to_sim] = np.arange(len(info.joint_names))
        if len(info.joint_names) != robot.n_joints:
            raise ConfigError("joint_names", len(info.joint_names), f"expected {robot.n_joints}")
        self._to_model = to_model
        com, feet = self._com0, self._feet0
        self.stepper.reset(obs.t, com, (feet[Side.LEFT], 0.0), (feet[Side.RIGHT], 0.0), self.walk)
        self._trunk_error = None
        self.evaluation = EvaluationLog()

    def step(self, obs: Observation) -> np.ndarray:
        """Joint command [rad] in the simulator's joint order."""
        if self._to_model is None or self._to_sim is None:
            raise ConfigError("controller", "full", "step() before reset()")
        ref = self.stepper.update(obs.t, self._trunk_error if self.feedback_trunk_error else None)
        self.last_reference = ref
        q = obs.q[self._to_model]
        dq = obs.dq[self._to_model]
        w, x, y, z = obs.imu.quat
        imu = ImuSample(np.array([x, y, z, w]), obs.imu.gyro, obs.imu.acc)
        left = WrenchSample(obs.left_wrench.force, obs.left_wrench.torque)
        right = WrenchSample(obs.right_wrench.force, obs.right_wrench.torque)
        out = self.stabilizer.update(obs.t, q, dq, imu, left, right, ref)
        self._trunk_error = out.trunk_error
        # Evaluation only (never fed back): the same row the ROS runner reads from run.mcap.
        gt = obs.ground_truth
        self.evaluation.append(obs.t, ref, gt.com, gt.base_pos, out.trunk_error)
        stats = self.stepper.stats
        self.evaluation.add_stepper_counters(
            obs.t, stats.footsteps_modified, stats.largest_footstep_change
        )
        return out.q_des[self._to_sim]

    def summary_extra(self) -> dict[str, Any]:
        """Controller counters for ``summary.json`` (evaluation figures: the runner)."""
        return {
            "stabilizer": {
                k: v for k, v in self.stabilizer.counters.items() if isinstance(v, (int, float))
            },
        }

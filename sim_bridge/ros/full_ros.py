"""The ``full`` controller for ``--transport ros``: ``planner_node`` + ``stabilizer_node``.

The same core objects as the in-process :class:`~sim_bridge.full_controller.FullController`,
as two processes over topics in lockstep with ``sim_bridge_node``: the bridge
publishes the sensors of tick k, ``stabilizer_node`` answers with the command
stamped t_k (using the latest ``/reference``) and publishes ``/trunk_error``,
which ``planner_node`` folds into its next plan (eqs. 37–38).

Both nodes get a parameter file written next to the run (``DIR/planner_params.yaml``,
``DIR/stabilizer_params.yaml``) from the scenario's ``gait`` section (schema in
:mod:`sim_bridge.full_controller`): the initial stance is Talos' half-sitting
as the bridge spawns it (base above the world origin), the walk is
``walk.n_steps`` / ``walk.step_length``, ``gait.stepper`` overrides go to the
planner, ``gait.stabilizer`` overrides to the stabilizer, and
``trunk_error_feedback: false`` becomes ``compensation.enabled: false``, and the
scenario's ``reactive: false`` (``run --reactive off``) becomes
``stepping.fixed_footsteps: true`` — through the same
:func:`~sim_bridge.full_controller.stepper_overrides_of` as in-process. The planner
publishes ``/diagnostics`` every :data:`PLANNER_DIAGNOSTICS_PERIOD` so the
footstep counters the runner reads from the recording are at most that old.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from reactive_stepping.params import flatten_mapping
from reactive_stepping.types import Side
from reactive_stepping.wholebody.robot_model import load_talos
from sim_bridge.evaluation import settings_from_stepper
from sim_bridge.full_controller import (
    half_sitting_stance,
    stepper_config_of,
    stepper_overrides_of,
    walk_from_gait,
    with_reactive,
)
from sim_bridge.ros.runner import LOCKSTEP_COMMAND_TIMEOUT, ControllerPlan, NodeSpec, RunContext

PLANNER_NODE = "planner_node"
STABILIZER_NODE = "stabilizer_node"
NODE_ARGS = ("--ros-args", "-p", "use_sim_time:=true")
PLANNER_DIAGNOSTICS_PERIOD = 0.1  # [s] simulated time between the planner's /diagnostics
LOCKSTEP_WAIT = 0.5 * LOCKSTEP_COMMAND_TIMEOUT  # [s] wall: a node gives up before the bridge
# Lockstep with the planner too: the sensors of t_k go out once the reference of t_k is;
# /clock moves on once the trunk error of t_k is out (as in-process).
LOCKSTEP_BRIDGE_PARAMS = {
    "lockstep_reference_topic": "/reference/com",
    "lockstep_feedback_topic": "/trunk_error",
}


def _plain(value: Any) -> Any:
    """YAML-safe value (tuples -> lists, numpy scalars -> float)."""
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item"):
        return value.item()
    return value


def planner_parameters(scenario: Any) -> dict[str, Any]:
    """``planner_node`` parameters of a scenario (its ``gait`` section and ``reactive`` flag)."""
    gait: Mapping[str, Any] = dict(scenario.gait or {})
    com, feet, com_height = half_sitting_stance(load_talos())
    params: dict[str, Any] = {
        "initial.com_xy": [float(com[0]), float(com[1])],
        "initial.left_foot_position": [float(v) for v in feet[Side.LEFT]],
        "initial.right_foot_position": [float(v) for v in feet[Side.RIGHT]],
        "gait.com_height": com_height,
        "diagnostics_period": PLANNER_DIAGNOSTICS_PERIOD,
        # Lockstep: one tick per /clock from t = 0, after the previous tick's trunk error.
        "trigger": "clock",
        "feedback_wait": LOCKSTEP_WAIT,
    }
    walk = walk_from_gait(gait)
    if walk is not None:
        params["walk.n_steps"] = walk.n_steps
        if walk.step_length is not None:
            params["walk.step_length"] = float(walk.step_length)
    for key, value in stepper_overrides_of(scenario).items():
        params[key] = _plain(value)
    # z~ exactly as the in-process controller's stepper_config_of(scenario, com_height).
    params["gait.com_height"] = stepper_config_of(scenario, com_height).gait.com_height
    if gait.get("trunk_error_feedback", True) is False:
        params["compensation.enabled"] = False
    return params


def _write(path: Path, node: str, params: Mapping[str, Any]) -> Path:
    path.write_text(yaml.safe_dump({node: {"ros__parameters": dict(params)}}, sort_keys=False))
    return path


def stabilizer_parameters(scenario: Any) -> dict[str, Any]:
    """``stabilizer_node`` parameters of a scenario (its ``gait.stabilizer`` overrides)."""
    gait: Mapping[str, Any] = dict(scenario.gait or {})
    overrides = flatten_mapping(dict(gait.get("stabilizer") or {}))
    return {
        # Lockstep: each sensor tick runs on the reference of its own stamp.
        "reference_sync": True,
        "reference_wait": LOCKSTEP_WAIT,  # [s] wall
        **{k: _plain(v) for k, v in overrides.items()},
    }


def write_node_parameters(
    scenario: Any, out_dir: Path, reactive: bool | None = None
) -> tuple[Path, Path]:
    """Write ``out_dir/{planner,stabilizer}_params.yaml`` for ``scenario``; their paths.

    The files ``run --transport ros`` hands to the two nodes, also used by
    ``launch/push_recovery.launch.py`` (on top of ``config/*.yaml``). ``reactive``:
    None keeps the scenario's, else on (True) or fixed footsteps (False).
    """
    scenario = with_reactive(scenario, reactive)
    planner = planner_parameters(scenario)  # refuses a bad gait section: nothing written
    stabilizer = stabilizer_parameters(scenario)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return (
        _write(out_dir / "planner_params.yaml", PLANNER_NODE, planner),
        _write(out_dir / "stabilizer_params.yaml", STABILIZER_NODE, stabilizer),
    )


def full_plan(ctx: RunContext) -> ControllerPlan:
    """Processes and parameters of the ``full`` controller for one run."""
    planner_file, stabilizer_file = write_node_parameters(ctx.scenario, ctx.out_dir)
    stepper_cfg = stepper_config_of(ctx.scenario, half_sitting_stance(load_talos())[2])
    return ControllerPlan(
        nodes=(
            NodeSpec(PLANNER_NODE, (*NODE_ARGS, "--params-file", str(planner_file))),
            NodeSpec(STABILIZER_NODE, (*NODE_ARGS, "--params-file", str(stabilizer_file))),
        ),
        record_topics=(
            "/reference",
            "/reference/com",
            "/joint_commands",
            "/trunk_error",
            "/stabilizer/com",
            "/stabilizer/zmp",
        ),
        # Listened to by a node and the recorder before tick 0 (/reference/com: the bridge).
        subscribes=(
            "/joint_states", "/imu", "/left_foot/wrench", "/right_foot/wrench", "/reference/com",
            "/reference", "/trunk_error",
        ),
        hold_without_controller=False,
        # Each node sees the publishers of what it waits on at every tick.
        ready_topics=(f"/{PLANNER_NODE}/lockstep_ready", f"/{STABILIZER_NODE}/lockstep_ready"),
        bridge_params=LOCKSTEP_BRIDGE_PARAMS,
        evaluation=settings_from_stepper(stepper_cfg, not stepper_cfg.stepping.fixed_footsteps),
    )

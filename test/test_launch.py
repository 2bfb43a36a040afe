"""The launch file parses and names only executables that setup.py installs."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def _console_scripts() -> set[str]:
    tree = ast.parse((REPO / "setup.py").read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and " = " in node.value:
            names.add(node.value.split(" = ")[0].strip())
    return names


def _node_calls(tree: ast.AST) -> list[ast.Call]:
    return [
        n for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Node"
    ]


def test_launch_file_names_installed_executables() -> None:
    files = sorted((REPO / "launch").glob("*.launch.py"))
    assert files, "no launch file"
    scripts = _console_scripts()
    for f in files:
        tree = ast.parse(f.read_text(), filename=str(f))  # parses
        funcs = [n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
        assert "generate_launch_description" in funcs
        calls = _node_calls(tree)
        assert calls, f"{f.name} starts no node"
        executables = []
        for call in calls:
            kw = {k.arg: k.value for k in call.keywords}
            assert isinstance(kw["package"], (ast.Constant, ast.Name))
            exe = kw["executable"]
            assert isinstance(exe, ast.Constant), "executable must be a literal"
            executables.append(exe.value)
        assert set(executables) <= scripts, f"not installed: {set(executables) - scripts}"
        assert {"sim_bridge_node", "planner_node", "stabilizer_node"} <= set(executables)


def test_launch_file_parameter_files_exist() -> None:
    text = (REPO / "launch" / "push_recovery.launch.py").read_text()
    for name in ("planner.yaml", "stabilizer.yaml", "sim_bridge.yaml"):
        assert name in text
        assert (REPO / "config" / name).is_file(), f"config/{name} missing"


def test_launch_file_hands_the_nodes_the_scenario_parameter_files() -> None:
    """The launch writes the same node parameters as ``run --transport ros`` (OpaqueFunction)."""
    text = (REPO / "launch" / "push_recovery.launch.py").read_text()
    tree = ast.parse(text)
    called = {
        getattr(n.func, "id", None) for n in ast.walk(tree) if isinstance(n, ast.Call)
    }
    assert {"write_node_parameters", "OpaqueFunction"} <= called
    assert "LOCKSTEP_BRIDGE_PARAMS" in text


@pytest.mark.parametrize("reactive", [True, False])
def test_scenario_parameter_files_give_the_nodes_the_inproc_configuration(
    tmp_path: Path, reactive: bool
) -> None:
    """Planner and stabilizer loading the files get the in-process controller's configs."""
    from reactive_stepping.ros.planner_node import load_planner_node_config
    from reactive_stepping.ros.stabilizer_node import load_node_config
    from reactive_stepping.types import Side
    from reactive_stepping.wholebody.robot_model import load_talos
    from sim_bridge.full_controller import (
        half_sitting_stance,
        load_stabilizer_config,
        stepper_config_of,
        walk_from_gait,
        with_reactive,
    )
    from sim_bridge.robot.config import load_scenario
    from sim_bridge.ros.full_ros import write_node_parameters

    scenario = load_scenario("paper_push_right")
    planner_file, stabilizer_file = write_node_parameters(scenario, tmp_path, reactive)
    node_cfg, stepper_cfg, _ = load_planner_node_config(
        [REPO / "config" / "planner.yaml", planner_file]
    )
    _, com_height = half_sitting_stance(load_talos())[1:]
    expected = stepper_config_of(with_reactive(scenario, reactive), com_height)
    assert stepper_cfg == expected
    assert stepper_cfg.stepping.fixed_footsteps is (not reactive)
    assert stepper_cfg.swing.apex_time_fraction == 0.8  # the scenario's, not the default 0.5
    walk = walk_from_gait(scenario.gait)
    assert walk is not None and node_cfg.walk.n_steps == walk.n_steps
    assert node_cfg.trigger == "clock"  # lockstep, as run --transport ros
    _, feet, _ = half_sitting_stance(load_talos())
    assert node_cfg.initial.left_foot_position == pytest.approx(tuple(feet[Side.LEFT]))
    stab_node_cfg, stab_cfg, _ = load_node_config([stabilizer_file])
    assert stab_node_cfg.reference_sync is True
    assert stab_cfg == load_stabilizer_config(scenario.gait.get("stabilizer"))

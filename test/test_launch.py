"""The launch file parses and names only executables that setup.py installs."""

from __future__ import annotations

import ast
from pathlib import Path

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

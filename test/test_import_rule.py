"""The architecture as a rule: the core never imports the ROS layer, ROS messages or MuJoCo.

Every module's imports are read with :mod:`ast` (nothing is imported), including
imports inside functions, so a lazy ``import rclpy`` in the core fails too.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# The core of reactive_stepping: the math, the whole-body controller, recording and the shared
# basics (top-level modules). The ROS layer (reactive_stepping/ros), the CLI and the benchmarks
# are the only other subpackages.
CORE_SUBPACKAGES = ("planning", "footstep", "stepping", "wholebody", "recording")
NON_CORE = ("ros", "cli", "bench")

# Importing any of these from the core breaks the rule.
ROS_ROOTS = ("rclpy", "rosidl_runtime_py", "rosgraph_msgs", "builtin_interfaces", "launch")
FORBIDDEN_IN_CORE = (*ROS_ROOTS, "mujoco", "sim_bridge", "reactive_stepping.ros")
# The simulated robot may use MuJoCo but never rclpy or the ROS layers.
FORBIDDEN_IN_SIM_ROBOT = (*ROS_ROOTS, "reactive_stepping.ros", "sim_bridge.ros")


@dataclass(frozen=True)
class Import:
    """One imported module name, where it is imported."""

    module: str  # the importing module's path, relative to the repository
    line: int
    name: str  # the dotted name imported


def imports_of(path: Path) -> Iterator[Import]:
    """Every absolute module name ``path`` imports (``from a.b import c`` gives ``a.b`` and
    ``a.b.c``, since ``c`` may be a module)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = str(path.relative_to(REPO))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(rel, node.lineno, alias.name)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield Import(rel, node.lineno, node.module)
            for alias in node.names:
                yield Import(rel, node.lineno, f"{node.module}.{alias.name}")


def _is_forbidden(name: str, forbidden: tuple[str, ...]) -> bool:
    root = name.split(".", 1)[0]
    if root.endswith("_msgs") or root.endswith("_srvs"):
        return True
    return any(name == f or name.startswith(f + ".") for f in forbidden)


def violations(files: list[Path], forbidden: tuple[str, ...]) -> list[str]:
    """``module:line imports name`` for every forbidden import in ``files``."""
    found = {
        f"{imp.module}:{imp.line} imports {imp.name}"
        for path in files
        for imp in imports_of(path)
        if _is_forbidden(imp.name, forbidden)
    }
    return sorted(found)


def core_files() -> list[Path]:
    """The core's modules: the core subpackages and the top-level shared basics."""
    package = REPO / "reactive_stepping"
    files = sorted(package.glob("*.py"))
    for sub in CORE_SUBPACKAGES:
        files += sorted((package / sub).rglob("*.py"))
    return files


def test_every_subpackage_is_classified() -> None:
    """A new subpackage must be declared core or not, so the rule cannot be bypassed."""
    subpackages = {p.parent.name for p in (REPO / "reactive_stepping").glob("*/__init__.py")}
    assert subpackages == set(CORE_SUBPACKAGES) | set(NON_CORE)


def test_the_core_imports_no_ros_no_mujoco_no_sim_bridge() -> None:
    files = core_files()
    assert len(files) > 20  # the rule reads the real tree
    bad = violations(files, FORBIDDEN_IN_CORE)
    assert not bad, "the core must not import ROS, MuJoCo or sim_bridge:\n" + "\n".join(bad)


def test_the_simulated_robot_imports_no_rclpy() -> None:
    files = sorted((REPO / "sim_bridge" / "robot").rglob("*.py"))
    assert files
    bad = violations(files, FORBIDDEN_IN_SIM_ROBOT)
    assert not bad, "sim_bridge.robot must not import rclpy or a ROS layer:\n" + "\n".join(bad)


def test_the_ros_layer_is_the_only_place_rclpy_is_imported() -> None:
    """Outside reactive_stepping/ros and sim_bridge/ros, only the CLI may reach rclpy (lazily,
    through the ROS layer's own modules)."""
    package = REPO / "reactive_stepping"
    outside = [
        p
        for p in sorted(package.rglob("*.py")) + sorted((REPO / "sim_bridge").rglob("*.py"))
        if "ros" not in p.relative_to(REPO).parts[:2]
    ]
    bad = [v for v in violations(outside, ("rclpy",)) if not v.startswith("reactive_stepping/cli")]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize(
    "source, expected",
    [
        ("import rclpy\n", "imports rclpy"),
        ("from geometry_msgs.msg import Point\n", "imports geometry_msgs.msg"),
        ("def f():\n    import mujoco\n", "imports mujoco"),
        ("from reactive_stepping.ros import messages\n", "imports reactive_stepping.ros"),
        ("from sim_bridge.robot.sim import TalosSim\n", "imports sim_bridge.robot.sim"),
    ],
)
def test_the_rule_names_the_module_and_the_import(
    tmp_path: Path, source: str, expected: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The checker itself: a planted import is found, with its module and line."""
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    planted = tmp_path / "reactive_stepping" / "planning" / "planted.py"
    planted.parent.mkdir(parents=True)
    planted.write_text(source)
    bad = violations([planted], FORBIDDEN_IN_CORE)
    assert bad and bad[0].startswith("reactive_stepping/planning/planted.py:")
    assert expected in bad[0]

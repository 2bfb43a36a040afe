"""The package builds with colcon (ament_python) into the install layout ROS users expect."""

from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
EXECUTABLES = (
    "reactive-stepping", "planner_node", "stabilizer_node", "sim_bridge_node", "recorder_node"
)


@pytest.fixture(scope="module")
def install_tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("colcon")
    colcon = Path(sys.prefix) / "bin" / "colcon"
    proc = subprocess.run(
        [
            str(colcon), "--log-base", str(work / "log"), "build",
            "--paths", str(REPO),
            "--build-base", str(work / "build"),
            "--install-base", str(work / "install"),
        ],
        cwd=work, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return work / "install" / "reactive_stepping"


def test_executables_installed_in_lib(install_tree: Path) -> None:
    for exe in EXECUTABLES:
        path = install_tree / "lib" / "reactive_stepping" / exe
        assert path.is_file(), f"missing {path}"
        assert os.access(path, os.X_OK)


def test_ament_index_marker_and_share(install_tree: Path) -> None:
    index = install_tree / "share" / "ament_index" / "resource_index"
    marker = index / "packages" / "reactive_stepping"
    assert marker.is_file()
    share = install_tree / "share" / "reactive_stepping"
    assert (share / "package.xml").is_file()
    src_configs = sorted(p.name for p in (REPO / "config").glob("*.yaml"))
    assert src_configs, "the source tree has no config/*.yaml"
    assert sorted(p.name for p in (share / "config").glob("*.yaml")) == src_configs
    src_scenarios = sorted(p.name for p in (REPO / "config" / "scenarios").glob("*.yaml"))
    inst_scenarios = sorted(p.name for p in (share / "config" / "scenarios").glob("*.yaml"))
    assert inst_scenarios == src_scenarios


def test_ament_index_finds_the_share_directory(install_tree: Path) -> None:
    env = dict(os.environ, AMENT_PREFIX_PATH=str(install_tree))
    code = (
        "from ament_index_python.packages import get_package_share_directory as g;"
        "print(g('reactive_stepping'))"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()) == install_tree / "share" / "reactive_stepping"


def test_installed_cli_runs(install_tree: Path) -> None:
    site = next((install_tree / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=f"{site}:{os.environ.get('PYTHONPATH', '')}")
    exe = install_tree / "lib" / "reactive_stepping" / "reactive-stepping"
    out = subprocess.run(
        [sys.executable, str(exe), "--help"], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    assert "plan" in out.stdout and "bench" in out.stdout


def test_package_xml_declares_message_dependencies() -> None:
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    deps = {e.text for e in root.findall("exec_depend")}
    used = set()
    for py in (REPO / "reactive_stepping").rglob("*.py"):
        for line in py.read_text().splitlines():
            line = line.strip()
            if line.startswith(("from ", "import ")):
                mod = line.split()[1].split(".")[0]
                if mod.endswith(("_msgs", "_srvs", "_interfaces")) or mod == "rclpy":
                    used.add(mod)
    for py in (REPO / "sim_bridge").rglob("*.py"):
        for line in py.read_text().splitlines():
            line = line.strip()
            if line.startswith(("from ", "import ")):
                mod = line.split()[1].split(".")[0]
                if mod.endswith(("_msgs", "_srvs", "_interfaces")) or mod == "rclpy":
                    used.add(mod)
    assert used <= deps, f"package.xml lacks exec_depend on {sorted(used - deps)}"
    assert "pytest" in " ".join(e.text or "" for e in root.findall("test_depend"))

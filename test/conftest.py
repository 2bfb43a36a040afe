"""Shared fixtures.

Every ROS process started by the tests runs with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (DDS stays on loopback) and a
``ROS_DOMAIN_ID`` of its own test, so parallel runs do not cross-talk.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
VENV_PREFIX = Path(sys.prefix)

# Set before anything imports rclpy in this process.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
_ament = os.environ.get("AMENT_PREFIX_PATH", "")
if str(VENV_PREFIX) not in _ament.split(":"):
    os.environ["AMENT_PREFIX_PATH"] = ":".join(p for p in (str(VENV_PREFIX), _ament) if p)

_domain_counter = itertools.count()

# Fixtures that start or join ROS processes: a test using one is marked ``ros``.
ROS_FIXTURES = frozenset({"ros_env", "ros_module_env", "start_node"})


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark ``ros`` every test that uses a ROS fixture (explicit marks add ``sim``, ``slow``)."""
    for item in items:
        if ROS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)


def _next_domain_id() -> int:
    # 1..99, spread by pid so two pytest runs on the machine rarely collide.
    return 1 + (os.getpid() * 7 + next(_domain_counter) * 13) % 99


def ros_process_env(domain: int) -> dict[str, str]:
    """This process's environment for a ROS child process: loopback only, ``domain``."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Environment for ROS processes of one test: loopback only, its own domain.

    The test process's own rclpy contexts (``ros_helpers.RosProbe``) join that domain too.
    """
    domain = _next_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return ros_process_env(domain)


@pytest.fixture(scope="module")
def ros_module_env() -> dict[str, str]:
    """Like ``ros_env``, for a module's fixtures (e.g. a run recorded once): a domain of its
    own, this process's environment untouched."""
    return ros_process_env(_next_domain_id())


class NodeProcess:
    """A node started as its own process; stopped with SIGINT at teardown."""

    def __init__(self, args: list[str], env: dict[str, str], log_path: Path) -> None:
        self.log_path = log_path
        self._log = open(log_path, "wb")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(args, env=env, stdout=self._log, stderr=subprocess.STDOUT)

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return int(self.proc.returncode)

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")


@pytest.fixture
def start_node(ros_env: dict[str, str], tmp_path: Path) -> Iterator:
    """``start_node("planner_node", "--ros-args", ...)`` runs a console script of the venv."""
    started: list[NodeProcess] = []

    def _start(executable: str, *args: str, env: dict[str, str] | None = None) -> NodeProcess:
        exe = VENV_PREFIX / "bin" / executable
        cmd = [str(exe), *args] if exe.exists() else [executable, *args]
        node = NodeProcess(cmd, env or ros_env, tmp_path / f"{executable}-{len(started)}.log")
        started.append(node)
        return node

    yield _start
    for node in reversed(started):
        node.stop()

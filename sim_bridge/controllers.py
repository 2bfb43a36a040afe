"""Controllers for in-process runs (``reactive-stepping run --transport inproc``).

A controller turns each :class:`~sim_bridge.observation.Observation` into
desired joint positions, like the ROS nodes do over topics::

    class Controller(Protocol):
        def reset(self, obs: Observation, info: SimInfo) -> None: ...
        def step(self, obs: Observation) -> np.ndarray: ...   # (n,) [rad], info.joint_names order

Registering one is a single line in :data:`CONTROLLERS` — name to
``"module:factory"`` (imported only when chosen, so this module never pulls in
pinocchio or MuJoCo) — or, at run time, :func:`register_controller`. A
factory is called with keyword ``scenario`` (the
:class:`~sim_bridge.config.Scenario`, for its ``gait`` and extension
sections) and returns a :class:`Controller`.

Built in: ``posture`` holds the initial half-sitting posture (the bridge's
servos alone, the paper's Fig. 7 baseline without any balance control).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from reactive_stepping.errors import ConfigError
from sim_bridge.observation import Observation, SimInfo


@runtime_checkable
class Controller(Protocol):
    """What the in-process runner drives each control period."""

    def reset(self, obs: Observation, info: SimInfo) -> None:
        """Start from the first observation after ``TalosSim.reset()``."""

    def step(self, obs: Observation) -> np.ndarray:
        """Desired joint positions [rad], ``info.joint_names`` order."""


ControllerFactory = Callable[..., Controller]

# name -> "module:attribute" of a factory (a class or function accepting scenario=...).
CONTROLLERS: dict[str, str] = {
    "posture": "sim_bridge.controllers:PostureController",
    "full": "sim_bridge.full_controller:FullController",
}

_RUNTIME: dict[str, ControllerFactory] = {}


class PostureController:
    """Hold the posture of reset (half-sitting): the servos do everything."""

    def __init__(self, scenario: Any = None) -> None:
        self._q_hold: np.ndarray | None = None

    def reset(self, obs: Observation, info: SimInfo) -> None:
        """Remember the nominal posture."""
        self._q_hold = info.q_nominal.copy()

    def step(self, obs: Observation) -> np.ndarray:
        """The held posture, every period."""
        if self._q_hold is None:
            raise ConfigError("controller", "posture", "step() before reset()")
        return self._q_hold


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Add a controller at run time (tests, plug-ins)."""
    _RUNTIME[name] = factory


def controller_names() -> list[str]:
    """Every registered controller name."""
    return sorted({*CONTROLLERS, *_RUNTIME})


def make_controller(name: str, **kwargs: Any) -> Controller:
    """Instantiate the controller registered as ``name`` (kwargs go to its factory)."""
    factory = _RUNTIME.get(name)
    if factory is None:
        target = CONTROLLERS.get(name)
        if target is None:
            raise ConfigError(
                "controller", name, f"unknown controller (known: {controller_names()})"
            )
        module_name, _, attr = target.partition(":")
        factory = getattr(importlib.import_module(module_name), attr)
    return factory(**kwargs)

"""The one controller registry, for both transports of ``reactive-stepping run``.

Each name maps to a :class:`ControllerEntry`: how to build it in-process
(``--transport inproc``, a :class:`Controller`) and over ROS (``--transport ros``,
a factory of a :class:`~sim_bridge.ros.runner.ControllerPlan`: the node processes
to start). Either may be missing (``posture_node`` exists only over ROS).

An in-process controller turns each :class:`~sim_bridge.robot.observation.Observation` into
desired joint positions, like the ROS nodes do over topics::

    class Controller(Protocol):
        def reset(self, obs: Observation, info: SimInfo) -> None: ...
        def step(self, obs: Observation) -> np.ndarray: ...   # (n,) [rad], info.joint_names order

Registering one is a single line in :data:`CONTROLLERS` — name to
``"module:factory"`` strings (imported only when chosen, so this module never pulls
in pinocchio, MuJoCo or rclpy) — or, at run time, :func:`register_controller`. An
in-process factory is called with keyword ``scenario`` (the
:class:`~sim_bridge.robot.config.Scenario`, for its ``gait`` and extension
sections) and returns a :class:`Controller`.

Built in: ``posture`` holds the initial half-sitting posture (the bridge's
servos alone, the paper's Fig. 7 baseline without any balance control).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from reactive_stepping.errors import ConfigError
from sim_bridge.robot.observation import Observation, SimInfo


@runtime_checkable
class Controller(Protocol):
    """What the in-process runner drives each control period."""

    def reset(self, obs: Observation, info: SimInfo) -> None:
        """Start from the first observation after ``TalosSim.reset()``."""

    def step(self, obs: Observation) -> np.ndarray:
        """Desired joint positions [rad], ``info.joint_names`` order."""


ControllerFactory = Callable[..., Controller]


@dataclass(frozen=True)
class ControllerEntry:
    """How one controller is built on each transport (a factory, or ``"module:attribute"``)."""

    inproc: ControllerFactory | str | None = None  # (scenario=...) -> Controller
    ros: Callable[..., Any] | str | None = None  # (RunContext) -> ControllerPlan


CONTROLLERS: dict[str, ControllerEntry] = {
    "posture": ControllerEntry(
        inproc="sim_bridge.controllers:PostureController", ros="sim_bridge.ros.runner:posture_plan"
    ),
    "posture_node": ControllerEntry(ros="sim_bridge.ros.runner:posture_node_plan"),
    "full": ControllerEntry(
        inproc="sim_bridge.full_controller:FullController", ros="sim_bridge.ros.full_ros:full_plan"
    ),
}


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


def register_controller(
    name: str,
    inproc: ControllerFactory | str | None = None,
    *,
    ros: Callable[..., Any] | str | None = None,
) -> None:
    """Add (or replace) a controller at run time (tests, plug-ins)."""
    CONTROLLERS[name] = ControllerEntry(inproc=inproc, ros=ros)


def controller_names(transport: str = "inproc") -> list[str]:
    """Every controller name available on ``transport`` (``inproc`` or ``ros``)."""
    return sorted(name for name, entry in CONTROLLERS.items() if getattr(entry, transport))


def resolve_factory(name: str, transport: str) -> Callable[..., Any]:
    """The factory of controller ``name`` on ``transport``, imported if given as a string."""
    entry = CONTROLLERS.get(name)
    target = None if entry is None else getattr(entry, transport)
    if target is None:
        raise ConfigError(
            "controller",
            name,
            f"unknown controller for --transport {transport}"
            f" (known: {controller_names(transport)})",
        )
    if isinstance(target, str):
        module_name, _, attr = target.partition(":")
        factory: Callable[..., Any] = getattr(importlib.import_module(module_name), attr)
        return factory
    return target


def make_controller(name: str, **kwargs: Any) -> Controller:
    """Instantiate the in-process controller registered as ``name`` (kwargs go to its factory)."""
    controller: Controller = resolve_factory(name, "inproc")(**kwargs)
    return controller

"""Configuration of the MuJoCo Talos simulation and of the scenarios it runs.

Two kinds of configuration live here:

* :class:`SimConfig` — the simulated robot and physics (typed dataclass,
  :func:`reactive_stepping.params.param` fields). It is read from
  ``config/sim_bridge.yaml``, section ``sim_bridge_node: ros__parameters:``,
  under the ``sim.`` prefix (``sim.timestep``, ``sim.gains.legs.kp``, ...), so
  the bridge node's own dataclass can nest it as a field named ``sim`` and load
  the whole section with :func:`reactive_stepping.params.load_config`.
  :func:`load_sim_config` reads just the ``sim.`` part.

* :class:`Scenario` — one run: duration, default controller, an optional
  pendulum push (:class:`PendulumConfig`), optional physics overrides and an
  optional ``gait`` section for the walking controllers.

Scenario YAML schema (``config/scenarios/<name>.yaml``)::

    name: paper_push_front     # optional; defaults to the file stem
    description: "..."         # optional, one line
    duration: 6.0              # [s] simulated time of the run
    controller: posture        # default controller of `reactive-stepping run`
    push:                      # optional; absent -> no scheduled strike
      mass: 7.5                # [kg] bob mass
      speed: 4.3               # [m/s] bob speed at impact (sets the release angle)
      azimuth_deg: 0.0         # [deg] side the bob comes FROM, in the robot's base
                               #   frame at reset: 0 front (+x), 90 left (+y),
                               #   180 back, -90 right. The push points the other way.
      height: 1.3              # [m] impact height above the floor (chest)
      impact_time: 2.0         # [s] simulated time of the strike
      rod_length: 2.0          # [m] pivot-to-bob-centre distance
      bob_radius: 0.08         # [m]
    sim:                       # optional SimConfig overrides (nested or dotted keys)
      gains: {legs: {kp: 30000.0}}
    gait: {...}                # optional mapping, parsed by the walking controller
    reactive: true             # optional, for the reactive on/off A/B (kept as given)

Unknown top-level keys are refused (``ConfigError`` naming the key); later
components add their sections to :data:`SCENARIO_SECTIONS`. ``push`` is validated
against :class:`PendulumConfig`, ``sim`` against :class:`SimConfig`; ``gait``
and the extension sections are kept as plain mappings for their consumers.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reactive_stepping.errors import ConfigError
from reactive_stepping.params import (
    config_from_mapping,
    load_node_params,
    param,
    read_yaml,
    replace_config,
)
from reactive_stepping.resources import config_path, scenario_path

BRIDGE_NODE_NAME = "sim_bridge_node"
SIM_PREFIX = "sim."

# Mass ratio of Talos to HRP-2, used by the "mass-scaled" scenarios.
TALOS_MASS = 90.3  # [kg]
HRP2_MASS = 58.0  # [kg]


@dataclass(frozen=True)
class ServoGains:
    """PD gains of the position servos of one joint group: tau = kp (q_des - q) - kv dq."""

    kp: float = param(3000.0, unit="N*m/rad", description="servo stiffness", low=0.0, high=1e6)
    kv: float = param(30.0, unit="N*m*s/rad", description="servo damping", low=0.0, high=1e5)


@dataclass(frozen=True)
class LegGains(ServoGains):
    """Stiff leg servos: with kp ~ 3e3 the legs comply, the robot rocks and drifts."""

    kp: float = param(3.0e4, unit="N*m/rad", description="servo stiffness", low=0.0, high=1e6)
    kv: float = param(300.0, unit="N*m*s/rad", description="servo damping", low=0.0, high=1e5)


@dataclass(frozen=True)
class GroupGains:
    """Servo gains per joint group (legs stiff: the robot is position controlled).

    Each group has its own class so its defaults are class defaults (what
    :func:`reactive_stepping.params.param_specs` reads for nested configs).
    """

    legs: LegGains = field(default_factory=LegGains)
    torso: ServoGains = field(default_factory=ServoGains)
    arms: ServoGains = field(default_factory=ServoGains)
    head: ServoGains = field(default_factory=ServoGains)
    grippers: ServoGains = field(default_factory=ServoGains)


@dataclass(frozen=True)
class FallConfig:
    """When the robot counts as fallen (any criterion)."""

    tilt_deg: float = param(
        45.0,
        unit="deg",
        description="trunk tilt from vertical above which it fell",
        low=1.0,
        high=90.0,
    )
    height_ratio: float = param(
        0.6, description="fell if base height < ratio * nominal height", low=0.0, high=1.0
    )


@dataclass(frozen=True)
class VideoConfig:
    """Offscreen rendering of ``--video``."""

    fps: float = param(
        30.0, unit="Hz", description="frames per second of run.mp4", low=1.0, high=120.0
    )
    width: int = param(640, unit="px", description="image width", low=64, high=1920)
    height: int = param(480, unit="px", description="image height", low=64, high=1080)
    distance: float = param(
        3.5, unit="m", description="tracking camera distance", low=0.5, high=20.0
    )
    azimuth_deg: float = param(
        135.0,
        unit="deg",
        description="tracking camera azimuth (MuJoCo convention)",
        low=-360.0,
        high=360.0,
    )
    elevation_deg: float = param(
        -15.0, unit="deg", description="tracking camera elevation", low=-89.0, high=89.0
    )


@dataclass(frozen=True)
class SimConfig:
    """The simulated Talos: physics, servos, contacts, fall criteria, rendering."""

    timestep: float = param(
        1e-3, unit="s", description="physics step", low=1e-4, high=5e-3, dynamic=False
    )
    control_period: float = param(
        5e-3,
        unit="s",
        description="period of step(): joint commands held for it",
        low=1e-4,
        high=0.1,
    )
    integrator: str = param(
        "implicitfast",
        description="MuJoCo integrator",
        choices=("implicitfast", "implicit", "Euler", "RK4"),
        dynamic=False,
    )
    armature: float = param(
        0.1,
        unit="kg*m^2",
        description="rotor inertia added to every actuated joint",
        low=0.0,
        high=10.0,
    )
    joint_damping: float = param(
        0.0,
        unit="N*m*s/rad",
        description="passive viscous damping of every joint",
        low=0.0,
        high=100.0,
    )
    effort_limits: bool = param(
        False, description="clamp servo torques to the URDF effort limits", dynamic=False
    )
    sole_friction: float = param(
        1.0, description="sliding friction coefficient sole/floor", low=0.05, high=3.0
    )
    contact_threshold: float = param(
        1.0, unit="N", description="normal force above which a sole counts as in contact", low=0.0
    )
    record_frames: bool = param(
        True, description="keep qpos frames at video.fps (for --video after the run)"
    )
    gains: GroupGains = field(default_factory=GroupGains)
    fall: FallConfig = field(default_factory=FallConfig)
    video: VideoConfig = field(default_factory=VideoConfig)

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return round(self.control_period / self.timestep)

    def check(self) -> None:
        """Cross-field rule: the control period is a whole number of physics steps."""
        n = self.control_period / self.timestep
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ConfigError(
                "control_period",
                self.control_period,
                f"must be a whole multiple (>= 1) of timestep = {self.timestep} [s]",
            )


@dataclass(frozen=True)
class PendulumConfig:
    """The disturbance pendulum: a pivot, a massless rod and a spherical bob."""

    enabled: bool = param(True, description="strike at impact_time (false: only fire_push())")
    mass: float = param(7.5, unit="kg", description="bob mass", low=0.01, high=100.0)
    speed: float = param(4.3, unit="m/s", description="bob speed at impact", low=0.01, high=15.0)
    azimuth_deg: float = param(
        0.0,
        unit="deg",
        description="side the bob comes from, base frame at reset: 0 front, 90 left",
        low=-360.0,
        high=360.0,
    )
    height: float = param(
        1.3, unit="m", description="impact height above the floor (Talos chest)", low=0.3, high=2.0
    )
    impact_time: float = param(2.0, unit="s", description="time of the strike", low=0.0)
    rod_length: float = param(2.0, unit="m", description="pivot to bob centre", low=0.3, high=10.0)
    bob_radius: float = param(0.08, unit="m", description="bob sphere radius", low=0.01, high=0.5)

    def check(self) -> None:
        """The requested speed must be reachable: a release from straight up gives v^2 = 4 g L."""
        g = 9.81  # [m/s^2]
        v_max = math.sqrt(4.0 * g * self.rod_length) * 0.98
        if self.speed > v_max:
            raise ConfigError(
                "push.speed",
                self.speed,
                f"unreachable with rod_length = {self.rod_length} [m] (max {v_max:.2f} m/s)",
                v_max,
            )


# Top-level scenario keys; components append their sections.
SCENARIO_SECTIONS: tuple[str, ...] = (
    "name",
    "description",
    "duration",
    "controller",
    "push",
    "sim",
    "gait",
    "reactive",
    "extra",
)


@dataclass(frozen=True)
class Scenario:
    """One run (see the module docstring for the YAML schema)."""

    name: str
    duration: float  # [s]
    controller: str = "posture"
    description: str = ""
    push: PendulumConfig | None = None
    sim_overrides: Mapping[str, Any] = field(default_factory=dict)
    gait: Mapping[str, Any] | None = None
    sections: Mapping[str, Any] = field(default_factory=dict)  # other known sections, raw

    def sim_config(self, base: SimConfig | None = None) -> SimConfig:
        """``base`` (default: config/sim_bridge.yaml) with this scenario's ``sim`` overrides."""
        cfg = base if base is not None else load_sim_config()
        return with_overrides(cfg, self.sim_overrides) if self.sim_overrides else cfg

    def with_duration(self, duration: float | None) -> Scenario:
        """A copy with another duration (None keeps it)."""
        if duration is None:
            return self
        _check_duration(duration)
        return dataclasses.replace(self, duration=float(duration))

    def with_push(self, **changes: Any) -> Scenario:
        """A copy with pendulum fields changed (e.g. ``impact_time=2.1``), validated.

        Raises:
            ConfigError: the scenario has no push, or a field is unknown or out of range
                (named ``push.<field>``).
        """
        if not changes:
            return self
        if self.push is None:
            raise ConfigError("push", None, f"scenario {self.name} has no push to change")
        try:
            push = replace_config(self.push, changes)
        except ConfigError as exc:
            raise ConfigError(f"push.{exc.key}", exc.value, exc.reason, exc.bound) from exc
        return dataclasses.replace(self, push=push)


def with_overrides(cfg: SimConfig, overrides: Mapping[str, Any]) -> SimConfig:
    """``cfg`` with (nested or dotted) ``overrides`` applied and validated.

    Nested values of ``cfg`` are kept: the merge starts from the instance's own
    values (``dataclasses.asdict``), not from the class defaults.
    """
    return replace_config(cfg, overrides)


def _check_duration(duration: Any) -> None:
    if isinstance(duration, bool) or not isinstance(duration, (int, float)):
        raise ConfigError("duration", duration, "expected a number [s]")
    if not math.isfinite(duration) or duration <= 0.0:
        raise ConfigError("duration", duration, "must be a finite positive number [s]")


def scenario_from_mapping(doc: Mapping[str, Any], default_name: str) -> Scenario:
    """Validate a scenario document (already parsed YAML)."""
    if not isinstance(doc, Mapping):
        raise ConfigError(default_name, type(doc).__name__, "a scenario must be a YAML mapping")
    for key in doc:
        if key not in SCENARIO_SECTIONS:
            raise ConfigError(
                str(key), doc[key], f"unknown scenario key (known: {list(SCENARIO_SECTIONS)})"
            )
    if "duration" not in doc:
        raise ConfigError("duration", None, "missing: simulated duration of the run [s]")
    duration = doc["duration"]
    _check_duration(duration)
    name = doc.get("name", default_name)
    controller = doc.get("controller", "posture")
    description = doc.get("description", "")
    for key, value in (("name", name), ("controller", controller), ("description", description)):
        if not isinstance(value, str):
            raise ConfigError(key, value, "expected a string")
    push = None
    raw_push = doc.get("push")
    if raw_push is not None:
        if not isinstance(raw_push, Mapping):
            raise ConfigError("push", raw_push, "expected a mapping of pendulum parameters")
        try:
            push = config_from_mapping(PendulumConfig, raw_push)
        except ConfigError as exc:
            key = exc.key if exc.key.startswith("push.") else f"push.{exc.key}"
            raise ConfigError(key, exc.value, exc.reason, exc.bound) from exc
    sim_overrides = doc.get("sim") or {}
    if not isinstance(sim_overrides, Mapping):
        raise ConfigError("sim", sim_overrides, "expected a mapping of SimConfig overrides")
    try:
        config_from_mapping(SimConfig, sim_overrides)  # validate keys and ranges now
    except ConfigError as exc:
        raise ConfigError(f"sim.{exc.key}", exc.value, exc.reason, exc.bound) from exc
    gait = doc.get("gait")
    if gait is not None and not isinstance(gait, Mapping):
        raise ConfigError("gait", gait, "expected a mapping")
    known = {"name", "description", "duration", "controller", "push", "sim", "gait"}
    sections = {k: v for k, v in doc.items() if k not in known}
    return Scenario(
        name=name,
        duration=float(duration),
        controller=controller,
        description=description,
        push=push,
        sim_overrides=dict(sim_overrides),
        gait=dict(gait) if gait is not None else None,
        sections=sections,
    )


def load_scenario(name_or_file: str | Path) -> Scenario:
    """A scenario by name (``config/scenarios/<name>.yaml``) or by YAML file path."""
    path = scenario_path(str(name_or_file))
    return scenario_from_mapping(read_yaml(path), default_name=path.stem)


def load_sim_config(path: str | Path | None = None) -> SimConfig:
    """The ``sim.*`` parameters of ``sim_bridge_node`` (default ``config/sim_bridge.yaml``)."""
    path = config_path("sim_bridge.yaml") if path is None else Path(path)
    raw = load_node_params(path, BRIDGE_NODE_NAME)
    sim = {k[len(SIM_PREFIX) :]: v for k, v in raw.items() if k.startswith(SIM_PREFIX)}
    try:
        return config_from_mapping(SimConfig, sim)
    except ConfigError as exc:
        raise ConfigError(f"{SIM_PREFIX}{exc.key}", exc.value, exc.reason, exc.bound) from exc

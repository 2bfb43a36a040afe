"""Cases of a grid of MuJoCo runs: one scenario change each, reproducible with ``run``.

A :class:`Case` is a scenario file plus the changes ``reactive-stepping run``
accepts as flags (``--reactive``, ``--impact-time``, ``--azimuth``,
``--push-mass``, ``--push-speed``, ``--duration``, ``--set``): its
:meth:`Case.command` is the ``run`` command that reproduces it and its
:attr:`Case.key` (the same text) identifies it in the results store. Nothing
per case is tuned: the controller settings are the scenario file's.

The robustness grid (:func:`robustness_cases`): directions × moments × gaits ×
reactive on/off. The gaits are scenario files with the paper's push
(:data:`GAIT_SCENARIOS`); the moments (:func:`moments`) are impact times taken
from the gait's own phase schedule (its StepperConfig): the single support of
the pushed step (:data:`PUSHED_STEP`, the paper's) and the double support that
follows it, i.e. one whole step cycle.
"""

from __future__ import annotations

import enum
import math
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from sim_bridge.robot.config import Scenario, load_scenario

PUSHED_STEP = 2  # [-] the strike falls in the step cycle of this step (the paper's)
CONTROLLER = "full"
TRANSPORT = "inproc"
POST_IMPACT = 4.0  # [s] simulated after the impact (1 s of steadiness must fit after recovery)
STOP_AFTER_FALL = 0.5  # [s] a case ends this long after a fall (the outcome is decided)
TIME_DECIMALS = 3  # impact times on the 1 ms physics grid


class Gait(enum.Enum):
    """What the robot is doing when the bob strikes."""

    STANDING = "standing"
    IN_PLACE = "in_place"
    WALKING = "walking"


# One scenario file per gait, each with the paper's push and push-recovery settings.
GAIT_SCENARIOS: dict[Gait, str] = {
    Gait.STANDING: "robustness_stand",
    Gait.IN_PLACE: "paper_push_front",
    Gait.WALKING: "robustness_walk",
}


class Support(enum.Enum):
    """Support phase of a moment of the step cycle."""

    SINGLE = "single"
    DOUBLE = "double"
    STANDING = "standing"  # the standing gait has no step cycle


@dataclass(frozen=True)
class Moment:
    """A moment of the step cycle: the phase and the impact time [s] it gives."""

    support: Support
    fraction: float  # [-] of the phase's duration elapsed at the impact
    impact_time: float  # [s]

    @property
    def label(self) -> str:
        """``SS 0.50`` (half-way through the single support), ``DS 0.50``; ``t 1.85 s``."""
        if self.support is Support.STANDING:  # no step cycle: the impact time
            return f"t {self.impact_time:.2f} s"
        prefix = {Support.SINGLE: "SS", Support.DOUBLE: "DS"}
        return f"{prefix[self.support]} {self.fraction:.2f}"


@dataclass(frozen=True)
class Case:
    """One run: a scenario with flag-level changes (see the module docstring)."""

    scenario: str
    reactive: bool
    impact_time: float | None = None  # [s]
    azimuth_deg: float | None = None  # [deg]
    mass: float | None = None  # [kg]
    speed: float | None = None  # [m/s]
    duration: float | None = None  # [s]
    stepper_set: tuple[tuple[str, str], ...] = ()
    # run the whole duration after a fall (as ``run`` does; else stop STOP_AFTER_FALL after it:
    # the outcome, fall time and counters are the same, only max_tilt_deg grows on the floor)
    full_duration: bool = False
    # descriptive fields copied into the result row (gait, phase, ...); not part of the key
    labels: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)
    # the run's whole summary.json goes into the result row as ``summary`` (sweep writes
    # DIR/<scenario>/<arm>/summary.json from it); not part of the key
    keep_summary: bool = field(default=False, compare=False)

    def flags(self, transport: str = TRANSPORT) -> str:
        """The ``run`` flags of the changes (``transport``: the grid's, ``inproc``)."""
        out = f" --reactive {'on' if self.reactive else 'off'} --transport {transport}"
        for flag, value in (
            ("--duration", self.duration),
            ("--impact-time", self.impact_time),
            ("--azimuth", self.azimuth_deg),
            ("--push-mass", self.mass),
            ("--push-speed", self.speed),
        ):
            if value is not None:
                out += f" {flag} {value:g}"
        for key, text in self.stepper_set:
            out += " --set " + shlex.quote(f"{key}={text}")
        return out

    def command(self, transport: str = TRANSPORT) -> str:
        """The ``reactive-stepping run`` command that reproduces this case.

        ``transport``: ``inproc`` (the grid's, the key) or ``ros`` (the same case over
        the three processes, :mod:`sim_bridge.grid.transport_check`).
        """
        return f"reactive-stepping run --scenario {self.scenario} --controller {CONTROLLER}" + (
            self.flags(transport)
        )

    @property
    def key(self) -> str:
        """Identity in the results store: the command."""
        return self.command()

    def build(self) -> Scenario:
        """The scenario as ``run`` builds it from :meth:`command` (ConfigError when invalid)."""
        import yaml

        from sim_bridge.full_controller import with_reactive, with_stepper_overrides

        scenario = load_scenario(self.scenario).with_duration(self.duration)
        changes = {
            k: v
            for k, v in (
                ("impact_time", self.impact_time),
                ("azimuth_deg", self.azimuth_deg),
                ("mass", self.mass),
                ("speed", self.speed),
            )
            if v is not None
        }
        if changes:
            scenario = scenario.with_push(**changes)
        scenario = with_stepper_overrides(
            scenario, {k: yaml.safe_load(v) for k, v in self.stepper_set}
        )
        return with_reactive(scenario, self.reactive)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for Ray and the results store)."""
        return {
            "scenario": self.scenario,
            "reactive": self.reactive,
            "impact_time": self.impact_time,
            "azimuth_deg": self.azimuth_deg,
            "mass": self.mass,
            "speed": self.speed,
            "duration": self.duration,
            "stepper_set": [list(kv) for kv in self.stepper_set],
            "full_duration": self.full_duration,
            "labels": dict(self.labels),
            "keep_summary": self.keep_summary,
        }

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> Case:
        """Inverse of :meth:`to_dict`."""
        return cls(
            scenario=str(doc["scenario"]),
            reactive=bool(doc["reactive"]),
            impact_time=doc.get("impact_time"),
            azimuth_deg=doc.get("azimuth_deg"),
            mass=doc.get("mass"),
            speed=doc.get("speed"),
            duration=doc.get("duration"),
            stepper_set=tuple((str(k), str(v)) for k, v in doc.get("stepper_set", ())),
            full_duration=bool(doc.get("full_duration", False)),
            labels=dict(doc.get("labels", {})),
            keep_summary=bool(doc.get("keep_summary", False)),
        )


def moments(scenario: Scenario, n: int) -> list[Moment]:
    """``n`` moments over the step cycle of the pushed step of ``scenario``'s schedule.

    n >= 2: n − 1 moments spread over the single support (at fractions
    (k + ½)/(n − 1): its start, middle and end) and one in the middle of the
    double support that follows; n = 1: the middle of the single support.
    Times are rounded to the physics step (1 ms).
    """
    from sim_bridge.full_controller import stepper_config_of

    if n < 1:
        raise ValueError(f"moments: n = {n}, expected >= 1")
    gait = stepper_config_of(scenario).gait
    ss, ds = gait.single_support_duration, gait.double_support_duration  # [s]
    t_ss = gait.initial_double_support_duration + (PUSHED_STEP - 1) * (ss + ds)  # [s]
    n_ss = max(n - 1, 1)
    out = [
        Moment(Support.SINGLE, (k + 0.5) / n_ss, round(t_ss + (k + 0.5) / n_ss * ss, TIME_DECIMALS))
        for k in range(n_ss)
    ]
    if n >= 2:
        out.append(Moment(Support.DOUBLE, 0.5, round(t_ss + ss + 0.5 * ds, TIME_DECIMALS)))
    return out


def directions(n: int) -> list[float]:
    """``n`` azimuths [deg] evenly around the robot, 0 = from the front, 90 = from the left."""
    if n < 1:
        raise ValueError(f"directions: n = {n}, expected >= 1")
    return [round(360.0 * k / n - (360.0 if 360.0 * k / n > 180.0 else 0.0), 6) for k in range(n)]


def robustness_cases(
    n_directions: int,
    n_moments: int,
    gaits: Sequence[Gait],
    *,
    mass: float | None = None,
    speed: float | None = None,
    post_impact: float = POST_IMPACT,
) -> list[Case]:
    """The grid of :mod:`reactive_stepping.cli.robustness`, in table order.

    The standing gait has no step cycle: its moments are the in-place gait's
    impact times (the same clock), labelled ``stand``.
    """
    out: list[Case] = []
    for gait in gaits:
        base = load_scenario(GAIT_SCENARIOS[gait])
        schedule = (
            base if gait is not Gait.STANDING else load_scenario(GAIT_SCENARIOS[Gait.IN_PLACE])
        )
        for moment in moments(schedule, n_moments):
            support = Support.STANDING if gait is Gait.STANDING else moment.support
            label = Moment(support, moment.fraction, moment.impact_time).label
            duration = round(moment.impact_time + post_impact, TIME_DECIMALS)
            for azimuth in directions(n_directions):
                for reactive in (False, True):
                    out.append(
                        Case(
                            scenario=GAIT_SCENARIOS[gait],
                            reactive=reactive,
                            impact_time=moment.impact_time,
                            azimuth_deg=azimuth,
                            mass=mass,
                            speed=speed,
                            duration=duration,
                            labels={
                                "gait": gait.value,
                                "phase": label,
                                "support": support.value,
                                "phase_fraction": moment.fraction,
                            },
                        )
                    )
    return out


def azimuth_unit(azimuth_deg: float) -> tuple[float, float]:
    """(x, y) of the push direction [-] (the bob comes FROM ``azimuth_deg``)."""
    a = math.radians(azimuth_deg)
    return (-math.cos(a), -math.sin(a))

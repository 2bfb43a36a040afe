"""Configuration of the reactive stepper (``planner_node`` parameters) and walk commands."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.footstep.qp import FootstepQPConfig
from reactive_stepping.params import config_from_mapping, load_node_params, param
from reactive_stepping.planning.compensation import CompensationConfig
from reactive_stepping.planning.gait import GaitConfig
from reactive_stepping.planning.planner import PlannerConfig
from reactive_stepping.planning.step_timing import StepTimingConfig
from reactive_stepping.planning.swing import SwingConfig
from reactive_stepping.types import Side


@dataclass(frozen=True)
class SteppingConfig:
    """Stepping modes and the stance-foot geometry used by the bounds."""

    fixed_footsteps: bool = param(
        False, description="keep foot placements, use only eq. (24) fluctuation (paper Fig. 7)"
    )
    on_demand: bool = param(
        True, description="while standing, a compensation beyond the dead zone starts stepping"
    )
    quiet_steps: int = param(
        2,
        low=0,
        high=50,
        description="landings without compensation before returning to standing",
    )
    min_section_duration: float = param(
        1e-3,
        unit="s",
        low=1e-4,
        high=0.1,
        description="a remainder of the current phase shorter than this merges into the next",
    )
    foot_length: float = param(
        0.21, unit="m", low=0.02, high=1.0, description="sole length (ZMP support region)"
    )
    foot_width: float = param(
        0.13, unit="m", low=0.02, high=1.0, description="sole width (ZMP support region)"
    )
    zmp_margin: float = param(
        0.005,
        unit="m",
        low=0.0,
        high=0.2,
        description="the planned single-support ZMP is kept this far inside the sole edges",
    )
    on_demand_double_support: float = param(
        0.1,
        unit="s",
        low=0.02,
        high=2.0,
        description="double support before the first on-demand step",
    )

    def zmp_half_extents(self) -> tuple[float, float]:
        """(half length, half width) [m] of the sole region the planned ZMP stays in."""
        return (0.5 * self.foot_length - self.zmp_margin, 0.5 * self.foot_width - self.zmp_margin)

    def check(self) -> None:
        """Cross-field rules."""
        from reactive_stepping.errors import ConfigError

        if 2.0 * self.zmp_margin >= min(self.foot_length, self.foot_width):
            raise ConfigError(
                "stepping.zmp_margin", self.zmp_margin, "must be < half the sole size"
            )


@dataclass(frozen=True)
class StepperConfig:
    """Everything :class:`ReactiveStepper` uses (``planner_node`` parameters)."""

    gait: GaitConfig = field(default_factory=GaitConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    footstep: FootstepQPConfig = field(default_factory=FootstepQPConfig)
    compensation: CompensationConfig = field(default_factory=CompensationConfig)
    stepping: SteppingConfig = field(default_factory=SteppingConfig)
    timing: StepTimingConfig = field(default_factory=StepTimingConfig)

    def planner_config(self) -> PlannerConfig:
        """The analytic planner's configuration."""
        return PlannerConfig(
            gait=self.gait, min_section_duration=self.stepping.min_section_duration
        )


@dataclass(frozen=True)
class WalkCommand:
    """A walk to start from :meth:`ReactiveStepper.reset`.

    Attributes:
        n_steps: Landings (>= 1). The last one lands beside the previous foot.
        step_length: Forward distance between successive feet [m] (None: gait config).
        first_side: First swing foot (None: ``gait.first_swing``).
    """

    n_steps: int
    step_length: float | None = None
    first_side: Side | None = None

    @classmethod
    def to_distance(
        cls, distance: float, step_length: float, first_side: Side | None = None
    ) -> WalkCommand:
        """Enough steps of ``step_length`` [m] to advance ``distance`` [m] (then close the feet)."""
        if not (math.isfinite(distance) and math.isfinite(step_length)) or step_length <= 0.0:
            raise InvalidInputError("step_length", step_length, "must be finite and > 0 [m]")
        n = max(1, math.ceil(abs(distance) / step_length - 1e-9)) + 1
        return cls(n, math.copysign(step_length, distance), first_side)


STEPPER_SECTIONS = ("gait", "swing", "footstep", "compensation", "stepping", "timing")


def load_stepper_config(
    path: str | Path,
    node_name: str = "planner_node",
    sections: tuple[str, ...] = STEPPER_SECTIONS,
) -> StepperConfig:
    """The :class:`StepperConfig` sections of a parameter file (other keys ignored).

    Args:
        path: ROS 2 parameter YAML.
        node_name: Its section.
        sections: The StepperConfig sections to read (the rest keeps the defaults).

    Raises:
        ConfigError: malformed file, or a bad value in one of the sections (names the key).
    """
    raw = load_node_params(path, node_name)
    mine = {k: v for k, v in raw.items() if k.split(".", 1)[0] in sections}
    return config_from_mapping(StepperConfig, mine)

"""Weights and limits of the footstep QP (eq. 31): ``footstep.*`` parameters."""

from __future__ import annotations

from dataclasses import dataclass

from reactive_stepping.errors import ConfigError
from reactive_stepping.params import param


@dataclass(frozen=True)
class FootstepQPConfig:
    """Weights and limits of the footstep QP (eq. 31)."""

    q1: float = param(
        1.0,
        unit="1/m^2",
        low=1e-6,
        high=1e6,
        description="Q1: weight on moving a footstep away from its reference (eq. 31)",
    )
    q2: float = param(
        20.0,
        unit="1/m^2",
        low=1e-6,
        high=1e6,
        description="Q2: weight on the ZMP fluctuation amplitude of each section (eq. 31)",
    )
    reach_forward: float = param(
        0.40,
        unit="m",
        low=0.0,
        high=1.0,
        description="largest forward step, in the previous foothold's frame",
    )
    reach_backward: float = param(
        0.30,
        unit="m",
        low=0.0,
        high=1.0,
        description="largest backward step, in the previous foothold's frame",
    )
    reach_outward: float = param(
        0.30,
        unit="m",
        low=0.0,
        high=1.0,
        description="largest lateral distance added to the nominal foot separation",
    )
    reach_inward: float = param(
        0.10,
        unit="m",
        low=0.0,
        high=1.0,
        description="largest lateral distance removed from the nominal foot separation",
    )
    min_foot_separation: float = param(
        0.14,
        unit="m",
        low=0.0,
        high=1.0,
        description="no leg crossing: smallest lateral distance between the feet (stance frame)",
    )
    max_fluctuation_x: float = param(
        0.085,
        unit="m",
        low=0.0,
        high=0.5,
        description="admissible ZMP fluctuation amplitude in x, single-support sections",
    )
    max_fluctuation_y: float = param(
        0.05,
        unit="m",
        low=0.0,
        high=0.5,
        description="admissible ZMP fluctuation amplitude in y, single-support sections",
    )
    max_fluctuation_double_x: float = param(
        0.10,
        unit="m",
        low=0.0,
        high=0.5,
        description="admissible ZMP fluctuation amplitude in x, double-support sections",
    )
    max_fluctuation_double_y: float = param(
        0.10,
        unit="m",
        low=0.0,
        high=0.5,
        description="admissible ZMP fluctuation amplitude in y, double-support sections",
    )
    eps_abs: float = param(
        1e-9,
        low=1e-14,
        high=1e-3,
        description="proxsuite absolute tolerance",
    )
    max_iter: int = param(
        100,
        low=1,
        high=100000,
        description="proxsuite iteration limit of the analysis solver (`solve_footstep_qp`)",
    )
    warm_start_new_horizon: bool = param(
        True,
        description="when a phase starts, start the elastic QP from the last solution read "
        "through keys (primal and dual; footstep/warm_start.py) instead of cold",
    )
    elastic_max_iter: int = param(
        25,
        low=1,
        high=100000,
        description="proxsuite outer-iteration limit of the per-tick elastic footstep QP (each "
        "runs at most 30 inner ones): sized to the tick, above what a converging solve needs "
        "(at most 20 over the bench's walk, push and large-error cases); a solve that does "
        "not converge stops there (status failed)",
    )
    soft_bound_weight: float = param(
        1.0e5,
        unit="1/m^2",
        low=0.0,
        high=1e9,
        description="analysis solver (`solve_footstep_qp`; the planner's per-tick QP is "
        "elastic, `footstep.slack_weight`): when the QP is infeasible, it is solved again "
        "with the ZMP bounds "
        "(fluctuation amplitudes, sole and support-hull rows) soft: this weight on the "
        "squared violation (reach and swing-speed bounds stay hard; 0: no soft retry)",
    )
    slack_weight: float = param(
        1.0e3,
        unit="1/m",
        low=0.0,
        high=1e9,
        description="linear weight on the slack that widens a section's ZMP bounds in the "
        "elastic QP (above the bounds' multipliers the solution is the hard QP's whenever "
        "that one is feasible)",
    )
    screened_rows: int = param(
        48,
        low=0,
        high=100000,
        description="elastic rows (sole, support hull, fluctuation) a solve of the per-tick "
        "footstep QP carries besides the hard and slack-sign ones: those nearest to their "
        "bounds; rows found violated after the solve are brought in and the solve goes on "
        "(footstep/screening.py; the solution is the whole problem's). 0: every row",
    )
    elastic_eps_abs: float = param(
        1e-7,
        low=1e-14,
        high=1e-3,
        description="proxsuite absolute tolerance of the per-tick elastic footstep QP",
    )
    q3: float = param(
        20.0,
        unit="1/m^2",
        low=1e-6,
        high=1e6,
        description="weight on shifting a single-support ZMP pass point inside its sole",
    )
    shift_pass_point: bool = param(
        True,
        description="let the single-support ZMP pass points (v_i, v_f of eqs. 25-26) "
        "move inside their sole",
    )
    footstep_cost: str = param(
        "relative",
        choices=("absolute", "relative"),
        description="Q1 on each foothold's deviation (absolute) or on each step's "
        "displacement deviation from the previous foothold (relative)",
    )
    terminal: str = param(
        "capture_point",
        choices=("rest", "capture_point"),
        description="terminal condition of a moved plan before the end of the walk: COG at "
        "rest over the last pass point, or only its capture point there",
    )

    def check(self) -> None:
        """Cross-field rules."""
        if self.reach_forward + self.reach_backward <= 0.0:
            raise ConfigError(
                "footstep.reach_forward", self.reach_forward, "forward + backward reach must be > 0"
            )

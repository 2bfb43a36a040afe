"""The reactive re-plan as a hook of :func:`~reactive_stepping.planning.planner.simulate_walk`."""

from __future__ import annotations

from reactive_stepping.footstep.elastic import FootstepSolver
from reactive_stepping.footstep.reactive import reactive_plan
from reactive_stepping.planning.lipm import Float2
from reactive_stepping.planning.planner import HorizonPlan, ReplanFn, SequentialPlanner
from reactive_stepping.stepping.config import StepperConfig


def make_reactive_replan(config: StepperConfig | None = None) -> ReplanFn:
    """A ``replan`` hook for :func:`~reactive_stepping.planning.planner.simulate_walk` (``plan``).

    Each tick re-plans with the footstep QP and stores the moved footsteps in the
    planner, so ``planner.footsteps`` ends as the footsteps finally executed. The
    swing-speed bound needs swing trajectories, which ``simulate_walk`` does not
    model; the ZMP of the current single support is kept inside the stance sole.
    """
    cfg = config if config is not None else StepperConfig()
    solver = FootstepSolver(cfg.footstep)

    def replan(
        planner: SequentialPlanner, t: float, com_offset: tuple[Float2, Float2] | None
    ) -> HorizonPlan:
        cx, cy, zx, zy = planner.commanded(t)
        if com_offset is not None:
            (dx, dvx), (dy, dvy) = com_offset
            cx = (cx[0] + dx, cx[1] + dvx)  # eq. (37)/(38)
            cy = (cy[0] + dy, cy[1] + dvy)
        half = cfg.stepping.zmp_half_extents()
        plan, steps, _ = reactive_plan(
            planner.walk,
            planner.footsteps,
            t,
            cx,
            cy,
            zx,
            zy,
            planner.cfg,
            cfg.footstep,
            solver,
            sole_half_extents=half,
            current_p4=planner.current_p4(t),
        )
        planner.footsteps = steps
        planner.plan = plan
        return plan

    return replan

"""``reactive-stepping plan``: the planner re-planning every control tick along a walk.

Writes what the planner commanded, sampled every ``--dt``, until the walk ends in
double support with the COG at rest over the final ZMP point:

* PLAN.csv: ``t,com_x,com_y,com_z,com_vx,com_vy,zmp_x,zmp_y,support``
  (support: ``double``, ``left`` or ``right`` = the stance foot);
* STEPS.csv (``--footsteps-out``): ``index,side,t_land,x,y,yaw`` (index 0: the
  initial feet).

``--push VX,VY --at T`` adds a COG velocity offset [m/s] at time T [s], as the
compensation of eqs. (37)–(38) would.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
from pathlib import Path

from reactive_stepping.errors import InvalidInputError
from reactive_stepping.planning.gait import nominal_walk
from reactive_stepping.planning.planner import (
    PlanLog,
    PlannerConfig,
    Push,
    ReplanFn,
    load_planner_config,
    nominal_replan,
    simulate_walk,
)
from reactive_stepping.reference import Footstep
from reactive_stepping.resources import config_path

PLAN_COLUMNS = ("t", "com_x", "com_y", "com_z", "com_vx", "com_vy", "zmp_x", "zmp_y", "support")
STEPS_COLUMNS = ("index", "side", "t_land", "x", "y", "yaw")
DEFAULT_STEPS = 6  # [-] landings of the nominal walk
DEFAULT_DT = 1e-3  # [s] output sampling period
VALUE_FORMAT = "{:.15g}"  # enough digits to differentiate the samples twice


def _velocity_pair(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--push {text!r}: expected VX,VY in m/s") from exc
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"--push {text!r}: expected two finite numbers VX,VY")
    return (values[0], values[1])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``plan``."""
    parser.add_argument(
        "--config", type=Path, default=None,
        help="parameter YAML (planner_node section; default: config/planner.yaml)",
    )
    parser.add_argument(
        "--steps", type=int, default=DEFAULT_STEPS, help=f"landings (default {DEFAULT_STEPS})"
    )
    parser.add_argument(
        "--push", type=_velocity_pair, default=None, metavar="VX,VY",
        help="COG velocity offset [m/s] added at --at",
    )
    parser.add_argument("--at", type=float, default=None, metavar="T", help="push time [s]")
    parser.add_argument(
        "--dt", type=float, default=DEFAULT_DT, help=f"sampling period [s] (default {DEFAULT_DT})"
    )
    parser.add_argument(
        "--fixed-footsteps", action="store_true",
        help="keep the foot placements: eq. (24) fluctuation only (default: the footstep QP "
        "moves future footsteps, STEPS.csv holds them as executed)",
    )
    parser.add_argument("--out", type=Path, required=True, metavar="PLAN.csv")
    parser.add_argument("--footsteps-out", type=Path, default=None, metavar="STEPS.csv")


def write_plan_csv(log: PlanLog, path: Path) -> None:
    """PLAN.csv: one row per sample, columns :data:`PLAN_COLUMNS`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = VALUE_FORMAT.format
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(PLAN_COLUMNS)
        for k in range(len(log.t)):
            com = log.com[k]
            vel = log.com_velocity[k]
            zmp = log.zmp[k]
            writer.writerow(
                [fmt(log.t[k]), fmt(com[0]), fmt(com[1]), fmt(com[2]), fmt(vel[0]), fmt(vel[1]),
                 fmt(zmp[0]), fmt(zmp[1]), log.support[k].value]
            )


def write_footsteps_csv(footsteps: list[Footstep], path: Path) -> None:
    """STEPS.csv: columns :data:`STEPS_COLUMNS`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = VALUE_FORMAT.format
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(STEPS_COLUMNS)
        for f in footsteps:
            writer.writerow(
                [f.index, f.side.value, fmt(f.t_land), fmt(f.position[0]), fmt(f.position[1]),
                 fmt(f.yaw)]
            )


def replan_for(args: argparse.Namespace, cfg: PlannerConfig) -> ReplanFn:
    """The per-tick planning step: reactive (footstep QP, Section III) by default, or the
    analytic planner with the planned footsteps with ``--fixed-footsteps``."""
    if getattr(args, "fixed_footsteps", False):
        return nominal_replan
    from reactive_stepping.stepping.config import load_stepper_config
    from reactive_stepping.stepping.replan import make_reactive_replan

    path = args.config if args.config is not None else config_path("planner.yaml")
    own = load_stepper_config(path, sections=("footstep", "stepping"))  # QP weights, limits
    stepper_cfg = dataclasses.replace(own, gait=cfg.gait)
    return make_reactive_replan(stepper_cfg)


def run(args: argparse.Namespace) -> int:
    """Simulate the walk and write the CSV files."""
    path = args.config if args.config is not None else config_path("planner.yaml")
    cfg = load_planner_config(path)
    if args.steps < 1:
        raise InvalidInputError("--steps", args.steps, "must be >= 1")
    if not (math.isfinite(args.dt) and args.dt > 0.0):
        raise InvalidInputError("--dt", args.dt, "must be a finite period > 0 [s]")
    push = None
    if (args.push is None) != (args.at is None):
        raise InvalidInputError("--push/--at", (args.push, args.at), "give both or neither")
    walk = nominal_walk(cfg.gait, args.steps)
    if args.push is not None:
        if not math.isfinite(args.at) or args.at < 0.0:
            raise InvalidInputError("--at", args.at, "must be a finite time >= 0 [s]")
        if args.at > walk.t_end:
            raise InvalidInputError(
                "--at", args.at, f"after the end of the walk ({walk.t_end:.3f} s)"
            )
        push = Push(velocity=args.push, t=args.at)
    log = simulate_walk(cfg, args.steps, push, args.dt, replan=replan_for(args, cfg), walk=walk)
    write_plan_csv(log, args.out)
    initial = [log.walk.initial_swing_foot, log.footsteps[0]]
    steps = sorted(initial, key=lambda f: f.side.value) + list(log.footsteps[1:])
    if args.footsteps_out is not None:
        write_footsteps_csv(steps, args.footsteps_out)
    end = log.com[-1]
    print(
        f"plan: {len(log.t)} samples over {log.t[-1]:.3f} s, {args.steps} steps, "
        f"{log.n_replans} re-plans; max |P4| {log.max_abs_p4:.3g} m/s^4; "
        f"final COG ({end[0]:.4f}, {end[1]:.4f}) m at "
        f"({log.com_velocity[-1, 0]:.2e}, {log.com_velocity[-1, 1]:.2e}) m/s -> {args.out}"
    )
    return 0

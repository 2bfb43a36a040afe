"""``reactive-stepping robustness``: a fixed push over directions × moments × gaits × on/off.

    reactive-stepping robustness [--directions N] [--moments M]
        [--gaits standing,in_place,walking] [--mass KG] [--speed M/S]
        [--after S] [--workers W] [--address ADDR] [--out DIR] [--resume]

Every case is a scenario change of one gait's scenario file
(:data:`sim_bridge.grid.cases.GAIT_SCENARIOS`): the side the bob comes from
(``--azimuth``), the impact time (a moment of the gait's step cycle,
:func:`sim_bridge.grid.cases.moments`), optionally the bob's mass and speed,
and reactive stepping on or off (off = ``stepping.fixed_footsteps``). A case
runs ``impact_time + --after`` simulated seconds, stopping 0.5 s after a fall.

Outputs in DIR:

* ``results.jsonl`` — the stream, one line per finished case (the resume
  checkpoint, :mod:`sim_bridge.grid.store`), with timing keys (``wall_time``,
  ``real_time_factor``, ``worker``, ``attempts``);
* ``robustness.json`` — a list, one object per case and arm in grid order,
  without the timing keys: ``gait``, ``azimuth_deg``, ``impact_time``, ``phase``
  (``SS f`` / ``DS f``: fraction f of the single / double support elapsed;
  ``stand f`` for standing), ``support``, ``phase_fraction``, ``reactive``,
  ``status`` (``ok`` | ``error``), ``fell``, ``fall_time``, ``time_to_recover``,
  ``com_velocity_change`` and ``push_velocity_change`` {x, y, norm} [m/s], ``impulse`` [N*s],
  ``footsteps_modified`` {count, largest_change [m]}, ``max_tilt_deg``,
  ``contact_time``, ``separation_time``, ``sim_time`` and ``command`` (the
  ``run`` command that reproduces the case);
* ``robustness.md`` — survival rates per gait and arm, and the cases against the bound;
* ``robustness.png`` — the heat map (direction × moment, a panel per gait and arm).

``--workers 0`` runs the cases serially in this process (no Ray).
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

DEFAULT_DIRECTIONS = 16  # [-]
DEFAULT_MOMENTS = 8  # [-]
GAIT_NAMES = ("standing", "in_place", "walking")


def _gaits(text: str) -> list[str]:
    names = [g.strip() for g in text.split(",") if g.strip()]
    unknown = [g for g in names if g not in GAIT_NAMES]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown gait(s) {unknown} (known: {GAIT_NAMES})")
    return names


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return value


def _workers(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text}")
    return value


def add_engine_arguments(parser: argparse.ArgumentParser, out: str) -> None:
    """``--workers``, ``--address``, ``--out``, ``--resume`` (robustness, envelope, sweep)."""
    parser.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="Ray actors (default: every CPU of the machine or cluster); 0: serial, no Ray",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="join a running Ray cluster (e.g. HEAD_IP:6379 after `ray start --head`)",
    )
    parser.add_argument("--out", type=Path, default=Path(out), help="output folder")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="keep DIR/results.jsonl and skip the cases already finished in it",
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``robustness``."""
    add_grid_arguments(parser)
    add_engine_arguments(parser, "out/robustness")


def add_grid_arguments(parser: argparse.ArgumentParser) -> None:
    """The grid's flags (robustness, robustness-check): directions, moments, gaits, push."""
    parser.add_argument(
        "--directions",
        type=_positive_int,
        default=DEFAULT_DIRECTIONS,
        help=f"push directions, evenly spaced ({DEFAULT_DIRECTIONS})",
    )
    parser.add_argument(
        "--moments",
        type=_positive_int,
        default=DEFAULT_MOMENTS,
        help="moments of the step cycle: M-1 in single support + 1 in double "
        f"support ({DEFAULT_MOMENTS})",
    )
    parser.add_argument(
        "--gaits",
        type=_gaits,
        default=list(GAIT_NAMES),
        help="comma-separated subset of " + ",".join(GAIT_NAMES),
    )
    parser.add_argument(
        "--mass", type=float, default=None, help="bob mass [kg] (default: the scenarios', 7.5)"
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=None,
        help="bob speed at impact [m/s] (default: the scenarios', 4.3)",
    )
    parser.add_argument(
        "--after", type=float, default=None, help="simulated time after the impact [s] (default 4)"
    )


def public_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """A results.jsonl row without the machine-dependent keys (robustness.json)."""
    from sim_bridge.grid.worker import PRIVATE_KEYS

    return {k: v for k, v in row.items() if k not in PRIVATE_KEYS}


def write_outputs(
    out: Path, cases: Sequence[Any], gaits: Sequence[str], title: str
) -> list[dict[str, Any]]:
    """robustness.json, .md and .png from DIR/results.jsonl (the rows of ``cases``).

    The descriptive labels (gait, phase, ...) are the cases' own, not the stored ones.
    """
    from sim_bridge.grid.capture import bound_table, with_timing_bounds
    from sim_bridge.grid.plots import heat_map, survival_table
    from sim_bridge.grid.store import ResultStore

    stored = ResultStore(out / "results.jsonl").read()
    public = [{**public_row(stored[c.key]), **dict(c.labels)} for c in cases if c.key in stored]
    public = with_timing_bounds(public)
    (out / "robustness.json").write_text(json.dumps(public, indent=1, sort_keys=True) + "\n")
    table = survival_table(public, gaits)
    bounds = bound_table(public, gaits)
    (out / "robustness.md").write_text(
        f"# {title}\n\n{table}\n\n## Against the box-LIPM capture bound\n\n{bounds}\n"
    )
    heat_map(public, gaits, out / "robustness.png")
    return public


def run(args: argparse.Namespace) -> int:
    """Build the grid, run it on the engine, write the outputs."""
    from sim_bridge.grid.cases import POST_IMPACT, Gait, robustness_cases
    from sim_bridge.grid.engine import ProgressBar, run_cases
    from sim_bridge.grid.store import ResultStore

    gaits = [Gait(g) for g in args.gaits]
    after = POST_IMPACT if args.after is None else float(args.after)
    cases = robustness_cases(
        args.directions, args.moments, gaits, mass=args.mass, speed=args.speed, post_impact=after
    )
    out: Path = args.out
    print(
        f"robustness: {args.directions} directions x {args.moments} moments x "
        f"{len(gaits)} gait(s) x 2 arms = {len(cases)} cases -> {out}",
        flush=True,
    )
    report = run_cases(
        cases,
        ResultStore(out / "results.jsonl"),
        workers=args.workers,
        address=args.address,
        resume=args.resume,
        progress=ProgressBar(),
    )
    push = f"{args.mass or 7.5:g} kg at {args.speed or 4.3:g} m/s"
    title = (
        f"Push survival, {push} at the chest: {args.directions} directions x {args.moments} moments"
    )
    public = write_outputs(out, cases, args.gaits, title)
    from sim_bridge.grid.capture import bound_table
    from sim_bridge.grid.plots import survival_table

    print(report.line())
    print()
    print(survival_table(public, args.gaits))
    print()
    print(bound_table(public, args.gaits))
    print()
    for name in ("robustness.json", "results.jsonl", "robustness.md", "robustness.png"):
        print(f"wrote {out / name}")
    missing = len(cases) - len(public)
    if missing:
        print(f"{missing} cases not finished: run again with --resume")
    return 0 if report.errors == 0 and missing == 0 else 1

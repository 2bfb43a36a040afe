"""``reactive-stepping robustness-check``: a sample of the robustness grid, in-process and over ROS.

    reactive-stepping robustness-check [--sample N] [--seed S]
        [--directions N] [--moments M] [--gaits standing,in_place,walking]
        [--mass KG] [--speed M/S] [--after S]
        [--workers W] [--address ADDR] [--out DIR] [--resume]
        [--time-tolerance S] [--length-tolerance M] [--domain-id ID] [--no-recordings]

Builds the grid of ``robustness`` (same flags, same cases, same keys), picks
``--sample`` of its cases with the fixed ``--seed``, spread over gaits, moments,
directions and both arms (:func:`sim_bridge.grid.transport_check.sample_cases`),
runs each in-process (the grid's ``CaseRunner``; ``--workers`` as for
``robustness``, default 0: serially here) and then over ROS, one case after the
other (bridge, planner and stabilizer as three processes in lockstep, each run in
a ``ROS_DOMAIN_ID`` of its own from ``--domain-id`` on, loopback discovery), and
compares the two: ``fell``, ``fall_time`` and ``time_to_recover`` (null on both
or within ``--time-tolerance``, default one control period), and the modified
footsteps (same count, largest change within ``--length-tolerance``) at every
sample the ROS run has of them (the planner's ``/diagnostics``, every 0.1 s, up to
the fall) against the in-process counters of every tick — the summary figures alone
would differ whenever a footstep is modified in the last 0.1 s before a fall.

Outputs in DIR (default ``out/robustness-check``):

* ``inproc/results.jsonl``, ``ros/results.jsonl`` — the streams (resume checkpoints,
  :mod:`sim_bridge.grid.store`); ``ros/<case>/`` — each ROS run's summary.json,
  run.mcap (unless ``--no-recordings``) and node logs;
* ``robustness-check.json`` — ``{"sample", "seed", "grid", "tolerances", "code",
  "totals", "engine", "cases"}`` (``code``: a digest of the python and YAML files the
  runs import, at the start and the end, and ``changed``);
  each case: its labels (``gait``, ``phase``, ...), ``azimuth_deg``, ``impact_time``,
  ``reactive``, ``inproc`` and ``ros`` (``status``, ``fell``, ``fall_time``,
  ``fall_reason``, ``time_to_recover``, ``footsteps_modified`` {count,
  largest_change}, ``wall_time``, ``real_time_factor``, ``sim_time``; ROS also
  ``ros_domain_id``, ``ros_dir``, ``ros_ticks``, ``ros_timeouts``, ``ros_lost``),
  ``agree``, ``differences`` (text, empty when they agree), ``notes`` (summary
  figures that differ only by the sampling), ``command`` and
  ``ros_command`` (the ``run`` commands that reproduce each side);
* ``robustness-check.md`` — the same as a table, the agreement count and wall times.

Exit status: 0 when every case agrees, 1 on a disagreement, an error or a case
not run, or when the source tree changed during the check (another edit: the two
transports may not have run the same code; run it on a tree nobody edits, e.g. an
extract of ``git archive`` with ``PYTHONPATH`` pointing at it); 130 after Ctrl-C
(``--resume`` continues).
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from reactive_stepping.cli.robustness import (
    _positive_int,
    _workers,
    add_grid_arguments,
)

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

DEFAULT_SAMPLE = 16  # [-] the acceptance's "at least 16 grid cases"
DEFAULT_OUT = "out/robustness-check"
JSON_NAME = "robustness-check.json"
MD_NAME = "robustness-check.md"


def _domain(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 100:
        raise argparse.ArgumentTypeError(f"expected a ROS_DOMAIN_ID in 1..100, got {text}")
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"expected a value >= 0, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``robustness-check``."""
    from sim_bridge.grid.transport_check import DEFAULT_SEED, LENGTH_TOLERANCE, TIME_TOLERANCE

    parser.add_argument(
        "--sample",
        type=_positive_int,
        default=DEFAULT_SAMPLE,
        help=f"cases of the grid to run on both transports ({DEFAULT_SAMPLE})",
    )
    parser.add_argument(
        "--seed", type=int, default=DEFAULT_SEED, help=f"seed of the sample ({DEFAULT_SEED})"
    )
    add_grid_arguments(parser)
    parser.add_argument(
        "--workers",
        type=_workers,
        default=0,
        help="Ray actors for the in-process side (default 0: serially here); "
        "the ROS runs are always serial",
    )
    parser.add_argument("--address", default=None, help="in-process side: join a Ray cluster")
    parser.add_argument("--out", type=Path, default=Path(DEFAULT_OUT), help="output folder")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="keep DIR/{inproc,ros}/results.jsonl and skip the cases already finished in them",
    )
    parser.add_argument(
        "--time-tolerance",
        type=_non_negative,
        default=TIME_TOLERANCE,
        metavar="S",
        help=f"fall_time / time_to_recover agree within this [s] ({TIME_TOLERANCE})",
    )
    parser.add_argument(
        "--length-tolerance",
        type=_non_negative,
        default=LENGTH_TOLERANCE,
        metavar="M",
        help=f"largest footstep change agrees within this [m] ({LENGTH_TOLERANCE})",
    )
    parser.add_argument(
        "--domain-id",
        type=_domain,
        default=None,
        help="ROS_DOMAIN_ID of the first ROS run, the next ones count up "
        "(default: $ROS_DOMAIN_ID, else one from the pid)",
    )
    parser.add_argument(
        "--no-recordings",
        action="store_true",
        help="delete each ROS run's run.mcap once its summary is written",
    )


def run(
    args: argparse.Namespace,
    inproc_factory: Callable[[], Any] | None = None,
    ros_factory: Callable[[], Any] | None = None,
) -> int:
    """Sample, run both transports, compare, write the outputs (factories: tests)."""
    from sim_bridge.grid.cases import POST_IMPACT, Gait, robustness_cases
    from sim_bridge.grid.engine import ProgressBar, run_cases
    from sim_bridge.grid.store import ResultStore
    from sim_bridge.grid.transport_check import (
        ROS_FOLDER,
        InprocCheckRunner,
        RosCaseRunner,
        Tolerances,
        compare_rows,
        default_first_domain,
        domain_ids,
        markdown_report,
        sample_cases,
        source_digest,
        totals,
    )

    digest_start = source_digest()
    gaits = [Gait(g) for g in args.gaits]
    after = POST_IMPACT if args.after is None else float(args.after)
    grid = robustness_cases(
        args.directions, args.moments, gaits, mass=args.mass, speed=args.speed, post_impact=after
    )
    cases = sample_cases(grid, args.sample, args.seed)
    out: Path = args.out
    tol = Tolerances(time=args.time_tolerance, length=args.length_tolerance)
    first = args.domain_id if args.domain_id is not None else default_first_domain()
    print(
        f"robustness-check: {len(cases)} of the {len(grid)} cases of {args.directions} "
        f"directions x {args.moments} moments x {len(gaits)} gait(s) x 2 arms (seed "
        f"{args.seed}), in-process then over ROS (domains from {first}) -> {out}",
        flush=True,
    )
    inproc_store = ResultStore(out / "inproc" / "results.jsonl")
    ros_store = ResultStore(out / ROS_FOLDER / "results.jsonl")
    print("in-process:", flush=True)
    if inproc_factory is None:
        inproc_factory = InprocCheckRunner
    inproc_report = run_cases(
        cases,
        inproc_store,
        workers=args.workers,
        address=args.address,
        resume=args.resume,
        progress=ProgressBar(),
        runner_factory=inproc_factory,
    )
    print(inproc_report.line(), flush=True)
    if ros_factory is None:
        domains = domain_ids(first)
        keep = not args.no_recordings

        def ros_factory() -> Any:
            return RosCaseRunner(out / ROS_FOLDER, domains, keep_recordings=keep)

    print("over ROS:", flush=True)
    ros_report = run_cases(
        cases,
        ros_store,
        workers=0,
        resume=args.resume,
        progress=ProgressBar(),
        runner_factory=ros_factory,
    )
    print(ros_report.line(), flush=True)

    digest_end = source_digest()
    code = {"digest_start": digest_start, "digest_end": digest_end,
            "changed": digest_start != digest_end}
    inproc_rows, ros_rows = inproc_store.read(), ros_store.read()
    rows = [compare_rows(c, inproc_rows.get(c.key), ros_rows.get(c.key), tol) for c in cases]
    push = f"{args.mass or 7.5:g} kg at {args.speed or 4.3:g} m/s"
    title = (
        f"ROS vs in-process, {len(cases)} cases of the robustness grid ({push}, "
        f"{args.directions} directions x {args.moments} moments, seed {args.seed})"
    )
    report = markdown_report(rows, title)
    report += (
        f"\nCode digest (python and YAML files the runs import) {digest_start} at the start, "
        f"{digest_end} at the end" + (": **changed during the check**.\n" if code["changed"]
                                      else " (unchanged).\n")
    )
    doc = {
        "sample": len(cases),
        "seed": args.seed,
        "grid": {
            "directions": args.directions,
            "moments": args.moments,
            "gaits": list(args.gaits),
            "mass": args.mass,
            "speed": args.speed,
            "after": after,
        },
        "tolerances": {"time": tol.time, "length": tol.length},
        "code": code,
        "totals": totals(rows),
        "engine": {"inproc": inproc_report.line(), "ros": ros_report.line()},
        "cases": rows,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / JSON_NAME).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    (out / MD_NAME).write_text(report)
    print()
    print(report)
    for name in (JSON_NAME, MD_NAME):
        print(f"wrote {out / name}")
    disagree = [r for r in rows if not r["agree"]]
    for r in disagree:
        print(f"DISAGREE: {r['command']}: {'; '.join(r['differences'])}")
    if code["changed"]:
        print(
            "robustness-check: the source tree changed during the check (code digest "
            f"{digest_start} -> {digest_end}): the two transports may have run different "
            "code; run it again on a tree nobody edits (e.g. an extract of `git archive`)"
        )
    return 1 if disagree or code["changed"] else 0

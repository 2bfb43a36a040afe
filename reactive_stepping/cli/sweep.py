"""``reactive-stepping sweep``: the A/B table, push direction × reactive off/on × outcome.

    reactive-stepping sweep [--transport ros|inproc] [--directions front,back,...]
                            [--no-scaled] [--duration S] [--out DIR] [--json]
                            [--impact-time S] [--set KEY=VALUE ...]

Runs ``paper_push_<dir>`` (7.5 kg at 4.3 m/s) for every direction and, unless
``--no-scaled``, ``paper_push_scaled_<dir>`` (× 90.3/58) for the four sides,
each with the full controller and ``--reactive off`` then ``on`` (nothing else
differs), and prints a markdown table (the README's results table) with the
command that reproduces each row; ``--json`` prints the rows as JSON instead.
With ``--transport ros`` each run writes ``DIR/<scenario>/<off|on>/`` (summary.json,
run.mcap), one after the other. With ``--transport inproc`` (writing
``DIR/<scenario>/<off|on>/summary.json``) the runs are cases of the grid engine
(:mod:`sim_bridge.grid.engine`): Ray actors (``--workers N``, default every CPU;
``--address`` joins a cluster; ``--workers 0`` serial), one line per run in
``DIR/results.jsonl`` as it finishes, ``--resume`` to continue.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from reactive_stepping.cli.run import (
    add_scenario_arguments,
    apply_scenario_arguments,
    scenario_flags,
)

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

DIRECTIONS = (
    "front",
    "back",
    "left",
    "right",
    "front_left",
    "front_right",
    "back_left",
    "back_right",
)
SCALED_DIRECTIONS = ("front", "back", "left", "right")
TRANSPORTS = ("ros", "inproc")
ARMS = (("off", False), ("on", True))
COLUMNS = (
    "scenario",
    "reactive",
    "fell",
    "fall_time",
    "max_tilt_deg",
    "footsteps_modified",
    "largest_change",
    "time_to_recover",
    "com_tracking_rms",
    "real_time_factor",
    "command",
)


def _directions(text: str) -> list[str]:
    names = [d.strip() for d in text.split(",") if d.strip()]
    unknown = [d for d in names if d not in DIRECTIONS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown direction(s) {unknown} (known: {DIRECTIONS})")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``sweep``."""
    parser.add_argument(
        "--transport",
        choices=TRANSPORTS,
        default="ros",
        help="ros: three processes, recorded (default); inproc: one process",
    )
    parser.add_argument(
        "--directions",
        type=_directions,
        default=list(DIRECTIONS),
        help="comma-separated subset of " + ",".join(DIRECTIONS),
    )
    parser.add_argument(
        "--no-scaled",
        action="store_true",
        help="leave out the mass-scaled pushes (x 90.3/58, four sides)",
    )
    parser.add_argument(
        "--duration", type=float, default=None, help="override the scenario duration [s]"
    )
    parser.add_argument("--out", type=Path, default=Path("out/sweep"), help="output folder")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="inproc: Ray actors (default: every CPU); 0: serial in this process",
    )
    parser.add_argument(
        "--address", default=None, help="inproc: join a running Ray cluster (HEAD_IP:6379)"
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="inproc: skip the runs already finished in DIR/results.jsonl",
    )
    add_scenario_arguments(parser)


def scenarios(directions: Sequence[str], scaled: bool) -> list[str]:
    """Scenario names of the sweep, in table order."""
    names = [f"paper_push_{d}" for d in directions]
    if scaled:
        names += [f"paper_push_scaled_{d}" for d in directions if d in SCALED_DIRECTIONS]
    return names


def command_of(
    scenario: str, arm: str, transport: str, duration: float | None, flags: str = ""
) -> str:
    """The ``reactive-stepping run`` command that reproduces one row (``flags``: ``--set``...)."""
    extra = (f" --duration {duration:g}" if duration is not None else "") + flags
    return (
        f"reactive-stepping run --scenario {scenario} --controller full --reactive {arm} "
        f"--transport {transport}{extra}"
    )


def row_of(
    scenario: str,
    arm: str,
    transport: str,
    duration: float | None,
    summary: Mapping[str, Any],
    flags: str = "",
) -> dict[str, Any]:
    """One table row from a run's summary."""
    modified = summary.get("footsteps_modified") or {}
    return {
        "scenario": scenario,
        "reactive": arm,
        "fell": bool(summary["fell"]),
        "fall_time": summary.get("fall_time"),
        "max_tilt_deg": float(summary["max_tilt_deg"]),
        "footsteps_modified": int(modified.get("count", 0)),
        "largest_change": float(modified.get("largest_change", 0.0)),
        "time_to_recover": summary.get("time_to_recover"),
        "com_tracking_rms": summary.get("com_tracking_rms"),
        "real_time_factor": float(summary["real_time_factor"]),
        "command": command_of(scenario, arm, transport, duration, flags),
    }


def _cell(key: str, value: Any) -> str:
    if value is None:
        return "-"
    if key == "fell":
        return "**fell**" if value else "stands"
    if key == "command":
        return f"`{value}`"
    if key in ("fall_time", "time_to_recover"):
        return f"{value:.2f} s"
    if key in ("largest_change", "com_tracking_rms"):
        return f"{value * 100.0:.1f} cm"
    if key == "max_tilt_deg":
        return f"{value:.1f}°"
    if key == "real_time_factor":
        return f"{value:.2f}"
    return str(value)


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a markdown table."""
    header = "| " + " | ".join(COLUMNS) + " |"
    rule = "|" + "|".join("---" for _ in COLUMNS) + "|"
    lines = [header, rule]
    for row in rows:
        lines.append("| " + " | ".join(_cell(k, row[k]) for k in COLUMNS) + " |")
    return "\n".join(lines)


def engine_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    """``--transport inproc``: every run is one case of the grid engine (Ray or serial).

    Each run writes its line to ``DIR/results.jsonl`` (``--resume`` skips those
    already there); the table rows are built from them, in table order.
    """
    from sim_bridge.grid.cases import Case
    from sim_bridge.grid.engine import ProgressBar, run_cases
    from sim_bridge.grid.store import CaseStatus, ResultStore
    from sim_bridge.summary import write_summary

    cases = [
        Case(
            scenario=scenario,
            reactive=reactive,
            impact_time=args.impact_time,
            azimuth_deg=args.azimuth,
            mass=args.push_mass,
            speed=args.push_speed,
            duration=args.duration,
            stepper_set=tuple(args.stepper_set),
            full_duration=True,
            labels={"arm": arm},
            keep_summary=True,
        )
        for scenario in scenarios(args.directions, not args.no_scaled)
        for arm, reactive in ARMS
    ]
    store = ResultStore(args.out / "results.jsonl")
    report = run_cases(
        cases,
        store,
        workers=args.workers,
        address=args.address,
        resume=args.resume,
        progress=ProgressBar(enabled=not args.json),
    )
    if not args.json:
        print(report.line(), flush=True)
    results = store.read()
    rows: list[dict[str, Any]] = []
    for case in cases:
        r = results.get(case.key)
        if r is None or r.get("status") != CaseStatus.OK.value:
            error = "not run" if r is None else r.get("error")
            raise RuntimeError(f"{case.command()}: {error}")
        write_summary(r["summary"], args.out / case.scenario / case.labels["arm"])
        rows.append(
            {
                "scenario": case.scenario,
                "reactive": case.labels["arm"],
                "fell": bool(r["fell"]),
                "fall_time": r["fall_time"],
                "max_tilt_deg": float(r["max_tilt_deg"]),
                "footsteps_modified": int(r["footsteps_modified"]["count"]),
                "largest_change": float(r["footsteps_modified"]["largest_change"]),
                "time_to_recover": r["time_to_recover"],
                "com_tracking_rms": r["com_tracking_rms"],
                "real_time_factor": float(r["real_time_factor"]),
                "command": case.command(),
            }
        )
    return rows


def run(args: argparse.Namespace) -> int:
    """Run every scenario both ways and print the table."""
    from reactive_stepping.cli.demo import run_arm

    flags = scenario_flags(args)
    rows: list[dict[str, Any]] = []
    if args.transport == "inproc":
        rows = engine_rows(args)
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            print()
            print(markdown_table(rows))
        return 0
    for scenario in scenarios(args.directions, not args.no_scaled):
        for arm, reactive in ARMS:
            if not args.json:
                print(f"running {scenario} reactive {arm} ({args.transport}) ...", flush=True)
            summary = run_arm(
                scenario,
                reactive,
                args.transport,
                args.out / scenario / arm,
                False,
                args.duration,
                lambda sc: apply_scenario_arguments(sc, args),
            )
            rows.append(row_of(scenario, arm, args.transport, args.duration, summary, flags))
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print()
        print(markdown_table(rows))
    return 0

"""``reactive-stepping sweep``: the A/B table, push direction × reactive off/on × outcome.

    reactive-stepping sweep [--transport ros|inproc] [--directions front,back,...]
                            [--no-scaled] [--duration S] [--out DIR] [--json]
                            [--impact-time S] [--set KEY=VALUE ...]

Runs ``paper_push_<dir>`` (7.5 kg at 4.3 m/s) for every direction and, unless
``--no-scaled``, ``paper_push_scaled_<dir>`` (× 90.3/58) for the four sides,
each with the full controller and ``--reactive off`` then ``on`` (nothing else
differs), and prints a markdown table (the README's results table) with the
command that reproduces each row; ``--json`` prints the rows as JSON instead.
Each run writes ``DIR/<scenario>/<off|on>/`` (summary.json, run.mcap with ros).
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
    "front", "back", "left", "right", "front_left", "front_right", "back_left", "back_right"
)
SCALED_DIRECTIONS = ("front", "back", "left", "right")
TRANSPORTS = ("ros", "inproc")
ARMS = (("off", False), ("on", True))
COLUMNS = (
    "scenario", "reactive", "fell", "fall_time", "max_tilt_deg", "footsteps_modified",
    "largest_change", "time_to_recover", "com_tracking_rms", "real_time_factor", "command",
)


def _directions(text: str) -> list[str]:
    names = [d.strip() for d in text.split(",") if d.strip()]
    unknown = [d for d in names if d not in DIRECTIONS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown direction(s) {unknown} (known: {DIRECTIONS})")
    return names


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``sweep``."""
    parser.add_argument("--transport", choices=TRANSPORTS, default="ros",
                        help="ros: three processes, recorded (default); inproc: one process")
    parser.add_argument("--directions", type=_directions, default=list(DIRECTIONS),
                        help="comma-separated subset of " + ",".join(DIRECTIONS))
    parser.add_argument("--no-scaled", action="store_true",
                        help="leave out the mass-scaled pushes (x 90.3/58, four sides)")
    parser.add_argument("--duration", type=float, default=None,
                        help="override the scenario duration [s]")
    parser.add_argument("--out", type=Path, default=Path("out/sweep"), help="output folder")
    parser.add_argument("--json", action="store_true", help="print the rows as JSON")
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


def run(args: argparse.Namespace) -> int:
    """Run every scenario both ways and print the table."""
    from reactive_stepping.cli.demo import run_arm

    flags = scenario_flags(args)
    rows: list[dict[str, Any]] = []
    for scenario in scenarios(args.directions, not args.no_scaled):
        for arm, reactive in ARMS:
            if not args.json:
                print(f"running {scenario} reactive {arm} ({args.transport}) ...", flush=True)
            summary = run_arm(
                scenario, reactive, args.transport, args.out / scenario / arm, False,
                args.duration, lambda sc: apply_scenario_arguments(sc, args),
            )
            rows.append(row_of(scenario, arm, args.transport, args.duration, summary, flags))
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print()
        print(markdown_table(rows))
    return 0

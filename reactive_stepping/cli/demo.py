"""``reactive-stepping demo``: the paper's push from the front, reactive stepping off then on.

    reactive-stepping demo [--out DIR] [--transport ros|inproc] [--scenario NAME]
                           [--duration S] [--no-video]

What ``make demo`` runs (``--out out/demo``). Both arms run the same scenario
with the full controller; the only difference is ``--reactive off|on`` (the
planner's ``stepping.fixed_footsteps``). Writes ``DIR/off/`` and ``DIR/on/``
(summary.json, run.mcap with ``ros``, run.mp4), the report of the on run with
the off run overlaid (``DIR/report/``, from the recordings: ``ros`` only), then
prints a two-line comparison and the paths of the artifacts.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

TRANSPORTS = ("ros", "inproc")
DEFAULT_SCENARIO = "paper_push_front"
CONTROLLER = "full"
ARMS = (("off", False), ("on", True))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``demo``."""
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    parser.add_argument(
        "--transport", choices=TRANSPORTS, default="ros",
        help="ros: three processes over topics, recorded to MCAP (default); inproc: one process",
    )
    parser.add_argument("--scenario", default=DEFAULT_SCENARIO, help="scenario name or file")
    parser.add_argument(
        "--duration", type=float, default=None, help="override the scenario duration [s]"
    )
    parser.add_argument("--no-video", action="store_true", help="skip the MP4 files")


def run_arm(
    scenario_name: str,
    reactive: bool,
    transport: str,
    out_dir: Path,
    video: bool,
    duration: float | None = None,
    prepare: Callable[[Any], Any] | None = None,
) -> dict[str, Any]:
    """One run of the A/B (full controller, ``reactive`` on or off); returns its summary.

    ``prepare``: applied to the loaded scenario first (e.g. ``run``'s ``--set``).
    """
    from sim_bridge.full_controller import with_reactive
    from sim_bridge.robot.config import load_scenario

    scenario = load_scenario(scenario_name).with_duration(duration)
    if prepare is not None:
        scenario = prepare(scenario)
    scenario = with_reactive(scenario, reactive)
    if transport == "inproc":
        from sim_bridge.runner import run_inproc

        return run_inproc(scenario, CONTROLLER, out_dir, video)
    from sim_bridge.ros.runner import run_ros

    return run_ros(scenario, CONTROLLER, out_dir, video, None)


def _seconds(value: Any) -> str:
    return "-" if value is None else f"{float(value):.2f} s"


def outcome_line(label: str, summary: Mapping[str, Any]) -> str:
    """One line: fell / fall time / footsteps modified / max tilt / time to recover."""
    modified = summary.get("footsteps_modified") or {}
    fell = "FELL at " + _seconds(summary.get("fall_time")) if summary["fell"] else "no fall"
    return (
        f"{label:<13} {fell:<16} | footsteps modified {int(modified.get('count', 0)):>2} "
        f"(largest {float(modified.get('largest_change', 0.0)):.3f} m) | "
        f"max tilt {float(summary['max_tilt_deg']):5.1f} deg | "
        f"time to recover {_seconds(summary.get('time_to_recover'))}"
    )


def run(args: argparse.Namespace) -> int:
    """Run both arms, write the report, print the comparison and the artifacts."""
    out: Path = args.out
    video = not args.no_video
    summaries: dict[str, dict[str, Any]] = {}
    for name, reactive in ARMS:
        print(f"running {args.scenario}, reactive {name} ({args.transport}) ...", flush=True)
        summaries[name] = run_arm(
            args.scenario, reactive, args.transport, out / name, video, args.duration
        )
    artifacts: list[Path] = []
    for name, _ in ARMS:
        artifacts.append(out / name / "summary.json")
        if (out / name / "run.mcap").exists():
            artifacts.append(out / name / "run.mcap")
        if video:
            artifacts.append(out / name / "run.mp4")
    report_note = ""
    on_mcap, off_mcap = out / "on" / "run.mcap", out / "off" / "run.mcap"
    if on_mcap.exists() and off_mcap.exists():
        from reactive_stepping.recording.report import write_report

        written = write_report(on_mcap, out / "report", compare=off_mcap)
        artifacts += [Path(f) for f in written["figures"]]
        if "loop_stages" in written:
            artifacts.append(Path(written["loop_stages"]))
        artifacts.append(Path(written["summary"]))
    else:
        report_note = "(no report: it is built from MCAP recordings, use --transport ros)"
    print()
    print(f"{args.scenario} ({args.transport}, controller {CONTROLLER}):")
    for name, _ in ARMS:
        print(outcome_line(f"reactive {name}:", summaries[name]))
    print()
    print("artifacts:")
    for path in artifacts:
        print(f"  {path}")
    if report_note:
        print(report_note)
    return 0

"""``reactive-stepping run``: a MuJoCo scenario with a controller, summary.json (+ run.mp4).

    reactive-stepping run --scenario NAME|FILE [--transport ros|inproc]
                          [--controller posture|full|...] [--reactive on|off]
                          [--out DIR] [--video] [--duration S]
                          [--impact-time S] [--azimuth DEG] [--push-mass KG]
                          [--push-speed M/S] [--set KEY=VALUE ...]

``--impact-time`` moves the pendulum's strike (``push.impact_time``),
``--azimuth`` the side it comes from (``push.azimuth_deg``: 0 front, 90 left),
``--push-mass`` / ``--push-speed`` its bob (``push.mass``, ``push.speed``); ``--set``
changes one planner (StepperConfig) parameter of the scenario, e.g.
``--set timing.min_single_support=0.3`` (repeatable; the value is YAML;
refused with the key named if unknown or out of range). Both apply to both
transports.

``--reactive on|off`` (controller ``full``): off is the planner's
``stepping.fixed_footsteps`` mode (paper Fig. 7) — the only difference between the
two arms of the A/B; absent: the scenario's ``reactive`` (default on).

* ``inproc``: :func:`sim_bridge.runner.run_inproc` — the simulation core and
  the controller in this process (fast; no topics).
* ``ros``: ``sim_bridge.ros.runner.run_ros`` — the bridge (and the controller
  nodes) as their own processes over topics, lockstep, recording
  ``DIR/run.mcap``::

      run_ros(scenario: Scenario, controller: str, out_dir: Path, video: bool,
              duration: float | None) -> dict   # the summary written to DIR/summary.json

Both write ``DIR/summary.json`` (keys in :mod:`sim_bridge.summary`); the
controller defaults to the scenario's ``controller`` field.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import Any

import yaml

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

TRANSPORTS = ("ros", "inproc")
REACTIVE_CHOICES = {"on": True, "off": False}
NO_STEPPER_CONTROLLERS = ("posture", "posture_node")  # --reactive means nothing to them
DEFAULT_TRANSPORT = "ros"  # the bridge plays the hardware over topics


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``run``."""
    parser.add_argument(
        "--scenario", required=True, help="scenario name (config/scenarios) or YAML file"
    )
    parser.add_argument(
        "--transport",
        choices=TRANSPORTS,
        default=DEFAULT_TRANSPORT,
        help=f"ros: bridge process, topics, MCAP; inproc: one process ({DEFAULT_TRANSPORT})",
    )
    parser.add_argument(
        "--controller", default=None, help="controller name (default: the scenario's), e.g. posture"
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output directory (default out/<scenario>)"
    )
    parser.add_argument(
        "--reactive",
        choices=tuple(REACTIVE_CHOICES),
        default=None,
        help="full controller: footstep modification on, or off = fixed footsteps "
        "(default: the scenario's, on)",
    )
    parser.add_argument("--video", action="store_true", help="also write DIR/run.mp4")
    parser.add_argument(
        "--duration", type=float, default=None, help="override the scenario duration [s]"
    )
    add_scenario_arguments(parser)


def _key_value(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` -> (key, value text); the value is read as YAML when applied."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """``--impact-time`` and ``--set``: changes of a scenario (``run``, ``sweep``)."""
    parser.add_argument(
        "--impact-time", type=float, default=None,
        help="move the pendulum's strike to this simulated time [s] (push.impact_time)",
    )
    parser.add_argument(
        "--azimuth", type=float, default=None, metavar="DEG",
        help="side the bob comes from [deg], 0 front, 90 left (push.azimuth_deg)",
    )
    parser.add_argument(
        "--push-mass", type=float, default=None, metavar="KG", help="bob mass [kg] (push.mass)"
    )
    parser.add_argument(
        "--push-speed", type=float, default=None, metavar="M/S",
        help="bob speed at impact [m/s] (push.speed)",
    )
    parser.add_argument(
        "--set", dest="stepper_set", type=_key_value, action="append", default=[],
        metavar="KEY=VALUE",
        help="planner parameter of the scenario, e.g. timing.min_single_support=0.3 "
        "(repeatable)",
    )


def apply_scenario_arguments(scenario: Any, args: argparse.Namespace) -> Any:
    """The scenario with ``--impact-time`` / ``--set`` applied (ConfigError names a bad key)."""
    from sim_bridge.full_controller import with_stepper_overrides

    changes = {
        key: value
        for key, value in (
            ("impact_time", args.impact_time),
            ("azimuth_deg", getattr(args, "azimuth", None)),
            ("mass", getattr(args, "push_mass", None)),
            ("speed", getattr(args, "push_speed", None)),
        )
        if value is not None
    }
    if changes:
        scenario = scenario.with_push(**changes)
    return with_stepper_overrides(
        scenario, {key: yaml.safe_load(value) for key, value in args.stepper_set}
    )


def scenario_flags(args: argparse.Namespace) -> str:
    """The ``--impact-time`` / ``--set`` flags of ``args`` as a command-line suffix."""
    flags = f" --impact-time {args.impact_time:g}" if args.impact_time is not None else ""
    for flag, attr in (("--azimuth", "azimuth"), ("--push-mass", "push_mass"),
                       ("--push-speed", "push_speed")):
        value = getattr(args, attr, None)
        if value is not None:
            flags += f" {flag} {value:g}"
    for key, value in args.stepper_set:
        flags += " --set " + shlex.quote(f"{key}={value}")
    return flags


def run(args: argparse.Namespace) -> int:
    """Run the scenario and print the summary.

    Over ROS, SIGINT/SIGTERM are taken over first thing (before MuJoCo and rclpy are
    imported): the first one stops the run cleanly (summary.json with ``interrupted:
    true``, the MCAP finalized), later ones are ignored with one line each; before
    anything was recorded, one line says so and the exit status is 130.
    """
    if args.transport == "ros":
        from sim_bridge.ros.shutdown import EXIT_INTERRUPTED, ShutdownSignals

        signals = ShutdownSignals(
            "stopping the run: clock, nodes, then the recording (further Ctrl-C are ignored)"
        ).install()
        try:
            return _run(args, signals)
        except KeyboardInterrupt:  # only from code that raises it itself
            print("reactive-stepping run: interrupted: nothing was recorded yet", file=sys.stderr)
            return EXIT_INTERRUPTED
        finally:
            signals.restore()
    return _run(args, None)


def _run(args: argparse.Namespace, signals: Any) -> int:
    from reactive_stepping.errors import ConfigError
    from sim_bridge.full_controller import with_reactive
    from sim_bridge.robot.config import load_scenario

    scenario = apply_scenario_arguments(
        load_scenario(args.scenario).with_duration(args.duration), args
    )
    controller = args.controller if args.controller is not None else scenario.controller
    if args.reactive is not None:
        if controller in NO_STEPPER_CONTROLLERS:
            raise ConfigError(
                "--reactive", args.reactive, f"controller {controller} has no stepper (use full)"
            )
        scenario = with_reactive(scenario, REACTIVE_CHOICES[args.reactive])
    out_dir = args.out if args.out is not None else Path("out") / scenario.name
    if args.transport == "inproc":
        from sim_bridge.controllers import make_controller
        from sim_bridge.runner import run_inproc

        make_controller(controller, scenario=scenario)  # fail fast on an unknown name
        summary = run_inproc(scenario, controller, out_dir, args.video)
    else:
        from sim_bridge.ros.runner import RunInterruptedError, run_ros
        from sim_bridge.ros.shutdown import EXIT_INTERRUPTED

        try:
            summary = run_ros(scenario, controller, out_dir, args.video, None, signals=signals)
        except RunInterruptedError as exc:
            print(f"reactive-stepping run: {exc}", file=sys.stderr)
            return EXIT_INTERRUPTED
    print(json.dumps(summary, indent=2, sort_keys=True))
    print(
        f"wrote {out_dir / 'summary.json'}" + (f" and {out_dir / 'run.mp4'}" if args.video else "")
    )
    return 0

"""``reactive-stepping run``: a MuJoCo scenario with a controller, summary.json (+ run.mp4).

    reactive-stepping run --scenario NAME|FILE [--transport ros|inproc]
                          [--controller posture|full|...] [--reactive on|off]
                          [--out DIR] [--video] [--duration S]

``--reactive on|off`` (controller ``full``): off is the planner's
``stepping.fixed_footsteps`` mode (paper Fig. 7) — the only difference between the
two arms of the A/B; absent: the scenario's ``reactive`` (default on).

* ``inproc``: :func:`sim_bridge.runner.run_inproc` — the simulation core and
  the controller in this process (fast; no topics).
* ``ros``: ``sim_bridge.ros_runner.run_ros`` — the bridge (and the controller
  nodes) as their own processes over topics, lockstep, recording
  ``DIR/run.mcap``. Agreed signature (helper E implements it)::

      run_ros(scenario: Scenario, controller: str, out_dir: Path, video: bool,
              duration: float | None) -> dict   # the summary written to DIR/summary.json

Both write ``DIR/summary.json`` (keys in :mod:`sim_bridge.summary`); the
controller defaults to the scenario's ``controller`` field.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")  # before anything imports MuJoCo
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

TRANSPORTS = ("ros", "inproc")
REACTIVE_CHOICES = {"on": True, "off": False}
NO_STEPPER_CONTROLLERS = ("posture", "posture_node")  # --reactive means nothing to them
DEFAULT_TRANSPORT = "ros"  # the issue: the bridge plays the hardware over topics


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


def run(args: argparse.Namespace) -> int:
    """Run the scenario and print the summary."""
    from reactive_stepping.errors import ConfigError
    from sim_bridge.config import load_scenario
    from sim_bridge.full_controller import with_reactive

    scenario = load_scenario(args.scenario).with_duration(args.duration)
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
        from sim_bridge.ros_runner import run_ros

        summary = run_ros(scenario, controller, out_dir, args.video, None)
    print(json.dumps(summary, indent=2, sort_keys=True))
    print(
        f"wrote {out_dir / 'summary.json'}" + (f" and {out_dir / 'run.mp4'}" if args.video else "")
    )
    return 0

"""The ``reactive-stepping`` command line.

Each subcommand lives in ``reactive_stepping/cli/<name>.py`` and exposes
``add_arguments(parser)`` and ``run(args) -> int``; the module is imported only
when its subcommand runs, so ``plan`` does not pay for importing MuJoCo.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import threading
from collections.abc import Sequence

from reactive_stepping.errors import ReactiveSteppingError

# name -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "plan": (
        "reactive_stepping.cli.plan", "simulate the planner along a walk, write PLAN.csv"
    ),
    "bench": ("reactive_stepping.cli.bench", "time the planner, QP, baseline MPC, stabilizer"),
    "envelope": ("reactive_stepping.cli.envelope", "push-recovery envelope on the ideal LIPM"),
    "run": ("reactive_stepping.cli.run", "run a MuJoCo scenario (bridge + controllers)"),
    "replay": (
        "reactive_stepping.cli.replay", "republish an MCAP recording, like ros2 bag play"
    ),
    "report": ("reactive_stepping.cli.report", "plots and a summary from an MCAP recording"),
    "recover": (
        "reactive_stepping.cli.recover", "rewrite a recording cut by a crash as a complete MCAP"
    ),
    "demo": ("reactive_stepping.cli.demo", "the paper's push, reactive off then on"),
    "sweep": ("reactive_stepping.cli.sweep", "A/B over every push direction"),
    "robustness": (
        "reactive_stepping.cli.robustness", "push survival over directions x moments x gaits"
    ),
    "robustness-check": (
        "reactive_stepping.cli.robustness_check",
        "a sample of the robustness grid in-process and over ROS, compared",
    ),
}


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The top-level parser; only the chosen subcommand's module is imported."""
    parser = argparse.ArgumentParser(prog="reactive-stepping", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if a in SUBCOMMANDS), None)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        if name == chosen:
            importlib.import_module(module).add_arguments(p)
    return parser


EXIT_INTERRUPTED = 130  # 128 + SIGINT


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``reactive-stepping`` (a Ctrl-C: one line, exit status 130)."""
    # A SIGINT inherited as ignored (a background job of a non-interactive shell) would be
    # lost until a subcommand installs its own handler: take it back at once.
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("reactive-stepping: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    module = importlib.import_module(SUBCOMMANDS[args.command][0])
    try:
        return int(module.run(args) or 0)
    except (ReactiveSteppingError, FileNotFoundError) as exc:
        print(f"reactive-stepping {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

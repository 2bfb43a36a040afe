"""``reactive-stepping replay FILE.mcap [--rate R] [--loop] [--topics ...]`` (``ros2 bag play``).

Republishes the recorded messages (raw CDR) with their recorded QoS and
``/clock`` from the recording's time (see :mod:`reactive_stepping.ros.replay` for
the timing, the QoS mapping and how a recorded ``/clock`` is treated). Exits
when the recording has been played (never with ``--loop``); SIGINT/SIGTERM
stop it cleanly (exit code 0). The ROS environment is the caller's
(``ROS_DOMAIN_ID``); DDS discovery stays on loopback unless
``ROS_AUTOMATIC_DISCOVERY_RANGE`` says otherwise.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

# DDS discovery on loopback unless the caller chose otherwise (before rclpy initializes).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``replay``."""
    from reactive_stepping.ros.replay import DEFAULT_CLOCK_RATE, DEFAULT_RATE, DEFAULT_WAIT_TIMEOUT

    parser.add_argument("mcap", type=Path, help="recording (run.mcap)")
    parser.add_argument(
        "--rate",
        type=float,
        default=DEFAULT_RATE,
        help=f"playback speed factor, 2.0 = twice as fast (default {DEFAULT_RATE})",
    )
    parser.add_argument("--loop", action="store_true", help="restart at the end, until Ctrl-C")
    parser.add_argument(
        "--topics",
        nargs="+",
        default=None,
        metavar="TOPIC",
        help="republish only these topics (default: every recorded topic)",
    )
    parser.add_argument(
        "--no-clock",
        dest="clock",
        action="store_false",
        help="do not generate /clock (a recorded /clock is then republished as it is)",
    )
    parser.add_argument(
        "--clock-rate",
        type=float,
        default=DEFAULT_CLOCK_RATE,
        metavar="HZ",
        help="/clock frequency during gaps of the recording [Hz, wall] "
        f"(default {DEFAULT_CLOCK_RATE:g}; /clock also ticks at every recorded instant)",
    )
    parser.add_argument(
        "--wait-for-subscribers",
        type=int,
        default=0,
        metavar="N",
        help="before playing, wait until every publisher has N subscribers, and after the "
        "first instant until reliable ones acknowledged it (default 0: no wait)",
    )
    parser.add_argument(
        "--wait-timeout",
        type=float,
        default=DEFAULT_WAIT_TIMEOUT,
        metavar="S",
        help="give up waiting for subscribers after S [s] and play "
        f"(default {DEFAULT_WAIT_TIMEOUT:g})",
    )


def run(args: argparse.Namespace) -> int:
    """Play the recording; print what was published."""
    from reactive_stepping.errors import InvalidInputError
    from reactive_stepping.ros.replay import check_rates

    check_rates(args.rate, args.clock_rate)
    if args.wait_for_subscribers < 0:
        raise InvalidInputError("--wait-for-subscribers", args.wait_for_subscribers, "must be >= 0")
    if not args.mcap.is_file():
        raise FileNotFoundError(f"no such recording: {args.mcap}")
    from reactive_stepping.recording.mcap_io import cut_notice, is_cut

    if is_cut(args.mcap):
        print(f"reactive-stepping replay: {cut_notice(args.mcap)}", file=sys.stderr, flush=True)

    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from reactive_stepping.ros.replay import (
        ACK_TIMEOUT,
        HANDSHAKE_TIMEOUT,
        NODE_NAME,
        Player,
        load_recording,
    )

    recording = load_recording(args.mcap, topics=args.topics, clock=args.clock)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node(NODE_NAME, context=context)
    try:
        player = Player(node, recording, rate=args.rate, clock_rate=args.clock_rate)
        topics = ", ".join(sorted(player.publishers))
        print(
            f"replaying {args.mcap}: {len(recording.messages)} messages, "
            f"{recording.duration_s:.3f} s recorded, rate {args.rate:g}"
            f"{', loop' if args.loop else ''}; topics: {topics}",
            flush=True,
        )
        handshake = 0.0
        if args.wait_for_subscribers > 0:
            player.wait_for_subscribers(args.wait_for_subscribers, args.wait_timeout, stop)
            handshake = HANDSHAKE_TIMEOUT
        stats = player.play(loop=args.loop, stop=stop, handshake_timeout=handshake)
        if not stop.is_set():
            player.wait_for_acks(ACK_TIMEOUT, stop)
        print(
            f"{'stopped' if stop.is_set() else 'done'}: {sum(stats.published.values())} messages "
            f"{stats.published}, {stats.clock_ticks} /clock, {stats.passes} pass(es), "
            f"{stats.recorded_duration_s:.3f} s recorded in {stats.wall_duration_s:.3f} s wall "
            f"(rate {stats.achieved_rate:.3f}), latest {stats.late_max_s * 1e3:.1f} ms behind, "
            f"handshake {stats.handshake_s * 1e3:.1f} ms",
            flush=True,
        )
        player.destroy()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0

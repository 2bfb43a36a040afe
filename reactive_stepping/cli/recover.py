"""``reactive-stepping recover CUT.mcap [--out FIXED.mcap]``: repair a recording cut by a crash.

A recorder killed with SIGKILL (or a machine that lost power) leaves an MCAP file
without its summary and footer; streaming readers read its complete chunks, but
indexed readers (``rosbags``, ``ros2 bag info``) refuse it ("File end magic is
invalid"). This rewrites it as a complete rosbag2-profile MCAP
(:func:`reactive_stepping.recording.mcap_io.recover`): schemas, channels with
their QoS metadata, every complete message, the ``rosbag2`` metadata record,
summary and footer; it reports how many messages and how much time it kept.
The default output is ``CUT.recovered.mcap`` beside the input; the input is
never modified.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``recover``."""
    parser.add_argument("mcap", type=Path, help="the cut recording (run.mcap)")
    parser.add_argument(
        "--out", type=Path, default=None,
        help="repaired file (default: CUT.recovered.mcap beside the input)",
    )


def run(args: argparse.Namespace) -> int:
    """Rewrite the file; print what was kept."""
    from reactive_stepping.recording.mcap_io import recover

    if not args.mcap.is_file():
        raise FileNotFoundError(f"no such recording: {args.mcap}")
    report = recover(args.mcap, args.out)
    print(report.describe())
    return 0
